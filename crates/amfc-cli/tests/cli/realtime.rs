//! `amfc realtime`: the controller on the wall clock. Every run here is `--no-rt` and short, and
//! nothing checks a timing (CI has 2 shared cores): the trajectory equals the offline run of the
//! same discrete controller, the JSON has its schema, bad input exits 2 with its message, and
//! Ctrl-C exits 130 with no file left.

use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

use amfc_core::observe::{MemoryRecorder, Sample};
use amfc_core::scenario::{ControllerKind, Override, Scenario};
use serde_json::Value;

use crate::{arg, files_in, repo, run};

/// The offline run of the discrete controller `kind` (`Scenario::simulate_with`) on fig4a over
/// `duration_s`, as CSV rows.
fn offline_rows(kind: ControllerKind, duration_s: f64) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(repo().join("scenarios/fig4a.toml")).unwrap();
    let set = Override::parse(&format!("simulation.duration_s={duration_s}")).unwrap();
    let s = Scenario::parse(&text, "fig4a", &[set]).unwrap();
    let mut controller = s.controller(kind).unwrap().unwrap();
    let mut rec = MemoryRecorder::new();
    s.simulate_with(&mut controller, &mut rec).unwrap();
    rec.samples.iter().map(|x| x.values().to_vec()).collect()
}

/// Header and rows of a CSV file.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut reader = csv::Reader::from_path(path).unwrap();
    let header = reader.headers().unwrap().iter().map(String::from).collect();
    let rows = reader
        .records()
        .map(|r| r.unwrap().iter().map(|x| x.parse().unwrap()).collect())
        .collect();
    (header, rows)
}

/// `amfc realtime scenarios/fig4a.toml --no-rt --controller CONTROLLER ARGS...`.
fn realtime(controller: &str, args: &[&str]) -> crate::Output {
    let mut all = vec![
        "realtime",
        "scenarios/fig4a.toml",
        "--no-rt",
        "--controller",
        controller,
    ];
    all.extend_from_slice(args);
    run(&all)
}

#[test]
fn realtime_trajectory_equals_the_offline_discrete_run_exactly() {
    let tmp = tempfile::tempdir().unwrap();
    for (name, kind) in [
        ("amfc", ControllerKind::Amfc),
        ("hgmfc", ControllerKind::Hgmfc),
        ("pid", ControllerKind::Pid),
    ] {
        let out = tmp.path().join(name);
        let o = realtime(name, &["--duration-s", "0.01", "--out-dir", arg(&out)]);
        assert_eq!(o.code, 0, "{}", o.stderr);
        let mut expected = vec![
            format!("fig4a-realtime-{name}.csv"),
            "fig4a-realtime-lateness.svg".to_string(),
        ];
        expected.sort();
        assert_eq!(files_in(&out), expected);
        let (header, rows) = read_csv(&out.join(format!("fig4a-realtime-{name}.csv")));
        assert_eq!(header, Sample::COLUMNS);
        let offline = offline_rows(kind, 0.01);
        // 200 periods of one RK4 step, and the sample at t = 0.01 s.
        assert_eq!(rows.len(), 201);
        assert_eq!(rows.len(), offline.len());
        for (k, (a, b)) in rows.iter().zip(&offline).enumerate() {
            for (j, (x, y)) in a.iter().zip(b).enumerate() {
                assert_eq!(
                    x.to_bits(),
                    y.to_bits(),
                    "{name} row {k}, {}: {x} vs {y}",
                    header[j]
                );
            }
        }
        let svg = std::fs::read_to_string(out.join("fig4a-realtime-lateness.svg")).unwrap();
        roxmltree::Document::parse(&svg).expect("the lateness plot is well-formed SVG");
        assert!(svg.contains("wake-up lateness"));
        assert!(o.stdout.contains("wrote:"), "{}", o.stdout);
    }
}

#[test]
fn realtime_amfc_agrees_with_amfc_run() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let o = realtime("amfc", &["--duration-s", "0.02", "--out-dir", arg(&out)]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let o = run(&[
        "run",
        "scenarios/fig4a.toml",
        "--set",
        "simulation.duration_s=0.02",
        "--format",
        "csv",
        "--out-dir",
        arg(&out),
    ]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let (h1, live) = read_csv(&out.join("fig4a-realtime-amfc.csv"));
    let (h2, offline) = read_csv(&out.join("fig4a-amfc.csv"));
    assert_eq!(h1, h2);
    assert_eq!(live.len(), offline.len());
    for (k, (a, b)) in live.iter().zip(&offline).enumerate() {
        for (j, (x, y)) in a.iter().zip(b).enumerate() {
            assert!(
                (x - y).abs() <= 1e-9 * x.abs().max(y.abs()),
                "row {k}, {}: {x} vs {y}",
                h1[j]
            );
        }
    }
}

/// A real loop (fig4a_real: a second-order valve, noisy, quantised, delayed sensors and a
/// differentiated acceleration) on the wall clock writes `amfc run`'s CSV of it to the last
/// byte: the same sampled loop, its extra columns, its noise stream.
#[test]
fn realtime_of_a_real_loop_writes_amfc_runs_csv_byte_for_byte() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    for controller in ["amfc", "pid"] {
        let o = run(&[
            "realtime",
            "scenarios/fig4a_real.toml",
            "--no-rt",
            "--quiet",
            "--controller",
            controller,
            "--duration-s",
            "0.05",
            "--out-dir",
            arg(&out),
        ]);
        assert_eq!(o.code, 0, "{}", o.stderr);
        let o = run(&[
            "run",
            "scenarios/fig4a_real.toml",
            "--quiet",
            "--set",
            "simulation.duration_s=0.05",
            "--set",
            &format!("controllers=[\"{controller}\"]"),
            "--format",
            "csv",
            "--out-dir",
            arg(&out),
        ]);
        assert_eq!(o.code, 0, "{}", o.stderr);
        let name = |kind: &str| {
            std::fs::read(out.join(format!("fig4a_real-{kind}{controller}.csv"))).unwrap()
        };
        let (live, offline) = (name("realtime-"), name(""));
        assert!(String::from_utf8_lossy(&live).starts_with(&Sample::ALL_COLUMNS.join(",")));
        assert_eq!(live.len(), offline.len(), "{controller}");
        assert!(live == offline, "{controller}: the CSVs differ");
    }
}

/// Checks `value` is an object with exactly `keys` (serde_json's map sorts them; the order
/// of the text is checked by [`check_order`]).
fn assert_keys(value: &Value, keys: &[&str]) {
    let object = value
        .as_object()
        .unwrap_or_else(|| panic!("not an object: {value}"));
    let mut expected = keys.to_vec();
    expected.sort_unstable();
    assert_eq!(object.keys().collect::<Vec<_>>(), expected, "{value}");
}

/// The keys of the JSON text in the issue's order.
fn check_order(text: &str) {
    let p = ["p50", "p99", "p999", "max"];
    let mut keys = vec!["period_s", "periods", "missed_deadlines", "lateness_us"];
    keys.extend(p);
    keys.push("compute_ns");
    keys.extend(p);
    keys.push("work_ns");
    keys.extend(p);
    keys.extend(["settings", "memory_locked", "cpu", "policy", "priority"]);
    assert!(crate::keys_in_order(text, &keys), "{text}");
}

/// The JSON report's schema: every key, its type, and p50 <= p99 <= p999 <= max.
fn check_schema(json: &Value, periods: u64) {
    assert_keys(
        json,
        &[
            "period_s",
            "periods",
            "missed_deadlines",
            "lateness_us",
            "compute_ns",
            "work_ns",
            "settings",
        ],
    );
    assert!((json["period_s"].as_f64().unwrap() - 5e-5).abs() < 1e-18);
    assert_eq!(json["periods"].as_u64(), Some(periods));
    assert!(json["missed_deadlines"].as_u64().unwrap() <= periods);
    for (key, integers) in [
        ("lateness_us", false),
        ("compute_ns", true),
        ("work_ns", true),
    ] {
        let p = &json[key];
        assert_keys(p, &["p50", "p99", "p999", "max"]);
        let values: Vec<f64> = ["p50", "p99", "p999", "max"]
            .iter()
            .map(|q| {
                if integers {
                    p[q].as_u64().unwrap_or_else(|| panic!("{key}.{q}: {p}")) as f64
                } else {
                    p[q].as_f64().unwrap_or_else(|| panic!("{key}.{q}: {p}"))
                }
            })
            .collect();
        assert!(values[0] >= 0.0, "{key}: {p}");
        assert!(values.windows(2).all(|w| w[0] <= w[1]), "{key}: {p}");
    }
    // Compute is part of the work.
    assert!(json["compute_ns"]["p50"].as_u64() <= json["work_ns"]["max"].as_u64());
    let settings = &json["settings"];
    assert_keys(settings, &["memory_locked", "cpu", "policy", "priority"]);
    // --no-rt asks for nothing; what it reads back may still show a policy or a CPU set from
    // outside (chrt, taskset), so only the types are fixed.
    assert_eq!(settings["memory_locked"], Value::Bool(false));
    assert!(settings["cpu"].is_null() || settings["cpu"].is_u64());
    assert!(settings["policy"].is_null() || settings["policy"].is_string());
    assert!(settings["priority"].is_null() || settings["priority"].is_i64());
}

#[test]
fn realtime_json_has_the_keys_of_the_issue() {
    let o = realtime("pid", &["--duration-s", "0.02", "--json"]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let json: Value = serde_json::from_str(&o.stdout).expect("stdout is only the JSON");
    check_schema(&json, 400);
    check_order(&o.stdout);
}

#[test]
fn realtime_two_seconds_of_amfc_run_40000_periods() {
    let o = realtime("amfc", &["--duration-s", "2", "--json"]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let json: Value = serde_json::from_str(&o.stdout).unwrap();
    check_schema(&json, 40_000);
    check_order(&o.stdout);
}

#[test]
fn realtime_help() {
    crate::snap::snapshot!("realtime_help", crate::amfc().args(["realtime", "--help"]));
}

#[test]
fn realtime_table_names_each_figure() {
    let o = realtime("hgmfc", &["--duration-s", "0.005"]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    for text in [
        "fig4a: hgmfc on the wall clock",
        "period 50 us (20000 Hz), 100 periods",
        "settings: memory not locked",
        "missed deadlines: ",
        "p50",
        "p99.9",
        "wake-up lateness (us)",
        "controller compute (ns)",
        "period's work (ns)",
    ] {
        assert!(o.stdout.contains(text), "{text:?} in\n{}", o.stdout);
    }
    assert!(!o.stdout.contains("wrote:"));
}

#[test]
fn realtime_bad_input_exits_2_with_a_message_naming_the_flag() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    for (value, shown) in [
        ("0", "0"),
        ("-1", "-1"),
        ("nan", "NaN"),
        ("inf", "inf"),
        ("1e9", "1000000000"),
        ("3601", "3601"),
    ] {
        let o = realtime("amfc", &["--duration-s", value, "--out-dir", arg(&out)]);
        assert_eq!(o.code, 2, "{value}: {}", o.stderr);
        assert_eq!(
            o.stderr,
            format!("error: --duration-s must be finite, > 0 and <= 3600 s (got {shown})\n")
        );
        assert!(o.stdout.is_empty());
    }
    let o = realtime("amfc", &["--duration-s", "1e-6"]);
    assert_eq!(o.code, 2, "{}", o.stderr);
    assert!(
        o.stderr
            .contains("--duration-s 1e-6 is less than half the controller period"),
        "{}",
        o.stderr
    );
    for unknown in ["foo", "model", "open_loop"] {
        let o = realtime(unknown, &["--duration-s", "0.01"]);
        assert_eq!(o.code, 2, "{}", o.stderr);
        assert!(
            o.stderr.contains(&format!(
                "invalid value '{unknown}' for '--controller <CONTROLLER>'"
            )) && o.stderr.contains("[possible values: amfc, hgmfc, pid]"),
            "{}",
            o.stderr
        );
    }
    let o = run(&["realtime", "scenarios/fig4a.toml", "--no-rt"]);
    assert_eq!(o.code, 2);
    assert!(
        o.stderr.contains("--controller <CONTROLLER>"),
        "{}",
        o.stderr
    );
    let o = realtime(
        "amfc",
        &[
            "--duration-s",
            "0.01",
            "--set",
            "simulation.sampling=\"per_stage\"",
        ],
    );
    assert_eq!(o.code, 2, "{}", o.stderr);
    assert!(o.stderr.contains("per_stage"), "{}", o.stderr);
    let o = realtime("amfc", &["--set", "plant.mass_kg=-1"]);
    assert_eq!(o.code, 2, "{}", o.stderr);
    assert!(o.stderr.contains("plant.mass_kg"), "{}", o.stderr);
    assert_eq!(files_in(&out), Vec::<String>::new());
}

#[test]
fn realtime_refuses_a_csv_past_max_output_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    // 0.01 s: 201 rows of 9 columns at 20 bytes and the header; the lateness plot at 40 KiB.
    let o = realtime(
        "amfc",
        &[
            "--duration-s",
            "0.01",
            "--out-dir",
            arg(&out),
            "--max-output-bytes",
            "10000",
        ],
    );
    assert_eq!(o.code, 2, "{}", o.stderr);
    let estimate =
        201 * 9 * 20 + Sample::COLUMNS.iter().map(|c| c.len() + 1).sum::<usize>() + (40 << 10);
    assert!(
        o.stderr
            .contains(&format!("would take about {estimate} bytes"))
            && o.stderr.contains("past the bound of 10000 bytes")
            && o.stderr.contains("--max-output-bytes"),
        "{}",
        o.stderr
    );
    assert_eq!(files_in(&out), Vec::<String>::new());
    // Without files there is nothing to bound; with the bound raised it runs.
    let o = realtime(
        "amfc",
        &["--duration-s", "0.01", "--max-output-bytes", "10"],
    );
    assert_eq!(o.code, 0, "{}", o.stderr);
    let bound = (estimate + 1).to_string();
    let o = realtime(
        "amfc",
        &[
            "--duration-s",
            "0.01",
            "--out-dir",
            arg(&out),
            "--max-output-bytes",
            &bound,
        ],
    );
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert_eq!(files_in(&out).len(), 2);
}

/// Issue 27, item 4: realtime's run lasts `--duration-s`, so the size bound names that flag, not
/// `simulation.duration_s` (which realtime does not read).
#[test]
fn realtime_past_max_output_bytes_names_duration_s_not_the_scenario_key() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("d");
    let o = realtime("pid", &["--duration-s", "3600", "--out-dir", arg(&out)]);
    assert_eq!(o.code, 2, "{}", o.stderr);
    assert!(
        o.stderr.contains("shorten the run (--duration-s)")
            && !o.stderr.contains("simulation.duration_s"),
        "{}",
        o.stderr
    );
    assert_eq!(files_in(&out), Vec::<String>::new());
}

/// Issue 27, item 2, the run-time part on the wall clock: a reference model whose state
/// overflows ends the run with exit 1 naming the model.
#[test]
fn realtime_with_a_model_that_overflows_fails_naming_the_model() {
    let o = realtime(
        "pid",
        &[
            "--duration-s",
            "0.02",
            "--set",
            "model.natural_frequency_rad_per_s=1e5",
        ],
    );
    assert_eq!(o.code, 1, "{}", o.stderr);
    assert!(
        o.stderr.contains("error: ") && o.stderr.contains("model"),
        "{}",
        o.stderr
    );
}

#[cfg(target_os = "linux")]
#[test]
fn realtime_ctrl_c_prints_what_was_measured_exits_130_and_leaves_no_file() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let child = crate::amfc()
        .args([
            "realtime",
            "scenarios/fig4a.toml",
            "--no-rt",
            "--controller",
            "amfc",
            "--duration-s",
            "600",
            "--set",
            "simulation.record_every=1000",
            "--json",
            "--out-dir",
            arg(&out),
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The temporary CSV exists once the handler is installed and the loop is about to start.
    let start = Instant::now();
    while files_in(&out).is_empty() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the loop never started"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(300));
    let killed = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let o = child.wait_with_output().unwrap();
    let stderr = String::from_utf8(o.stderr).unwrap();
    assert_eq!(o.status.code(), Some(130), "{stderr}");
    assert!(
        stderr.contains("error: interrupted after ")
            && stderr.contains(" of 12000000 periods; no file was written"),
        "{stderr}"
    );
    let json: Value = serde_json::from_slice(&o.stdout).expect("the report so far");
    let periods = json["periods"].as_u64().unwrap();
    assert!(periods < 12_000_000, "{periods}");
    if periods > 0 {
        check_schema(&json, periods);
    }
    assert_eq!(files_in(&out), Vec::<String>::new(), "partial files left");
}
