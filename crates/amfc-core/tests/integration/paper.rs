//! The paper's four scenarios against docs/model.md §6 (metrics) and the reference trajectories
//! of the independent implementation (every 50 us sample), plus the mirror symmetry and the RK4
//! accuracy checks of docs/model.md §10.

use std::path::PathBuf;

use amfc_core::metrics::Metrics;
use amfc_core::observe::{MemoryRecorder, Sample};
use amfc_core::scenario::{ControllerKind, Override, Scenario};

pub(crate) fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The text of `scenarios/<name>.toml`.
pub(crate) fn load_text(name: &str) -> String {
    let path = repo().join("scenarios").join(format!("{name}.toml"));
    std::fs::read_to_string(&path).unwrap()
}

fn load(name: &str, overrides: &[&str]) -> Scenario {
    let text = load_text(name);
    let o: Vec<Override> = overrides
        .iter()
        .map(|s| Override::parse(s).unwrap())
        .collect();
    Scenario::parse(&text, name, &o).unwrap()
}

fn run(s: &Scenario, kind: ControllerKind) -> (Metrics, Vec<Sample>) {
    let mut rec = MemoryRecorder::new();
    let result = s.simulate(kind, &mut rec).unwrap();
    (result.metrics, rec.samples)
}

/// One row of docs/model.md §6: v(0.2), ss err %, rise ms, OS %, ISE(r-v), ISE(vm-v), sat, ripple %.
struct Row {
    fig: &'static str,
    kind: ControllerKind,
    v_final: f64,
    ss_err: f64,
    rise_ms: f64,
    os: f64,
    ise: f64,
    ise_model: Option<f64>,
    sat: Option<f64>,
    ripple: Option<f64>,
}

#[allow(clippy::too_many_arguments)] // one argument per column of the table
const fn row(
    fig: &'static str,
    kind: ControllerKind,
    v_final: f64,
    ss_err: f64,
    rise_ms: f64,
    os: f64,
    ise: f64,
    ise_model: f64,
    sat: f64,
    ripple: f64,
) -> Row {
    Row {
        fig,
        kind,
        v_final,
        ss_err,
        rise_ms,
        os,
        ise,
        ise_model: Some(ise_model),
        sat: Some(sat),
        ripple: Some(ripple),
    }
}

use ControllerKind::{Amfc, Model, Pid};

const TABLE: [Row; 8] = [
    row(
        "fig4a", Amfc, 0.0145649, 2.9008, 17.55, 0.0000, 1.6403e-06, 7.1941e-08, 0.05374, 0.0000,
    ),
    row(
        "fig4a", Pid, 0.0150000, 0.0002, 14.55, 0.2345, 9.0111e-07, 1.0525e-07, 0.10447, 0.0000,
    ),
    row(
        "fig4b", Amfc, 0.0145893, 2.7381, 13.65, 1.3345, 1.5154e-06, 3.0600e-08, 0.00000, 0.0000,
    ),
    row(
        "fig4b", Pid, 0.0080257, 39.8283, 3.10, 56.6253, 1.7176e-05, 1.7455e-05, 0.99900, 151.7255,
    ),
    row(
        "fig4c", Amfc, 0.0145365, 3.0897, 33.35, 0.0000, 2.1157e-06, 4.3001e-07, 0.14346, 0.0000,
    ),
    row(
        "fig4c", Pid, 0.0150089, -0.0593, 31.70, 0.1271, 1.5053e-06, 2.6597e-07, 0.21670, 0.0003,
    ),
    row(
        "fig5", Amfc, 0.0143249, 2.2449, 18.65, 0.2011, 1.7071e-06, 1.0401e-07, 0.06148, 4.2912,
    ),
    row(
        "fig5", Pid, 0.0149900, 0.0078, 17.00, 0.4270, 9.8722e-07, 8.4075e-08, 0.11297, 0.1512,
    ),
];

/// docs/model.md §9's agreement: |a - b| <= 1e-3 |b| + tol. The table prints 4-5 digits, so the
/// ISE tolerance also allows half a unit in the last printed digit.
fn agree(what: &str, a: f64, b: f64, tol: f64) {
    assert!(
        (a - b).abs() <= 1e-3 * b.abs() + tol,
        "{what}: got {a}, table {b} (tolerance {})",
        1e-3 * b.abs() + tol
    );
}

#[test]
fn paper_scenarios_reproduce_the_metrics_table() {
    for r in &TABLE {
        let s = load(r.fig, &[]);
        let (m, _) = run(&s, r.kind);
        let what = |k: &str| format!("{} {} {k}", r.fig, r.kind);
        if r.fig == "fig4b" && r.kind == Pid {
            // The PID's limit cycle: its phase at 0.2 s moves with rounding; compare sat and ripple within 5 %.
            let sat = m.saturated_fraction.unwrap();
            let ripple = m.ripple_pct.unwrap();
            assert!(
                (sat / r.sat.unwrap() - 1.0).abs() < 0.05,
                "{}: {sat}",
                what("sat")
            );
            assert!(
                (ripple / r.ripple.unwrap() - 1.0).abs() < 0.05,
                "{}: {ripple}",
                what("ripple")
            );
            continue;
        }
        agree(&what("v(0.2)"), m.final_velocity_m_per_s, r.v_final, 1e-7);
        agree(&what("ss err"), m.ss_error_pct.unwrap(), r.ss_err, 0.01);
        agree(&what("rise"), m.rise_time_ms.unwrap(), r.rise_ms, 0.06);
        agree(&what("OS"), m.overshoot_pct.unwrap(), r.os, 0.01);
        agree(&what("ISE"), m.ise, r.ise, 1e-12);
        agree(
            &what("ISE model"),
            m.ise_model.unwrap(),
            r.ise_model.unwrap(),
            1e-12,
        );
        agree(
            &what("sat"),
            m.saturated_fraction.unwrap(),
            r.sat.unwrap(),
            1e-3,
        );
        agree(
            &what("ripple"),
            m.ripple_pct.unwrap(),
            r.ripple.unwrap(),
            0.01,
        );
    }
}

#[test]
fn the_model_row_matches_and_is_the_same_in_every_scenario() {
    for fig in ["fig4a", "fig4b", "fig4c", "fig5"] {
        let (m, _) = run(&load(fig, &[]), Model);
        agree("model v(0.2)", m.final_velocity_m_per_s, 0.0150000, 1e-7);
        agree("model ss err", m.ss_error_pct.unwrap(), 0.0, 0.01);
        agree("model rise", m.rise_time_ms.unwrap(), 13.20, 0.06);
        agree("model OS", m.overshoot_pct.unwrap(), 3.8411, 0.01);
        agree("model ISE", m.ise, 1.4571e-06, 1e-12);
        assert_eq!(m.ise_model, None);
        assert_eq!(m.saturated_fraction, None);
        assert_eq!(m.ripple_pct, None);
    }
}

fn reference_csv(name: &str) -> Vec<Vec<f64>> {
    let path = repo()
        .join("tests/data/reference")
        .join(format!("{name}.csv"));
    let mut reader = csv::Reader::from_path(&path).unwrap();
    let header: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
    assert_eq!(
        header,
        [
            "t_s",
            "v_model_m_per_s",
            "v_m_per_s",
            "a_m_per_s2",
            "p_l_pa",
            "i_ma",
            "f_load_n"
        ]
    );
    reader
        .records()
        .map(|r| r.unwrap().iter().map(|x| x.parse().unwrap()).collect())
        .collect()
}

#[test]
fn trajectories_match_the_independent_implementation_sample_by_sample() {
    for fig in ["fig4a", "fig4b", "fig4c", "fig5"] {
        for kind in [Amfc, Pid] {
            if fig == "fig4b" && kind == Pid {
                continue; // the limit cycle's phase moves with rounding
            }
            let (_, samples) = run(&load(fig, &[]), kind);
            let reference = reference_csv(&format!("{fig}_{kind}"));
            assert_eq!(samples.len(), reference.len());
            // Columns scale differently; compare each relative to its own peak magnitude.
            let ours = |s: &Sample| {
                [
                    s.t_s,
                    s.v_model_m_per_s,
                    s.v_m_per_s,
                    s.a_m_per_s2,
                    s.p_l_pa,
                    s.i_ma,
                    s.f_load_n,
                ]
            };
            for col in 0..7 {
                let peak = reference
                    .iter()
                    .map(|r| r[col].abs())
                    .fold(0.0, f64::max)
                    .max(1e-30);
                let worst = samples
                    .iter()
                    .zip(&reference)
                    .map(|(s, r)| (ours(s)[col] - r[col]).abs() / peak)
                    .fold(0.0, f64::max);
                // The files print 10 significant digits; the same semantics agree to ~5e-11.
                assert!(
                    worst < 1e-9,
                    "{fig} {kind} column {col}: worst relative difference {worst:e}"
                );
            }
        }
    }
}

#[test]
fn a_negative_reference_gives_the_mirror_image() {
    for kind in [Amfc, Pid] {
        let (up_m, up) = run(&load("fig4a", &[]), kind);
        let (down_m, down) = run(&load("fig4a", &["reference.velocity_m_per_s=-0.015"]), kind);
        for (a, b) in up.iter().zip(&down) {
            for (x, y) in [
                (a.v_m_per_s, b.v_m_per_s),
                (a.p_l_pa, b.p_l_pa),
                (a.a_m_per_s2, b.a_m_per_s2),
                (a.i_ma, b.i_ma),
            ] {
                assert!(
                    (x + y).abs() <= 1e-12 * x.abs().max(1e-30),
                    "{kind}: {x} vs {y}"
                );
            }
        }
        assert!((up_m.final_velocity_m_per_s + down_m.final_velocity_m_per_s).abs() < 1e-15);
        for name in [
            "ss_error_pct",
            "rise_time_ms",
            "overshoot_pct",
            "ise",
            "saturated_fraction",
            "ripple_pct",
        ] {
            let (a, b) = (
                up_m.get(name).unwrap().unwrap(),
                down_m.get(name).unwrap().unwrap(),
            );
            assert!(
                (a - b).abs() <= 1e-9 * a.abs().max(1e-12),
                "{kind} {name}: {a} vs {b}"
            );
        }
    }
}

/// The largest |v| difference at the 50 us sample times between a run and a finer one.
fn max_velocity_difference(coarse: &[Sample], fine: &[Sample], ratio: usize) -> f64 {
    coarse
        .iter()
        .enumerate()
        .map(|(k, s)| (s.v_m_per_s - fine[k * ratio].v_m_per_s).abs())
        .fold(0.0, f64::max)
}

#[test]
fn rk4_integration_error_at_50_us_is_negligible() {
    // docs/model.md §10: hold the controller period at 50 us and compare 1 and 16 RK4 substeps.
    let (_, coarse) = run(&load("fig4a", &[]), Amfc);
    let fine = load(
        "fig4a",
        &[
            "simulation.dt_s=3.125e-6",
            "simulation.controller_period_s=5e-5",
        ],
    );
    let (_, fine) = run(&fine, Amfc);
    let substeps = max_velocity_difference(&coarse, &fine, 16);
    assert!(
        substeps < 1e-6,
        "fig4a AMFC 50 us vs 16 substeps: {substeps:e} m/s"
    );
    assert!(
        substeps < 1e-9,
        "docs/model.md §1 expects about 1e-10 m/s, got {substeps:e}"
    );
    // With held sampling, dividing dt also divides the controller period, changing the loop itself:
    // docs/model.md §1 reports 2.3e-6 m/s.
    let (_, held) = run(&load("fig4a", &["simulation.dt_s=3.125e-6"]), Amfc);
    let held_diff = max_velocity_difference(&coarse, &held, 16);
    assert!(
        (1e-6..1e-5).contains(&held_diff),
        "held-sampling difference {held_diff:e} m/s"
    );
}

#[test]
fn every_bundled_scenario_loads_and_runs() {
    let mut count = 0;
    for entry in std::fs::read_dir(repo().join("scenarios")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("toml") {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        let table: toml::Table = text.parse().unwrap();
        if table.contains_key("base") {
            continue; // a sweep file (amfc_core::sweep), tested with the sweeps
        }
        let stem = path.file_stem().unwrap().to_str().unwrap();
        // Table files are relative to the scenario's directory.
        let s = Scenario::parse_in(&text, stem, &[], path.parent())
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        for &kind in s.controllers() {
            let (m, _) = run(&s, kind);
            assert!(m.final_velocity_m_per_s.is_finite(), "{stem} {kind}");
        }
        count += 1;
    }
    assert!(count >= 5, "found {count} scenarios");
}
