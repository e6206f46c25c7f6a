//! The parts give amfc-core's sampled run exactly: the loop alone, and the plant and the
//! controller under the master algorithm of docs/fmi.md.

use amfc_core::observe::{MemoryRecorder, Sample};
use amfc_core::scenario::{ControllerKind, Override, Scenario};
use amfc_fmi::Part;

use crate::{fig4a, free, get, set, start, step, Fmu};

/// `Simulation::run_sampled` of the scenario's discrete `kind` controller.
fn sampled(scenario: &Scenario, kind: ControllerKind) -> Vec<Sample> {
    let mut controller = scenario.controller(kind).unwrap().unwrap();
    let mut recorder = MemoryRecorder::new();
    scenario
        .simulate_with(&mut controller, &mut recorder)
        .unwrap();
    recorder.samples
}

fn with(scenario: &Scenario, sets: &[&str]) -> Scenario {
    let o: Vec<Override> = sets.iter().map(|s| Override::parse(s).unwrap()).collect();
    scenario.with_overrides(&o).unwrap()
}

/// The loop FMU stepped by `every` RK4 steps: each communication point's outputs are that
/// sample of the sampled run, bit for bit.
fn loop_equals_sampled_run(scenario: Scenario, kind: ControllerKind, every: usize) {
    let expected = sampled(&scenario, kind);
    let dt = scenario.timing().dt_s;
    let fmu = Fmu::new(scenario, Part::Loop, Some(kind));
    let c = start(&fmu, "loop");
    let columns = Sample::COLUMNS;
    let vrs: Vec<u32> = columns[1..].iter().map(|n| fmu.vr(n)).collect();
    let h = every as f64 * dt;
    let mut k = 0;
    loop {
        let row = expected[k].values();
        for (i, vr) in vrs.iter().enumerate() {
            let got = get(c, *vr);
            assert!(
                got.to_bits() == row[i + 1].to_bits(),
                "{kind} {} at sample {k}: {got} != {}",
                columns[i + 1],
                row[i + 1]
            );
        }
        if k + every >= expected.len() {
            break;
        }
        assert_eq!(step(c, k as f64 * dt, h), amfc_fmi::ffi::Fmi2Status::Ok);
        k += every;
    }
    assert!(k > expected.len() / 2);
    free(c);
}

#[test]
fn the_loop_is_the_sampled_run_bit_for_bit() {
    loop_equals_sampled_run(fig4a(), ControllerKind::Amfc, 1);
    loop_equals_sampled_run(fig4a(), ControllerKind::Hgmfc, 7);
    let slow = with(&fig4a(), &["simulation.controller_period_s=1.5e-4"]);
    loop_equals_sampled_run(slow, ControllerKind::Pid, 2);
}

/// The master algorithm of docs/fmi.md over the plant and controller FMUs: read the plant's
/// measured outputs, set the controller's inputs, read its current, set the plant's input, step
/// both by one controller period. Gives the sampled run's v and i, bit for bit.
fn master_equals_sampled_run(scenario: Scenario, kind: ControllerKind) {
    let expected = sampled(&scenario, kind);
    let timing = scenario.timing();
    let substeps = timing.controller_substeps;
    let period = timing.controller_period_s();
    let reference = scenario.reference().clone();
    let plant = Fmu::new(scenario.clone(), Part::Plant, None);
    let controller = Fmu::new(scenario, Part::Controller, Some(kind));
    let p = start(&plant, "plant");
    let c = start(&controller, "controller");
    let (v_meas, a_meas, v_true) = (
        plant.vr("v_meas_m_per_s"),
        plant.vr("a_meas_m_per_s2"),
        plant.vr("v_m_per_s"),
    );
    let (r_in, v_in, a_in, i_out) = (
        controller.vr("r_m_per_s"),
        controller.vr("v_m_per_s"),
        controller.vr("a_m_per_s2"),
        controller.vr("i_ma"),
    );
    let i_in = plant.vr("i_ma");
    let mut k = 0;
    while k < expected.len() {
        let t = k as f64 * timing.dt_s;
        assert_eq!(set(c, r_in, reference.at(t)), amfc_fmi::ffi::Fmi2Status::Ok);
        assert_eq!(set(c, v_in, get(p, v_meas)), amfc_fmi::ffi::Fmi2Status::Ok);
        assert_eq!(set(c, a_in, get(p, a_meas)), amfc_fmi::ffi::Fmi2Status::Ok);
        let i = get(c, i_out);
        assert_eq!(set(p, i_in, i), amfc_fmi::ffi::Fmi2Status::Ok);
        let s = &expected[k];
        assert_eq!(
            get(p, v_true).to_bits(),
            s.v_m_per_s.to_bits(),
            "{kind} v at {k}"
        );
        assert_eq!(i.to_bits(), s.i_ma.to_bits(), "{kind} i at {k}");
        if k + substeps >= expected.len() {
            break;
        }
        assert_eq!(step(c, t, period), amfc_fmi::ffi::Fmi2Status::Ok);
        assert_eq!(step(p, t, period), amfc_fmi::ffi::Fmi2Status::Ok);
        k += substeps;
    }
    free(p);
    free(c);
}

#[test]
fn plant_and_controller_under_the_master_algorithm_are_the_sampled_run() {
    master_equals_sampled_run(fig4a(), ControllerKind::Amfc);
    let slow = with(&fig4a(), &["simulation.controller_period_s=1e-4"]);
    master_equals_sampled_run(slow, ControllerKind::Pid);
}

#[test]
fn a_parameter_set_before_initialisation_is_a_set_override() {
    let fmu = Fmu::new(fig4a(), Part::Loop, Some(ControllerKind::Amfc));
    let expected = sampled(
        &with(&fig4a(), &["plant.mass_kg=60", "amfc.theta=50"]),
        ControllerKind::Amfc,
    );
    let c = fmu.instantiate("mass");
    let (mass, theta, v) = (
        fmu.vr("plant.mass_kg"),
        fmu.vr("amfc.theta"),
        fmu.vr("v_m_per_s"),
    );
    // SAFETY: a live instance.
    unsafe {
        assert_eq!(set(c, mass, 60.0), amfc_fmi::ffi::Fmi2Status::Ok);
        assert_eq!(
            amfc_fmi::boundary::fmi2EnterInitializationMode(c),
            amfc_fmi::ffi::Fmi2Status::Ok
        );
        assert_eq!(set(c, theta, 50.0), amfc_fmi::ffi::Fmi2Status::Ok);
        assert_eq!(
            amfc_fmi::boundary::fmi2ExitInitializationMode(c),
            amfc_fmi::ffi::Fmi2Status::Ok
        );
    }
    assert_eq!(get(c, mass), 60.0);
    let dt = 5e-5;
    for (k, sample) in expected.iter().take(400).enumerate() {
        assert_eq!(get(c, v).to_bits(), sample.v_m_per_s.to_bits(), "at {k}");
        assert_eq!(step(c, k as f64 * dt, dt), amfc_fmi::ffi::Fmi2Status::Ok);
    }
    free(c);
}

/// The plant FMU's input `f_ext_n`, held over each communication step, is the external force of
/// eqn 3: the plant under a held 500 N moves as the scenario with a constant 500 N
/// `[load.external_force]` does, and a held 0 as the scenario without one, bit for bit.
#[test]
fn the_plant_takes_the_external_force_as_its_input() {
    let base = fig4a();
    let pushed = with(
        &base,
        &["load.external_force={times_s=[0.0, 1.0], values_n=[500.0, 500.0]}"],
    );
    for (f_ext, scenario) in [(0.0, &base), (500.0, &pushed)] {
        let mut stepper = scenario.stepper(scenario.plant());
        let fmu = Fmu::new(base.clone(), Part::Plant, None);
        let p = start(&fmu, "plant");
        let (i_in, f_in, v) = (fmu.vr("i_ma"), fmu.vr("f_ext_n"), fmu.vr("v_m_per_s"));
        let dt = scenario.timing().dt_s;
        for k in 0..400 {
            let i = 6.0 + (k as f64 * 0.01).sin();
            assert_eq!(set(p, i_in, i), amfc_fmi::ffi::Fmi2Status::Ok);
            assert_eq!(set(p, f_in, f_ext), amfc_fmi::ffi::Fmi2Status::Ok);
            assert_eq!(step(p, k as f64 * dt, dt), amfc_fmi::ffi::Fmi2Status::Ok);
            stepper.step(i).unwrap();
            assert_eq!(
                get(p, v).to_bits(),
                stepper.outputs().v_m_per_s.to_bits(),
                "F_ext {f_ext} at step {k}"
            );
        }
        free(p);
    }
}

/// Issue 27, item 3: the loop FMU's `v_model_m_per_s` and the controller FMU's (under the
/// master algorithm, r(t_k) set at each point) are one quantity, the scenario's reference model
/// at t_k: the loop integrates it beside the plant with r(t) at the RK4 stage times (the sampled
/// run's, `amfc run`'s column), the controller over each period with the r it is given held
/// (the AMFC's own model; the one beside the PID). For a step they are the same bit for bit;
/// for a ramp they differ by the hold alone, within ||h||_1 T max|dr/dt| (docs/model.md) at
/// every point.
#[test]
fn the_loop_and_the_controller_report_the_same_model_velocity() {
    let ramp = "reference={kind=\"ramp\", rate_m_per_s2=0.5, velocity_m_per_s=0.015}";
    for (sets, bound) in [(vec![], 0.0), (vec![ramp], 1.1 * 5e-5 * 0.5)] {
        let scenario = with(&fig4a(), &sets);
        for kind in [ControllerKind::Amfc, ControllerKind::Pid] {
            let timing = scenario.timing();
            let whole = Fmu::new(scenario.clone(), Part::Loop, Some(kind));
            let plant = Fmu::new(scenario.clone(), Part::Plant, None);
            let controller = Fmu::new(scenario.clone(), Part::Controller, Some(kind));
            let (l, p, c) = (
                start(&whole, "loop"),
                start(&plant, "plant"),
                start(&controller, "controller"),
            );
            let loop_model = whole.vr("v_model_m_per_s");
            let model = controller.vr("v_model_m_per_s");
            let (v_meas, a_meas) = (plant.vr("v_meas_m_per_s"), plant.vr("a_meas_m_per_s2"));
            let (r_in, v_in, a_in, i_out) = (
                controller.vr("r_m_per_s"),
                controller.vr("v_m_per_s"),
                controller.vr("a_m_per_s2"),
                controller.vr("i_ma"),
            );
            let i_in = plant.vr("i_ma");
            let mut worst = 0.0f64;
            for k in 0..400 {
                let t = k as f64 * timing.dt_s;
                let ok = amfc_fmi::ffi::Fmi2Status::Ok;
                assert_eq!(set(c, r_in, scenario.reference().at(t)), ok);
                assert_eq!(set(c, v_in, get(p, v_meas)), ok);
                assert_eq!(set(c, a_in, get(p, a_meas)), ok);
                assert_eq!(set(p, i_in, get(c, i_out)), ok);
                let (a, b) = (get(l, loop_model), get(c, model));
                if bound == 0.0 {
                    assert_eq!(
                        a.to_bits(),
                        b.to_bits(),
                        "{kind} {sets:?} at k = {k}: {a} vs {b}"
                    );
                }
                worst = worst.max((a - b).abs());
                for x in [l, c, p] {
                    assert_eq!(step(x, t, timing.dt_s), ok);
                }
            }
            free(l);
            free(p);
            free(c);
            assert!(worst <= bound, "{kind} {sets:?}: {worst} > {bound}");
            if bound > 0.0 {
                assert!(worst > 0.0, "{kind}: the hold shows for a ramp");
            }
        }
    }
}

/// Issue 27, item 2, the run-time part in the loop FMU: a reference model whose state overflows
/// makes `fmi2DoStep` fail with a logged reason naming the model, as a divergence does (before,
/// every step was fmi2OK and `v_model_m_per_s` NaN).
#[test]
fn a_loop_fmu_whose_model_overflows_fails_its_step() {
    let runaway = with(&fig4a(), &["model.natural_frequency_rad_per_s=1e5"]);
    for kind in [ControllerKind::Pid, ControllerKind::Amfc] {
        let fmu = Fmu::new(runaway.clone(), Part::Loop, Some(kind));
        model_overflow_fails_a_step(&fmu, runaway.timing().dt_s);
    }
}

/// The same in the controller FMU: the model the controller follows (the AMFC's own, the one
/// beside the PID) overflows and `fmi2DoStep` fails naming it.
#[test]
fn a_controller_fmu_whose_model_overflows_fails_its_step() {
    let runaway = with(&fig4a(), &["model.natural_frequency_rad_per_s=1e5"]);
    for kind in [ControllerKind::Pid, ControllerKind::Amfc] {
        let fmu = Fmu::new(runaway.clone(), Part::Controller, Some(kind));
        model_overflow_fails_a_step(&fmu, runaway.timing().dt_s);
    }
}

/// The plant FMU holds no model: the same scenario's plant steps on (at rest, no current).
#[test]
fn a_plant_fmu_is_no_failure_of_a_model_it_does_not_hold() {
    let runaway = with(&fig4a(), &["model.natural_frequency_rad_per_s=1e5"]);
    let dt = runaway.timing().dt_s;
    let fmu = Fmu::new(runaway, Part::Plant, None);
    let c = start(&fmu, "plant");
    for k in 0..1000 {
        assert_eq!(
            step(c, k as f64 * dt, dt),
            amfc_fmi::ffi::Fmi2Status::Ok,
            "step {k}"
        );
    }
    free(c);
}

/// Steps `fmu` (r = 0.015 m/s where it is an input) by `dt_s` until a step fails: it must fail
/// with fmi2Error within 1000 steps, every model output before it finite, and the reason logged
/// (where the test's logger receives it) names the model.
fn model_overflow_fails_a_step(fmu: &Fmu, dt_s: f64) {
    let c = start(fmu, "runaway");
    let model = fmu.vr("v_model_m_per_s");
    if fmu.export.part() == Part::Controller {
        assert_eq!(
            set(c, fmu.vr("r_m_per_s"), 0.015),
            amfc_fmi::ffi::Fmi2Status::Ok
        );
    }
    let mut failed = None;
    for k in 0..1000 {
        let status = step(c, k as f64 * dt_s, dt_s);
        if status != amfc_fmi::ffi::Fmi2Status::Ok {
            failed = Some((k, status));
            break;
        }
        assert!(
            get(c, model).is_finite(),
            "v_model is not finite at step {k}"
        );
    }
    let (k, status) = failed.expect("every step succeeded");
    assert_eq!(status, amfc_fmi::ffi::Fmi2Status::Error, "step {k}");
    if let Some((_, _, message)) = fmu.take_messages().last() {
        assert!(
            message.contains("the reference model became non-finite at t = "),
            "{message}"
        );
    }
    free(c);
}
