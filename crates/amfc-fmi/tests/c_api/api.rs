//! The C API's contract: the call sequence, independent instances, reset, FMU states, and
//! every bad call (null pointers, a wrong GUID, a wrong communication point, a bad parameter)
//! answered with an error status and a logged reason, never a crash.

use std::ffi::{c_void, CString};
use std::ptr::{null, null_mut};

use amfc_core::scenario::ControllerKind;
use amfc_fmi::boundary::*;
use amfc_fmi::ffi::*;
use amfc_fmi::Part;

use crate::{fig4a, free, get, set, start, step, Fmu};

const DT: f64 = 5e-5;

fn loop_fmu() -> Fmu {
    Fmu::new(fig4a(), Part::Loop, Some(ControllerKind::Amfc))
}

/// The last error message logged.
fn last_error(fmu: &Fmu) -> String {
    fmu.take_messages()
        .into_iter()
        .rev()
        .find(|(s, _, _)| *s == Fmi2Status::Error)
        .map(|(_, category, m)| {
            assert_eq!(category, "logStatusError");
            m
        })
        .unwrap_or_default()
}

fn logs() -> bool {
    cfg!(all(
        target_os = "linux",
        any(target_arch = "x86_64", target_arch = "aarch64")
    ))
}

fn assert_logged(fmu: &Fmu, part: &str) {
    if logs() {
        let m = last_error(fmu);
        assert!(m.contains(part), "{m:?} does not contain {part:?}");
    }
}

#[test]
fn two_instances_are_independent_and_reset_starts_over() {
    let fmu = loop_fmu();
    let a = start(&fmu, "a");
    let b = start(&fmu, "b");
    assert_ne!(a, b);
    let v = fmu.vr("v_m_per_s");
    for k in 0..100 {
        assert_eq!(step(a, k as f64 * DT, DT), Fmi2Status::Ok);
    }
    let va = get(a, v);
    assert!(va > 0.0);
    assert_eq!(get(b, v), 0.0, "b has not moved");
    for k in 0..100 {
        assert_eq!(step(b, k as f64 * DT, DT), Fmi2Status::Ok);
    }
    assert_eq!(get(b, v), va);
    // SAFETY: live instances.
    unsafe {
        assert_eq!(fmi2Terminate(a), Fmi2Status::Ok);
        assert_eq!(get(a, v), va, "values are readable when terminated");
        assert_eq!(fmi2Reset(a), Fmi2Status::Ok);
        assert_eq!(fmi2EnterInitializationMode(a), Fmi2Status::Ok);
        assert_eq!(fmi2ExitInitializationMode(a), Fmi2Status::Ok);
    }
    assert_eq!(get(a, v), 0.0);
    assert_eq!(
        step(a, 0.0, 100.0 * DT),
        Fmi2Status::Ok,
        "one step of 100 dt"
    );
    assert_eq!(get(a, v), va, "the same as 100 steps of dt");
    free(a);
    free(b);
    free(a); // a second free of a freed instance is ignored
}

#[test]
fn null_and_foreign_components_are_errors() {
    let mut x = 0.0;
    let vr = 0u32;
    let mut state: Fmi2FmuState = null_mut();
    let foreign = &mut x as *mut f64 as *mut c_void;
    for c in [null_mut(), foreign] {
        // SAFETY: the FMU must refuse these components without using them.
        unsafe {
            assert_eq!(fmi2EnterInitializationMode(c), Fmi2Status::Error);
            assert_eq!(fmi2DoStep(c, 0.0, DT, FMI2_TRUE), Fmi2Status::Error);
            assert_eq!(fmi2GetReal(c, &vr, 1, &mut x), Fmi2Status::Error);
            assert_eq!(fmi2SetReal(c, &vr, 1, &x), Fmi2Status::Error);
            assert_eq!(fmi2GetFMUstate(c, &mut state), Fmi2Status::Error);
            assert_eq!(fmi2Reset(c), Fmi2Status::Error);
            assert_eq!(
                fmi2SetDebugLogging(c, FMI2_TRUE, 0, null()),
                Fmi2Status::Error
            );
            fmi2FreeInstance(c);
        }
    }
    // SAFETY: static strings.
    unsafe {
        assert_eq!(
            std::ffi::CStr::from_ptr(fmi2GetVersion()).to_str(),
            Ok("2.0")
        );
        assert_eq!(
            std::ffi::CStr::from_ptr(fmi2GetTypesPlatform()).to_str(),
            Ok("default")
        );
    }
}

#[test]
fn instantiate_refuses_a_wrong_guid_type_or_location() {
    let fmu = loop_fmu();
    let other = CString::new("{00000000-0000-0000-0000-000000000000}").unwrap();
    assert!(fmu.instantiate_with("x", &other).is_null());
    assert_logged(&fmu, "is not this FMU's");
    let name = CString::new("x").unwrap();
    let missing = CString::new("file:///nonexistent/resources").unwrap();
    // SAFETY: valid or null arguments; the FMU must refuse the bad ones.
    unsafe {
        assert!(fmi2Instantiate(
            name.as_ptr(),
            FMI2_CO_SIMULATION,
            fmu.guid.as_ptr(),
            missing.as_ptr(),
            null(),
            0,
            0
        )
        .is_null());
        let plain = Fmi2CallbackFunctions {
            logger: None,
            allocate_memory: None,
            free_memory: None,
            step_finished: None,
            component_environment: null_mut(),
        };
        for (kind, guid, uri) in [
            (FMI2_MODEL_EXCHANGE, fmu.guid.as_ptr(), fmu.uri.as_ptr()),
            (FMI2_CO_SIMULATION, null(), fmu.uri.as_ptr()),
            (FMI2_CO_SIMULATION, fmu.guid.as_ptr(), null()),
            (FMI2_CO_SIMULATION, fmu.guid.as_ptr(), missing.as_ptr()),
        ] {
            assert!(fmi2Instantiate(name.as_ptr(), kind, guid, uri, &plain, 0, 0).is_null());
        }
        assert!(fmi2Instantiate(
            null(),
            FMI2_CO_SIMULATION,
            fmu.guid.as_ptr(),
            fmu.uri.as_ptr(),
            &plain,
            0,
            0
        )
        .is_null());
        // Without a logger it still works.
        let c = fmi2Instantiate(
            name.as_ptr(),
            FMI2_CO_SIMULATION,
            fmu.guid.as_ptr(),
            fmu.uri.as_ptr(),
            &plain,
            0,
            1,
        );
        assert!(!c.is_null());
        assert_eq!(fmi2DoStep(c, 0.0, DT, 0), Fmi2Status::Error);
        fmi2FreeInstance(c);
    }
}

#[test]
fn the_call_sequence_is_checked() {
    let fmu = loop_fmu();
    let c = fmu.instantiate("seq");
    let v = fmu.vr("v_m_per_s");
    let mut x = 0.0;
    // SAFETY: a live instance.
    unsafe {
        assert_eq!(fmi2DoStep(c, 0.0, DT, 0), Fmi2Status::Error);
        assert_logged(
            &fmu,
            "fmi2DoStep: not allowed in state instantiated (only in stepComplete)",
        );
        assert_eq!(fmi2GetReal(c, &v, 1, &mut x), Fmi2Status::Error);
        assert_eq!(fmi2ExitInitializationMode(c), Fmi2Status::Error);
        assert_eq!(fmi2Terminate(c), Fmi2Status::Error);
        assert_eq!(
            fmi2SetupExperiment(c, 0, 0.0, 1.0, 0, 0.0),
            Fmi2Status::Error
        );
        assert_logged(&fmu, "startTime must be 0");
        assert_eq!(
            fmi2SetupExperiment(c, 1, 1e-6, 0.0, 1, 10.0 * DT),
            Fmi2Status::Ok
        );
        assert_eq!(fmi2EnterInitializationMode(c), Fmi2Status::Ok);
        assert_eq!(fmi2EnterInitializationMode(c), Fmi2Status::Error);
        // Outputs are readable in initialisation mode: the values at t = 0.
        assert_eq!(fmi2GetReal(c, &v, 1, &mut x), Fmi2Status::Ok);
        assert_eq!(x, 0.0);
        assert_eq!(fmi2ExitInitializationMode(c), Fmi2Status::Ok);
        assert_eq!(set(c, v, 1.0), Fmi2Status::Error);
        assert_logged(&fmu, "v_m_per_s is an output");
        assert_eq!(set(c, 9999, 1.0), Fmi2Status::Error);
        assert_logged(&fmu, "unknown value reference 9999");
        assert_eq!(set(c, fmu.vr("plant.mass_kg"), 60.0), Fmi2Status::Error);
        assert_logged(&fmu, "plant.mass_kg is a fixed parameter");
        assert_eq!(fmi2GetReal(c, &v, 1, null_mut()), Fmi2Status::Error);
        assert_eq!(fmi2GetReal(c, null(), 1, &mut x), Fmi2Status::Error);
        assert_eq!(fmi2GetReal(c, null(), 0, null_mut()), Fmi2Status::Ok);
        let mut i = 0;
        assert_eq!(fmi2GetInteger(c, null(), 0, null_mut()), Fmi2Status::Ok);
        assert_eq!(fmi2GetInteger(c, &v, 1, &mut i), Fmi2Status::Error);
        assert_eq!(fmi2SetBoolean(c, &v, 1, &i), Fmi2Status::Error);
        // The step: whole numbers of dt, at the instance's time, within the stop time.
        assert_eq!(fmi2DoStep(c, 0.0, 3e-5, 0), Fmi2Status::Error);
        assert_logged(&fmu, "is not a whole number of RK4 steps");
        assert_eq!(fmi2DoStep(c, 0.0, -DT, 0), Fmi2Status::Error);
        assert_eq!(fmi2DoStep(c, 0.0, f64::NAN, 0), Fmi2Status::Error);
        assert_eq!(fmi2DoStep(c, DT, DT, 0), Fmi2Status::Error);
        assert_logged(
            &fmu,
            "currentCommunicationPoint = 5e-5 s is not the instance's time 0 s",
        );
        assert_eq!(fmi2DoStep(c, 0.0, 11.0 * DT, 0), Fmi2Status::Error);
        assert_logged(&fmu, "past the stop time");
        // A refused step leaves the instance as it was.
        assert_eq!(
            fmi2DoStep(c, 1e-15, 10.0 * DT, 0),
            Fmi2Status::Ok,
            "within the tolerance"
        );
        let mut t = 0.0;
        assert_eq!(
            fmi2GetRealStatus(c, FMI2_LAST_SUCCESSFUL_TIME, &mut t),
            Fmi2Status::Ok
        );
        assert!((t - 10.0 * DT).abs() < 1e-18);
        let mut done = 1;
        assert_eq!(
            fmi2GetBooleanStatus(c, FMI2_TERMINATED, &mut done),
            Fmi2Status::Ok
        );
        assert_eq!(done, FMI2_FALSE);
        // Unsupported functions.
        let mut size = 0usize;
        assert_eq!(
            fmi2SerializedFMUstateSize(c, null_mut(), &mut size),
            Fmi2Status::Error
        );
        assert_logged(&fmu, "cannot be serialized");
        assert_eq!(
            fmi2GetDirectionalDerivative(c, null(), 0, null(), 0, null(), null_mut()),
            Fmi2Status::Error
        );
        assert_eq!(fmi2SetTime(c, 0.0), Fmi2Status::Error);
        assert_logged(&fmu, "co-simulation only");
        assert_eq!(fmi2CancelStep(c), Fmi2Status::Error);
        let mut status = Fmi2Status::Ok;
        assert_eq!(
            fmi2GetStatus(c, FMI2_DO_STEP_STATUS, &mut status),
            Fmi2Status::Error
        );
        // Logging categories.
        let calls = CString::new("logCalls").unwrap();
        let bogus = CString::new("logBogus").unwrap();
        assert_eq!(
            fmi2SetDebugLogging(c, FMI2_TRUE, 1, &calls.as_ptr()),
            Fmi2Status::Ok
        );
        assert_eq!(
            fmi2SetDebugLogging(c, FMI2_TRUE, 1, &bogus.as_ptr()),
            Fmi2Status::Error
        );
        assert_eq!(
            fmi2SetDebugLogging(c, FMI2_TRUE, 1, null()),
            Fmi2Status::Error
        );
        fmu.take_messages();
        assert_eq!(fmi2Terminate(c), Fmi2Status::Ok);
        if logs() {
            let trace = fmu.take_messages();
            assert!(
                trace.iter().any(|(s, cat, m)| *s == Fmi2Status::Ok
                    && cat == "logCalls"
                    && m.contains("fmi2Terminate")),
                "{trace:?}"
            );
        }
        assert_eq!(fmi2DoStep(c, 10.0 * DT, DT, 0), Fmi2Status::Error);
        fmi2FreeInstance(c);
    }
}

#[test]
fn a_bad_parameter_is_an_error_at_initialisation_with_the_clis_message() {
    let fmu = loop_fmu();
    let c = fmu.instantiate("bad");
    let mass = fmu.vr("plant.mass_kg");
    // SAFETY: a live instance.
    unsafe {
        assert_eq!(
            set(c, mass, -1.0),
            Fmi2Status::Ok,
            "stored, not yet checked"
        );
        assert_eq!(get_before_init(c, mass), -1.0);
        assert_eq!(fmi2EnterInitializationMode(c), Fmi2Status::Ok);
        assert_eq!(fmi2ExitInitializationMode(c), Fmi2Status::Error);
        assert_logged(
            &fmu,
            "fmi2ExitInitializationMode: resources/scenario.toml: plant.mass_kg must be finite and > 0 (got -1)",
        );
        assert_eq!(
            fmi2DoStep(c, 0.0, DT, 0),
            Fmi2Status::Error,
            "in the error state"
        );
        assert_eq!(fmi2Reset(c), Fmi2Status::Ok);
        assert_eq!(fmi2EnterInitializationMode(c), Fmi2Status::Ok);
        assert_eq!(
            fmi2ExitInitializationMode(c),
            Fmi2Status::Ok,
            "reset drops the value"
        );
        assert_eq!(get(c, mass), 53.4);
        fmi2FreeInstance(c);
    }
}

/// fmi2GetReal of a parameter is refused before initialisation mode (the standard's states).
unsafe fn get_before_init(c: Fmi2Component, vr: u32) -> f64 {
    let mut x = f64::NAN;
    // SAFETY: a live instance.
    unsafe {
        assert_eq!(fmi2GetReal(c, &vr, 1, &mut x), Fmi2Status::Error);
        assert_eq!(fmi2EnterInitializationMode(c), Fmi2Status::Ok);
        assert_eq!(fmi2GetReal(c, &vr, 1, &mut x), Fmi2Status::Ok);
        assert_eq!(fmi2Reset(c), Fmi2Status::Ok);
        assert_eq!(set(c, vr, x), Fmi2Status::Ok);
    }
    x
}

#[test]
fn a_diverging_step_is_an_error_not_a_crash() {
    let fmu = Fmu::new(fig4a(), Part::Plant, None);
    let c = start(&fmu, "nan");
    let i = fmu.vr("i_ma");
    assert_eq!(set(c, i, f64::NAN), Fmi2Status::Ok);
    assert_eq!(step(c, 0.0, DT), Fmi2Status::Error);
    assert_logged(&fmu, "step from t = 0 s failed");
    // SAFETY: a live instance.
    unsafe {
        assert_eq!(fmi2Reset(c), Fmi2Status::Ok);
    }
    free(c);
}

#[test]
fn fmu_states_round_trip() {
    let fmu = Fmu::new(fig4a(), Part::Controller, Some(ControllerKind::Pid));
    let c = start(&fmu, "state");
    let (r, v, i) = (fmu.vr("r_m_per_s"), fmu.vr("v_m_per_s"), fmu.vr("i_ma"));
    let run = |from: usize, n: usize| -> Vec<f64> {
        (from..from + n)
            .map(|k| {
                assert_eq!(set(c, r, 0.015), Fmi2Status::Ok);
                assert_eq!(set(c, v, 1e-4 * k as f64), Fmi2Status::Ok);
                let u = get(c, i);
                assert_eq!(step(c, k as f64 * DT, DT), Fmi2Status::Ok);
                u
            })
            .collect()
    };
    run(0, 50);
    let mut saved: Fmi2FmuState = null_mut();
    let mut x = 0.0;
    let mut foreign = &mut x as *mut f64 as *mut c_void;
    // SAFETY: a live instance and the FMU's own states (or ones it must refuse).
    unsafe {
        assert_eq!(fmi2GetFMUstate(c, &mut saved), Fmi2Status::Ok);
        assert!(!saved.is_null());
        let first = run(50, 50);
        assert_eq!(fmi2SetFMUstate(c, saved), Fmi2Status::Ok);
        assert_eq!(run(50, 50), first, "the same from the saved state");
        // Overwriting a saved state in place.
        let again = saved;
        assert_eq!(fmi2GetFMUstate(c, &mut saved), Fmi2Status::Ok);
        assert_eq!(saved, again);
        assert_eq!(fmi2SetFMUstate(c, foreign), Fmi2Status::Error);
        assert_logged(&fmu, "not an FMU state of this instance");
        assert_eq!(fmi2SetFMUstate(c, null_mut()), Fmi2Status::Error);
        assert_eq!(fmi2GetFMUstate(c, &mut foreign), Fmi2Status::Error);
        assert_eq!(fmi2GetFMUstate(c, null_mut()), Fmi2Status::Error);
        // Across a reset, and out of the error state.
        assert_eq!(fmi2Reset(c), Fmi2Status::Ok);
        assert_eq!(fmi2SetFMUstate(c, saved), Fmi2Status::Ok);
        let mut t = 0.0;
        assert_eq!(
            fmi2GetRealStatus(c, FMI2_LAST_SUCCESSFUL_TIME, &mut t),
            Fmi2Status::Ok
        );
        assert!((t - 100.0 * DT).abs() < 1e-15);
        assert_eq!(fmi2FreeFMUstate(c, &mut saved), Fmi2Status::Ok);
        assert!(saved.is_null());
        assert_eq!(
            fmi2FreeFMUstate(c, &mut saved),
            Fmi2Status::Ok,
            "null: nothing to free"
        );
        assert_eq!(fmi2SetFMUstate(c, again), Fmi2Status::Error, "freed");
        // A state left unfreed is freed with its instance.
        let mut left: Fmi2FmuState = null_mut();
        assert_eq!(fmi2GetFMUstate(c, &mut left), Fmi2Status::Ok);
        fmi2FreeInstance(c);
    }
}

#[test]
fn the_controller_output_is_a_function_of_the_inputs_set() {
    let fmu = Fmu::new(fig4a(), Part::Controller, Some(ControllerKind::Amfc));
    let c = start(&fmu, "ctl");
    let (r, v, i, vm) = (
        fmu.vr("r_m_per_s"),
        fmu.vr("v_m_per_s"),
        fmu.vr("i_ma"),
        fmu.vr("v_model_m_per_s"),
    );
    assert_eq!(set(c, r, 0.015), Fmi2Status::Ok);
    assert_eq!(get(c, i), 0.0, "at rest with the model at rest");
    assert_eq!(step(c, 0.0, DT), Fmi2Status::Ok);
    assert!(get(c, vm) > 0.0, "the model has moved");
    let u0 = get(c, i);
    assert_eq!(set(c, v, 0.01), Fmi2Status::Ok);
    let u1 = get(c, i);
    assert!(
        u1 < u0,
        "faster than the model: less current ({u1} vs {u0})"
    );
    assert_eq!(step(c, DT, 2.5 * DT), Fmi2Status::Error);
    assert_logged(&fmu, "is not a whole number of controller periods");
    free(c);
}

/// Issue 27, item 6: the logged reasons write numbers as the CLI does (`1e300`), never as 300
/// digits: a communication point, a step past the stop time, a bad step size, a start time.
#[test]
fn logged_numbers_are_written_as_the_cli_writes_them() {
    if !logs() {
        return;
    }
    let fmu = loop_fmu();
    let c = start(&fmu, "c");
    for (t, h, expect) in [
        (
            1e300,
            DT,
            "fmi2DoStep: currentCommunicationPoint = 1e300 s is not the instance's time 0 s",
        ),
        (
            0.0,
            -1e300,
            "fmi2DoStep: communicationStepSize must be finite and > 0, got -1e300",
        ),
    ] {
        assert_eq!(step(c, t, h), Fmi2Status::Error);
        assert_eq!(last_error(&fmu), expect);
    }
    free(c);
    let c = fmu.instantiate("stop");
    // SAFETY: a live instance.
    unsafe {
        assert_eq!(
            fmi2SetupExperiment(c, FMI2_FALSE, 0.0, 0.0, FMI2_TRUE, 1e-3),
            Fmi2Status::Ok
        );
        assert_eq!(fmi2EnterInitializationMode(c), Fmi2Status::Ok);
        assert_eq!(fmi2ExitInitializationMode(c), Fmi2Status::Ok);
    }
    assert_eq!(step(c, 0.0, 1e300), Fmi2Status::Error);
    assert_eq!(
        last_error(&fmu),
        "fmi2DoStep: the step to 1e300 s goes past the stop time 0.001 s"
    );
    free(c);
    let c = fmu.instantiate("start");
    // SAFETY: a live instance.
    unsafe {
        assert_eq!(
            fmi2SetupExperiment(c, FMI2_FALSE, 0.0, 1e300, FMI2_FALSE, 0.0),
            Fmi2Status::Error
        );
    }
    assert!(last_error(&fmu).ends_with("got 1e300"));
    free(c);
}

/// Issue 27, item 6 (`parts::whole_steps`): a communication step that is not a whole number of
/// RK4 steps says its numbers as the CLI does (before, 1e300 was written with 301 digits).
#[test]
fn a_step_of_no_whole_number_of_dt_is_said_with_short_numbers() {
    if !logs() {
        return;
    }
    let fmu = loop_fmu();
    let c = start(&fmu, "c");
    assert_eq!(step(c, 0.0, 1e300), Fmi2Status::Error);
    let m = last_error(&fmu);
    assert!(m.contains("1e300") && m.len() < 300, "{m}");
    free(c);
}
