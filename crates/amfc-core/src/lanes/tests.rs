//! Every lane bitwise its scalar run: each law, load law and sampling, on both instruction sets
//! (4 and 8 lanes), with failing lanes among good ones.

use super::*;
use crate::observe::NoObserver;
use crate::plant::{CoefficientShape, ExponentShape, PlantCoefficients};
use crate::scenario::{Edit, Override};

const FIG4A: &str = include_str!("../../../../scenarios/fig4a.toml");

use crate::testing::fig4a as scenario;

/// fig4a with the keys `unset` removed, then `overrides` set.
fn edited(unset: &[&str], overrides: &[&str]) -> Scenario {
    let mut edits: Vec<Edit> = unset.iter().map(|k| Edit::unset(k).unwrap()).collect();
    edits.extend(
        overrides
            .iter()
            .map(|s| Edit::Set(Override::parse(s).unwrap())),
    );
    Scenario::parse_edited(FIG4A, "fig4a", &edits).unwrap()
}

/// The metrics as bit patterns (None as a pattern of its own), so -0 and 0 differ.
fn bits(m: &Result<Metrics>) -> std::result::Result<Vec<Option<u64>>, String> {
    m.as_ref()
        .map(|m| m.values().iter().map(|v| v.map(f64::to_bits)).collect())
        .map_err(|e| e.to_string())
}

fn engines() -> Vec<LaneEngine> {
    [Isa::Baseline, Isa::Avx2].map(LaneEngine::new).to_vec()
}

/// Runs `cases` (scenario, controller) on the scalar engine and on every lane engine, and
/// checks every lane's metrics (or error) against its scalar run, bit for bit.
fn check(cases: &[(Scenario, ControllerKind)]) {
    let scalar: Vec<Result<Metrics>> = cases
        .iter()
        .map(|(s, k)| s.simulate(*k, &mut NoObserver).map(|r| r.metrics))
        .collect();
    let runs: Vec<LaneRun> = cases
        .iter()
        .map(|(s, k)| LaneRun::of(s, *k).expect("covered").expect("a law"))
        .collect();
    for engine in engines() {
        let lanes = run_all_on(engine, &runs);
        for (i, (l, s)) in lanes.iter().zip(&scalar).enumerate() {
            assert_eq!(bits(l), bits(s), "case {i} ({}) on {engine:?}", cases[i].1);
        }
    }
}

#[test]
fn every_law_in_every_lane_is_its_scalar_run() {
    let short = "simulation.duration_s=0.02";
    let mut cases = Vec::new();
    for (i, c) in [0.0, 2.0e6, 4.9e6, 1.2e7, 9.8e6].iter().enumerate() {
        let theta = [10.0, 100.0, 1e3, 1e5, 300.0][i];
        let s = scenario(&[
            short,
            &format!("load.coefficient={c:e}"),
            &format!("amfc.theta={theta:e}"),
            &format!("plant.mass_kg={}", 45.0 + 3.0 * i as f64),
        ]);
        for k in [
            ControllerKind::Amfc,
            ControllerKind::Hgmfc,
            ControllerKind::Pid,
            ControllerKind::OpenLoop,
        ] {
            cases.push((s.clone(), k));
        }
    }
    // A dead zone (xi_b > w_m^2) and an infinite theta among the others.
    cases.push((
        scenario(&[short, "amfc.xi_b=40000.0"]),
        ControllerKind::Amfc,
    ));
    cases.push((scenario(&[short, "amfc.theta=inf"]), ControllerKind::Amfc));
    check(&cases);
}

#[test]
fn load_laws_sampling_periods_and_steps_per_lane() {
    let short = "simulation.duration_s=0.01";
    let mut cases = Vec::new();
    for extra in [
        vec!["load.exponent=1.5"],
        vec!["load.exponent=2.5", "load.coefficient=3e7"],
        vec!["load.amplitude=0.98e6", "load.frequency_hz=20.0"],
        vec!["load.coefficient=0.0"],
        vec!["reference.start_s=0.002"],
        vec!["reference.velocity_m_per_s=-0.015"],
        vec!["pid.anti_windup=true"],
    ] {
        let mut o = vec![short];
        o.extend(extra);
        let s = scenario(&o);
        for k in [ControllerKind::Amfc, ControllerKind::Pid] {
            cases.push((s.clone(), k));
        }
    }
    check(&cases);
    for timing in [
        vec![short, "simulation.sampling=\"per_stage\""],
        vec![
            short,
            "simulation.dt_s=1e-5",
            "simulation.controller_period_s=5e-5",
        ],
    ] {
        let s = scenario(&timing);
        let other = scenario(&[timing.as_slice(), &["load.exponent=1.5"]].concat());
        check(&[
            (s.clone(), ControllerKind::Amfc),
            (s.clone(), ControllerKind::Pid),
            (other.clone(), ControllerKind::Amfc),
            (other, ControllerKind::Pid),
        ]);
    }
}

#[test]
fn a_diverging_run_leaves_its_lane_with_the_scalar_error_and_the_others_go_on() {
    // A tiny oil volume at a coarse step: RK4 is unstable, the run diverges (docs/model.md §2).
    let stiff = scenario(&[
        "simulation.duration_s=0.01",
        "simulation.dt_s=1e-3",
        "plant.total_volume_m3=1e-8",
    ]);
    let good = scenario(&["simulation.duration_s=0.01", "simulation.dt_s=1e-3"]);
    let cases = vec![
        (good.clone(), ControllerKind::Pid),
        (stiff.clone(), ControllerKind::Pid),
        (good.clone(), ControllerKind::Amfc),
        (stiff, ControllerKind::Amfc),
        (good, ControllerKind::OpenLoop),
    ];
    let scalar: Vec<Result<Metrics>> = cases
        .iter()
        .map(|(s, k)| s.simulate(*k, &mut NoObserver).map(|r| r.metrics))
        .collect();
    assert!(scalar[1].is_err() && scalar[0].is_ok(), "{:?}", scalar[1]);
    check(&cases);
}

#[test]
fn uncovered_shapes_are_left_to_the_scalar_engine() {
    let s = scenario(&[]);
    assert!(LaneRun::of(&s, ControllerKind::Model).is_none());
    assert!(LaneRun::of(&s, ControllerKind::Amfc).is_some());
    let ramp = scenario(&["reference.kind=\"ramp\"", "reference.rate_m_per_s2=1.0"]);
    assert!(LaneRun::of(&ramp, ControllerKind::Pid).is_none());
    let real = scenario(&["sensor.delay_s=5e-5"]);
    assert!(LaneRun::of(&real, ControllerKind::Pid).is_none());
    // A law that cannot be built is the scalar engine's error.
    let bad = scenario(&["amfc.z2_max=0.001", "controllers=[\"pid\"]"]);
    let lanes = LaneRun::of(&bad, ControllerKind::Amfc)
        .unwrap()
        .unwrap_err();
    let scalar = bad
        .simulate(ControllerKind::Amfc, &mut NoObserver)
        .unwrap_err();
    assert_eq!(lanes.to_string(), scalar.to_string());
}

#[test]
fn the_detected_engine_is_a_valid_choice() {
    let e = LaneEngine::detect();
    assert_eq!(e.lanes(), if e.isa() == Isa::Avx2 { 8 } else { 4 });
    assert_eq!(LaneEngine::new(Isa::Baseline).isa(), Isa::Baseline);
    assert_eq!(LaneEngine::new(Isa::Baseline).lanes(), 4);
    assert!(["sse2", "avx2"].contains(&e.isa().name()));
}

#[test]
fn load_tables_and_external_forces_per_lane() {
    // A coefficient table, an external force, both, and the power law, side by side in one
    // batch: each lane reads its own table (a scalar lookup per lane) or its own law.
    let short = "simulation.duration_s=0.01";
    let table = [
        "load.kind=\"table\"",
        "load.times_s=[0.0, 0.004, 0.004, 0.01]",
        "load.coefficients=[4.9e6, 4.9e6, 9.8e6, 9.8e6]",
    ];
    let force = [
        "load.external_force.times_s=[0.0, 0.003, 0.01]",
        "load.external_force.values_n=[0.0, 300.0, -200.0]",
    ];
    let mut cases = Vec::new();
    for (unset, extra) in [
        (&["load.coefficient"][..], table.to_vec()),
        (&[][..], force.to_vec()),
        (
            &["load.coefficient"][..],
            [table.as_slice(), force.as_slice(), &["load.exponent=1.5"]].concat(),
        ),
        (&[][..], vec!["load.exponent=2.5"]),
    ] {
        let s = edited(unset, &[&[short][..], &extra].concat());
        for k in [
            ControllerKind::Amfc,
            ControllerKind::Pid,
            ControllerKind::Hgmfc,
        ] {
            cases.push((s.clone(), k));
        }
    }
    check(&cases);
}

#[test]
fn a_table_or_sine_command_is_left_to_the_scalar_engine_and_simulate_laws_still_runs_it() {
    let table = edited(
        &["reference"],
        &[
            "reference.kind=\"table\"",
            "reference.times_s=[0.0, 0.2]",
            "reference.values_m_per_s=[0.015, 0.015]",
            "simulation.duration_s=0.01",
        ],
    );
    let sine = edited(
        &["reference"],
        &[
            "reference.kind=\"sine\"",
            "reference.offset_m_per_s=0.01",
            "reference.amplitude_m_per_s=0.002",
            "reference.frequency_hz=200.0",
            "simulation.duration_s=0.02",
        ],
    );
    for s in [&table, &sine] {
        assert!(LaneRun::of(s, ControllerKind::Pid).is_none());
        let pid = s.pid().unwrap();
        let laws = [LaneLaw::Pid(pid), LaneLaw::Pid(pid)];
        let scalar = s
            .simulate(ControllerKind::Pid, &mut NoObserver)
            .map(|r| r.metrics);
        for m in simulate_laws(s, &laws) {
            assert_eq!(bits(&m), bits(&scalar));
        }
    }
}

#[test]
fn batches_whose_lanes_share_a_load_shape_take_its_branches_and_stay_their_scalar_runs() {
    // Every lane sinusoidal, every lane a power law (n != 2), every lane a table, every lane
    // an external force: each batch's load shape is decided once (not Mixed), and each lane
    // is still its scalar run.
    let short = "simulation.duration_s=0.01";
    let table = |c: f64| {
        vec![
            "load.kind=\"table\"".to_string(),
            "load.times_s=[0.0, 0.004, 0.004, 0.01]".into(),
            format!("load.coefficients=[{c:e}, {c:e}, 9.8e6, 9.8e6]"),
        ]
    };
    // (keys unset, the overrides of lane i)
    type Family<'a> = (&'a [&'a str], Box<dyn Fn(usize) -> Vec<String>>);
    let families: [Family; 4] = [
        (
            &[],
            Box::new(|i| {
                vec![
                    format!("load.amplitude={:e}", 0.2e6 + 0.1e6 * i as f64),
                    "load.frequency_hz=20.0".into(),
                ]
            }),
        ),
        (
            &[],
            Box::new(|i| {
                let n = [1.1, 1.3, 1.5, 1.7, 1.9, 2.1, 2.3, 2.5][i];
                vec![format!("load.exponent={n}")]
            }),
        ),
        (
            &["load.coefficient"],
            Box::new(move |i| table(4.9e6 + 1e5 * i as f64)),
        ),
        (
            &[],
            Box::new(|i| {
                vec![
                    "load.external_force.times_s=[0.0, 0.003, 0.01]".into(),
                    format!("load.external_force.values_n=[0.0, {}, -200.0]", 100 * i),
                ]
            }),
        ),
    ];
    for (unset, family) in &families {
        let cases: Vec<(Scenario, ControllerKind)> = (0..8)
            .map(|i| {
                let sets: Vec<String> = [vec![short.to_string()], family(i)].concat();
                let sets: Vec<&str> = sets.iter().map(String::as_str).collect();
                (edited(unset, &sets), ControllerKind::Amfc)
            })
            .collect();
        let runs: Vec<LaneRun> = cases
            .iter()
            .map(|(s, k)| LaneRun::of(s, *k).unwrap().unwrap())
            .collect();
        let shape = PlantCoefficients::<amfc_control::F64Lanes<8>>::gather(|i| {
            runs[i].plant.coefficients().clone()
        })
        .load_shape;
        let what = family(0);
        assert_ne!(shape.coefficient, CoefficientShape::Mixed, "{what:?}");
        assert_ne!(shape.exponent, ExponentShape::Mixed, "{what:?}");
        check(&cases);
    }
}
