//! A step that comes late (`reference.start_s` > 0) is the step at 0 shifted in time: with a
//! constant load nothing moves before it, so every step-response metric must be the same as
//! for the step at 0 on a run as much shorter, for the model and for every controller, to within
//! what RK4 makes of the jump: the last stage of the step before 0.1 s already sees it (the
//! step at 0 has no step before it), a fraction of a sample, which the HGMFC's relay amplifies. The
//! settling time used to be measured from t = 0 (the model's read 135.8 ms for a step at 0.1 s
//! that settles 35.8 ms after it).

use amfc_core::metrics::Metrics;
use amfc_core::scenario::{ControllerKind, Override, Scenario};

use crate::paper::load_text;

fn metrics(kind: ControllerKind, sets: &[&str]) -> Metrics {
    let o: Vec<Override> = sets.iter().map(|s| Override::parse(s).unwrap()).collect();
    let s = Scenario::parse(&load_text("fig4a"), "fig4a", &o).unwrap();
    s.simulate(kind, &mut amfc_core::observe::NoObserver)
        .unwrap()
        .metrics
}

#[test]
fn a_late_step_has_the_metrics_of_the_step_at_zero() {
    // 0.1 s = 2000 steps of 50 us: the late run is the early one with 2000 samples of rest first.
    let late = ["reference.start_s=0.1", "simulation.duration_s=0.3"];
    for kind in [
        ControllerKind::Model,
        ControllerKind::Amfc,
        ControllerKind::Hgmfc,
        ControllerKind::Pid,
    ] {
        let (early, late) = (metrics(kind, &[]), metrics(kind, &late));
        // Both absent (the model has no ripple), or both there and close.
        let same = |name: &str, a: Option<f64>, b: Option<f64>, tol: f64| match (a, b) {
            (None, None) => {}
            (Some(a), Some(b)) => assert!(
                (a - b).abs() <= tol,
                "{kind}: {name} of the step at 0 is {a}, of the step at 0.1 s {b}"
            ),
            _ => panic!("{kind}: {name} is {a:?} for the step at 0, {b:?} at 0.1 s"),
        };
        // Times to within one sample; percentages to 1e-3 (5e-2 for the relay).
        let pct = if kind == ControllerKind::Hgmfc {
            5e-2
        } else {
            1e-3
        };
        same(
            "settling_time_ms",
            early.settling_time_ms,
            late.settling_time_ms,
            0.05 + 1e-9,
        );
        same(
            "rise_time_ms",
            early.rise_time_ms,
            late.rise_time_ms,
            0.05 + 1e-9,
        );
        same(
            "overshoot_pct",
            early.overshoot_pct,
            late.overshoot_pct,
            pct,
        );
        same("ss_error_pct", early.ss_error_pct, late.ss_error_pct, pct);
        same("ripple_pct", early.ripple_pct, late.ripple_pct, pct);
        same(
            "final_velocity_m_per_s",
            Some(early.final_velocity_m_per_s),
            Some(late.final_velocity_m_per_s),
            if kind == ControllerKind::Hgmfc {
                1e-5
            } else {
                1e-7
            },
        );
        // The rest before the step adds nothing to the integrals, which differ by at most the
        // one sample at the step's instant: r^2 dt and r dt (r = 0.015 m/s, dt = 50 us).
        let (r, dt) = (0.015, 5e-5);
        same("ise", Some(early.ise), Some(late.ise), r * r * dt);
        same("iae", Some(early.iae), Some(late.iae), r * dt);
        same("ise_model", early.ise_model, late.ise_model, r * r * dt);
        // The share of saturated samples counts the samples at rest too.
        if let (Some(a), Some(b)) = (early.saturated_fraction, late.saturated_fraction) {
            let n_early = 4001.0;
            let n_late = 6001.0;
            assert!(
                (a * n_early - b * n_late).abs() <= 1.0 + 1e-9,
                "{kind}: {a} vs {b}"
            );
        }
    }
    // The numbers: the model settles 35.8 ms after the step, not 135.8 ms after t = 0.
    let model = metrics(ControllerKind::Model, &late);
    assert!(
        (model.settling_time_ms.unwrap() - 35.8).abs() < 0.06,
        "{model:?}"
    );
}
