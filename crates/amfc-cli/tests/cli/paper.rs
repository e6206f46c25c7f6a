//! `amfc run scenarios/<fig>.toml --json` against the metrics table of docs/model.md §6, with
//! the agreement rule of §9: |a - b| <= 1e-3 |b| + tol per metric.

use serde_json::Value;

use crate::run;

/// One row of docs/model.md §6: v(0.2), ss err %, rise ms, OS %, ISE(r-v), ISE(vm-v), sat, ripple %.
struct Row {
    fig: &'static str,
    controller: &'static str,
    values: [Option<f64>; 8],
}

const fn row(fig: &'static str, controller: &'static str, v: [f64; 8]) -> Row {
    Row {
        fig,
        controller,
        values: [
            Some(v[0]),
            Some(v[1]),
            Some(v[2]),
            Some(v[3]),
            Some(v[4]),
            Some(v[5]),
            Some(v[6]),
            Some(v[7]),
        ],
    }
}

/// The model's row: the same in every scenario (the model does not see the load).
const fn model(fig: &'static str) -> Row {
    Row {
        fig,
        controller: "model",
        values: [
            Some(0.0150000),
            Some(0.0),
            Some(13.20),
            Some(3.8411),
            Some(1.4571e-06),
            None,
            None,
            None,
        ],
    }
}

/// The JSON keys of the table's columns, and the tolerance of §9 for each.
const COLUMNS: [(&str, f64); 8] = [
    ("final_velocity_m_per_s", 1e-7),
    ("ss_error_pct", 0.01),
    ("rise_time_ms", 0.06),
    ("overshoot_pct", 0.01),
    ("ise", 1e-12),
    ("ise_model", 1e-12),
    ("saturated_fraction", 1e-3),
    ("ripple_pct", 0.01),
];

#[rustfmt::skip]
const TABLE: [Row; 12] = [
    model("fig4a"),
    row("fig4a", "amfc", [0.0145649, 2.9008, 17.55, 0.0000, 1.6403e-06, 7.1941e-08, 0.05374, 0.0000]),
    row("fig4a", "pid", [0.0150000, 0.0002, 14.55, 0.2345, 9.0111e-07, 1.0525e-07, 0.10447, 0.0000]),
    model("fig4b"),
    row("fig4b", "amfc", [0.0145893, 2.7381, 13.65, 1.3345, 1.5154e-06, 3.0600e-08, 0.00000, 0.0000]),
    row("fig4b", "pid", [0.0080257, 39.8283, 3.10, 56.6253, 1.7176e-05, 1.7455e-05, 0.99900, 151.7255]),
    model("fig4c"),
    row("fig4c", "amfc", [0.0145365, 3.0897, 33.35, 0.0000, 2.1157e-06, 4.3001e-07, 0.14346, 0.0000]),
    row("fig4c", "pid", [0.0150089, -0.0593, 31.70, 0.1271, 1.5053e-06, 2.6597e-07, 0.21670, 0.0003]),
    model("fig5"),
    row("fig5", "amfc", [0.0143249, 2.2449, 18.65, 0.2011, 1.7071e-06, 1.0401e-07, 0.06148, 4.2912]),
    row("fig5", "pid", [0.0149900, 0.0078, 17.00, 0.4270, 9.8722e-07, 8.4075e-08, 0.11297, 0.1512]),
];

/// The `--json` output of a paper scenario, checked for shape.
fn run_json(fig: &str) -> Value {
    let out = run(&["run", &format!("scenarios/{fig}.toml"), "--json"]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let json: Value = serde_json::from_str(&out.stdout).expect("stdout is JSON");
    assert_eq!(json["scenario"], fig);
    let runs = json["runs"].as_array().expect("runs");
    let names: Vec<&str> = runs
        .iter()
        .map(|r| r["controller"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["model", "amfc", "pid"]);
    let names = amfc_core::metrics::Metrics::NAMES;
    for r in runs {
        assert_eq!(r["metrics"].as_object().unwrap().len(), names.len());
    }
    // serde_json's Map sorts its keys; the order on the wire is checked on the text.
    for chunk in out.stdout.split("\"controller\"").skip(1) {
        assert!(
            crate::keys_in_order(chunk, &names),
            "metric keys in order: {chunk}"
        );
    }
    json
}

fn metrics<'a>(json: &'a Value, controller: &str) -> &'a Value {
    json["runs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["controller"] == controller)
        .map(|r| &r["metrics"])
        .unwrap()
}

#[test]
fn run_json_reproduces_the_metrics_table_of_reconstruction_section_6() {
    for fig in ["fig4a", "fig4b", "fig4c", "fig5"] {
        let json = run_json(fig);
        for r in TABLE.iter().filter(|r| r.fig == fig) {
            let m = metrics(&json, r.controller);
            if fig == "fig4b" && r.controller == "pid" {
                // The PID's limit cycle: its phase at 0.2 s moves with rounding (§9), so only
                // sat and ripple are compared, within 5 %.
                for (key, want) in [
                    ("saturated_fraction", r.values[6]),
                    ("ripple_pct", r.values[7]),
                ] {
                    let got = m[key].as_f64().unwrap();
                    let want = want.unwrap();
                    assert!(
                        (got / want - 1.0).abs() < 0.05,
                        "{fig} pid {key}: {got} vs {want}"
                    );
                }
                continue;
            }
            for ((key, tol), want) in COLUMNS.iter().zip(r.values) {
                match want {
                    None => assert!(m[key].is_null(), "{fig} {} {key}: {}", r.controller, m[key]),
                    Some(b) => {
                        let a = m[key].as_f64().unwrap_or_else(|| {
                            panic!("{fig} {} {key} is {}", r.controller, m[key])
                        });
                        assert!(
                            (a - b).abs() <= 1e-3 * b.abs() + tol,
                            "{fig} {} {key}: got {a}, table {b}",
                            r.controller
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn json_carries_full_precision_and_nulls_for_missing_metrics() {
    let json = run_json("fig4a");
    // The AMFC never enters the 2 % band (2.9 % steady-state error): no settling time.
    assert!(metrics(&json, "amfc")["settling_time_ms"].is_null());
    // The C implementation of docs/model.md §6 gives v(0.2) = 0.014564872744.
    let v = metrics(&json, "amfc")["final_velocity_m_per_s"]
        .as_f64()
        .unwrap();
    assert!((v - 0.014_564_872_744).abs() < 1e-11, "{v}");
}

#[test]
fn the_user_servo_example_runs() {
    let out = run(&["run", "scenarios/my_servo.toml", "--json"]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let json: Value = serde_json::from_str(&out.stdout).unwrap();
    let names: Vec<&str> = json["runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["controller"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["model", "amfc", "hgmfc", "pid"]);
}
