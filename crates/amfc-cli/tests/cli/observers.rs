//! The observers of issue 25 from the outside: `amfc design` prints the observer section (the
//! window, the choice, the observer in use), `amfc tune --seeds` refuses a noise-free scenario
//! and averages over seeds otherwise, `amfc bode` says its loops are the ideal ones, and a run
//! closes its loop through the observer.

use serde_json::Value;

use crate::run;

const NOISY: [&str; 4] = [
    "--set",
    "sensor.velocity_noise_std_m_per_s=7.5e-5",
    "--set",
    "sensor.acceleration=\"observer\"",
];

fn with<'a>(head: &[&'a str], tail: &[&'a str]) -> Vec<&'a str> {
    head.iter()
        .chain(NOISY.iter())
        .chain(tail)
        .copied()
        .collect()
}

#[test]
fn design_prints_the_window_and_the_choice() {
    let out = run(&with(&["design", "scenarios/fig4a.toml"], &[]));
    assert_eq!(out.code, 0, "{}", out.stderr);
    let section = out
        .stdout
        .split_once("Observer design (docs/model.md §13)\n\n")
        .expect("an observer section")
        .1;
    for line in [
        "  input gain b0           87.5353 m/s^3 per mA (B_p[1] at v* = 0.015 m/s)",
        "  window for w_o (rad/s)  [496.32, 1710.53]: lower 3 w_m; upper the smallest of sampling 0.1 / T = 2000, delay 0.1 / (D T) = none (D = 0), noise ((rho w_m r / sigma)^2 / (1.75 T))^(1/3) = 1710.53",
        "  chosen w_o              1710.53 rad/s (the upper end, set by the noise bound; w_o T = 0.0855266)",
        "  in use                  eso, w_o = 1710.53 rad/s (default), b0 = 87.5353 m/s^3 per mA (default)",
    ] {
        assert!(section.contains(line), "{line}\nnot in\n{section}");
    }
    // The JSON has the same numbers under `observer`, the AMFC's keys where they were.
    let out = run(&with(&["design", "scenarios/fig4a.toml", "--json"], &[]));
    let d: Value = serde_json::from_str(&out.stdout).unwrap();
    assert!(d["w_p_rad_per_s"].as_f64().is_some());
    let w = &d["observer"]["window"];
    assert_eq!(w["upper_bound"], "noise");
    assert!((w["bandwidth_rad_per_s"].as_f64().unwrap() - 1710.531).abs() < 1e-3);
    assert_eq!(d["observer"]["in_use"]["kind"], "eso");
    // An empty window: five periods of delay.
    let out = run(&with(
        &["design", "scenarios/fig4a.toml"],
        &["--set", "sensor.delay_s=2.5e-4"],
    ));
    assert!(
        out.stdout.contains("warning: the window for the observer bandwidth is empty: its delay bound 400 rad/s is below 3 w_m = 496.32 rad/s"),
        "{}",
        out.stdout
    );
}

#[test]
fn a_run_of_an_observer_closes_the_loop_through_it() {
    let out = run(&with(&["run", "scenarios/fig4a.toml", "--json"], &[]));
    assert_eq!(out.code, 0, "{}", out.stderr);
    let r: Value = serde_json::from_str(&out.stdout).unwrap();
    let runs = r["runs"].as_array().unwrap();
    let amfc = runs.iter().find(|x| x["controller"] == "amfc").unwrap();
    let m = &amfc["metrics"];
    // The design rule's ESO at 0.5 % of noise: at the ideal loop's steady-state error (2.9 %),
    // off the limit cycle of the differentiated acceleration (26 %).
    let ss = m["ss_error_pct"].as_f64().unwrap();
    assert!(ss.abs() < 6.0, "{m}");
    assert!(m["ripple_pct"].as_f64().unwrap() < 5.0, "{m}");
    let out = run(&[
        "check",
        "scenarios/fig4a.toml",
        "--set",
        "sensor.acceleration=\"observer\"",
        "--set",
        "observer.bandwidth_rad_per_s=2e4",
    ]);
    assert_eq!(out.code, 2);
    assert!(
        out.stderr.contains(
            "observer.bandwidth_rad_per_s must be < 1 / simulation.controller_period_s = 20000"
        ),
        "{}",
        out.stderr
    );
}

#[test]
fn bode_says_its_loops_are_the_ideal_ones() {
    let out = run(&with(&["bode", "scenarios/fig4a.toml", "--json"], &[]));
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert!(
        out.stderr.contains("note: scenarios/fig4a.toml: sensor.acceleration = \"observer\" is not in the linear loop: the responses use the exact acceleration A(s) = s (the ideal loop's)"),
        "{}",
        out.stderr
    );
    let plain = run(&["bode", "scenarios/fig4a.toml", "--json"]);
    assert!(!plain.stderr.contains("note:"), "{}", plain.stderr);
}

#[test]
fn tune_seeds_average_over_the_noise_and_need_it() {
    let out = run(&["tune", "scenarios/fig4a.toml", "--seeds", "2"]);
    assert_eq!(out.code, 2);
    assert_eq!(
        out.stderr.trim_end(),
        "error: scenarios/fig4a.toml: tune.seeds: is 2, but the scenario has no noise (sensor.velocity_noise_std_m_per_s = 0): every seed gives the same run; tune with 1 seed"
    );
    let out = run(&["tune", "scenarios/fig4a.toml", "--seeds", "0"]);
    assert_eq!(out.code, 2);
    assert!(
        out.stderr
            .contains("--seeds: tune.seeds must be >= 1 (got 0)"),
        "{}",
        out.stderr
    );
    let out = run(&[
        "tune",
        "scenarios/fig4a.toml",
        "--set",
        "simulation.duration_s=0.01",
        "--set",
        "sensor.velocity_noise_std_m_per_s=7.5e-6",
        "--seeds",
        "2",
        "--json",
    ]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let t: Value = serde_json::from_str(&out.stdout).unwrap();
    assert_eq!(t["seeds"], 2);
    assert!(t["toml"]
        .as_str()
        .unwrap()
        .contains("mean ISE over 2 seeds"));
    // One seed, the default, writes no `seeds` key: the JSON reads as it always did.
    let one = run(&[
        "tune",
        "scenarios/fig4a.toml",
        "--set",
        "simulation.duration_s=0.01",
        "--json",
    ]);
    let t: Value = serde_json::from_str(&one.stdout).unwrap();
    assert!(t.get("seeds").is_none());
}
