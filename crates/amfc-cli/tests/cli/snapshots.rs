//! Snapshots of what a user reads: help, the metrics table, the JSON, the design report and error
//! messages (insta + insta-cmd; the `.snap` files are in `snapshots/` and are checked in).
//!
//! Temporary paths are replaced by `[TMP]`, and full-precision floats are cut to a few significant
//! digits (4 for metrics, as many as docs/model.md §6 prints; 6 for the design), so that a
//! harmless change in the last bits of a result (a reordered sum, another platform's libm) does
//! not break a snapshot: some metrics are rounding noise (the model's steady-state error of
//! -3e-9 %). The numbers themselves are checked elsewhere: `paper.rs` against §6, `files.rs` bit
//! for bit against an in-process run.

use crate::snap::{snapshot, snapshot_cut};
use crate::{amfc, arg};

#[test]
fn help() {
    snapshot!("help", amfc().arg("--help"));
}

#[test]
fn run_help() {
    snapshot!("run_help", amfc().args(["run", "--help"]));
}

#[test]
fn design_help() {
    snapshot!("design_help", amfc().args(["design", "--help"]));
}

#[test]
fn run_fig4a_table() {
    snapshot!(
        "run_fig4a_table",
        amfc().args(["run", "scenarios/fig4a.toml"]),
    );
}

#[test]
fn run_fig4a_json() {
    snapshot_cut!(
        "run_fig4a_json",
        amfc().args(["run", "scenarios/fig4a.toml", "--json"]),
        4,
    );
}

#[test]
fn run_fig4a_with_files() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("out");
    let dir_s = arg(&dir).to_string();
    snapshot!(
        "run_fig4a_with_files",
        amfc().args([
            "run",
            "scenarios/fig4a.toml",
            "--out-dir",
            &dir_s,
            "--format",
            "csv,mcap",
            "--plot",
        ]),
    );
}

#[test]
fn design_fig4a() {
    snapshot!(
        "design_fig4a",
        amfc().args(["design", "scenarios/fig4a.toml"]),
    );
}

#[test]
fn design_my_servo_json() {
    snapshot_cut!(
        "design_my_servo_json",
        amfc().args(["design", "scenarios/my_servo.toml", "--json"]),
        6,
    );
}

#[test]
fn check_fig5() {
    snapshot!("check_fig5", amfc().args(["check", "scenarios/fig5.toml"]));
}

#[test]
fn error_out_of_range() {
    snapshot!(
        "error_out_of_range",
        amfc().args([
            "run",
            "scenarios/fig4a.toml",
            "--set",
            "plant.supply_pressure_pa=-2.1e7",
        ]),
    );
}

#[test]
fn error_syntax() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("broken.toml");
    std::fs::write(&path, "name = \"broken\"\n[plant]\nmass_kg = = 53.4\n").unwrap();
    let p = arg(&path).to_string();
    snapshot!("error_syntax", amfc().args(["check", &p]));
}

#[test]
fn error_unknown_key() {
    snapshot!(
        "error_unknown_key",
        amfc().args(["run", "scenarios/fig4a.toml", "--set", "plant.mas_kg=3"]),
    );
}

#[test]
fn error_missing_file() {
    snapshot!(
        "error_missing_file",
        amfc().args(["run", "scenarios/nope.toml"]),
    );
}

#[test]
fn error_bad_set() {
    snapshot!(
        "error_bad_set",
        amfc().args(["run", "scenarios/fig4a.toml", "--set", "plantmass"]),
    );
}

#[test]
fn error_unwritable_out_dir() {
    let tmp = tempfile::tempdir().unwrap();
    let blocker = tmp.path().join("blocker");
    std::fs::write(&blocker, "a file").unwrap();
    let dir = blocker.join("out");
    let dir_s = arg(&dir).to_string();
    snapshot!(
        "error_unwritable_out_dir",
        amfc().args(["run", "scenarios/fig4a.toml", "--out-dir", &dir_s]),
    );
}

#[test]
fn error_failed_run() {
    snapshot_cut!(
        "error_failed_run",
        amfc().args([
            "run",
            "scenarios/fig4a.toml",
            "--set",
            "plant.total_volume_m3=1e-9",
            "--set",
            "simulation.dt_s=1e-3",
        ]),
        4,
    );
}
