//! `amfc sweep`: the CSV's columns and rows (compared with in-process runs), the same bytes for
//! any `--jobs`, failed cases as rows, bad sweep files (exit 2, no file), the heat map, and
//! Ctrl-C and SIGHUP (exit 130, 129 with the finished rows written).

use std::path::{Path, PathBuf};

use amfc_core::metrics::Metrics;
use amfc_core::observe::NoObserver;
use amfc_core::scenario::{ControllerKind, Override, Scenario};

use crate::snap::snapshot;
use crate::{amfc, arg, files_in, repo, run, run_cmd};

/// A temporary directory holding `sweep.toml` (with `text`) and a copy of fig4a.toml beside it,
/// so `base = "fig4a.toml"` resolves relative to the sweep file, not to the working directory.
pub fn sweep_dir(text: &str) -> (tempfile::TempDir, PathBuf) {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::copy(
        repo().join("scenarios/fig4a.toml"),
        tmp.path().join("fig4a.toml"),
    )
    .unwrap();
    let path = tmp.path().join("sweep.toml");
    std::fs::write(&path, text).unwrap();
    (tmp, path)
}

/// fig4a over 20 ms (400 steps), so a test sweep of a few cases takes milliseconds.
const SHORT: &str = "\"simulation.duration_s\" = { values = [0.02] }";

/// Header and records of a CSV text.
fn parse_csv(text: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv::Reader::from_reader(text.as_bytes());
    let header = r.headers().unwrap().iter().map(String::from).collect();
    let rows = r
        .records()
        .map(|rec| rec.unwrap().iter().map(String::from).collect())
        .collect();
    (header, rows)
}

/// fig4a with `sets`, run in process with `kind`.
fn core_metrics(sets: &[String], kind: ControllerKind) -> Metrics {
    let text = std::fs::read_to_string(repo().join("scenarios/fig4a.toml")).unwrap();
    let o: Vec<Override> = sets.iter().map(|s| Override::parse(s).unwrap()).collect();
    let s = Scenario::parse(&text, "fig4a", &o).unwrap();
    s.simulate(kind, &mut NoObserver).unwrap().metrics
}

/// Issue 27, item 6: the summary gives the threads that ran, never more than the cases need
/// (`--jobs 64` on one case ran on 64 threads and said so).
#[test]
fn the_summary_counts_the_threads_that_ran() {
    let (_tmp, sweep) = sweep_dir(&format!(
        "base = \"fig4a.toml\"\ncontrollers = [\"pid\"]\n[grid]\n{SHORT}\n"
    ));
    let o = run(&["sweep", arg(&sweep), "--jobs", "64"]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(
        o.stderr
            .contains("1 cases x 1 controller = 1 rows, 0 failed; ")
            && o.stderr.contains(" s on 1 job ("),
        "{}",
        o.stderr
    );
    assert!(!o.stderr.contains(" 0 cases/s"), "{}", o.stderr);
}

#[test]
fn csv_has_a_row_per_case_and_controller_equal_to_the_core_runs() {
    let (tmp, sweep) = sweep_dir(&format!(
        r#"
base = "fig4a.toml"
controllers = ["amfc", "pid"]
[grid]
"load.coefficient" = {{ values = [0.0, 4.9e6] }}
"amfc.theta" = {{ logspace = [100.0, 1000.0], num = 3 }}
{SHORT}
"#
    ));
    let out = tmp.path().join("results/table.csv");
    let o = run(&["sweep", arg(&sweep), "--out", arg(&out)]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert_eq!(o.stdout, "", "the CSV goes to --out");
    assert!(
        o.stderr
            .contains("6 cases x 2 controllers = 12 rows, 0 failed"),
        "{}",
        o.stderr
    );
    assert!(o.stderr.contains("cases/s"), "{}", o.stderr);
    assert_eq!(files_in(out.parent().unwrap()), ["table.csv"]);
    let (header, rows) = parse_csv(&std::fs::read_to_string(&out).unwrap());
    let mut expect = vec![
        "case",
        "controller",
        "load.coefficient",
        "amfc.theta",
        "simulation.duration_s",
    ];
    // The default metrics are the first ten: a sweep's CSV keeps the columns it always had.
    expect.extend(Metrics::SWEEP_DEFAULT);
    expect.push("error");
    assert_eq!(header, expect);
    assert_eq!(rows.len(), 12);
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(row.len(), header.len());
        assert_eq!(row[0], (i / 2).to_string());
        assert_eq!(row[1], ["amfc", "pid"][i % 2]);
        assert_eq!(row.last().unwrap(), "", "no error");
    }
    // Case 4: the second load, the second theta (10^2.5, between the exact ends).
    let case4 = &rows[8];
    assert_eq!(case4[2].parse::<f64>().unwrap(), 4.9e6);
    let theta: f64 = case4[3].parse().unwrap();
    assert!((theta - 10f64.powf(2.5)).abs() < 1e-9, "{theta}");
    for (row, kind) in rows[8..10]
        .iter()
        .zip([ControllerKind::Amfc, ControllerKind::Pid])
    {
        let m = core_metrics(
            &[
                "load.coefficient=4.9e6".into(),
                format!("amfc.theta={}", row[3]),
                "simulation.duration_s=0.02".into(),
            ],
            kind,
        );
        for (j, v) in m
            .values()
            .iter()
            .enumerate()
            .take(Metrics::SWEEP_DEFAULT.len())
        {
            let cell = &row[5 + j];
            match v {
                // Bit for bit: the CSV holds shortest round-trip floats.
                Some(v) => assert_eq!(
                    cell.parse::<f64>().unwrap().to_bits(),
                    v.to_bits(),
                    "{kind} {}",
                    Metrics::NAMES[j]
                ),
                None => assert_eq!(cell, "", "{kind} {} does not exist", Metrics::NAMES[j]),
            }
        }
    }
}

#[test]
fn metrics_kept_and_monte_carlo_columns() {
    let (_tmp, sweep) = sweep_dir(&format!(
        r#"
base = "fig4a.toml"
controllers = ["pid"]
metrics = ["ripple_pct", "ss_error_pct"]
seed = 3
[grid]
{SHORT}
[monte_carlo]
draws = 4
[monte_carlo.vary]
"plant.mass_kg" = {{ uniform = [42.72, 64.08] }}
"#
    ));
    let o = run(&["sweep", arg(&sweep)]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let (header, rows) = parse_csv(&o.stdout);
    assert_eq!(
        header,
        [
            "case",
            "controller",
            "simulation.duration_s",
            "plant.mass_kg",
            "ss_error_pct",
            "ripple_pct",
            "error"
        ]
    );
    assert_eq!(rows.len(), 4);
    for row in &rows {
        let m: f64 = row[3].parse().unwrap();
        assert!((42.72..=64.08).contains(&m), "{m}");
    }
    // The metrics of any command are kept when named, in the order of the metric names.
    let (_tmp, sweep) = sweep_dir(&format!(
        r#"
base = "fig4a.toml"
controllers = ["pid"]
metrics = ["gain_db", "rms_error_m_per_s", "ise"]
[grid]
{SHORT}
"#
    ));
    let o = run(&["sweep", arg(&sweep)]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let (header, rows) = parse_csv(&o.stdout);
    assert_eq!(
        header,
        [
            "case",
            "controller",
            "simulation.duration_s",
            "ise",
            "rms_error_m_per_s",
            "gain_db",
            "error"
        ]
    );
    let m = core_metrics(&["simulation.duration_s=0.02".into()], ControllerKind::Pid);
    assert_eq!(
        rows[0][4].parse::<f64>().unwrap().to_bits(),
        m.rms_error_m_per_s.to_bits()
    );
    assert_eq!(rows[0][5], "", "no gain for a step");
}

#[test]
fn a_monte_carlo_sweep_plots_a_histogram_per_controller() {
    let (tmp, sweep) = sweep_dir(&format!(
        r#"
base = "fig4a.toml"
controllers = ["amfc", "pid"]
seed = 3
[grid]
{SHORT}
[monte_carlo]
draws = 12
[monte_carlo.vary]
"plant.mass_kg" = {{ uniform = [42.72, 64.08] }}
"#
    ));
    let svg = tmp.path().join("mc.svg");
    let o = run(&[
        "sweep",
        arg(&sweep),
        "--out",
        arg(&tmp.path().join("mc.csv")),
        "--plot",
        arg(&svg),
        "--metric",
        "ise",
    ]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(
        o.stderr.contains("(histogram of ise for amfc, pid)"),
        "{}",
        o.stderr
    );
    let text = svg_doc(&svg);
    let t = texts(&text);
    assert!(
        t.iter().any(|x| x.starts_with("amfc: 12 cases with ise")),
        "{t:?}"
    );
    assert!(
        t.iter().any(|x| x.starts_with("pid: 12 cases with ise")),
        "{t:?}"
    );
    assert!(t.iter().any(|x| x == "fig4a: ise over 12 cases"), "{t:?}");
    // One controller when --controller names it; no --x or --y for a histogram.
    let o = run(&[
        "sweep",
        arg(&sweep),
        "--out",
        arg(&tmp.path().join("mc.csv")),
        "--plot",
        arg(&svg),
        "--controller",
        "pid",
    ]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let t = texts(&svg_doc(&svg));
    assert!(!t.iter().any(|x| x.starts_with("amfc:")), "{t:?}");
    let o = run(&["sweep", arg(&sweep), "--plot", "--x", "plant.mass_kg"]);
    assert_eq!(o.code, 2, "{}", o.stderr);
    assert!(
        o.stderr.contains("--x plant.mass_kg: ")
            && o.stderr
                .contains("draws a histogram per controller, which has no --x"),
        "{}",
        o.stderr
    );
}

/// A sweep with Monte Carlo draws over a grid, for the job-count test.
const DETERMINISM: &str = r#"
base = "fig4a.toml"
controllers = ["amfc", "pid"]
seed = 42
[grid]
"load.coefficient" = { linspace = [0.0, 1.2e7], num = 3 }
"simulation.duration_s" = { values = [0.02] }
[monte_carlo]
draws = 5
[monte_carlo.vary]
"plant.bulk_modulus_pa" = { normal = [3.43e8, 3.43e7] }
"plant.flow_gain" = { log_uniform = [1.296e-9, 1.944e-9] }
"#;

#[test]
fn the_same_bytes_whatever_the_number_of_jobs() {
    let (_tmp, sweep) = sweep_dir(DETERMINISM);
    let one = run(&["sweep", arg(&sweep), "--jobs", "1"]);
    let two = run(&["sweep", arg(&sweep), "--jobs", "2"]);
    let three = run(&["sweep", arg(&sweep), "--jobs", "3"]);
    assert_eq!(one.code, 0, "{}", one.stderr);
    assert_eq!(parse_csv(&one.stdout).1.len(), 30);
    assert!(one.stdout == two.stdout, "--jobs 1 and --jobs 2 differ");
    assert!(one.stdout == three.stdout, "--jobs 1 and --jobs 3 differ");
    // Another seed draws other values.
    let (_tmp2, other) = sweep_dir(&DETERMINISM.replace("seed = 42", "seed = 43"));
    let o = run(&["sweep", arg(&other), "--jobs", "2"]);
    assert!(o.stdout != one.stdout);
    // 0 is one per core, as in Python; beyond 1024 or negative is bad input.
    let all = run(&["sweep", arg(&sweep), "--jobs", "0"]);
    assert!(all.code == 0 && all.stdout == one.stdout, "{}", all.stderr);
    for bad in ["-1", "1025"] {
        let out = run(&["sweep", arg(&sweep), "--jobs", bad]);
        assert_eq!(out.code, 2);
        assert_eq!(
            out.stderr,
            format!("error: jobs must be 0 (one per core) or 1 to 1024 (got {bad})\n")
        );
    }
}

#[test]
fn an_override_of_a_swept_key_is_refused_and_unset_works_on_the_base() {
    let sweep = "scenarios/sweep_load_theta.toml";
    let out = run(&["sweep", sweep, "--set", "load.coefficient=1"]);
    assert_eq!(out.code, 2, "{}", out.stderr);
    assert_eq!(
        out.stderr,
        "error: scenarios/sweep_load_theta.toml: override load.coefficient: the sweep varies load.coefficient, which every case sets; an override of it would be ignored (remove the override, or the key from the sweep)\n"
    );
    let unset = run(&["sweep", sweep, "--unset", "amfc"]);
    assert_eq!(unset.code, 2);
    assert!(
        unset
            .stderr
            .contains("override amfc: the sweep varies amfc.theta"),
        "{}",
        unset.stderr
    );
    // Q for P in the base, by --unset and --set.
    let p = "amfc.p=[[1.84935, 0.00500541], [0.00500541, 2.4e-5]]";
    let swapped = run(&[
        "sweep",
        sweep,
        "--set",
        "simulation.duration_s=0.01",
        "--unset",
        "amfc.q11",
        "--unset",
        "amfc.q22",
        "--set",
        p,
    ]);
    assert_eq!(swapped.code, 0, "{}", swapped.stderr);
}

#[test]
fn the_lanes_and_the_scalar_engine_write_the_same_bytes() {
    // Every controller, a load exponent drawn per case (powf per lane), a diverging case.
    let (_tmp, sweep) = sweep_dir(&format!(
        r#"
base = "fig4a.toml"
controllers = ["amfc", "hgmfc", "pid", "open_loop", "model"]
seed = 7
[grid]
"plant.total_volume_m3" = {{ values = [1.79e-3, 1e-8] }}
"simulation.dt_s" = {{ values = [5e-5, 1e-3] }}
{SHORT}
[monte_carlo]
draws = 5
[monte_carlo.vary]
"load.exponent" = {{ uniform = [1.5, 2.5] }}
"plant.mass_kg" = {{ uniform = [42.72, 64.08] }}
"#
    ));
    let lanes = run(&["sweep", arg(&sweep), "--jobs", "2"]);
    let scalar = run(&["sweep", arg(&sweep), "--jobs", "1", "--engine", "scalar"]);
    assert_eq!(lanes.code, 0, "{}", lanes.stderr);
    assert_eq!(scalar.code, 0, "{}", scalar.stderr);
    assert_eq!(parse_csv(&lanes.stdout).1.len(), 20 * 5);
    assert!(lanes.stdout.contains("diverged") || lanes.stdout.contains("not finite"));
    assert!(
        lanes.stdout == scalar.stdout,
        "--engine lanes and scalar differ"
    );
    let bad = run(&["sweep", arg(&sweep), "--engine", "gpu"]);
    assert_eq!(bad.code, 2, "{}", bad.stderr);
}

#[test]
fn amfc_simd_forces_an_instruction_set_and_refuses_what_it_cannot_use() {
    let (tmp, sweep) = sweep_dir(&format!(
        "base = \"fig4a.toml\"\ncontrollers = [\"amfc\", \"pid\"]\n[grid]\n\
         \"load.coefficient\" = {{ linspace = [0.0, 1.2e7], num = 9 }}\n{SHORT}\n"
    ));
    let default = run(&["sweep", arg(&sweep), "--jobs", "1"]);
    assert_eq!(default.code, 0, "{}", default.stderr);
    // Each instruction set the CPU has writes the same bytes as the default.
    let cpu = amfc_core::lanes::CpuFeatures::detect();
    for isa in ["sse2", "avx2"].into_iter().filter(|isa| cpu.has(isa)) {
        let o = run_cmd(amfc().env("AMFC_SIMD", isa).args(["sweep", arg(&sweep)]));
        assert_eq!(o.code, 0, "{isa}: {}", o.stderr);
        assert!(o.stdout == default.stdout, "AMFC_SIMD={isa} differs");
    }
    // An unknown name, and an instruction set this build or CPU cannot run: exit 2 before
    // anything is written, the message core gives (and Python raises).
    let out = tmp.path().join("out.csv");
    for value in ["neon", "avx512"] {
        let o = run_cmd(amfc().env("AMFC_SIMD", value).args([
            "sweep",
            arg(&sweep),
            "--out",
            arg(&out),
        ]));
        assert_eq!(o.code, 2, "{value}: {}", o.stderr);
        assert_eq!(o.stdout, "");
        let expect = amfc_core::lanes::LaneEngine::from_setting(Some(value), &cpu)
            .unwrap_err()
            .to_string();
        assert_eq!(o.stderr, format!("error: {expect}\n"), "{value}");
        assert!(!out.exists());
    }
    // The scalar engine does not read it.
    let scalar =
        run_cmd(
            amfc()
                .env("AMFC_SIMD", "neon")
                .args(["sweep", arg(&sweep), "--engine", "scalar"]),
        );
    assert_eq!(scalar.code, 0, "{}", scalar.stderr);
    assert!(scalar.stdout == default.stdout);
}

#[test]
fn a_failed_case_is_a_row_with_its_error_and_the_sweep_goes_on() {
    let (_tmp, sweep) = sweep_dir(&format!(
        r#"
base = "fig4a.toml"
controllers = ["amfc", "pid"]
[grid]
"plant.mass_kg" = {{ values = [53.4, -1.0, 60.0] }}
{SHORT}
"#
    ));
    let o = run(&["sweep", arg(&sweep), "--jobs", "2"]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(
        o.stderr
            .contains("3 cases x 2 controllers = 6 rows, 2 failed"),
        "{}",
        o.stderr
    );
    let (header, rows) = parse_csv(&o.stdout);
    assert_eq!(rows.len(), 6);
    let n_metrics = Metrics::SWEEP_DEFAULT.len();
    for (i, row) in rows.iter().enumerate() {
        let metrics = &row[4..4 + n_metrics];
        let error = &row[header.len() - 1];
        if i / 2 == 1 {
            assert_eq!(row[2], "-1.0");
            assert!(metrics.iter().all(|m| m.is_empty()), "{row:?}");
            assert_eq!(error, "plant.mass_kg must be finite and > 0 (got -1)");
        } else {
            assert!(!metrics[0].is_empty(), "{row:?}");
            assert_eq!(error, "");
        }
    }
}

/// How a bad-input case breaks the sweep.
struct Bad {
    name: &'static str,
    /// The sweep file's text.
    sweep: &'static str,
    /// Extra arguments.
    args: &'static [&'static str],
    /// Every one of these must be in stderr (`[SWEEP]` stands for the sweep file's path).
    expect: &'static [&'static str],
}

const GOOD_GRID: &str = "base = \"fig4a.toml\"\n[grid]\n\"amfc.theta\" = { values = [100.0] }\n";

const BAD: &[Bad] = &[
    Bad {
        name: "unknown scenario key in the grid",
        sweep: "base = \"fig4a.toml\"\n[grid]\n\"plant.mas_kg\" = { values = [1.0] }\n",
        args: &[],
        expect: &["[SWEEP]: grid.plant.mas_kg: plant.mas_kg: unknown field `mas_kg`"],
    },
    Bad {
        name: "unknown top-level key",
        sweep: "base = \"fig4a.toml\"\ndraws = 3\n",
        args: &[],
        expect: &["[SWEEP]: ", "unknown field `draws`"],
    },
    Bad {
        name: "linspace without num",
        sweep: "base = \"fig4a.toml\"\n[grid]\n\"amfc.theta\" = { linspace = [1.0, 2.0] }\n",
        args: &[],
        expect: &["[SWEEP]: grid.amfc.theta: linspace and logspace need num = N"],
    },
    Bad {
        name: "logspace through zero",
        sweep: "base = \"fig4a.toml\"\n[grid]\n\"load.coefficient\" = { logspace = [0.0, 1e7], num = 3 }\n",
        args: &[],
        expect: &["[SWEEP]: grid.load.coefficient.logspace ends must be > 0 (got 0)"],
    },
    Bad {
        name: "axis with two specs",
        sweep: "base = \"fig4a.toml\"\n[grid]\n\"amfc.theta\" = { values = [1.0], linspace = [1.0, 2.0] }\n",
        args: &[],
        expect: &["[SWEEP]: grid.amfc.theta: give exactly one of values"],
    },
    Bad {
        name: "mistyped grid value",
        sweep: "base = \"fig4a.toml\"\n[grid]\n\"plant.mass_kg\" = { values = [\"heavy\"] }\n",
        args: &[],
        expect: &["[SWEEP]: grid.plant.mass_kg: plant.mass_kg: invalid type: string \"heavy\""],
    },
    Bad {
        name: "unknown distribution",
        sweep: "base = \"fig4a.toml\"\n[monte_carlo]\ndraws = 2\n[monte_carlo.vary]\n\"plant.mass_kg\" = { gamma = [1.0, 2.0] }\n",
        args: &[],
        expect: &["[SWEEP]: monte_carlo.vary.plant.mass_kg: unknown field `gamma`"],
    },
    Bad {
        name: "unknown metric",
        sweep: "base = \"fig4a.toml\"\nmetrics = [\"speed\"]\n",
        args: &[],
        expect: &["[SWEEP]: metrics: unknown metric \"speed\""],
    },
    Bad {
        name: "unknown controller",
        sweep: "base = \"fig4a.toml\"\ncontrollers = [\"lqr\"]\n",
        args: &[],
        expect: &["[SWEEP]: controllers: unknown controller \"lqr\""],
    },
    Bad {
        name: "syntax error",
        sweep: "base = \"fig4a.toml\"\n[grid\n",
        args: &[],
        expect: &["[SWEEP]:2:"],
    },
    Bad {
        name: "missing base file",
        sweep: "base = \"nope.toml\"\n",
        args: &[],
        expect: &["[SWEEP]: base: cannot read scenario ", "nope.toml: No such file or directory"],
    },
    Bad {
        name: "invalid base scenario through --set",
        sweep: GOOD_GRID,
        args: &["--set", "plant.mass_kg=-5"],
        expect: &["[SWEEP]: base scenario fig4a.toml: plant.mass_kg must be finite and > 0 (got -5)"],
    },
    Bad {
        name: "bad --set",
        sweep: GOOD_GRID,
        args: &["--set", "plant.mass_kg"],
        expect: &["--set: override \"plant.mass_kg\" must be key.path=value"],
    },
    Bad {
        name: "--plot with one grid axis",
        sweep: GOOD_GRID,
        args: &["--plot"],
        expect: &["--plot: the heat map needs a sweep with at least two [grid] axes (or Monte Carlo draws, for a histogram); [SWEEP] has 1 (amfc.theta)"],
    },
    Bad {
        name: "--x not an axis",
        sweep: "base = \"fig4a.toml\"\n[grid]\n\"amfc.theta\" = { values = [100.0] }\n\"load.coefficient\" = { values = [0.0] }\n",
        args: &["--plot", "--x", "plant.mass_kg"],
        expect: &["--x plant.mass_kg: not a [grid] axis of [SWEEP]; its axes are amfc.theta, load.coefficient"],
    },
    Bad {
        name: "--metric not kept",
        sweep: "base = \"fig4a.toml\"\nmetrics = [\"ise\"]\n[grid]\n\"amfc.theta\" = { values = [100.0] }\n\"load.coefficient\" = { values = [0.0] }\n",
        args: &["--plot"],
        expect: &["--metric ss_error_pct: not kept by [SWEEP] (its metrics are ise)"],
    },
    Bad {
        name: "--controller not swept",
        sweep: "base = \"fig4a.toml\"\ncontrollers = [\"pid\"]\n[grid]\n\"amfc.theta\" = { values = [100.0] }\n\"load.coefficient\" = { values = [0.0] }\n",
        args: &["--plot", "--controller", "amfc"],
        expect: &["--controller amfc: not swept by [SWEEP] (its controllers are pid)"],
    },
];

#[test]
fn bad_sweeps_exit_2_naming_the_file_and_key_and_write_nothing() {
    for case in BAD {
        let (tmp, sweep) = sweep_dir(case.sweep);
        let out_dir = tmp.path().join("out");
        let mut cmd = amfc();
        cmd.args(["sweep", arg(&sweep), "--out", arg(&out_dir.join("r.csv"))]);
        cmd.args(case.args);
        let o = run_cmd(&mut cmd);
        assert_eq!(o.code, 2, "{}: {}", case.name, o.stderr);
        assert_eq!(o.stdout, "", "{}", case.name);
        let stderr = o.stderr.replace(arg(&sweep), "[SWEEP]");
        assert!(stderr.starts_with("error: "), "{}: {stderr}", case.name);
        assert_eq!(stderr.lines().count(), 1, "{}: {stderr}", case.name);
        for e in case.expect {
            assert!(stderr.contains(e), "{}: {e:?} not in {stderr}", case.name);
        }
        assert_eq!(files_in(&out_dir), Vec::<String>::new(), "{}", case.name);
        // No heat map in the working directory either.
        assert!(!repo().join("sweep.svg").exists());
    }
}

#[test]
fn missing_sweep_file_and_unusable_out_exit_2() {
    let tmp = tempfile::tempdir().unwrap();
    let o = run(&["sweep", arg(&tmp.path().join("nope.toml"))]);
    assert_eq!(o.code, 2);
    assert!(
        o.stderr
            .contains("nope.toml: cannot read sweep file: No such file or directory"),
        "{}",
        o.stderr
    );
    let (tmp, sweep) = sweep_dir(GOOD_GRID);
    let o = run(&["sweep", arg(&sweep), "--out", arg(tmp.path())]);
    assert_eq!(o.code, 2);
    assert!(
        o.stderr.contains("is a directory; give a file name"),
        "{}",
        o.stderr
    );
    std::fs::write(tmp.path().join("blocker"), "a file").unwrap();
    let o = run(&[
        "sweep",
        arg(&sweep),
        "--out",
        arg(&tmp.path().join("blocker/r.csv")),
    ]);
    assert_eq!(o.code, 2, "{}", o.stderr);
    assert!(
        o.stderr.contains("cannot create output directory"),
        "{}",
        o.stderr
    );
    assert_eq!(
        std::fs::read_to_string(tmp.path().join("blocker")).unwrap(),
        "a file"
    );
}

/// The SVG's elements, parsed as XML.
fn svg_doc(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap();
    let doc = roxmltree::Document::parse(&text)
        .unwrap_or_else(|e| panic!("{} is not XML: {e}", path.display()));
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    text
}

fn rect_fills(text: &str) -> Vec<String> {
    let doc = roxmltree::Document::parse(text).unwrap();
    doc.descendants()
        .filter(|n| n.has_tag_name("rect"))
        .filter_map(|n| n.attribute("fill").map(String::from))
        .collect()
}

fn texts(text: &str) -> Vec<String> {
    let doc = roxmltree::Document::parse(text).unwrap();
    doc.descendants()
        .filter(|n| n.has_tag_name("text"))
        .filter_map(|n| n.text().map(|t| t.trim().to_string()))
        .collect()
}

#[test]
fn the_bundled_load_theta_sweep_draws_a_heat_map() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("lt.csv");
    let o = run(&[
        "sweep",
        "scenarios/sweep_load_theta.toml",
        "--set",
        "simulation.duration_s=0.02",
        "--out",
        arg(&out),
        "--plot",
    ]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    // The default heat map sits beside --out.
    assert_eq!(files_in(tmp.path()), ["lt.csv", "lt.svg"]);
    let svg = tmp.path().join("lt.svg");
    assert!(
        o.stderr.contains(&format!(
            "wrote {} (heat map of ss_error_pct for amfc over load.coefficient x amfc.theta)",
            svg.display()
        )),
        "{}",
        o.stderr
    );
    let text = svg_doc(&svg);
    let labels = texts(&text);
    for want in [
        "fig4a: ss_error_pct of amfc",
        "ss_error_pct",
        "load.coefficient",
        "amfc.theta (log scale)",
        "1e1",
        "1e3",
        "1e5",
        "1e7",
    ] {
        assert!(
            labels.iter().any(|l| l == want),
            "{want:?} not in {labels:?}"
        );
    }
    // 13 x 9 cells, the background and the colour bar's steps; no failed (grey) cell.
    let fills = rect_fills(&text);
    assert!(fills.len() >= 117 + 128, "{}", fills.len());
    assert!(!fills.iter().any(|f| f == "#8C8C8C"));
    assert!(!labels.iter().any(|l| l == "failed"));
}

#[test]
fn failed_cells_are_grey_and_the_heat_map_takes_its_axes_by_name() {
    let (tmp, sweep) = sweep_dir(&format!(
        r#"
base = "fig4a.toml"
controllers = ["pid", "amfc"]
[grid]
"plant.mass_kg" = {{ values = [-1.0, 53.4] }}
"load.coefficient" = {{ linspace = [0.0, 1.2e7], num = 3 }}
{SHORT}
"#
    ));
    let svg = tmp.path().join("maps/m.svg");
    let o = run(&[
        "sweep",
        arg(&sweep),
        "--plot",
        arg(&svg),
        "--x",
        "load.coefficient",
        "--y",
        "plant.mass_kg",
        "--metric",
        "ise",
        "--controller",
        "amfc",
    ]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(
        o.stdout.starts_with("case,controller,"),
        "the CSV goes to stdout"
    );
    let text = svg_doc(&svg);
    let labels = texts(&text);
    for want in [
        "fig4a: ise of amfc",
        "ise",
        "plant.mass_kg",
        "load.coefficient",
        "failed",
        "-1",
        "53.4",
    ] {
        assert!(
            labels.iter().any(|l| l == want),
            "{want:?} not in {labels:?}"
        );
    }
    let grey = rect_fills(&text).iter().filter(|f| *f == "#8C8C8C").count();
    // Three failed cells (mass -1 at each load) and the legend's swatch.
    assert_eq!(grey, 4);
}

/// The signals `pid`'s main thread blocks (`SigBlk` of /proc/PID/status): amfc blocks the
/// signals it takes in every thread, for its signal thread to take them.
#[cfg(target_os = "linux")]
fn blocked_signals(pid: u32) -> u64 {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("SigBlk:"))
                .and_then(|m| u64::from_str_radix(m.trim(), 16).ok())
        })
        .unwrap_or(0)
}

/// Sends `signal` (number `number`, a name for kill(1)) to a long sweep once some cases have
/// finished, and checks it exits `code` with the finished rows written and no temporary file.
#[cfg(target_os = "linux")]
fn interrupt_a_long_sweep(signal: &str, number: u32, code: i32) {
    use std::process::Stdio;
    use std::time::{Duration, Instant};

    // 200,000 fig4a runs: minutes of work, so the interrupt comes long before the end.
    let (tmp, sweep) = sweep_dir(
        r#"
base = "fig4a.toml"
controllers = ["amfc"]
[grid]
"load.coefficient" = { linspace = [0.0, 1.2e7], num = 2000 }
"amfc.theta" = { logspace = [10.0, 1e5], num = 100 }
"#,
    );
    let out = tmp.path().join("out/partial.csv");
    let child = amfc()
        .args(["sweep", arg(&sweep), "--jobs", "2", "--out", arg(&out)])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until the signal is blocked for the signal thread to take it (bit number - 1 of
    // SigBlk), then a little longer, so the run starts and some cases finish.
    let start = Instant::now();
    while blocked_signals(child.id()) & (1 << (number - 1)) == 0 {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "SIG{signal} not taken after 60 s"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(1500));
    let killed = std::process::Command::new("kill")
        .args([format!("-{signal}"), child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let o = child.wait_with_output().unwrap();
    let stderr = String::from_utf8(o.stderr).unwrap();
    assert_eq!(o.status.code(), Some(code), "{stderr}");
    let (header, rows) = parse_csv(&std::fs::read_to_string(&out).unwrap());
    assert_eq!(header.len(), 2 + 2 + Metrics::SWEEP_DEFAULT.len() + 1);
    assert_eq!(
        &header[..4],
        ["case", "controller", "load.coefficient", "amfc.theta"]
    );
    assert!(rows.len() < 200_000, "{}", rows.len());
    let mut last = None;
    for row in &rows {
        assert_eq!(row.len(), header.len());
        let case: usize = row[0].parse().unwrap();
        assert!(
            last.is_none_or(|l| case > l),
            "rows in case order, once each"
        );
        last = Some(case);
        assert_eq!(row[1], "amfc");
        for cell in &row[2..4] {
            assert!(cell.parse::<f64>().unwrap().is_finite());
        }
    }
    let line = stderr.lines().last().unwrap_or_default();
    assert_eq!(
        line,
        format!(
            "error: interrupted: {n} of 200000 cases finished; their {n} rows were written to {}",
            out.display(),
            n = rows.len()
        ),
        "{stderr}"
    );
    assert_eq!(
        files_in(out.parent().unwrap()),
        ["partial.csv"],
        "no temporary file left"
    );
}

#[cfg(target_os = "linux")]
#[test]
fn ctrl_c_writes_the_finished_rows_and_exits_130() {
    interrupt_a_long_sweep("INT", 2, 130);
}

#[cfg(target_os = "linux")]
#[test]
fn sighup_writes_the_finished_rows_and_exits_129() {
    interrupt_a_long_sweep("HUP", 1, 129);
}

#[test]
fn help_names_every_option() {
    let o = run(&["sweep", "--help"]);
    assert_eq!(o.code, 0);
    for opt in [
        "--set",
        "--jobs",
        "--out",
        "--plot",
        "--x",
        "--y",
        "--metric",
        "--controller",
        "--engine",
    ] {
        assert!(o.stdout.contains(opt), "{opt} in {}", o.stdout);
    }
    let o = run(&[
        "sweep",
        "scenarios/sweep_load_theta.toml",
        "--x",
        "amfc.theta",
    ]);
    assert_eq!(o.code, 2, "--x needs --plot");
    let o = run(&["sweep", "scenarios/sweep_load_theta.toml", "--jobs", "1025"]);
    assert_eq!(o.code, 2, "--jobs 1025");
}

#[test]
fn snapshot_help() {
    snapshot!("sweep_help", amfc().args(["sweep", "--help"]));
}

#[test]
fn snapshot_plot_without_two_axes() {
    // A grid of one axis and no Monte Carlo draws: neither a heat map nor a histogram.
    let (tmp, sweep) = sweep_dir(GOOD_GRID);
    snapshot!(
        "sweep_error_plot_without_two_axes",
        amfc()
            .current_dir(tmp.path())
            .args(["sweep", "sweep.toml", "--plot"]),
    );
    drop(sweep);
}

#[test]
fn snapshot_plot_unknown_axis() {
    snapshot!(
        "sweep_error_plot_unknown_axis",
        amfc().args([
            "sweep",
            "scenarios/sweep_load_theta.toml",
            "--plot",
            "--y",
            "load.coef",
        ]),
    );
}

#[test]
fn snapshot_unknown_metric() {
    snapshot!(
        "sweep_error_unknown_metric",
        amfc().args([
            "sweep",
            "scenarios/sweep_load_theta.toml",
            "--plot",
            "--metric",
            "ss_error",
        ]),
    );
}

#[test]
fn snapshot_unknown_key_in_a_bundled_sweep() {
    snapshot!(
        "sweep_error_bad_set",
        amfc().args([
            "sweep",
            "scenarios/sweep_load_theta.toml",
            "--set",
            "plant.mas_kg=3",
        ]),
    );
}
