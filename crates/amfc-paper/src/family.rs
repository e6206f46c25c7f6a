//! How flat the PID's ISE is (docs/model.md §5): every gain set of a log grid is run at
//! Fig. 4(a); those within a wide tolerance of the best ISE are run at C = 0 (Fig. 4(b)) to see
//! how many oscillate, and those within a narrow tolerance at Fig. 4(c) and Fig. 5 too, to see
//! whether any reproduces the paper's PID claims. The gain sets run on core's lane engine
//! (several per step in SIMD lanes, each bitwise its own run), in blocks spread over rayon's
//! threads, so the result does not depend on the number of threads.

use rayon::prelude::*;
use serde::Serialize;

use super::{Fig, PaperScenarios, ReproduceSettings};
use amfc_core::control::PidGains;
use amfc_core::lanes::{simulate_laws, LaneLaw};
use amfc_core::metrics::Metrics;
use amfc_core::observe::NoObserver;
use amfc_core::scenario::{ControllerKind, Scenario};
use amfc_core::sweep::BLOCK_CASES;
use amfc_core::{Error, Result};

/// A log10 grid of PID gains: for each gain `[first, last, step]` in decades.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FamilyGrid {
    /// log10 Kp (Kp in mA/(m/s)).
    pub kp_log10: [f64; 3],
    /// log10 KI (KI in mA/m).
    pub ki_log10: [f64; 3],
    /// log10 Kd (Kd in mA s^2/m).
    pub kd_log10: [f64; 3],
}

impl FamilyGrid {
    /// docs/model.md §5: Kp 1e3..1e7 and KI 1e2..1e6 in half decades, Kd 1e-2..1e2 in decades
    /// (9 x 9 x 5 = 405 gain sets).
    pub fn paper() -> Self {
        FamilyGrid {
            kp_log10: [3.0, 7.0, 0.5],
            ki_log10: [2.0, 6.0, 0.5],
            kd_log10: [-2.0, 2.0, 1.0],
        }
    }

    /// Checks each axis: finite, step > 0, last >= first, at most 1000 values.
    pub fn validate(&self) -> Result<()> {
        for (name, [first, last, step]) in [
            ("reproduce.family.kp_log10", self.kp_log10),
            ("reproduce.family.ki_log10", self.ki_log10),
            ("reproduce.family.kd_log10", self.kd_log10),
        ] {
            if !(first.is_finite() && last.is_finite() && step > 0.0 && step.is_finite()) {
                return Err(Error::Inconsistent {
                    field: name.into(),
                    message: format!(
                        "[first, last, step] must be finite with step > 0 (got [{first}, {last}, {step}])"
                    ),
                });
            }
            if !(last >= first && (last - first) / step <= 1000.0) {
                return Err(Error::Inconsistent {
                    field: name.into(),
                    message: format!(
                        "needs first <= last and at most 1000 steps (got [{first}, {last}, {step}])"
                    ),
                });
            }
        }
        Ok(())
    }

    fn axis([first, last, step]: [f64; 3]) -> Vec<f64> {
        let n = ((last - first) / step + 1e-9).floor() as usize;
        (0..=n)
            .map(|i| 10f64.powf(first + step * i as f64))
            .collect()
    }

    /// The gain sets, Kp slowest, Kd fastest.
    pub fn gains(&self) -> Vec<PidGains> {
        let (kp, ki, kd) = (
            Self::axis(self.kp_log10),
            Self::axis(self.ki_log10),
            Self::axis(self.kd_log10),
        );
        let mut out = Vec::with_capacity(kp.len() * ki.len() * kd.len());
        for &p in &kp {
            for &i in &ki {
                for &d in &kd {
                    out.push(PidGains {
                        kp: p,
                        ki: i,
                        kd: d,
                    });
                }
            }
        }
        out
    }
}

/// One gain set of the family and how it does in each figure.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FamilyMember {
    /// Kp (mA/(m/s)).
    pub kp: f64,
    /// KI (mA/m).
    pub ki: f64,
    /// Kd (mA s^2/m).
    pub kd: f64,
    /// ISE at Fig. 4(a) ((m/s)^2 s).
    pub ise: f64,
    /// ISE over the family's best.
    pub ise_ratio: f64,
    /// Steady-state error at Fig. 4(a) (%).
    pub fig4a_ss_error_pct: Option<f64>,
    /// Ripple at Fig. 4(b), C = 0 (%); None if that run failed.
    pub fig4b_ripple_pct: Option<f64>,
    /// Steady-state error at Fig. 4(c) (%).
    pub fig4c_ss_error_pct: Option<f64>,
    /// Ripple at Fig. 5 (%).
    pub fig5_ripple_pct: Option<f64>,
}

/// The ISE-flat PID family.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PidFamily {
    /// Gain sets on the grid.
    pub sets: usize,
    /// Of them, runs at Fig. 4(a) that failed (diverged).
    pub failed: usize,
    /// The best ISE on the grid ((m/s)^2 s).
    pub best_ise: f64,
    /// Its gains: Kp (mA/(m/s)).
    pub best_kp: f64,
    /// KI (mA/m).
    pub best_ki: f64,
    /// Kd (mA s^2/m).
    pub best_kd: f64,
    /// The wide tolerance (relative).
    pub wide_tolerance: f64,
    /// The narrow tolerance (relative).
    pub narrow_tolerance: f64,
    /// The ripple above which a run at C = 0 oscillates (%).
    pub oscillation_ripple_pct: f64,
    /// Gain sets within the wide tolerance.
    pub within_wide: usize,
    /// Of them, those that oscillate at C = 0.
    pub within_wide_oscillating: usize,
    /// Gain sets within the narrow tolerance.
    pub within_narrow: usize,
    /// Of them, those that oscillate at C = 0.
    pub within_narrow_oscillating: usize,
    /// The AMFC's ripple at Fig. 5 (%), for comparison.
    pub amfc_fig5_ripple_pct: Option<f64>,
    /// The AMFC's steady-state error at Fig. 4(c) (%), for comparison.
    pub amfc_fig4c_ss_error_pct: Option<f64>,
    /// Narrow members whose Fig. 5 ripple exceeds the AMFC's (the paper's Fig. 5 claim).
    pub fig5_ripple_above_amfc: usize,
    /// Narrow members whose |steady-state error| at Fig. 4(c) exceeds the AMFC's (the paper's
    /// Fig. 4(c) claim).
    pub fig4c_error_above_amfc: usize,
    /// Narrow members that do both.
    pub both_claims: usize,
    /// The narrow member with the largest Fig. 5 ripple.
    pub example: Option<FamilyMember>,
    /// Every narrow member, by ISE.
    pub members: Vec<FamilyMember>,
}

/// The metrics of each gain set of `gains` in `s`, in order (None where the gains are invalid
/// or the run failed): blocks of gain sets on the lane engine, spread over rayon's threads.
fn pid_runs(s: &Scenario, gains: &[PidGains]) -> Vec<Option<Metrics>> {
    gains
        .par_chunks(BLOCK_CASES)
        .flat_map_iter(|chunk| {
            let laws: Vec<Option<LaneLaw>> = chunk
                .iter()
                .map(|&g| s.pid_with(g).ok().map(LaneLaw::Pid))
                .collect();
            let valid: Vec<LaneLaw> = laws.iter().flatten().copied().collect();
            let mut results = simulate_laws(s, &valid).into_iter();
            laws.into_iter()
                .map(|law| law.and_then(|_| results.next().and_then(|r| r.ok())))
                .collect::<Vec<_>>()
        })
        .collect()
}

/// Runs the grid of `settings.family` (docs/model.md §5, "How flat").
pub fn pid_family(scenarios: &PaperScenarios, settings: &ReproduceSettings) -> Result<PidFamily> {
    settings.family.validate()?;
    let grid = settings.family.gains();
    let fig4a = scenarios.get(Fig::Fig4a);
    let fig4a_runs: Vec<(PidGains, Option<Metrics>)> =
        grid.iter().copied().zip(pid_runs(fig4a, &grid)).collect();
    let ok: Vec<(PidGains, Metrics)> = fig4a_runs
        .iter()
        .filter_map(|(g, m)| m.filter(|m| m.ise.is_finite()).map(|m| (*g, m)))
        .collect();
    let Some(&(best_gains, best)) = ok.iter().min_by(|a, b| a.1.ise.total_cmp(&b.1.ise)) else {
        return Err(Error::Inconsistent {
            field: "reproduce.family".into(),
            message: "every gain set of the grid failed at Fig. 4(a)".into(),
        });
    };
    let [wide, narrow] = settings.family_tolerances;
    let within = |tol: f64| -> Vec<(PidGains, Metrics)> {
        ok.iter()
            .filter(|(_, m)| m.ise <= best.ise * (1.0 + tol))
            .copied()
            .collect()
    };
    let oscillates =
        |ripple: Option<f64>| ripple.is_none_or(|r| r > settings.oscillation_ripple_pct);
    let wide_set = within(wide);
    let gains_of = |set: &[(PidGains, Metrics)]| set.iter().map(|(g, _)| *g).collect::<Vec<_>>();
    let wide_ripple: Vec<Option<f64>> = pid_runs(scenarios.get(Fig::Fig4b), &gains_of(&wide_set))
        .into_iter()
        .map(|m| m.and_then(|m| m.ripple_pct))
        .collect();
    let narrow_set = within(narrow);
    let narrow_gains = gains_of(&narrow_set);
    let at = |fig: Fig| pid_runs(scenarios.get(fig), &narrow_gains);
    let (fig4b, fig4c, fig5) = (at(Fig::Fig4b), at(Fig::Fig4c), at(Fig::Fig5));
    let mut members: Vec<FamilyMember> = narrow_set
        .iter()
        .enumerate()
        .map(|(i, (g, m))| FamilyMember {
            kp: g.kp,
            ki: g.ki,
            kd: g.kd,
            ise: m.ise,
            ise_ratio: m.ise / best.ise,
            fig4a_ss_error_pct: m.ss_error_pct,
            fig4b_ripple_pct: fig4b[i].and_then(|m| m.ripple_pct),
            fig4c_ss_error_pct: fig4c[i].and_then(|m| m.ss_error_pct),
            fig5_ripple_pct: fig5[i].and_then(|m| m.ripple_pct),
        })
        .collect();
    members.sort_by(|a, b| a.ise.total_cmp(&b.ise));
    let amfc = |fig: Fig| -> Result<Metrics> {
        Ok(scenarios
            .get(fig)
            .simulate(ControllerKind::Amfc, &mut NoObserver)?
            .metrics)
    };
    let amfc_fig5 = amfc(Fig::Fig5)?.ripple_pct;
    let amfc_fig4c = amfc(Fig::Fig4c)?.ss_error_pct;
    let ripple_above = |m: &FamilyMember| match (m.fig5_ripple_pct, amfc_fig5) {
        (Some(a), Some(b)) => a > b,
        _ => false,
    };
    let error_above = |m: &FamilyMember| match (m.fig4c_ss_error_pct, amfc_fig4c) {
        (Some(a), Some(b)) => a.abs() > b.abs(),
        _ => false,
    };
    let example = members
        .iter()
        .filter(|m| m.fig5_ripple_pct.is_some())
        .max_by(|a, b| {
            a.fig5_ripple_pct
                .unwrap_or(f64::NEG_INFINITY)
                .total_cmp(&b.fig5_ripple_pct.unwrap_or(f64::NEG_INFINITY))
        })
        .copied();
    Ok(PidFamily {
        sets: grid.len(),
        failed: grid.len() - ok.len(),
        best_ise: best.ise,
        best_kp: best_gains.kp,
        best_ki: best_gains.ki,
        best_kd: best_gains.kd,
        wide_tolerance: wide,
        narrow_tolerance: narrow,
        oscillation_ripple_pct: settings.oscillation_ripple_pct,
        within_wide: wide_set.len(),
        within_wide_oscillating: wide_ripple.iter().filter(|r| oscillates(**r)).count(),
        within_narrow: members.len(),
        within_narrow_oscillating: members
            .iter()
            .filter(|m| oscillates(m.fig4b_ripple_pct))
            .count(),
        amfc_fig5_ripple_pct: amfc_fig5,
        amfc_fig4c_ss_error_pct: amfc_fig4c,
        fig5_ripple_above_amfc: members.iter().filter(|m| ripple_above(m)).count(),
        fig4c_error_above_amfc: members.iter().filter(|m| error_above(m)).count(),
        both_claims: members
            .iter()
            .filter(|m| ripple_above(m) && error_above(m))
            .count(),
        example,
        members,
    })
}

#[cfg(test)]
mod tests {
    use super::super::tests::paper;
    use super::*;

    #[test]
    fn the_paper_grid_has_405_sets_kp_slowest() {
        let g = FamilyGrid::paper().gains();
        assert_eq!(g.len(), 405);
        assert!((g[0].kp - 1e3).abs() < 1e-9 && (g[0].kd - 1e-2).abs() < 1e-15);
        assert!((g[4].kd - 1e2).abs() < 1e-9);
        assert!((g[404].kp - 1e7).abs() < 1e-3 && (g[404].ki - 1e6).abs() < 1e-6);
        let bad = FamilyGrid {
            kd_log10: [1.0, 0.0, 1.0],
            ..FamilyGrid::paper()
        };
        assert!(bad
            .validate()
            .unwrap_err()
            .to_string()
            .contains("first <= last"));
    }

    #[test]
    fn a_small_family_around_the_tuned_gains() {
        let mut settings = ReproduceSettings::paper();
        // Kp 10^5.5 and 10^6, KI 10^4.5 and 10^5, Kd 10^-1 and 10^0: 8 sets.
        settings.family = FamilyGrid {
            kp_log10: [5.5, 6.0, 0.5],
            ki_log10: [4.5, 5.0, 0.5],
            kd_log10: [-1.0, 0.0, 1.0],
        };
        let f = pid_family(&paper(), &settings).unwrap();
        assert_eq!(f.sets, 8);
        assert_eq!(f.failed, 0);
        assert!(f.within_narrow >= 1 && f.within_narrow <= f.within_wide);
        assert!(f.best_ise > 9.0e-7 && f.best_ise < 9.2e-7, "{}", f.best_ise);
        assert!(f.members.windows(2).all(|w| w[0].ise <= w[1].ise));
        assert_eq!(f.members.len(), f.within_narrow);
    }
}
