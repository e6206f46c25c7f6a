//! The real loop (a valve with spool dynamics, sensors with delay, noise, resolution and a
//! differentiated acceleration): the loop FMU is `Scenario::simulate` (what `amfc run` writes)
//! sample for sample, bit for bit; the plant FMU, whose measured outputs are the sensors', and
//! the controller FMU under the master algorithm give the same; an FMU state restores the
//! spool, the sensors' delay line, differentiator and noise generator, so the run goes on
//! exactly as it did.

use std::ptr::null_mut;

use amfc_core::observe::{MemoryRecorder, Sample};
use amfc_core::scenario::{describe_error, ControllerKind, Override, Scenario, Value};
use amfc_fmi::boundary::*;
use amfc_fmi::ffi::{Fmi2FmuState, Fmi2Status};
use amfc_fmi::{Causality, Part};

use crate::{fig4a, fig4a_real, free, get, set, start, step, Fmu};

/// `Scenario::simulate` of the scenario's `kind` controller: in a real loop, the discrete
/// controller through the sensors on the plant with its valve (`amfc run`'s run).
fn simulated(scenario: &Scenario, kind: ControllerKind) -> Vec<Sample> {
    assert!(!scenario.is_ideal_loop());
    let mut recorder = MemoryRecorder::new();
    scenario.simulate(kind, &mut recorder).unwrap();
    recorder.samples
}

fn with(scenario: &Scenario, sets: &[&str]) -> Scenario {
    let o: Vec<Override> = sets.iter().map(|s| Override::parse(s).unwrap()).collect();
    scenario.with_overrides(&o).unwrap()
}

/// fig4a with a first-order valve and the ideal sensors.
fn first_order_valve() -> Scenario {
    with(
        &fig4a(),
        &["valve.model=\"first_order\"", "valve.time_constant_s=2e-3"],
    )
}

/// fig4a with the ideal valve and real sensors (delay, noise, resolution; the plant's
/// acceleration, delayed), read every second RK4 step.
fn sensors_only() -> Scenario {
    with(
        &fig4a(),
        &[
            "simulation.controller_period_s=1e-4",
            "sensor.delay_s=2e-4",
            "sensor.velocity_noise_std_m_per_s=2e-5",
            "sensor.seed=11",
            "sensor.velocity_resolution_m_per_s=1e-5",
        ],
    )
}

/// The loop FMU stepped by `every` RK4 steps: at each communication point every output is
/// that sample of `Scenario::simulate`, bit for bit. Returns the number of points compared.
fn loop_equals_simulate(scenario: Scenario, kind: ControllerKind, every: usize) -> usize {
    let expected = simulated(&scenario, kind);
    let dt = scenario.timing().dt_s;
    let fmu = Fmu::new(scenario, Part::Loop, Some(kind));
    // The loop's outputs are the columns `amfc run` writes for a real loop, in its order.
    let outputs: Vec<String> = fmu
        .export
        .variables()
        .iter()
        .filter(|v| v.causality == Causality::Output)
        .map(|v| v.name.clone())
        .collect();
    assert_eq!(outputs, Sample::columns(true)[1..]);
    let columns = Sample::ALL_COLUMNS;
    let vrs: Vec<u32> = columns[1..].iter().map(|n| fmu.vr(n)).collect();
    let c = start(&fmu, "loop");
    let h = every as f64 * dt;
    let (mut k, mut points) = (0, 0);
    loop {
        let row = expected[k].all_values();
        for (i, vr) in vrs.iter().enumerate() {
            let got = get(c, *vr);
            assert!(
                got.to_bits() == row[i + 1].to_bits(),
                "{kind} {} at sample {k}: {got} != {}",
                columns[i + 1],
                row[i + 1]
            );
        }
        points += 1;
        if k + every >= expected.len() {
            break;
        }
        assert_eq!(step(c, k as f64 * dt, h), Fmi2Status::Ok);
        k += every;
    }
    assert!(k > expected.len() / 2);
    free(c);
    points
}

#[test]
fn the_real_loop_fmu_is_scenario_simulate_sample_for_sample() {
    assert_eq!(
        loop_equals_simulate(fig4a_real(), ControllerKind::Amfc, 1),
        4001
    );
    loop_equals_simulate(fig4a_real(), ControllerKind::Pid, 3);
    loop_equals_simulate(fig4a_real(), ControllerKind::Hgmfc, 7);
    // Sensors read every second step, the loop stepped by three: the instants fall inside the
    // communication steps.
    let slow = with(
        &fig4a_real(),
        &["simulation.controller_period_s=1e-4", "sensor.delay_s=2e-4"],
    );
    loop_equals_simulate(slow, ControllerKind::Amfc, 3);
    // The two other plants: a first-order valve, and the ideal valve behind real sensors.
    loop_equals_simulate(first_order_valve(), ControllerKind::Amfc, 1);
    loop_equals_simulate(sensors_only(), ControllerKind::Pid, 1);
}

/// The master algorithm of docs/fmi.md over the plant and controller FMUs: read the plant's
/// measured outputs (the sensors'), set the controller's inputs, read its current, set the
/// plant's input, step both by one controller period (the plant by single RK4 steps when
/// `plant_by_dt`). Gives `Scenario::simulate`'s v, i, v_meas, a_meas and i_spool, bit for bit.
fn master_equals_simulate(scenario: Scenario, kind: ControllerKind, plant_by_dt: bool) {
    let expected = simulated(&scenario, kind);
    let timing = scenario.timing();
    let (dt, substeps) = (timing.dt_s, timing.controller_substeps);
    let period = timing.controller_period_s();
    let reference = scenario.reference().clone();
    let plant = Fmu::new(scenario.clone(), Part::Plant, None);
    let controller = Fmu::new(scenario, Part::Controller, Some(kind));
    let p = start(&plant, "plant");
    let c = start(&controller, "controller");
    let [v_meas, a_meas, v_true, spool, i_in] = [
        "v_meas_m_per_s",
        "a_meas_m_per_s2",
        "v_m_per_s",
        "i_spool_ma",
        "i_ma",
    ]
    .map(|n| plant.vr(n));
    let [r_in, v_in, a_in, i_out] =
        ["r_m_per_s", "v_m_per_s", "a_m_per_s2", "i_ma"].map(|n| controller.vr(n));
    let mut k = 0;
    while k < expected.len() {
        let t = k as f64 * dt;
        let (vm, am) = (get(p, v_meas), get(p, a_meas));
        assert_eq!(set(c, r_in, reference.at(t)), Fmi2Status::Ok);
        assert_eq!(set(c, v_in, vm), Fmi2Status::Ok);
        assert_eq!(set(c, a_in, am), Fmi2Status::Ok);
        let i = get(c, i_out);
        assert_eq!(set(p, i_in, i), Fmi2Status::Ok);
        let s = &expected[k];
        for (name, got, want) in [
            ("v", get(p, v_true), s.v_m_per_s),
            ("i", i, s.i_ma),
            ("v_meas", vm, s.v_meas_m_per_s),
            ("a_meas", am, s.a_meas_m_per_s2),
            ("i_spool", get(p, spool), s.i_spool_ma),
        ] {
            assert_eq!(got.to_bits(), want.to_bits(), "{kind} {name} at {k}");
        }
        if k + substeps >= expected.len() {
            break;
        }
        assert_eq!(step(c, t, period), Fmi2Status::Ok);
        if plant_by_dt {
            for j in 0..substeps {
                assert_eq!(step(p, (k + j) as f64 * dt, dt), Fmi2Status::Ok);
            }
        } else {
            assert_eq!(step(p, t, period), Fmi2Status::Ok);
        }
        k += substeps;
    }
    assert!(k + substeps >= expected.len(), "ran to the end");
    free(p);
    free(c);
}

#[test]
fn plant_and_controller_under_the_master_algorithm_are_the_real_loop() {
    master_equals_simulate(fig4a_real(), ControllerKind::Amfc, false);
    master_equals_simulate(fig4a_real(), ControllerKind::Pid, false);
    // Sensors on their own clock: read at the controller instants whatever the plant's steps.
    let slow = with(
        &fig4a_real(),
        &[
            "simulation.controller_period_s=1.5e-4",
            "sensor.delay_s=3e-4",
        ],
    );
    master_equals_simulate(slow, ControllerKind::Amfc, true);
    // The ideal valve's spool output is the current set (limited): read after setting it.
    master_equals_simulate(sensors_only(), ControllerKind::Amfc, true);
    master_equals_simulate(first_order_valve(), ControllerKind::Hgmfc, false);
}

/// Every output of the instance `c` of `fmu`, in value-reference order.
fn outputs(fmu: &Fmu, c: amfc_fmi::ffi::Fmi2Component) -> Vec<u64> {
    fmu.export
        .variables()
        .iter()
        .filter(|v| v.causality == Causality::Output)
        .map(|v| get(c, v.value_reference).to_bits())
        .collect()
}

/// Steps `c` (at step `from` of dt) `n` times by dt, the plant's input (if it has one) a
/// current that varies, and gives the outputs after each step.
fn run(fmu: &Fmu, c: amfc_fmi::ffi::Fmi2Component, from: usize, n: usize) -> Vec<Vec<u64>> {
    let dt = fmu.export.scenario().timing().dt_s;
    let input = fmu
        .export
        .variables()
        .by_name("i_ma")
        .and_then(|v| (v.causality == Causality::Input).then_some(v.value_reference));
    (from..from + n)
        .map(|k| {
            if let Some(i) = input {
                assert_eq!(set(c, i, 12.0 * (k as f64 * 0.013).sin()), Fmi2Status::Ok);
            }
            assert_eq!(step(c, k as f64 * dt, dt), Fmi2Status::Ok);
            outputs(fmu, c)
        })
        .collect()
}

/// Asserts that two runs' outputs are the same bits, naming the first step where they differ.
fn assert_same(got: &[Vec<u64>], want: &[Vec<u64>], what: &str) {
    assert_eq!(got.len(), want.len(), "{what}");
    if let Some(k) = (0..got.len()).find(|&k| got[k] != want[k]) {
        let values = |row: &[u64]| row.iter().map(|b| f64::from_bits(*b)).collect::<Vec<_>>();
        panic!(
            "{what}: step {k} differs: {:?} != {:?}",
            values(&got[k]),
            values(&want[k])
        );
    }
}

/// Saves the state of `part` of fig4a_real after 300 steps (the delay line full, the noise
/// drawn, the spool moving), runs 500 more, restores it (also after a reset, and into a second
/// instance's copy of the run): the same 500 steps again, bit for bit.
fn state_round_trips(part: Part, kind: Option<ControllerKind>) {
    let fmu = Fmu::new(fig4a_real(), part, kind);
    let c = start(&fmu, "state");
    run(&fmu, c, 0, 300);
    let mut saved: Fmi2FmuState = null_mut();
    // SAFETY: a live instance and its own state.
    unsafe {
        assert_eq!(fmi2GetFMUstate(c, &mut saved), Fmi2Status::Ok);
    }
    let first = run(&fmu, c, 300, 500);
    // The run moved on: the outputs are not constant (the noise and the spool changed them).
    assert_ne!(first[0], first[499]);
    // SAFETY: as above.
    unsafe {
        assert_eq!(fmi2SetFMUstate(c, saved), Fmi2Status::Ok);
    }
    assert_same(
        &run(&fmu, c, 300, 500),
        &first,
        &format!("{part}: from the saved state"),
    );
    // SAFETY: as above.
    unsafe {
        assert_eq!(fmi2Reset(c), Fmi2Status::Ok);
        assert_eq!(fmi2SetFMUstate(c, saved), Fmi2Status::Ok);
    }
    assert_same(
        &run(&fmu, c, 300, 500),
        &first,
        &format!("{part}: after a reset"),
    );
    // An uninterrupted instance gives the same: restoring changed nothing.
    let other = start(&fmu, "other");
    assert_same(
        &run(&fmu, other, 0, 800)[300..],
        &first,
        &format!("{part}: uninterrupted"),
    );
    // SAFETY: as above.
    unsafe {
        assert_eq!(fmi2FreeFMUstate(c, &mut saved), Fmi2Status::Ok);
    }
    free(c);
    free(other);
}

#[test]
fn an_fmu_state_restores_the_spool_and_the_sensors() {
    state_round_trips(Part::Loop, Some(ControllerKind::Amfc));
    state_round_trips(Part::Plant, None);
}

#[test]
fn valve_and_sensor_keys_are_parameters_validated_at_initialisation() {
    let fmu = Fmu::new(fig4a_real(), Part::Loop, Some(ControllerKind::Amfc));
    let sets = [
        ("valve.natural_frequency_rad_per_s", 1000.0),
        ("sensor.velocity_noise_std_m_per_s", 3e-5),
        ("sensor.delay_s", 1e-4),
        ("sensor.differentiator_time_constant_s", 2e-4),
    ];
    let overrides: Vec<String> = sets.iter().map(|(k, x)| format!("{k}={x}")).collect();
    let refs: Vec<&str> = overrides.iter().map(String::as_str).collect();
    let expected = simulated(&with(&fig4a_real(), &refs), ControllerKind::Amfc);
    let c = fmu.instantiate("set");
    for (key, x) in sets {
        assert_eq!(set(c, fmu.vr(key), x), Fmi2Status::Ok, "{key}");
    }
    let vrs: Vec<u32> = Sample::ALL_COLUMNS[1..].iter().map(|n| fmu.vr(n)).collect();
    let dt = 5e-5;
    // SAFETY: a live instance.
    unsafe {
        assert_eq!(fmi2EnterInitializationMode(c), Fmi2Status::Ok);
        assert_eq!(fmi2ExitInitializationMode(c), Fmi2Status::Ok);
    }
    for (k, sample) in expected.iter().take(600).enumerate() {
        let row = sample.all_values();
        for (i, vr) in vrs.iter().enumerate() {
            assert_eq!(get(c, *vr).to_bits(), row[i + 1].to_bits(), "at {k}");
        }
        assert_eq!(step(c, k as f64 * dt, dt), Fmi2Status::Ok);
    }
    free(c);
    // The seed (an integer) and the kinds are fixed at export; the controller reads none of
    // the valve's or the sensors' keys.
    let table = fmu.export.variables();
    for fixed in ["sensor.seed", "sensor.acceleration", "valve.model"] {
        assert!(table.by_name(fixed).is_none(), "{fixed}");
    }
    let controller = Fmu::new(fig4a_real(), Part::Controller, Some(ControllerKind::Amfc));
    assert!(controller
        .export
        .variables()
        .iter()
        .all(|v| !v.name.starts_with("valve.") && !v.name.starts_with("sensor.")));

    // Bad values: fmi2Error at fmi2ExitInitializationMode, with the CLI's message.
    for (key, x) in [
        ("sensor.delay_s", 7e-5),
        ("valve.natural_frequency_rad_per_s", 1e6),
        ("sensor.velocity_resolution_m_per_s", -1.0),
        ("valve.damping_ratio", f64::NAN),
    ] {
        let o = Override {
            path: key.into(),
            value: Value::Float(x),
        };
        let cli = fig4a_real().with_overrides(&[o]).unwrap_err();
        let message = describe_error("resources/scenario.toml", &cli);
        assert!(message.contains(key), "{message}");
        let c = fmu.instantiate("bad");
        assert_eq!(set(c, fmu.vr(key), x), Fmi2Status::Ok);
        // SAFETY: a live instance.
        unsafe {
            assert_eq!(fmi2EnterInitializationMode(c), Fmi2Status::Ok);
            assert_eq!(fmi2ExitInitializationMode(c), Fmi2Status::Error, "{key}");
            if crate::logger().is_some() {
                let logged = fmu.take_messages();
                assert!(
                    logged.iter().any(|(s, _, m)| *s == Fmi2Status::Error
                        && m == &format!("fmi2ExitInitializationMode: {message}")),
                    "{logged:?} has no {message:?}"
                );
            }
            assert_eq!(fmi2Reset(c), Fmi2Status::Ok);
        }
        free(c);
    }
}
