//! Snapshots of what a user reads: help, the metrics table, the JSON, the design report and error
//! messages (insta + insta-cmd; the `.snap` files are in `snapshots/` and are checked in).
//!
//! Temporary paths are replaced by `[TMP]`, and full-precision floats are cut to a few significant
//! digits (4 for metrics, as many as docs/model.md §6 prints; 6 for the design), so that a
//! harmless change in the last bits of a result (a reordered sum, another platform's libm) does
//! not break a snapshot: some metrics are rounding noise (the model's steady-state error of
//! -3e-9 %). The numbers themselves are checked elsewhere: `paper.rs` against §6, `files.rs` bit
//! for bit against an in-process run.

use std::process::Command;

use insta_cmd::assert_cmd_snapshot;

use crate::{amfc, arg, run_cmd};

/// Snapshots a command's exit code, stdout and stderr (insta-cmd's layout) after replacing each
/// `(from, to)` pair in them.
fn snapshot_with(name: &str, cmd: &mut Command, replace: &[(&str, &str)], digits: Option<usize>) {
    let line: Vec<String> = std::iter::once("amfc".to_string())
        .chain(cmd.get_args().map(|a| a.to_string_lossy().into_owned()))
        .collect();
    let out = run_cmd(cmd);
    let clean = |s: &str| {
        let mut s = s.to_string();
        for (from, to) in replace {
            s = s.replace(from, to);
        }
        if let Some(n) = digits {
            s = cut_digits(&hide_tiny_percentages(&s), n);
        }
        s
    };
    let text = format!(
        "success: {}\nexit_code: {}\n----- stdout -----\n{}\n----- stderr -----\n{}",
        out.code == 0,
        out.code,
        clean(&out.stdout),
        clean(&out.stderr)
    );
    let mut settings = insta::Settings::clone_current();
    settings.set_omit_expression(true);
    settings.set_description(clean(&line.join(" ")));
    settings.bind(|| insta::assert_snapshot!(name, text));
}

/// Writes a JSON percentage below 1e-4 % as `"[< 1e-4]"`: those are zero up to rounding (the
/// model's steady-state error, the ripple of a settled run), and their digits are noise.
fn hide_tiny_percentages(s: &str) -> String {
    s.lines()
        .map(|line| {
            let Some((key, value)) = line.split_once("_pct\": ") else {
                return line.to_string();
            };
            let number = value.trim_end_matches(',');
            match number.parse::<f64>() {
                Ok(x) if x.abs() < 1e-4 && x != 0.0 => {
                    format!("{key}_pct\": \"[< 1e-4]\"{}", &value[number.len()..])
                }
                _ => line.to_string(),
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
        + if s.ends_with('\n') { "\n" } else { "" }
}

/// Keeps at most `n` significant digits of each decimal number with a fraction (digits are cut,
/// not rounded); integers, exponents and digits inside words (`fig4a`) are left alone.
pub(crate) fn cut_digits(s: &str, n: usize) -> String {
    let c: Vec<char> = s.chars().collect();
    let mut out = String::with_capacity(s.len());
    let mut i = 0;
    while i < c.len() {
        let starts_number =
            c[i].is_ascii_digit() && (i == 0 || !(c[i - 1].is_alphanumeric() || c[i - 1] == '_'));
        if !starts_number {
            out.push(c[i]);
            i += 1;
            continue;
        }
        let start = i;
        while i < c.len() && (c[i].is_ascii_digit() || c[i] == '.') {
            i += 1;
        }
        let mantissa: String = c[start..i].iter().collect();
        if !mantissa.contains('.') {
            out.push_str(&mantissa);
            continue;
        }
        // The integer part is kept whole (it is the magnitude); the fraction is cut.
        let (int, frac) = mantissa.split_once('.').unwrap_or((&mantissa, ""));
        out.push_str(int);
        let mut significant = int.trim_start_matches('0').len();
        let mut kept = String::new();
        for ch in frac.chars() {
            if significant > 0 || ch != '0' {
                significant += 1;
            }
            if significant > n {
                break;
            }
            kept.push(ch);
        }
        if !kept.is_empty() {
            out.push('.');
            out.push_str(&kept);
        }
    }
    out
}

#[test]
fn cutting_digits_keeps_n_significant_ones() {
    assert_eq!(
        cut_digits("\"v\": 0.014564872744123456,", 9),
        "\"v\": 0.0145648727,"
    );
    assert_eq!(cut_digits("1.4570575434850217e-6", 9), "1.45705754e-6");
    assert_eq!(cut_digits("13.200000000000001", 4), "13.20");
    assert_eq!(cut_digits("-3.1919027606204984e-9", 4), "-3.191e-9");
    assert_eq!(cut_digits("fig4a 4001 5e-5", 4), "fig4a 4001 5e-5");
    assert_eq!(cut_digits("G = 10110989.3170 >= 2", 4), "G = 10110989 >= 2");
    assert_eq!(cut_digits("0.0 and 1.5", 4), "0.0 and 1.5");
}

#[test]
fn help() {
    assert_cmd_snapshot!("help", amfc().arg("--help"));
}

#[test]
fn run_help() {
    assert_cmd_snapshot!("run_help", amfc().args(["run", "--help"]));
}

#[test]
fn design_help() {
    assert_cmd_snapshot!("design_help", amfc().args(["design", "--help"]));
}

#[test]
fn run_fig4a_table() {
    assert_cmd_snapshot!(
        "run_fig4a_table",
        amfc().args(["run", "scenarios/fig4a.toml"])
    );
}

#[test]
fn run_fig4a_json() {
    snapshot_with(
        "run_fig4a_json",
        amfc().args(["run", "scenarios/fig4a.toml", "--json"]),
        &[],
        Some(4),
    );
}

#[test]
fn run_fig4a_with_files() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("out");
    let dir_s = arg(&dir).to_string();
    snapshot_with(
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
        &[(dir_s.as_str(), "[TMP]/out")],
        None,
    );
}

#[test]
fn design_fig4a() {
    assert_cmd_snapshot!(
        "design_fig4a",
        amfc().args(["design", "scenarios/fig4a.toml"])
    );
}

#[test]
fn design_my_servo_json() {
    snapshot_with(
        "design_my_servo_json",
        amfc().args(["design", "scenarios/my_servo.toml", "--json"]),
        &[],
        Some(6),
    );
}

#[test]
fn check_fig5() {
    assert_cmd_snapshot!("check_fig5", amfc().args(["check", "scenarios/fig5.toml"]));
}

#[test]
fn error_out_of_range() {
    assert_cmd_snapshot!(
        "error_out_of_range",
        amfc().args([
            "run",
            "scenarios/fig4a.toml",
            "--set",
            "plant.supply_pressure_pa=-2.1e7"
        ])
    );
}

#[test]
fn error_syntax() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("broken.toml");
    std::fs::write(&path, "name = \"broken\"\n[plant]\nmass_kg = = 53.4\n").unwrap();
    let p = arg(&path).to_string();
    snapshot_with(
        "error_syntax",
        amfc().args(["check", &p]),
        &[(arg(tmp.path()), "[TMP]")],
        None,
    );
}

#[test]
fn error_unknown_key() {
    assert_cmd_snapshot!(
        "error_unknown_key",
        amfc().args(["run", "scenarios/fig4a.toml", "--set", "plant.mas_kg=3"])
    );
}

#[test]
fn error_missing_file() {
    assert_cmd_snapshot!(
        "error_missing_file",
        amfc().args(["run", "scenarios/nope.toml"])
    );
}

#[test]
fn error_bad_set() {
    assert_cmd_snapshot!(
        "error_bad_set",
        amfc().args(["run", "scenarios/fig4a.toml", "--set", "plantmass"])
    );
}

#[test]
fn error_unwritable_out_dir() {
    let tmp = tempfile::tempdir().unwrap();
    let blocker = tmp.path().join("blocker");
    std::fs::write(&blocker, "a file").unwrap();
    let dir = blocker.join("out");
    let dir_s = arg(&dir).to_string();
    snapshot_with(
        "error_unwritable_out_dir",
        amfc().args(["run", "scenarios/fig4a.toml", "--out-dir", &dir_s]),
        &[(arg(tmp.path()), "[TMP]")],
        None,
    );
}

#[test]
fn error_failed_run() {
    snapshot_with(
        "error_failed_run",
        amfc().args([
            "run",
            "scenarios/fig4a.toml",
            "--set",
            "plant.total_volume_m3=1e-9",
            "--set",
            "simulation.dt_s=1e-3",
        ]),
        &[],
        Some(4),
    );
}
