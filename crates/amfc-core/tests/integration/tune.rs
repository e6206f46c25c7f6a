//! The PID ISE tuning of docs/model.md §5 on the paper's Fig. 4(a) scenario: Rosenbrock's
//! method reproduces the reference run exactly (gains, evaluations, stages), Nelder-Mead with
//! SciPy's defaults reproduces SciPy's cross-check, and the `[pid]` block pastes back into the
//! scenario with the same ISE.

use std::path::PathBuf;

use amfc_core::observe::NoObserver;
use amfc_core::optimize::StopReason;
use amfc_core::scenario::{ControllerKind, Scenario};
use amfc_core::tune::{tune_pid, tune_pid_nelder_mead, PidTuning, TuneMethod, TuneSettings};

/// docs/model.md §5, §6: the optimal ISE of r - v at C = 4.9e6 ((m/s)^2 s).
const ISE_REFERENCE: f64 = 9.011e-7;

fn fig4a_text() -> String {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/fig4a.toml");
    std::fs::read_to_string(path).unwrap()
}

fn fig4a() -> Scenario {
    Scenario::parse(&fig4a_text(), "fig4a", &[]).unwrap()
}

/// `x` rounded to 5 significant digits, as docs/model.md prints it.
fn sig5(x: f64) -> String {
    format!("{x:.4e}")
}

fn assert_ise_near_reference(t: &PidTuning) {
    let rel = (t.ise - ISE_REFERENCE).abs() / ISE_REFERENCE;
    assert!(
        rel < 5e-3,
        "ISE {:e} is {:.3} % off {ISE_REFERENCE:e}",
        t.ise,
        100.0 * rel
    );
}

#[test]
fn rosenbrock_reproduces_the_reference_tuning_and_its_block_pastes_back() {
    let scenario = fig4a();
    let t = tune_pid(&scenario, &TuneSettings::paper()).unwrap();
    assert_ise_near_reference(&t);
    // The reference run, digit for digit: Kp = 5.2175e5, KI = 5.4550e4, Kd = 0.66736,
    // ISE = 9.0111e-7, 259 evaluations, 7 stages. The evaluation and stage counts pin down the
    // algorithm's details (tests after whole sweeps, `<=` a success, the Gram-Schmidt rotation).
    assert_eq!(t.method, TuneMethod::Rosenbrock);
    assert_eq!(
        [
            sig5(t.gains.kp),
            sig5(t.gains.ki),
            sig5(t.gains.kd),
            sig5(t.ise)
        ],
        ["5.2175e5", "5.4550e4", "6.6736e-1", "9.0111e-7"],
        "{t:?}"
    );
    assert_eq!((t.evaluations, t.stages), (259, 7), "{t:?}");
    // The default bounds (0 to 10^4 times the start) never meet the paper's search.
    assert!(t.active_bounds().is_empty(), "{t:?}");
    assert_eq!(t.stop, StopReason::StepsBelowTolerance);
    // The scenario file carries these gains to 5 digits.
    for (tuned, file) in [
        (t.gains.kp, scenario.pid_gains().kp),
        (t.gains.ki, scenario.pid_gains().ki),
        (t.gains.kd, scenario.pid_gains().kd),
    ] {
        assert!((tuned - file).abs() <= 1e-4 * file, "{tuned} vs {file}");
    }

    // Paste the block over the file's [pid] table: the same gains, bit for bit the same ISE.
    let text = fig4a_text();
    let start = text.find("[pid]").unwrap();
    let end = text.find("[simulation]").unwrap();
    let pasted = format!("{}{}\n{}", &text[..start], t.to_toml(), &text[end..]);
    let again = Scenario::parse(&pasted, "fig4a", &[]).unwrap();
    assert_eq!(again.pid_gains().kp.to_bits(), t.gains.kp.to_bits());
    assert_eq!(again.pid_gains().ki.to_bits(), t.gains.ki.to_bits());
    assert_eq!(again.pid_gains().kd.to_bits(), t.gains.kd.to_bits());
    let run = again
        .simulate(ControllerKind::Pid, &mut NoObserver)
        .unwrap();
    assert_eq!(run.metrics.ise.to_bits(), t.ise.to_bits());
}

#[test]
fn nelder_mead_reaches_the_same_ise_at_scipys_gains() {
    let t = tune_pid_nelder_mead(&fig4a(), &TuneSettings::paper()).unwrap();
    assert_ise_near_reference(&t);
    // SciPy's cross-check (docs/model.md §5): Kp = 5.2264e5, KI = 5.4546e4, Kd = 0.998,
    // ISE = 9.0111e-7; the flat ISE surface lets the two methods agree on the ISE only.
    assert_eq!(t.method, TuneMethod::NelderMead);
    assert_eq!(
        [
            sig5(t.gains.kp),
            sig5(t.gains.ki),
            format!("{:.3}", t.gains.kd),
            sig5(t.ise)
        ],
        ["5.2264e5", "5.4546e4", "0.998", "9.0111e-7"],
        "{t:?}"
    );
    assert_eq!(t.stop, StopReason::SimplexConverged);
    assert_eq!(t.evaluations, 150, "{t:?}");
}
