//! [`Watchdog`]: what an end does when the other goes quiet. Each period either had a new valid
//! datagram (fed) or not; the N-th period in a row without one trips it (the plant's end then
//! holds the valve at 0 mA, as a servo amplifier does when its command line goes quiet; the
//! controller's end sends 0 mA and stops), and the next valid datagram clears it.

use serde::Serialize;

/// Counts the periods without a valid datagram.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Watchdog {
    limit: u64,
    quiet: u64,
    tripped: bool,
    trips: u64,
    periods_tripped: u64,
    first_trip_period: Option<u64>,
}

/// What the watchdog did over a run (the JSON's `watchdog`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct WatchdogReport {
    /// N: periods in a row without a valid datagram that trip it.
    pub periods: u64,
    /// How many times it tripped.
    pub trips: u64,
    /// Periods run while it was tripped.
    pub periods_tripped: u64,
    /// The period in which it first tripped, if it did.
    pub first_trip_period: Option<u64>,
    /// Whether it was tripped when the run ended.
    pub tripped_at_end: bool,
}

impl WatchdogReport {
    /// One line for the table.
    pub fn describe(&self) -> String {
        let n = self.periods;
        match self.first_trip_period {
            None => format!("watchdog ({n} periods): never tripped"),
            Some(first) => format!(
                "watchdog ({n} periods): tripped {} time{}, first in period {first}; {} period{} \
tripped{}",
                self.trips,
                if self.trips == 1 { "" } else { "s" },
                self.periods_tripped,
                if self.periods_tripped == 1 { "" } else { "s" },
                if self.tripped_at_end {
                    "; tripped at the end"
                } else {
                    ""
                }
            ),
        }
    }
}

impl Watchdog {
    /// Trips on the `limit`-th period in a row without a valid datagram (`limit` >= 1).
    pub fn new(limit: u64) -> Self {
        Watchdog {
            limit: limit.max(1),
            quiet: 0,
            tripped: false,
            trips: 0,
            periods_tripped: 0,
            first_trip_period: None,
        }
    }

    /// Period `k` ran fed or not; returns whether the watchdog is tripped for it.
    pub fn period(&mut self, k: u64, fed: bool) -> bool {
        if fed {
            self.quiet = 0;
            self.tripped = false;
        } else {
            self.quiet += 1;
            if self.quiet >= self.limit && !self.tripped {
                self.tripped = true;
                self.trips += 1;
                self.first_trip_period.get_or_insert(k);
            }
        }
        if self.tripped {
            self.periods_tripped += 1;
        }
        self.tripped
    }

    /// Trips it now, in period `k`, whatever the count (a lockstep end's timeout).
    pub fn trip(&mut self, k: u64) {
        if !self.tripped {
            self.tripped = true;
            self.trips += 1;
            self.first_trip_period.get_or_insert(k);
        }
        self.periods_tripped += 1;
    }

    /// Whether it is tripped now.
    pub fn tripped(&self) -> bool {
        self.tripped
    }

    /// What it did.
    pub fn report(&self) -> WatchdogReport {
        WatchdogReport {
            periods: self.limit,
            trips: self.trips,
            periods_tripped: self.periods_tripped,
            first_trip_period: self.first_trip_period,
            tripped_at_end: self.tripped,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_nth_quiet_period_trips_it_and_a_valid_datagram_clears_it() {
        let mut w = Watchdog::new(3);
        // fed, then quiet: the third quiet period in a row is the first tripped one.
        let fed = [true, false, false, false, false, true, false, false, true];
        let got: Vec<bool> = fed
            .iter()
            .enumerate()
            .map(|(k, &f)| w.period(k as u64, f))
            .collect();
        assert_eq!(
            got,
            [false, false, false, true, true, false, false, false, false]
        );
        assert_eq!(
            w.report(),
            WatchdogReport {
                periods: 3,
                trips: 1,
                periods_tripped: 2,
                first_trip_period: Some(3),
                tripped_at_end: false
            }
        );
        assert_eq!(
            w.report().describe(),
            "watchdog (3 periods): tripped 1 time, first in period 3; 2 periods tripped"
        );
        assert_eq!(
            Watchdog::new(10).report().describe(),
            "watchdog (10 periods): never tripped"
        );
        // N = 1: every quiet period is tripped.
        let mut w = Watchdog::new(1);
        assert!(w.period(0, false));
        assert!(!w.period(1, true));
        assert!(w.period(2, false));
        assert_eq!(w.report().trips, 2);
        assert!(w.tripped());
        // A timeout trips it at once.
        let mut w = Watchdog::new(10);
        w.period(0, true);
        w.trip(1);
        assert_eq!(
            w.report().describe(),
            "watchdog (10 periods): tripped 1 time, first in period 1; 1 period tripped; tripped at the end"
        );
    }
}
