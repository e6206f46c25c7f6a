//! `amfc tune` and `amfc reproduce` from the outside: the tuned ISE of Fig. 4(a) against
//! docs/model.md §5, the `[pid]` block run back through `amfc run`, and snapshots of the output
//! and the errors. Full-precision numbers in the snapshots are cut to 6 significant digits, so a
//! last-bit change in the core does not break them (the numbers are checked here and in
//! amfc-core's own tests). The full `amfc reproduce` takes minutes in a debug build; it is run,
//! from the release binary, by `tests/test_reproduction.py`.

use serde_json::Value;

use crate::snap::{cut_digits, snapshot, snapshot_cut};
use crate::{amfc, arg, files_in, run};

/// Snapshots `amfc <args>` with numbers cut to 6 significant digits (temporary paths are
/// `[TMP]` by the snapshot filters).
macro_rules! snapshot_args {
    ($name:expr, $args:expr $(,)?) => {
        snapshot_cut!($name, amfc().args($args), 6)
    };
}

#[test]
fn cutting_keeps_six_digits() {
    assert_eq!(cut_digits("kp = 521749.0869456394", 6), "kp = 521749");
    assert_eq!(cut_digits("9.011112303657308e-7", 6), "9.01111e-7");
    assert_eq!(cut_digits("fig4a 259", 6), "fig4a 259");
}

#[test]
fn tune_fig4a_reaches_the_paper_ise_and_its_block_runs() {
    let out = run(&["tune", "scenarios/fig4a.toml", "--json"]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let t: Value = serde_json::from_str(&out.stdout).unwrap();
    let ise = t["ise"].as_f64().unwrap();
    assert!((ise / 9.011e-7 - 1.0).abs() < 0.005, "ISE {ise}");
    assert_eq!(t["method"], "rosenbrock");
    assert_eq!(t["evaluations"], 259);
    assert_eq!(t["stages"], 7);
    assert_eq!(t["stop"], "steps_below_tolerance");
    assert_eq!(t["converged"], true);
    let g = &t["gains"];
    let (kp, ki, kd) = (
        g["kp"].as_f64().unwrap(),
        g["ki"].as_f64().unwrap(),
        g["kd"].as_f64().unwrap(),
    );
    for (k, v) in [("kp", kp), ("ki", ki), ("kd", kd)] {
        assert!(
            t["toml"]
                .as_str()
                .unwrap()
                .contains(&format!("{k} = {v:?} ")),
            "{k} in the block"
        );
    }
    // The gains pasted into the scenario give the tuned ISE, bit for bit.
    let sets = [
        format!("pid.kp={kp:?}"),
        format!("pid.ki={ki:?}"),
        format!("pid.kd={kd:?}"),
    ];
    let mut args = vec!["run", "scenarios/fig4a.toml", "--json"];
    for s in &sets {
        args.extend(["--set", s.as_str()]);
    }
    let out = run(&args);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let r: Value = serde_json::from_str(&out.stdout).unwrap();
    let pid = r["runs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|run| run["controller"] == "pid")
        .unwrap();
    assert_eq!(
        pid["metrics"]["ise"].as_f64().unwrap().to_bits(),
        ise.to_bits()
    );
}

#[test]
fn tune_short_fig4a() {
    snapshot_args!(
        "tune_short_fig4a",
        &[
            "tune",
            "scenarios/fig4a.toml",
            "--set",
            "simulation.duration_s=0.05",
        ],
    );
}

#[test]
fn tune_short_fig4a_nelder_mead_json() {
    snapshot_args!(
        "tune_short_fig4a_nelder_mead_json",
        &[
            "tune",
            "scenarios/fig4a.toml",
            "--set",
            "simulation.duration_s=0.02",
            "--method",
            "nelder-mead",
            "--json",
        ],
    );
}

#[test]
fn tune_with_a_bound_the_search_presses_against_reports_it() {
    snapshot_args!(
        "tune_bounds_active",
        &[
            "tune",
            "scenarios/fig4a.toml",
            "--bounds",
            "kp=0:5e3",
            "--bounds",
            "kd=1:inf",
        ],
    );
    let out = run(&[
        "tune",
        "scenarios/fig4a.toml",
        "--bounds",
        "kp=0:5e3,kd=1:inf",
        "--json",
    ]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let json: Value = serde_json::from_str(&out.stdout).unwrap();
    assert!(json["gains"]["kp"].as_f64().unwrap() <= 5e3);
    assert_eq!(json["bounds"]["kp"][1].as_f64(), Some(5e3));
    // Defaults: 0 to 10^4 times the start (1e3, 1e4, 1).
    assert_eq!(json["bounds"]["ki"][1].as_f64(), Some(1e8));
    // An infinite bound is the string "inf" in JSON, never null (which is "does not exist").
    assert_eq!(json["bounds"]["kd"], serde_json::json!([1.0, "inf"]));
    let active: Vec<(&str, &str)> = json["active_bounds"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| (a["gain"].as_str().unwrap(), a["side"].as_str().unwrap()))
        .collect();
    assert_eq!(active, [("kp", "upper"), ("kd", "lower")]);
}

#[test]
fn tune_where_every_trial_diverges_fails_with_exit_1() {
    // RK4 is unstable for the plant at dt = 4 ms: before, this printed `ISE inf`, "converged"
    // and the start gains with exit 0.
    snapshot_args!(
        "tune_error_every_trial_diverges",
        &[
            "tune",
            "scenarios/fig4a.toml",
            "--set",
            "simulation.dt_s=0.004",
            "--json",
        ],
    );
}

#[test]
fn tune_error_bad_bounds() {
    for (i, bounds) in [
        "kp",
        "kp=1",
        "kq=0:1",
        "kp=a:1",
        "kp=5:1",
        "kp=-1:1",
        "kp=0:1,",
        "kp=2000:3000",
    ]
    .into_iter()
    .enumerate()
    {
        snapshot!(
            format!("tune_error_bad_bounds_{i}"),
            amfc().args(["tune", "scenarios/fig4a.toml", "--bounds", bounds]),
        );
    }
}

/// Issue 27, item 6: a gain bounded twice (in one list or in two `--bounds`) is an error, as a
/// controller or a metric listed twice is; before, the last bound silently won.
#[test]
fn a_gain_bounded_twice_is_an_error() {
    for bounds in [
        vec!["--bounds", "kp=0:1e3,kp=0:2e3"],
        vec!["--bounds", "kp=0:1e3", "--bounds", "ki=0:1e6,kp=0:2e3"],
    ] {
        let mut args = vec!["tune", "scenarios/fig4a.toml"];
        args.extend(bounds);
        let o = run(&args);
        assert_eq!(o.code, 2, "{}", o.stderr);
        assert_eq!(
            o.stderr.trim(),
            "error: --bounds: tune.bounds.kp: given twice (0:1000 and 0:2000); give each gain one bound"
        );
        assert!(o.stdout.is_empty());
    }
}

#[test]
fn tune_help() {
    snapshot!("tune_help", amfc().args(["tune", "--help"]));
}

#[test]
fn tune_error_bad_scenario() {
    snapshot!(
        "tune_error_bad_scenario",
        amfc().args([
            "tune",
            "scenarios/fig4a.toml",
            "--set",
            "plant.current_limit_ma=-1",
        ]),
    );
}

#[test]
fn tune_error_unknown_method() {
    snapshot!(
        "tune_error_unknown_method",
        amfc().args(["tune", "scenarios/fig4a.toml", "--method", "simplex"]),
    );
}

#[test]
fn reproduce_help() {
    snapshot!("reproduce_help", amfc().args(["reproduce", "--help"]));
}

#[test]
fn reproduce_error_unwritable_out_dir() {
    let tmp = tempfile::tempdir().unwrap();
    let blocker = tmp.path().join("blocker");
    std::fs::write(&blocker, "a file").unwrap();
    let dir = blocker.join("out");
    let dir_s = arg(&dir).to_string();
    snapshot_args!(
        "reproduce_error_unwritable_out_dir",
        &["reproduce", "--out-dir", &dir_s],
    );
    assert_eq!(files_in(tmp.path()), vec!["blocker".to_string()]);
}
