//! Hardware in the loop over UDP (docs/hil.md): the sampled loop split at the wire, both ways.
//!
//! - `amfc plant-server` ([`crate::cmd::plant_server`]): the scenario's plant, valve and
//!   sensing end ([`amfc_core::sampled::PlantEnd`]) served to a controller elsewhere
//!   ([`server::serve`]);
//! - `amfc realtime --plant udp:` ([`crate::cmd::realtime_udp`]): the built-in controller
//!   ([`amfc_core::sampled::SampledLoop`]) driving a plant elsewhere ([`client::drive`]).
//!
//! One concept a module: [`wire`] the datagrams' bytes, [`link`] the socket and what crossed,
//! [`watchdog`] the periods without a valid datagram, [`server`] and [`client`] the two loops.
//! Neither loop is a second copy of the sampled loop: each drives amfc-core's half of it.

pub mod client;
pub mod link;
pub mod server;
pub mod watchdog;
pub mod wire;

use amfc_core::observe::{Column, Every, Observer};

use crate::write::csv::CsvWriter;
use crate::write::Opt;

/// The name of the CSV column of the watchdog's state (0 or 1).
pub const WATCHDOG_COLUMN: &str = "watchdog";

/// The plant server's CSV columns in the ideal loop: `amfc run`'s but the reference model's
/// (the controller's, at the other end), then [`WATCHDOG_COLUMN`].
pub const PLANT_COLUMNS: [Column; 7] = [
    Column::TS,
    Column::RMPerS,
    Column::VMPerS,
    Column::AMPerS2,
    Column::PLPa,
    Column::IMa,
    Column::FLoadN,
];

/// The plant server's CSV columns in a real loop: [`PLANT_COLUMNS`] and the sensor columns
/// (what the sensing end sent, the spool).
pub const PLANT_COLUMNS_REAL: [Column; 10] = [
    Column::TS,
    Column::RMPerS,
    Column::VMPerS,
    Column::AMPerS2,
    Column::PLPa,
    Column::IMa,
    Column::FLoadN,
    Column::VMeasMPerS,
    Column::AMeasMPerS2,
    Column::ISpoolMa,
];

/// The CSV columns of `amfc realtime --plant udp:`: what the controller's end knows (t, r, the
/// pressure received, its command, what the controller read), then the plant's
/// [`WATCHDOG_COLUMN`] as received.
pub const CONTROLLER_COLUMNS: [Column; 6] = [
    Column::TS,
    Column::RMPerS,
    Column::PLPa,
    Column::IMa,
    Column::VMeasMPerS,
    Column::AMeasMPerS2,
];

/// The plant server's columns for a real loop or not.
pub fn plant_columns(real_loop: bool) -> &'static [Column] {
    if real_loop {
        &PLANT_COLUMNS_REAL
    } else {
        &PLANT_COLUMNS
    }
}

/// Where an end's rows go: an observer that also records the watchdog's state of the rows that
/// follow.
pub trait PlantRecord: Observer {
    /// The watchdog's state from the next sample on.
    fn watchdog(&mut self, tripped: bool);
}

impl PlantRecord for Every<Opt<CsvWriter>> {
    fn watchdog(&mut self, tripped: bool) {
        if let Some(csv) = self.inner_mut().0.as_mut() {
            csv.set_flag(tripped);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_plant_columns_are_amfc_runs_but_the_models() {
        for real_loop in [false, true] {
            let expect: Vec<Column> = Column::of_loop(real_loop)
                .iter()
                .copied()
                .filter(|c| !matches!(c, Column::VModelMPerS | Column::AModelMPerS2))
                .collect();
            assert_eq!(plant_columns(real_loop), expect.as_slice());
        }
        // The controller's end: in amfc run's order, every one a column of a real loop.
        let order: Vec<usize> = CONTROLLER_COLUMNS
            .iter()
            .map(|c| Column::ALL.iter().position(|a| a == c).unwrap())
            .collect();
        assert!(order.windows(2).all(|w| w[0] < w[1]));
    }
}
