//! Commands and loads from tables, `amfc bode`, `amfc check --json`, a scenario on standard
//! input, and the plots' command line and sub-pixel coordinates, end to end.

use std::io::Write;
use std::path::Path;
use std::process::Stdio;

use crate::snap::{snapshot, snapshot_cut};
use crate::{amfc, arg, files_in, repo, run, run_cmd};

/// fig4a's text with its `[reference]` replaced by `reference` (the TOML lines of the table).
fn fig4a_with_reference(reference: &str) -> String {
    let text = std::fs::read_to_string(repo().join("scenarios/fig4a.toml")).unwrap();
    let from = "[reference]\nkind = \"step\"\nvelocity_m_per_s = 0.015            # the text's 0.0015 does not fit the figures (docs/model.md §2)\n";
    assert!(text.contains(from));
    text.replace(from, &format!("[reference]\n{reference}\n"))
}

/// How many coordinates of the SVG's polylines have a fractional part.
fn fractional_points(svg: &str) -> usize {
    svg.split("points=\"")
        .skip(1)
        .filter_map(|rest| rest.split('"').next())
        .flat_map(|p| p.split([' ', ',']))
        .filter_map(|v| v.parse::<f64>().ok())
        .filter(|v| v.fract() != 0.0)
        .count()
}

#[test]
fn a_table_command_from_a_csv_file_gives_the_steps_csv_byte_for_byte() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("scenarios");
    std::fs::create_dir_all(dir.join("profiles")).unwrap();
    std::fs::write(
        dir.join("profiles/step.csv"),
        "t_s,r_m_per_s\n0.0,0.015\n0.2,0.015\n",
    )
    .unwrap();
    let table = dir.join("fig4a.toml");
    std::fs::write(
        &table,
        fig4a_with_reference("kind = \"table\"\nfile = \"profiles/step.csv\""),
    )
    .unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let o = run(&[
        "run",
        "scenarios/fig4a.toml",
        "--out-dir",
        arg(&a),
        "--format",
        "csv",
    ]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let o = run(&["run", arg(&table), "--out-dir", arg(&b), "--format", "csv"]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let names = files_in(&a);
    assert_eq!(names, files_in(&b));
    for name in names {
        assert_eq!(
            std::fs::read(a.join(&name)).unwrap(),
            std::fs::read(b.join(&name)).unwrap(),
            "{name}"
        );
    }
    // The table's step-response metrics do not exist; its error metrics are the step's.
    let step = run(&["run", "scenarios/fig4a.toml", "--json"]);
    let tab = run(&["run", arg(&table), "--json"]);
    let step: serde_json::Value = serde_json::from_str(&step.stdout).unwrap();
    let tab: serde_json::Value = serde_json::from_str(&tab.stdout).unwrap();
    for (s, t) in step["runs"]
        .as_array()
        .unwrap()
        .iter()
        .zip(tab["runs"].as_array().unwrap())
    {
        assert!(t["metrics"]["rise_time_ms"].is_null());
        assert!(t["metrics"]["ss_error_pct"].is_null());
        assert_eq!(s["metrics"]["ise"], t["metrics"]["ise"]);
        assert_eq!(
            s["metrics"]["rms_error_m_per_s"],
            t["metrics"]["rms_error_m_per_s"]
        );
        assert!(s["metrics"]["gain_db"].is_null());
    }
}

/// A broken table: the files beside the scenario, its `[reference]` (or an extra `--set`), and
/// what the one error line must hold.
struct Bad {
    name: &'static str,
    files: &'static [(&'static str, &'static str)],
    reference: &'static str,
    sets: &'static [&'static str],
    expect: &'static [&'static str],
}

const BAD: &[Bad] = &[
    Bad {
        name: "lengths unequal",
        files: &[],
        reference: "kind = \"table\"\ntimes_s = [0.0, 0.1, 0.2]\nvalues_m_per_s = [0.0, 0.015]",
        sets: &[],
        expect: &["case.toml: reference.values_m_per_s: has 2 values but reference.times_s has 3"],
    },
    Bad {
        name: "one point",
        files: &[],
        reference: "kind = \"table\"\ntimes_s = [0.0]\nvalues_m_per_s = [0.015]",
        sets: &[],
        expect: &["case.toml: reference.times_s: a table needs at least two points (got 1)"],
    },
    Bad {
        name: "a non-finite value",
        files: &[],
        reference: "kind = \"table\"\ntimes_s = [0.0, 0.2]\nvalues_m_per_s = [0.015, inf]",
        sets: &[],
        expect: &["case.toml: reference.values_m_per_s[1] must be finite (got inf)"],
    },
    Bad {
        name: "times decreasing",
        files: &[],
        reference: "kind = \"table\"\ntimes_s = [0.0, 0.2, 0.1]\nvalues_m_per_s = [0.015, 0.015, 0.015]",
        sets: &[],
        expect: &["case.toml: reference.times_s[2] must be >= reference.times_s[1] = 0.2", "(got 0.1)"],
    },
    Bad {
        name: "a CSV with a missing column",
        files: &[("p.csv", "t_s,r_m_per_s\n0,0.015\n0.2\n")],
        reference: "kind = \"table\"\nfile = \"p.csv\"",
        sets: &[],
        expect: &["case.toml: reference.file: ", "p.csv, line 3, column 2 (r_m_per_s): missing"],
    },
    Bad {
        name: "a CSV with an extra column",
        files: &[("p.csv", "t_s,r_m_per_s\n0,0.015,7\n0.2,0.015\n")],
        reference: "kind = \"table\"\nfile = \"p.csv\"",
        sets: &[],
        expect: &["case.toml: reference.file: ", "p.csv, line 2, column 3: an extra column"],
    },
    Bad {
        name: "a CSV with a non-number",
        files: &[("p.csv", "t_s,r_m_per_s\n0,0.015\n0.2,lots\n")],
        reference: "kind = \"table\"\nfile = \"p.csv\"",
        sets: &[],
        expect: &["p.csv, line 3, column 2 (r_m_per_s): \"lots\" is not a number"],
    },
    Bad {
        name: "a CSV whose times go back",
        files: &[("p.csv", "t_s,r_m_per_s\n0,0.015\n0.2,0.015\n0.1,0.015\n")],
        reference: "kind = \"table\"\nfile = \"p.csv\"",
        sets: &[],
        expect: &["p.csv, line 4, column 1 (t_s) must be >= 0.2, the time on line 3"],
    },
    Bad {
        name: "a CSV file that is not there",
        files: &[],
        reference: "kind = \"table\"\nfile = \"nope.csv\"",
        sets: &[],
        expect: &["case.toml: reference.file: cannot read ", "nope.csv: No such file or directory"],
    },
    Bad {
        name: "a load coefficient CSV with the command's header",
        files: &[("c.csv", "t_s,r_m_per_s\n0,1\n1,1\n")],
        reference: "kind = \"step\"\nvelocity_m_per_s = 0.015",
        sets: &["load={kind=\"table\", file=\"c.csv\"}"],
        expect: &["case.toml: load.file: ", "c.csv, line 1, column 2: the header's column 2 must be coefficient (got \"r_m_per_s\")"],
    },
    Bad {
        name: "an external force CSV with a non-number",
        files: &[("f.csv", "t_s,f_n\n0,0\n1,x\n")],
        reference: "kind = \"step\"\nvelocity_m_per_s = 0.015",
        sets: &["load.external_force={file=\"f.csv\"}"],
        expect: &["case.toml: load.external_force.file: ", "f.csv, line 3, column 2 (f_n): \"x\" is not a number"],
    },
];

#[test]
fn broken_tables_exit_2_naming_the_file_the_line_and_the_column() {
    let mut failures = Vec::new();
    for case in BAD {
        let tmp = tempfile::tempdir().unwrap();
        for (name, text) in case.files {
            std::fs::write(tmp.path().join(name), text).unwrap();
        }
        let scenario = tmp.path().join("case.toml");
        std::fs::write(&scenario, fig4a_with_reference(case.reference)).unwrap();
        let out_dir = tmp.path().join("out");
        let mut cmd = amfc();
        cmd.args(["run", arg(&scenario), "--out-dir", arg(&out_dir)]);
        for s in case.sets {
            cmd.args(["--set", s]);
        }
        let o = run_cmd(&mut cmd);
        let errors: Vec<&str> = o
            .stderr
            .lines()
            .filter(|l| l.starts_with("error:"))
            .collect();
        let ok = o.code == 2
            && errors.len() == 1
            && case.expect.iter().all(|e| errors[0].contains(e))
            && o.stdout.is_empty()
            && files_in(&out_dir).is_empty();
        if !ok {
            failures.push(format!(
                "{}: exit {}, stderr:\n{}\nwant: {:?}",
                case.name, o.code, o.stderr, case.expect
            ));
        }
    }
    // Over the 10 MiB cap.
    let tmp = tempfile::tempdir().unwrap();
    let big = std::fs::File::create(tmp.path().join("big.csv")).unwrap();
    big.set_len(10 * 1024 * 1024 + 1).unwrap();
    let scenario = tmp.path().join("case.toml");
    std::fs::write(
        &scenario,
        fig4a_with_reference("kind = \"table\"\nfile = \"big.csv\""),
    )
    .unwrap();
    let o = run(&["check", arg(&scenario)]);
    assert_eq!(o.code, 2, "{}", o.stderr);
    assert!(
        o.stderr
            .contains("big.csv: the table file is larger than 10485760 bytes (10 MiB)"),
        "{}",
        o.stderr
    );
    assert!(failures.is_empty(), "\n{}", failures.join("\n\n"));
}

/// Issue 27, items 4 and 5: a number beyond f64 in a table CSV is said as TOML says it; what a
/// message repeats of a file is at most 200 characters with the length said (in text and in
/// `check --json`), and a file that is not text is said to be one, none of it repeated
/// (`/proc/self/environ` printed the environment).
#[test]
fn table_files_are_echoed_within_200_characters_and_binaries_not_at_all() {
    let tmp = tempfile::tempdir().unwrap();
    let long = "x".repeat(1000);
    let cut = format!("\"{}\"... (1000 characters)", "x".repeat(200));
    std::fs::write(tmp.path().join("big.csv"), "t_s,r_m_per_s\n0,1\n1,1e999\n").unwrap();
    std::fs::write(
        tmp.path().join("head.csv"),
        format!("t_s,{long}\n0,1\n1,1\n"),
    )
    .unwrap();
    std::fs::write(
        tmp.path().join("cell.csv"),
        format!("t_s,r_m_per_s\n0,{long}\n1,1\n"),
    )
    .unwrap();
    std::fs::write(tmp.path().join("bin.csv"), b"t_s\0SECRET=1\0r_m_per_s\n").unwrap();
    let cases = [
        ("big.csv", "big.csv, line 3, column 2 (r_m_per_s): 1e999 is beyond the largest finite number (1.8e308)".to_string()),
        ("head.csv", format!("head.csv, line 1, column 2: the header's column 2 must be r_m_per_s (got {cut})")),
        ("cell.csv", format!("cell.csv, line 2, column 2 (r_m_per_s): {cut} is not a number")),
        ("bin.csv", "bin.csv: not a text file: line 1 holds the control character U+0000".to_string()),
        ("/proc/self/environ", "/proc/self/environ: not a text file: line 1 holds the control character U+0000".to_string()),
    ];
    for (file, expect) in cases {
        let path = if file.starts_with('/') {
            file.to_string()
        } else {
            tmp.path().join(file).display().to_string()
        };
        if !Path::new(&path).exists() {
            continue; // no /proc on this system
        }
        let set = format!("reference={{kind=\"table\", file=\"{path}\"}}");
        let o = run(&["check", "scenarios/fig4a.toml", "--set", &set]);
        assert_eq!(o.code, 2, "{file}: {}", o.stderr);
        assert!(o.stderr.contains(&expect), "{file}: {}", o.stderr);
        assert!(
            o.stderr.len() < 700,
            "{file}: {} bytes: {}",
            o.stderr.len(),
            o.stderr
        );
        assert!(
            !o.stderr.contains("SECRET") && !o.stderr.contains("PATH="),
            "{file}"
        );
        let o = run(&["check", "scenarios/fig4a.toml", "--set", &set, "--json"]);
        assert_eq!(o.code, 2);
        let v: serde_json::Value = serde_json::from_str(&o.stdout).unwrap();
        let error = v["error"].as_str().unwrap();
        assert!(error.contains(&expect), "{file}: {error}");
        assert!(
            !error.contains("SECRET") && !error.contains("PATH="),
            "{file}"
        );
    }
}

#[test]
fn check_json_reports_ok_warnings_and_errors() {
    let o = run(&["check", "scenarios/fig4a.toml", "--json"]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let v: serde_json::Value = serde_json::from_str(&o.stdout).unwrap();
    assert_eq!(v["scenario"], "fig4a");
    assert_eq!(v["ok"], true);
    assert!(v["error"].is_null());
    // The paper's design warns (its Qtilde is not positive definite), as `amfc run` does.
    let warnings = v["warnings"].as_array().unwrap();
    assert!(!warnings.is_empty());
    assert!(warnings[0].as_str().unwrap().starts_with("amfc design: "));
    let o = run(&[
        "check",
        "scenarios/fig4a.toml",
        "--json",
        "--set",
        "plant.mass_kg=-1",
    ]);
    assert_eq!(o.code, 2);
    let v: serde_json::Value = serde_json::from_str(&o.stdout).unwrap();
    assert_eq!(v["ok"], false);
    assert!(v["scenario"].is_null());
    assert_eq!(
        v["error"],
        "scenarios/fig4a.toml: plant.mass_kg must be finite and > 0 (got -1)"
    );
    assert_eq!(
        o.stderr,
        "error: scenarios/fig4a.toml: plant.mass_kg must be finite and > 0 (got -1)\n"
    );
    assert!(crate::keys_in_order(
        &o.stdout,
        &["scenario", "ok", "warnings", "error"]
    ));
}

/// Runs `amfc ARGS` with `stdin` on its standard input, from `dir`.
fn run_with_stdin(dir: &Path, args: &[&str], stdin: &[u8]) -> crate::Output {
    let mut child = amfc()
        .current_dir(dir)
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut input = child.stdin.take().unwrap();
    // A reader that stops at the cap closes its end early: a broken pipe here is fine.
    input.write_all(stdin).ok();
    drop(input);
    let out = child.wait_with_output().unwrap();
    crate::Output {
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8(out.stdout).unwrap(),
        stderr: String::from_utf8(out.stderr).unwrap(),
    }
}

#[test]
fn a_dash_reads_the_scenario_from_standard_input() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(
        tmp.path().join("p.csv"),
        "t_s,r_m_per_s\n0,0.015\n0.2,0.015\n",
    )
    .unwrap();
    // Without a name it is `stdin`; its table files are relative to the current directory.
    let text = fig4a_with_reference("kind = \"table\"\nfile = \"p.csv\"")
        .replace("name = \"fig4a\"\n", "");
    let o = run_with_stdin(tmp.path(), &["check", "-"], text.as_bytes());
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert_eq!(o.stdout, "ok: stdin (model, amfc, pid)\n");
    let named = fig4a_with_reference("kind = \"table\"\nfile = \"p.csv\"");
    let o = run_with_stdin(tmp.path(), &["check", "-", "--json"], named.as_bytes());
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(o.stdout.contains("\"scenario\": \"fig4a\""), "{}", o.stdout);
    let o = run_with_stdin(
        tmp.path(),
        &["run", "-", "--set", "plant.mass_kg=-1"],
        named.as_bytes(),
    );
    assert_eq!(o.code, 2);
    assert_eq!(
        o.stderr,
        "error: <stdin>: plant.mass_kg must be finite and > 0 (got -1)\n"
    );
    // The same cap as a file.
    let huge = vec![b'#'; 10 * 1024 * 1024 + 10];
    let o = run_with_stdin(tmp.path(), &["check", "-"], &huge);
    assert_eq!(o.code, 2);
    assert!(
        o.stderr.contains(
            "<stdin>: cannot read scenario: the scenario is larger than 10485760 bytes (10 MiB)"
        ),
        "{}",
        o.stderr
    );
}

#[test]
fn bode_writes_the_columns_the_json_and_the_plot() {
    let tmp = tempfile::tempdir().unwrap();
    let (csv, svg) = (tmp.path().join("b.csv"), tmp.path().join("b.svg"));
    let o = run(&[
        "bode",
        "scenarios/fig4a.toml",
        "--points",
        "50",
        "--csv",
        arg(&csv),
        "--plot",
        arg(&svg),
    ]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "f_hz,plant_gain_db,plant_phase_deg,model_gain_db,model_phase_deg,pid_loop_gain_db,pid_loop_phase_deg,amfc_loop_gain_db,amfc_loop_phase_deg"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|c| c.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 50);
    assert_eq!(rows[0][0], 0.1);
    assert_eq!(rows[49][0], 1000.0);
    // Phases are unwrapped: no step of more than 180 degrees between neighbours.
    for col in [2, 4, 6, 8] {
        for w in rows.windows(2) {
            assert!((w[1][col] - w[0][col]).abs() < 180.0, "column {col}");
        }
    }
    let svg_text = std::fs::read_to_string(&svg).unwrap();
    roxmltree::Document::parse(&svg_text).unwrap();
    assert!(fractional_points(&svg_text) > 100);
    for label in [
        "plant i -&gt; v",
        "model r -&gt; v_m",
        "PID loop r -&gt; v",
        "AMFC loop r -&gt; v",
        "gain (dB)",
        "phase (deg)",
    ] {
        assert!(svg_text.contains(label), "{label}");
    }
    // The JSON: the same columns as arrays, the operating point, the loop's terms, the margins.
    let o = run(&["bode", "scenarios/fig4a.toml", "--points", "50", "--json"]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let v: serde_json::Value = serde_json::from_str(&o.stdout).unwrap();
    assert_eq!(v["scenario"], "fig4a");
    for (j, col) in [
        "f_hz",
        "plant_gain_db",
        "plant_phase_deg",
        "model_gain_db",
        "model_phase_deg",
        "pid_loop_gain_db",
        "pid_loop_phase_deg",
        "amfc_loop_gain_db",
        "amfc_loop_phase_deg",
    ]
    .iter()
    .enumerate()
    {
        let a = v[col].as_array().unwrap();
        assert_eq!(a.len(), 50, "{col}");
        for (i, x) in a.iter().enumerate() {
            // serde_json's parser may be one ulp off the shortest round-trip text.
            let (x, y) = (x.as_f64().unwrap(), rows[i][j]);
            assert!((x - y).abs() <= 1e-15 * y.abs(), "{col}[{i}]: {x} vs {y}");
        }
    }
    assert_eq!(v["operating_point"]["velocity_m_per_s"], 0.015);
    assert!(v["margins"]["phase_margin_deg"].as_f64().unwrap() > 0.0);
    assert!(v["loop_terms"]["a_p"].is_array());
}

#[test]
fn bode_refuses_what_it_cannot_linearise_or_grid() {
    // Without a load, 0.05 m/s needs more than the valve's 15 mA.
    let o = run(&[
        "bode",
        "scenarios/fig4a.toml",
        "--set",
        "load.coefficient=0",
        "--velocity-m-per-s",
        "0.05",
    ]);
    assert_eq!(o.code, 2, "{}", o.stderr);
    assert!(
        o.stderr.starts_with("error: scenarios/fig4a.toml: operating point v* = 0.05 m/s is unreachable: it needs i* = "),
        "{}",
        o.stderr
    );
    assert!(
        o.stderr.contains("mA (at P_l* = ") && o.stderr.contains("beyond the current limit"),
        "{}",
        o.stderr
    );
    let o = run(&["bode", "scenarios/fig4a.toml", "--velocity-m-per-s", "1"]);
    assert_eq!(o.code, 2, "{}", o.stderr);
    assert!(
        o.stderr
            .contains("beyond the supply; the largest steady speed"),
        "{}",
        o.stderr
    );
    for (args, expect) in [
        (
            &["--f-min-hz", "0"][..],
            "error: --f-min-hz must be finite and > 0 (got 0)",
        ),
        (
            &["--f-min-hz", "10", "--f-max-hz", "1"],
            "error: --f-max-hz must be > --f-min-hz = 10 (got 1)",
        ),
        (
            &["--points", "1"],
            "error: --points must be in 2 ..= 100000 (got 1)",
        ),
    ] {
        let mut cmd = amfc();
        cmd.args(["bode", "scenarios/fig4a.toml"]).args(args);
        let o = run_cmd(&mut cmd);
        assert_eq!(o.code, 2, "{args:?}");
        assert_eq!(o.stderr.trim_end(), expect, "{args:?}");
    }
}

#[test]
fn snapshot_bode_fig4a() {
    snapshot_cut!(
        "bode_fig4a",
        amfc().args(["bode", "scenarios/fig4a.toml"]),
        4
    );
}

#[test]
fn snapshot_bode_help() {
    snapshot!("bode_help", amfc().args(["bode", "--help"]));
}

#[test]
fn the_run_plot_draws_the_command_with_sub_pixel_lines() {
    let tmp = tempfile::tempdir().unwrap();
    let o = run(&[
        "run",
        "scenarios/fig4a.toml",
        "--out-dir",
        arg(tmp.path()),
        "--format",
        "svg",
    ]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let svg = std::fs::read_to_string(tmp.path().join("fig4a.svg")).unwrap();
    roxmltree::Document::parse(&svg).unwrap();
    assert!(svg.contains("command r"), "r(t) is drawn and in the legend");
    assert!(svg.contains("stroke-dasharray"), "r(t) is dashed");
    assert!(
        fractional_points(&svg) > 1000,
        "{}",
        fractional_points(&svg)
    );
}
