//! The output-size bound (issue 18): `amfc run`, `amfc sweep` and `amfc realtime` estimate the
//! size of the files they will write before anything runs and refuse past `--max-output-bytes`
//! (2 GiB by default) with exit 2; the estimate is honest, within a factor of 1.5 of what real
//! runs write.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use crate::snap::snapshot;
use crate::{amfc, arg, files_in, run_cmd};

/// The estimate (bytes) in a refusal: `... would take about N bytes ...`.
fn estimate_in(stderr: &str) -> u64 {
    let rest = stderr
        .split_once("would take about ")
        .unwrap_or_else(|| panic!("no estimate in {stderr}"))
        .1;
    rest.split_once(' ').unwrap().0.parse().unwrap()
}

/// The total size of the regular files in `dir` and below.
fn size_of(dir: &Path) -> u64 {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            let m = e.metadata().unwrap();
            if m.is_dir() {
                size_of(&e.path())
            } else {
                m.len()
            }
        })
        .sum()
}

#[test]
fn a_run_whose_files_would_be_enormous_is_refused_before_it_starts() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let out_s = arg(&out).to_string();
    // 1e4 s at dt 5e-5 s: 2e8 steps, 150 GB of CSV and MCAP.
    let start = Instant::now();
    snapshot!(
        "run_error_output_budget",
        amfc().args([
            "run",
            "scenarios/fig4a.toml",
            "--set",
            "simulation.duration_s=1e4",
            "--out-dir",
            &out_s,
        ]),
    );
    assert!(start.elapsed() < Duration::from_secs(20), "refused late");
    assert_eq!(files_in(&out), Vec::<String>::new());
}

#[test]
fn a_sweep_whose_files_would_be_enormous_is_refused_before_any_case_runs() {
    // 9 million cases x 2 controllers.
    let (tmp, _) = crate::sweep::sweep_dir(
        r#"
base = "fig4a.toml"
controllers = ["amfc", "pid"]
[grid]
"load.coefficient" = { linspace = [0.0, 1.2e7], num = 3000 }
"amfc.theta" = { logspace = [10.0, 1e5], num = 3000 }
"#,
    );
    let out = tmp.path().join("out");
    let csv = out.join("big.csv");
    let start = Instant::now();
    snapshot!(
        "sweep_error_output_budget",
        amfc()
            .current_dir(tmp.path())
            .args(["sweep", "sweep.toml", "--out", arg(&csv), "--plot"]),
    );
    assert!(start.elapsed() < Duration::from_secs(20), "refused late");
    assert_eq!(files_in(&out), Vec::<String>::new());
}

/// Runs `args` (with an output directory `out` in them) refused at a bound of 1 byte, reads the
/// estimate, then at the estimate (it runs) and one byte less (refused again): the bound is
/// exact. Returns the estimate and the size written.
fn estimate_and_written(mut command: impl FnMut() -> Command, out: &Path) -> (u64, u64) {
    let refused = run_cmd(command().args(["--max-output-bytes", "1"]));
    assert_eq!(refused.code, 2, "{}", refused.stderr);
    assert!(
        refused.stderr.contains("past the bound of 1 bytes (1 B)")
            && refused.stderr.contains("raise --max-output-bytes"),
        "{}",
        refused.stderr
    );
    let estimate = estimate_in(&refused.stderr);
    let just_below = (estimate - 1).to_string();
    assert_eq!(
        run_cmd(command().args(["--max-output-bytes", &just_below])).code,
        2
    );
    assert_eq!(size_of(out), 0, "a refusal writes nothing");
    let bound = estimate.to_string();
    let ran = run_cmd(command().args(["--max-output-bytes", &bound]));
    assert_eq!(ran.code, 0, "{}", ran.stderr);
    (estimate, size_of(out))
}

#[test]
fn the_estimate_is_within_a_factor_of_1_5_of_what_runs_write() {
    let cases: [(&str, &[&str]); 5] = [
        (
            "fig4a csv mcap svg",
            &["run", "scenarios/fig4a.toml", "--plot"],
        ),
        ("fig4a_real csv mcap", &["run", "scenarios/fig4a_real.toml"]),
        (
            "my_servo csv every 7th",
            &[
                "run",
                "scenarios/my_servo.toml",
                "--format",
                "csv",
                "--set",
                "simulation.record_every=7",
            ],
        ),
        (
            "fig5 mcap over 1 s",
            &[
                "run",
                "scenarios/fig5.toml",
                "--format",
                "mcap",
                "--set",
                "simulation.duration_s=1",
            ],
        ),
        (
            "realtime csv and lateness plot",
            &[
                "realtime",
                "scenarios/fig4a.toml",
                "--controller",
                "pid",
                "--no-rt",
                "--duration-s",
                "0.05",
            ],
        ),
    ];
    for (what, args) in cases {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("out");
        let (estimate, written) = estimate_and_written(
            || {
                let mut c = amfc();
                c.args(args).args(["--out-dir", arg(&out)]);
                c
            },
            &out,
        );
        let ratio = estimate as f64 / written as f64;
        assert!(
            (1.0 / 1.5..=1.5).contains(&ratio),
            "{what}: estimate {estimate}, written {written} (x{ratio:.2})"
        );
    }
    // A sweep's CSV and heat map.
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let csv = out.join("sweep.csv");
    let (estimate, written) = estimate_and_written(
        || {
            let mut c = amfc();
            c.args([
                "sweep",
                "scenarios/sweep_load_theta.toml",
                "--out",
                arg(&csv),
                "--plot",
            ]);
            c
        },
        &out,
    );
    let ratio = estimate as f64 / written as f64;
    assert!(
        (1.0 / 1.5..=1.5).contains(&ratio),
        "sweep: estimate {estimate}, written {written} (x{ratio:.2})"
    );
}
