//! Messages that name what the user wrote (issue 18, items 6, 8, 9, 11, 12, 14, 16): a design
//! failure names the plant value that causes it, a bad Q entry its key, a duplicate key its path,
//! a number beyond f64 its key, a matrix its shape; plausibility warnings on stderr, once; names
//! bounded for file names. Snapshots of what a user reads, and the exit codes.

use crate::snap::snapshot;
use crate::{amfc, arg, files_in, repo, run, run_cmd};

/// `amfc check scenarios/fig4a.toml --set SET`.
fn check_with(set: &str) -> std::process::Command {
    let mut c = amfc();
    c.args(["check", "scenarios/fig4a.toml", "--set", set]);
    c
}

#[test]
fn design_failures_name_the_plant_value_that_causes_them() {
    // The five of issue 18: each a unit typo of a plant value, which used to blame amfc.z2_max.
    for (name, set) in [
        (
            "design_impossible_bulk_modulus",
            "plant.bulk_modulus_pa=343",
        ),
        (
            "design_impossible_total_volume",
            "plant.total_volume_m3=1790",
        ),
        ("design_impossible_heavy_mass", "plant.mass_kg=1e300"),
        ("design_impossible_light_mass", "plant.mass_kg=1e-300"),
        ("design_impossible_leakage", "plant.leakage_m5_per_n_s=1e10"),
    ] {
        snapshot!(name, check_with(set));
        let key = set.split('=').next().unwrap();
        let out = run_cmd(&mut check_with(set));
        assert_eq!(out.code, 2, "{set}: {}", out.stderr);
        assert!(
            out.stderr
                .starts_with(&format!("error: scenarios/fig4a.toml: {key} = ")),
            "{set}: {}",
            out.stderr
        );
        assert!(
            out.stderr.contains("makes the AMFC design impossible"),
            "{}",
            out.stderr
        );
    }
    // A typical plant with a Z2max set too low still blames Z2max, with the plant's values.
    snapshot!("design_impossible_z2_max", check_with("amfc.z2_max=0.001"));
}

#[test]
fn a_q_entry_or_a_p_that_is_not_positive_definite_is_named() {
    snapshot!("error_q22_negative", check_with("amfc.q22=-1"));
    let out = run_cmd(&mut check_with("amfc.q12=100"));
    assert_eq!(out.code, 2);
    assert!(
        out.stderr
            .starts_with("error: scenarios/fig4a.toml: amfc.q12 = 100 makes Q = "),
        "{}",
        out.stderr
    );
}

/// fig4a.toml with `from` replaced by `to`, written as `dir/name`.
fn fig4a_edited(dir: &std::path::Path, name: &str, from: &str, to: &str) -> String {
    let text = std::fs::read_to_string(repo().join("scenarios/fig4a.toml")).unwrap();
    assert!(text.contains(from), "{from:?}");
    let path = dir.join(name);
    std::fs::write(&path, text.replacen(from, to, 1)).unwrap();
    arg(&path).to_string()
}

#[test]
fn a_duplicate_key_is_named_with_its_path_and_lines() {
    let tmp = tempfile::tempdir().unwrap();
    let path = fig4a_edited(
        tmp.path(),
        "dup.toml",
        "mass_kg = 53.4",
        "mass_kg = 53.4\nmass_kg = 60",
    );
    snapshot!("error_duplicate_key", amfc().args(["check", &path]));
    let path = fig4a_edited(
        tmp.path(),
        "dup_table.toml",
        "[load]",
        "[plant]\nx = 1\n[load]",
    );
    let out = run(&["check", &path]);
    assert_eq!(out.code, 2);
    assert!(
        out.stderr.ends_with(
            "dup_table.toml:18:2: duplicate table [plant]: it is already defined on line 7\n"
        ),
        "{}",
        out.stderr
    );
}

#[test]
fn a_number_beyond_f64_is_one_message_in_a_file_and_in_a_set() {
    let tmp = tempfile::tempdir().unwrap();
    let path = fig4a_edited(tmp.path(), "big.toml", "mass_kg = 53.4", "mass_kg = 1e400");
    snapshot!("error_overflow_in_file", amfc().args(["check", &path]));
    snapshot!("error_overflow_in_set", check_with("plant.mass_kg=1e400"));
    let message = "plant.mass_kg = 1e400 is beyond the largest finite number (1.8e308)\n";
    let file = run(&["check", &path]);
    let set = run_cmd(&mut check_with("plant.mass_kg=1e400"));
    assert!(file.stderr.ends_with(message), "{}", file.stderr);
    assert!(set.stderr.ends_with(message), "{}", set.stderr);
    assert_eq!((file.code, set.code), (2, 2));
}

#[test]
fn a_matrix_of_the_wrong_shape_says_the_shape_wanted() {
    let tmp = tempfile::tempdir().unwrap();
    let path = fig4a_edited(
        tmp.path(),
        "p.toml",
        "q11 = 274.0\n",
        "p = [[1, 0, 0], [0, 1]]\n",
    );
    let path_s = path.clone();
    let out = run(&["check", &path_s, "--set", "amfc.q22=1"]);
    assert_eq!(out.code, 2);
    // The shape is checked when the file is read, before Q and P are compared.
    assert!(
        out.stderr.ends_with(
            "p.toml: amfc.p: must be a 2 x 2 matrix [[p11, p12], [p12, p22]] (2 rows of 2 numbers); row 1 has 3 numbers\n"
        ),
        "{}",
        out.stderr
    );
    snapshot!("error_p_shape", check_with("amfc.p=[[1,0,0],[0,1]]"));
}

#[test]
fn an_empty_format_is_said_to_be_one_and_the_formats_listed() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("out");
    let dir_s = arg(&dir).to_string();
    snapshot!(
        "error_format_empty_entry",
        amfc().args([
            "run",
            "scenarios/fig4a.toml",
            "--out-dir",
            &dir_s,
            "--format",
            "csv,"
        ]),
    );
    for list in [",csv", "csv,,mcap", ""] {
        let out = run(&[
            "run",
            "scenarios/fig4a.toml",
            "--out-dir",
            &dir_s,
            "--format",
            list,
        ]);
        assert_eq!(out.code, 2, "{list:?}");
        assert!(
            out.stderr.starts_with(
                "error: --format: an empty entry is not a format (is there a trailing or doubled comma?); the formats are csv, mcap, svg, comma separated\n"
            ),
            "{list:?}: {}",
            out.stderr
        );
        assert!(files_in(&dir).is_empty());
    }
    // A good list still works, and an unknown entry keeps clap's message.
    let out = run(&[
        "run",
        "scenarios/fig4a.toml",
        "--out-dir",
        &dir_s,
        "--format",
        "cssv",
    ]);
    assert!(
        out.stderr.contains("invalid value 'cssv'"),
        "{}",
        out.stderr
    );
}

#[test]
fn plausibility_warnings_go_to_stderr_once_and_the_run_goes_on() {
    snapshot!(
        "check_warning_command_beyond_speed",
        check_with("reference.velocity_m_per_s=15")
    );
    snapshot!(
        "check_warning_low_supply",
        check_with("plant.supply_pressure_pa=68.6")
    );
    // `amfc run` prints each once, before the design's warnings, and runs (the paper's design
    // in a user's scenario: without amfc.expect_warnings, it warns).
    let out = run(&[
        "run",
        "scenarios/fig4a.toml",
        "--json",
        "--unset",
        "amfc.expect_warnings",
        "--set",
        "reference.velocity_m_per_s=0.04",
        "--set",
        "simulation.duration_s=0.01",
    ]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let lines: Vec<&str> = out.stderr.lines().collect();
    assert!(
        lines[0].starts_with("warning: scenarios/fig4a.toml: reference.velocity_m_per_s = 0.04 is above 0.030753 m/s, the largest steady speed the servo can drive"),
        "{}",
        out.stderr
    );
    assert_eq!(
        lines
            .iter()
            .filter(|l| l.contains("reference.velocity_m_per_s = "))
            .count(),
        1
    );
    assert!(
        lines[1].starts_with("warning: scenarios/fig4a.toml: AMFC design: "),
        "{}",
        out.stderr
    );
    assert_eq!(lines.len(), 2, "{}", out.stderr);
    // --quiet: no warning at all, the same run.
    let quiet = run(&[
        "run",
        "scenarios/fig4a.toml",
        "--json",
        "--quiet",
        "--set",
        "reference.velocity_m_per_s=0.04",
        "--set",
        "simulation.duration_s=0.01",
    ]);
    assert_eq!((quiet.code, quiet.stderr.as_str()), (0, ""));
    assert_eq!(quiet.stdout, out.stdout);
    assert!(out.stdout.contains("\"runs\""));
    // `amfc sweep` warns once about its base scenario, not per case.
    let tmp = tempfile::tempdir().unwrap();
    let sweep = tmp.path().join("sweep.toml");
    let base = repo().join("scenarios/fig4a.toml");
    std::fs::write(
        &sweep,
        format!(
            "base = {:?}\ncontrollers = [\"pid\"]\n[grid]\n\"pid.kp\" = {{ values = [1e5, 2e5, 3e5] }}\n\"simulation.duration_s\" = {{ values = [0.01] }}\n",
            arg(&base)
        ),
    )
    .unwrap();
    let out = run(&[
        "sweep",
        arg(&sweep),
        "--jobs",
        "1",
        "--set",
        "reference.velocity_m_per_s=15",
    ]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let warnings: Vec<&str> = out
        .stderr
        .lines()
        .filter(|l| l.starts_with("warning:"))
        .collect();
    assert_eq!(warnings.len(), 1, "{}", out.stderr);
    assert!(
        warnings[0].starts_with(&format!(
            "warning: {}: base scenario fig4a: reference.velocity_m_per_s = 15 is above 0.030753 m/s",
            arg(&sweep)
        )),
        "{}",
        warnings[0]
    );
    // No bundled scenario warns.
    for entry in std::fs::read_dir(repo().join("scenarios")).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            continue; // scenarios/profiles: the table files
        }
        let text = std::fs::read_to_string(&path).unwrap();
        if text.contains("base =") {
            continue;
        }
        let out = run(&["check", arg(&path)]);
        assert_eq!(
            (out.code, out.stderr.as_str()),
            (0, ""),
            "{}",
            path.display()
        );
    }
}

#[test]
fn a_step_after_the_end_of_the_run_is_refused() {
    snapshot!(
        "error_step_after_the_end",
        check_with("reference.start_s=10")
    );
}

#[test]
fn names_are_bounded_at_validation_so_every_output_file_can_be_written() {
    snapshot!("error_name_blank", check_with("name=\"  \""));
    let long = format!("name=\"{}\"", "a".repeat(300));
    snapshot!("error_name_too_long", check_with(&long));
    // A run with either used to write `  -amfc.csv` or fail at the rename (exit 1); now it exits
    // 2 before any file exists.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("out");
    for set in ["name=\"  \"", long.as_str(), "name=\"a/b\"", "name=\"-x\""] {
        let out = run(&[
            "run",
            "scenarios/fig4a.toml",
            "--set",
            set,
            "--out-dir",
            arg(&dir),
        ]);
        assert_eq!(out.code, 2, "{set}: {}", out.stderr);
        assert!(
            out.stderr
                .starts_with("error: scenarios/fig4a.toml: name: "),
            "{}",
            out.stderr
        );
        assert!(files_in(&dir).is_empty(), "{:?}", files_in(&dir));
    }
    // The longest name writes every file.
    let longest = format!(
        "name=\"{}\"",
        "n".repeat(amfc_core::scenario::MAX_NAME_CHARS)
    );
    let out = run(&[
        "run",
        "scenarios/fig4a.toml",
        "--set",
        &longest,
        "--set",
        "simulation.duration_s=0.01",
        "--out-dir",
        arg(&dir),
        "--plot",
    ]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert_eq!(files_in(&dir).len(), 5, "{:?}", files_in(&dir));
    // A file stem that is no name, with no `name` in the file: the message says to set one.
    let unnamed = fig4a_edited(tmp.path(), "my servo.toml", "name = \"fig4a\"\n", "");
    snapshot!("error_stem_not_a_name", amfc().args(["check", &unnamed]));
}

#[test]
fn a_device_or_a_file_over_10_mib_is_refused_before_it_is_read() {
    // `/dev/zero` used to be read forever; a sweep's file and its base the same.
    for (command, what) in [
        ("check", "scenario"),
        ("run", "scenario"),
        ("sweep", "sweep file"),
    ] {
        let out = run(&[command, "/dev/zero"]);
        assert_eq!(out.code, 2, "{command}: {}", out.stderr);
        assert_eq!(
            out.stderr,
            format!("error: /dev/zero: cannot read {what}: not a regular file (a device, a fifo or a socket)\n"),
            "{command}"
        );
    }
    let tmp = tempfile::tempdir().unwrap();
    let big = tmp.path().join("big.toml");
    std::fs::write(&big, "#".repeat(10 * 1024 * 1024 + 1)).unwrap();
    let out = run(&["check", arg(&big)]);
    assert_eq!(out.code, 2, "{}", out.stderr);
    assert!(
        out.stderr.ends_with(
            "big.toml: cannot read scenario: the scenario is larger than 10485760 bytes (10 MiB)\n"
        ),
        "{}",
        out.stderr
    );
    // Exactly 10 MiB is read (and is then a scenario without its tables).
    std::fs::write(&big, "#".repeat(10 * 1024 * 1024)).unwrap();
    let out = run(&["check", arg(&big)]);
    assert_eq!(out.code, 2, "{}", out.stderr);
    assert!(!out.stderr.contains("larger than"), "{}", out.stderr);
}

/// Issue 27, item 7: the README's first command prints no warning a new user cannot act on: the
/// paper's scenario states its design's warning (`amfc.expect_warnings`), so `run` prints one
/// note; the table shows only the metrics that apply to a step; a scenario that does not expect
/// the warning still warns, and an unknown id is refused with the ids listed.
#[test]
fn the_first_run_prints_a_note_and_only_the_metrics_that_apply() {
    let o = run(&["run", "scenarios/fig4a.toml"]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert_eq!(
        o.stderr,
        "note: scenarios/fig4a.toml: AMFC design: Qtilde is not positive definite at Z2 = 0.006953 and 5 (the Lyapunov sufficient condition is not met), as the scenario expects (amfc.expect_warnings)\n"
    );
    assert!(!o.stdout.contains("gain at sine f") && !o.stdout.contains("phase at sine f"));
    assert!(o.stdout.contains("rise time 10-90 % (ms)"), "{}", o.stdout);
    let o = run(&[
        "run",
        "scenarios/fig4a.toml",
        "--unset",
        "amfc.expect_warnings",
    ]);
    assert!(
        o.stderr.starts_with(
            "warning: scenarios/fig4a.toml: AMFC design: Qtilde is not positive definite"
        ),
        "{}",
        o.stderr
    );
    // A sine shows gain and phase, and no step-response rows.
    let o = run(&[
        "run",
        "scenarios/fig4a.toml",
        "--set",
        "reference={kind=\"sine\", offset_m_per_s=0.01, amplitude_m_per_s=0.002, frequency_hz=50}",
    ]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(o.stdout.contains("gain at sine f (dB)") && o.stdout.contains("phase at sine f (deg)"));
    assert!(!o.stdout.contains("rise time") && !o.stdout.contains("steady-state error"));
    let o = run(&[
        "check",
        "scenarios/fig4a.toml",
        "--set",
        "amfc.expect_warnings=[\"qtilde\"]",
    ]);
    assert_eq!(o.code, 2);
    assert_eq!(
        o.stderr.trim(),
        "error: scenarios/fig4a.toml: amfc.expect_warnings: unknown warning \"qtilde\"; the design warnings are qtilde_not_positive_definite, fast_loop_gain_at_least_2, xi_b_at_least_w_m_squared, z1_beyond_eqn_31, ultimate_bound_vacuous, amfc_fast_loop_unstable, pid_loop_unstable"
    );
    // `amfc design` names each warning's id.
    let o = run(&["design", "scenarios/fig4a.toml"]);
    assert!(o.stdout.contains(
        "warning (qtilde_not_positive_definite): Qtilde is not positive definite at Z2 = 0.006953"
    ));
}

/// Issue 27, item 7: `amfc check` of a sweep file checks it as a sweep (it said "unknown field
/// `base`"), in text and in `--json`, and a broken sweep names its error.
#[test]
fn check_of_a_sweep_file_checks_it_as_a_sweep() {
    let o = run(&["check", "scenarios/sweep_load_theta.toml"]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert_eq!(
        o.stdout,
        "ok: sweep scenarios/sweep_load_theta.toml over fig4a: 117 cases x 2 controllers (amfc, pid); run it with amfc sweep scenarios/sweep_load_theta.toml\n"
    );
    assert!(!o.stderr.contains("unknown field"), "{}", o.stderr);
    let o = run(&["check", "scenarios/sweep_load_theta.toml", "--json"]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let v: serde_json::Value = serde_json::from_str(&o.stdout).unwrap();
    assert_eq!(
        (v["scenario"].as_str(), v["ok"].as_bool()),
        (Some("fig4a"), Some(true))
    );
    let o = run(&[
        "check",
        "scenarios/sweep_load_theta.toml",
        "--set",
        "plant.mass_kg=-1",
    ]);
    assert_eq!(o.code, 2);
    assert_eq!(
        o.stderr.trim(),
        "error: scenarios/sweep_load_theta.toml: base scenario fig4a.toml: plant.mass_kg must be finite and > 0 (got -1)"
    );
}
