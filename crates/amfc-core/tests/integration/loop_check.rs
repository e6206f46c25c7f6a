//! The loop check of docs/model.md §14 against the simulation at two clear points, both with a
//! second-order valve of 628 rad/s (z_v = 0.7) and the exact acceleration: at C = 0 the check
//! says the AMFC's fast loop is unstable and the run limit-cycles between the current limits;
//! at C = 9.8e6 the check says stable and the run settles.

use amfc_core::loop_check::Verdict;
use amfc_core::observe::NoObserver;
use amfc_core::scenario::{ControllerKind, Override, Scenario};

use crate::paper::load_text;

fn with_valve(name: &str) -> Scenario {
    let o: Vec<Override> = [
        "valve.model=\"second_order\"",
        "valve.natural_frequency_rad_per_s=628",
        "valve.damping_ratio=0.7",
    ]
    .iter()
    .map(|s| Override::parse(s).unwrap())
    .collect();
    Scenario::parse(&load_text(name), name, &o).unwrap()
}

#[test]
fn the_verdict_agrees_with_the_simulation_at_two_clear_points() {
    // C = 0 (Fig. 4(b)): about -23 dB of gain margin.
    let s = with_valve("fig4b");
    let check = s.loop_check();
    let m = check.amfc_fast_loop.margins().unwrap();
    assert_eq!(m.verdict, Verdict::Unstable);
    assert!(m.gain_margin_db.unwrap() < -20.0, "{m:?}");
    let run = s.simulate(ControllerKind::Amfc, &mut NoObserver).unwrap();
    let sat = run.metrics.saturated_fraction.unwrap();
    let ripple = run.metrics.ripple_pct.unwrap();
    // The current between its limits most of the time, the velocity swinging by more than r.
    assert!(sat > 0.8, "saturated fraction {sat}");
    assert!(ripple > 50.0, "ripple {ripple} %");

    // C = 9.8e6 (Fig. 4(c)): about +20 dB; the current saturates only in the transient (as
    // with the ideal valve, 14 % of the run) and the velocity settles.
    let s = with_valve("fig4c");
    let m = s.loop_check().amfc_fast_loop.margins().unwrap().clone();
    assert_eq!(m.verdict, Verdict::Stable);
    assert!(m.gain_margin_db.unwrap() > 15.0, "{m:?}");
    let run = s.simulate(ControllerKind::Amfc, &mut NoObserver).unwrap();
    let sat = run.metrics.saturated_fraction.unwrap();
    let ripple = run.metrics.ripple_pct.unwrap();
    assert!(sat < 0.25, "saturated fraction {sat}");
    assert!(ripple < 0.5, "ripple {ripple} %");
}
