//! Design warnings with stable ids: [`DesignWarning`] (an id and its message), the ids there are
//! ([`DESIGN_WARNING_IDS`], listed in docs/scenario.md) and the check of a scenario's
//! `amfc.expect_warnings` ([`expected_warning_ids`]).
//!
//! A warning a scenario expects (the paper's own scenarios state that their design does not meet
//! the sufficient Lyapunov condition) is said as a one-line note by `amfc run` and issues no
//! `amfc.DesignWarning` in Python; any other still warns. A check that adds warnings gives each
//! an id here, so a scenario can expect it.

use serde::Serialize;

use crate::error::{Error, Result};

/// One warning of a design check: a stable id and the message with its numbers.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct DesignWarning {
    /// The warning's id, one of [`DESIGN_WARNING_IDS`]; stable across versions, so a scenario
    /// can name it in `amfc.expect_warnings`.
    pub id: &'static str,
    /// What it says, with its numbers (as `amfc design` prints it after `warning: `).
    pub message: String,
}

/// A design warning's id and what it means, for docs/scenario.md and the messages that list
/// them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WarningId {
    /// The id.
    pub id: &'static str,
    /// When the warning is given.
    pub meaning: &'static str,
}

/// Qtilde is not positive definite at an end of [Z2min, Z2max] (the paper's own design).
pub const QTILDE_NOT_POSITIVE_DEFINITE: &str = "qtilde_not_positive_definite";
/// The sampled fast loop's gain G = b k p22 dt is at least 2.
pub const FAST_LOOP_GAIN_AT_LEAST_2: &str = "fast_loop_gain_at_least_2";
/// xi_b >= w_m^2: the min-max law gives no control.
pub const XI_B_AT_LEAST_W_M_SQUARED: &str = "xi_b_at_least_w_m_squared";
/// Z1 at or beyond eqn 31's limit.
pub const Z1_BEYOND_EQN_31: &str = "z1_beyond_eqn_31";
/// The ultimate bound's ball reaches outside the law's unsaturated region.
pub const ULTIMATE_BOUND_VACUOUS: &str = "ultimate_bound_vacuous";

/// Every design warning's id, in the order the report gives them, then the loop check's
/// ([`crate::loop_check`]: a loop the linear check finds unstable).
pub const DESIGN_WARNING_IDS: [WarningId; 7] = [
    WarningId {
        id: QTILDE_NOT_POSITIVE_DEFINITE,
        meaning: "Qtilde is not positive definite at Z2min or Z2max: the Lyapunov sufficient condition is not met (the paper's own design)",
    },
    WarningId {
        id: FAST_LOOP_GAIN_AT_LEAST_2,
        meaning: "the sampled fast-loop gain G = b k p22 dt is >= 2: the acceleration loop is unstable and the current chatters",
    },
    WarningId {
        id: XI_B_AT_LEAST_W_M_SQUARED,
        meaning: "xi_b >= w_m^2: the min-max law gives u = 0 (eqn 27)",
    },
    WarningId {
        id: Z1_BEYOND_EQN_31,
        meaning: "Z1 >= sqrt(A / K_q,max), against eqn 31",
    },
    WarningId {
        id: ULTIMATE_BOUND_VACUOUS,
        meaning: "the ultimate bound's ball reaches outside the law's unsaturated region",
    },
    WarningId {
        id: crate::loop_check::AMFC_FAST_LOOP_UNSTABLE,
        meaning: "the AMFC's fast loop is unstable with this valve, sensor delay, acceleration source and controller period (docs/model.md §14): expect a limit cycle between the current limits",
    },
    WarningId {
        id: crate::loop_check::PID_LOOP_UNSTABLE,
        meaning: "the PID's loop is unstable with this valve, sensor delay, acceleration source and controller period (docs/model.md §14): expect a limit cycle",
    },
];

/// The ids of `amfc.expect_warnings`, checked: each one of [`DESIGN_WARNING_IDS`] (an unknown
/// one is refused with the ids listed), none twice.
pub fn expected_warning_ids(given: &[String]) -> Result<Vec<&'static str>> {
    let mut out: Vec<&'static str> = Vec::with_capacity(given.len());
    for name in given {
        let Some(known) = DESIGN_WARNING_IDS.iter().find(|w| w.id == name) else {
            return Err(Error::parse(format!(
                "amfc.expect_warnings: unknown warning {}; the design warnings are {}",
                crate::echo::quoted(name),
                DESIGN_WARNING_IDS.map(|w| w.id).join(", ")
            )));
        };
        if out.contains(&known.id) {
            return Err(Error::parse(format!(
                "amfc.expect_warnings: {:?} is listed twice",
                known.id
            )));
        }
        out.push(known.id);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expected_ids_are_known_ones_listed_once() {
        let ids = |names: &[&str]| {
            expected_warning_ids(&names.iter().map(|s| s.to_string()).collect::<Vec<_>>())
        };
        assert_eq!(
            ids(&["qtilde_not_positive_definite"]).unwrap(),
            [QTILDE_NOT_POSITIVE_DEFINITE]
        );
        assert_eq!(ids(&[]).unwrap(), Vec::<&str>::new());
        assert_eq!(
            ids(&["qtilde"]).unwrap_err().to_string(),
            "amfc.expect_warnings: unknown warning \"qtilde\"; the design warnings are qtilde_not_positive_definite, fast_loop_gain_at_least_2, xi_b_at_least_w_m_squared, z1_beyond_eqn_31, ultimate_bound_vacuous, amfc_fast_loop_unstable, pid_loop_unstable"
        );
        // The loop check's warnings can be expected too.
        assert_eq!(
            ids(&["amfc_fast_loop_unstable", "pid_loop_unstable"]).unwrap(),
            [
                crate::loop_check::AMFC_FAST_LOOP_UNSTABLE,
                crate::loop_check::PID_LOOP_UNSTABLE
            ]
        );
        assert_eq!(
            ids(&["z1_beyond_eqn_31", "z1_beyond_eqn_31"])
                .unwrap_err()
                .to_string(),
            "amfc.expect_warnings: \"z1_beyond_eqn_31\" is listed twice"
        );
        let mut seen: Vec<&str> = DESIGN_WARNING_IDS.iter().map(|w| w.id).collect();
        seen.dedup();
        assert_eq!(seen.len(), DESIGN_WARNING_IDS.len());
    }
}
