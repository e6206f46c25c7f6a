//! Property tests over random valid parameters (docs/model.md §1, §10):
//! a run either finishes finite or fails with a clear error; with zero current the stored energy
//! never increases; the linearisation matches finite differences everywhere in the valid box.

use amfc_core::control::{Pid, PidGains};
use amfc_core::linearize::linearize;
use amfc_core::model::ReferenceModel;
use amfc_core::observe::MemoryRecorder;
use amfc_core::plant::{LoadLaw, PlantState, Servo, ServoParams, ServoPlant};
use amfc_core::reference::Reference;
use amfc_core::rk4::rk4_step;
use amfc_core::scenario::{ControllerKind, Override, Scenario};
use amfc_core::sim::{Simulation, Timing};
use amfc_core::Error;
use proptest::prelude::*;

/// Each parameter of the paper's servo scaled by a factor in [1/3, 3] (log-uniform).
fn servo_params() -> impl Strategy<Value = ServoParams> {
    prop::collection::vec(-1.0f64..1.0, 9).prop_map(|f| {
        let s = |i: usize| 3f64.powf(f[i]);
        let p = ServoParams::paper();
        ServoParams {
            piston_area_m2: p.piston_area_m2 * s(0),
            viscous_damping_n_s_per_m: p.viscous_damping_n_s_per_m * s(1),
            leakage_m5_per_n_s: p.leakage_m5_per_n_s * s(2),
            flow_gain: p.flow_gain * s(3),
            current_limit_ma: p.current_limit_ma * s(4),
            mass_kg: p.mass_kg * s(5),
            supply_pressure_pa: p.supply_pressure_pa * s(6),
            total_volume_m3: p.total_volume_m3 * s(7),
            bulk_modulus_pa: p.bulk_modulus_pa * s(8),
        }
    })
}

fn load_law() -> impl Strategy<Value = LoadLaw> {
    (0.0f64..1.2e7, 1.0f64..3.0, 0.0f64..0.5, 0.0f64..50.0).prop_map(|(c, n, a, f)| LoadLaw {
        coefficient: c,
        exponent: n,
        amplitude: a * c,
        frequency_hz: f,
        ..LoadLaw::quadratic(0.0)
    })
}

fn fig4a_text() -> String {
    let path =
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/fig4a.toml");
    std::fs::read_to_string(path).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    /// Any valid servo, load and controller: finite samples to the end, or a failed-run error
    /// that gives the time (never a panic, never a NaN row).
    #[test]
    fn runs_finish_finite_or_fail_clearly(
        params in servo_params(),
        load in load_law(),
        theta in 10f64..1e4,
        kind in prop::sample::select(vec![ControllerKind::Amfc, ControllerKind::Hgmfc, ControllerKind::Pid]),
    ) {
        let p = params;
        let overrides: Vec<Override> = [
            format!("plant.piston_area_m2={:e}", p.piston_area_m2),
            format!("plant.viscous_damping_n_s_per_m={:e}", p.viscous_damping_n_s_per_m),
            format!("plant.leakage_m5_per_n_s={:e}", p.leakage_m5_per_n_s),
            format!("plant.flow_gain={:e}", p.flow_gain),
            format!("plant.current_limit_ma={:e}", p.current_limit_ma),
            format!("plant.mass_kg={:e}", p.mass_kg),
            format!("plant.supply_pressure_pa={:e}", p.supply_pressure_pa),
            format!("plant.total_volume_m3={:e}", p.total_volume_m3),
            format!("plant.bulk_modulus_pa={:e}", p.bulk_modulus_pa),
            format!("load.coefficient={:e}", load.coefficient),
            format!("load.exponent={:e}", load.exponent),
            format!("load.amplitude={:e}", load.amplitude),
            format!("load.frequency_hz={:e}", load.frequency_hz),
            format!("amfc.theta={theta:e}"),
            "simulation.duration_s=0.05".to_string(),
        ]
        .iter()
        .map(|s| Override::parse(s).unwrap())
        .collect();
        let scenario = match Scenario::parse(&fig4a_text(), "prop", &overrides) {
            Ok(s) => s,
            // A parameter set the design rejects (e.g. Z2max < Z2min) is an input error, named.
            Err(e) => {
                prop_assert!(e.is_input_error(), "{e}");
                return Ok(());
            }
        };
        let mut rec = MemoryRecorder::new();
        match scenario.simulate(kind, &mut rec) {
            Ok(result) => {
                prop_assert_eq!(rec.samples.len(), 1001);
                for s in &rec.samples {
                    prop_assert!(s.values().iter().all(|x| x.is_finite()), "non-finite sample {:?}", s);
                    prop_assert!(s.i_ma.abs() <= p.current_limit_ma * (1.0 + 1e-12));
                }
                prop_assert!(result.metrics.ise.is_finite());
            }
            Err(e @ (Error::NonFinite { .. } | Error::Diverged { .. })) => {
                prop_assert!(e.to_string().contains("t = "), "{e}");
                prop_assert!(rec.samples.iter().all(|s| s.values().iter().all(|x| x.is_finite())));
            }
            Err(e) => prop_assert!(false, "unexpected error {e}"),
        }
    }

    /// With zero current, dE/dt = -B v^2 - C_t P_l^2 - F_l v <= 0 (docs/model.md §10): exactly, from
    /// the right-hand side, and along an RK4 trajectory from a charged, moving state.
    #[test]
    fn zero_current_never_adds_energy(
        params in servo_params(),
        load in load_law(),
        v0 in -0.05f64..0.05,
        p0 in -5e6f64..5e6,
    ) {
        let servo = Servo::new(params, load.clone()).unwrap();
        let x = PlantState { v_m_per_s: v0, p_l_pa: p0 };
        let (dv, dp) = servo.derivatives(0.0, x, 0.0);
        let de_dt = params.mass_kg * v0 * dv + params.total_volume_m3 / (4.0 * params.bulk_modulus_pa) * p0 * dp;
        let expected = -params.viscous_damping_n_s_per_m * v0 * v0
            - params.leakage_m5_per_n_s * p0 * p0
            - load.force_n(0.0, v0) * v0;
        prop_assert!(de_dt <= 1e-9 * (params.mass_kg * v0 * dv.abs()).abs().max(1e-12));
        prop_assert!((de_dt - expected).abs() <= 1e-9 * expected.abs().max(1e-9), "{de_dt} vs {expected}");

        let mut f = |t: f64, s: &[f64; 2]| {
            let (a, b) = servo.derivatives(t, PlantState { v_m_per_s: s[0], p_l_pa: s[1] }, 0.0);
            [a, b]
        };
        // The load's damping n C |v|^(n-1) at the largest speed the energy allows sets the step.
        let v_max = (2.0 * servo.stored_energy_j(x) / params.mass_kg).sqrt();
        let load_rate = load.exponent * (load.coefficient + load.amplitude) * v_max.powf(load.exponent - 1.0) / params.mass_kg;
        let dt = 0.25 * amfc_core::sim::stable_dt_s(&servo).min(1.0 / load_rate.max(1e-30));
        let mut s = [v0, p0];
        let mut energy = servo.stored_energy_j(x);
        for k in 0..2000 {
            s = rk4_step(&mut f, k as f64 * dt, &s, dt);
            let e = servo.stored_energy_j(PlantState { v_m_per_s: s[0], p_l_pa: s[1] });
            prop_assert!(e <= energy * (1.0 + 1e-12) + 1e-15, "energy rose from {energy} to {e} at step {k}");
            energy = e;
        }
    }

    /// The linearisation's A_p and B_p equal central differences of the nonlinear plant at any
    /// reachable operating point of any valid servo.
    #[test]
    fn linearisation_matches_finite_differences(
        params in servo_params(),
        load in load_law(),
        fraction in -0.9f64..0.9,
    ) {
        let load = LoadLaw { amplitude: 0.0, ..load };
        let servo = Servo::new(params, load).unwrap();
        let v_free = params.flow_gain * params.current_limit_ma * params.supply_pressure_pa.sqrt() / params.piston_area_m2;
        let v_star = fraction * v_free;
        let Ok(lin) = linearize(&servo, v_star) else { return Ok(()) };
        let op = lin.point;
        let f = |v: f64, pl: f64, i: f64| servo.derivatives(0.0, PlantState { v_m_per_s: v, p_l_pa: pl }, i);
        let (hv, hp, hi) = (1e-6 * v_free, 1e-6 * params.supply_pressure_pa, 1e-6 * params.current_limit_ma);
        let d = |g: &dyn Fn(f64) -> (f64, f64), h: f64| {
            let (a1, b1) = g(h);
            let (a0, b0) = g(-h);
            ((a1 - a0) / (2.0 * h), (b1 - b0) / (2.0 * h))
        };
        let (j11, j21) = d(&|h| f(op.velocity_m_per_s + h, op.p_l_pa, op.current_ma), hv);
        let (j12, j22) = d(&|h| f(op.velocity_m_per_s, op.p_l_pa + h, op.current_ma), hp);
        let (_, j2i) = d(&|h| f(op.velocity_m_per_s, op.p_l_pa, op.current_ma + h), hi);
        let a21 = j12 * j21 - j22 * j11;
        let a22 = j11 + j22;
        let b2 = j12 * j2i;
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-5 * b.abs().max(a.abs()) + 1e-9;
        prop_assert!(close(lin.a_p[(1, 0)], a21), "A_p[1,0] {} vs {a21}", lin.a_p[(1, 0)]);
        prop_assert!(close(lin.a_p[(1, 1)], a22), "A_p[1,1] {} vs {a22}", lin.a_p[(1, 1)]);
        prop_assert!(close(lin.b_p[1], b2), "B_p[1] {} vs {b2}", lin.b_p[1]);
    }
}

/// v crossing zero under the power-law load: a sine reference through zero, open loop reversal.
#[test]
fn velocity_reversal_under_the_power_law_load_is_smooth() {
    let overrides: Vec<Override> = [
        "reference.kind=\"sine\"",
        "reference.offset_m_per_s=0.002",
        "reference.amplitude_m_per_s=0.01",
        "reference.frequency_hz=10",
    ]
    .iter()
    .map(|s| Override::parse(s).unwrap())
    .collect();
    let mut text = fig4a_text();
    text = text.replace("kind = \"step\"\nvelocity_m_per_s = 0.015            # the text's 0.0015 does not fit the figures (docs/model.md §2)\n", "");
    let scenario = Scenario::parse(&text, "reversal", &overrides).unwrap();
    for kind in [ControllerKind::Amfc, ControllerKind::Pid] {
        let mut rec = MemoryRecorder::new();
        scenario.simulate(kind, &mut rec).unwrap();
        let crossings = rec
            .samples
            .windows(2)
            .filter(|w| w[0].v_m_per_s * w[1].v_m_per_s < 0.0)
            .count();
        assert!(crossings >= 2, "{kind}: {crossings} zero crossings");
        // The load force always opposes the motion.
        assert!(rec.samples.iter().all(|s| s.f_load_n * s.v_m_per_s >= 0.0));
    }
}

/// A load pressure beyond supply reverses the valve flow (signed root) instead of giving NaN: a
/// 50 t mass tracking a 1 Hz sine brakes so hard that |P_l| > Ps while the valve pushes against it.
#[test]
fn pressure_beyond_supply_reverses_the_flow() {
    let params = ServoParams {
        mass_kg: 5.0e4,
        ..ServoParams::paper()
    };
    let servo = Servo::new(params, LoadLaw::quadratic(0.0)).unwrap();
    let model = ReferenceModel::second_order(165.44, 0.72).unwrap();
    let reference = Reference::Sine {
        offset_m_per_s: 0.001,
        amplitude_m_per_s: 0.04,
        frequency_hz: 1.0,
    };
    let plant = ServoPlant::new(&servo);
    let sim = Simulation::new(
        &plant,
        model,
        &reference,
        Pid::new(
            PidGains {
                kp: 1e5,
                ki: 0.0,
                kd: 0.0,
            },
            15.0,
        )
        .unwrap(),
        Timing::new(5e-5, 1.0).unwrap(),
    );
    let mut rec = MemoryRecorder::new();
    sim.run(&mut rec).unwrap();
    assert!(rec
        .samples
        .iter()
        .all(|s| s.values().iter().all(|x| x.is_finite())));
    // Samples where the valve's pressure drop Ps - sgn(i) P_l is negative.
    let reversed: Vec<_> = rec
        .samples
        .iter()
        .filter(|s| s.i_ma * s.p_l_pa > 0.0 && s.p_l_pa.abs() > params.supply_pressure_pa)
        .collect();
    assert!(
        reversed.len() > 100,
        "only {} reverse-flow samples",
        reversed.len()
    );
    for s in reversed.iter().take(50) {
        let q = params.load_flow_m3_per_s(s.i_ma, s.p_l_pa);
        assert!(
            q * s.i_ma < 0.0,
            "flow {q} at i = {} should oppose the current",
            s.i_ma
        );
    }
}

/// fig4a with a reference model whose RK4 step is unstable at dt (w_m dt = 5): the model's
/// state grows to inf and then NaN within about 220 steps, while the command stays finite.
fn fig4a_with_a_runaway_model() -> Scenario {
    let sets = [
        "model.natural_frequency_rad_per_s=1e5",
        "simulation.duration_s=0.02",
    ];
    let o: Vec<Override> = sets.iter().map(|s| Override::parse(s).unwrap()).collect();
    Scenario::parse(&fig4a_text(), "fig4a", &o).unwrap()
}

/// Issue 27, item 2, the run-time part: a non-finite model state ends the run as a divergence
/// does, naming the model, for every controller of the scalar engine and the sampled loop
/// (before, the run finished with an all-NaN model: exit 0, NaN metrics, and an AMFC
/// following nothing).
#[test]
fn a_non_finite_model_state_ends_the_run_naming_the_model() {
    let s = fig4a_with_a_runaway_model();
    for kind in [
        ControllerKind::Model,
        ControllerKind::Amfc,
        ControllerKind::Hgmfc,
        ControllerKind::Pid,
    ] {
        let e = match s.simulate(kind, &mut MemoryRecorder::new()) {
            Ok(r) => panic!("{kind} finished: {:?}", r.metrics),
            Err(e) => e,
        };
        assert!(!e.is_input_error(), "{kind}: {e}");
        assert!(matches!(e, Error::ModelNonFinite { .. }), "{kind}: {e}");
        // RK4 on the model at w_m dt = 1e5 x 5e-5 = 5, beyond its stability region.
        let m = e.to_string();
        assert!(
            m.starts_with("the reference model became non-finite at t = ")
                && m.ends_with("here 100000 1/s x 5e-5 s = 5; lower simulation.dt_s or model.natural_frequency_rad_per_s"),
            "{kind}: {m}"
        );
    }
    // The sampled loop (an FMU's, the wall clock's) too.
    let mut pid = s.controller(ControllerKind::Pid).unwrap().unwrap();
    let e = s
        .simulate_with(&mut pid, &mut MemoryRecorder::new())
        .unwrap_err();
    assert!(matches!(e, Error::ModelNonFinite { .. }), "{e}");
}
