//! The C boundary: every function of FMI 2.0's `fmi2Functions.h`, exported unprefixed (a binary
//! FMU). Each one checks the component against the instances this library created, checks its
//! pointer arguments, turns them into Rust values and slices, and calls [`Instance`]; none of
//! them lets a panic unwind into C (a panic is caught, logged and returned as `fmi2Fatal`).
//!
//! Functions that this FMU does not support (serialisation of FMU states, directional
//! derivatives, input and output derivatives, asynchronous steps, and all of Model Exchange)
//! return `fmi2Error` with the reason logged.
//!
//! # Safety
//!
//! The contract of every exported function is the FMI 2.0 standard's: pointers are null or
//! valid for what the standard says (`nvr` elements for a value-reference array, a
//! NUL-terminated string for an `fmi2String`), and one instance is not used from two threads at
//! once. Within that, a null pointer, a component that is not a live instance of this library,
//! and an FMU state that is not one of the instance's are refused with `fmi2Error`, never
//! dereferenced.

// The safety contract is the standard's, stated once above for every function of this module.
#![allow(clippy::missing_safety_doc)]

use std::ffi::{c_char, c_int, c_void, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::Mutex;

use crate::export::{resource_dir, Export};
use crate::ffi::*;
use crate::instance::Instance;
use crate::log::Logger;

/// The addresses of the live instances this library created.
static LIVE: Mutex<Vec<usize>> = Mutex::new(Vec::new());

fn live() -> std::sync::MutexGuard<'static, Vec<usize>> {
    // A panic while the lock was held cannot leave the list inconsistent (push and remove only).
    LIVE.lock().unwrap_or_else(|e| e.into_inner())
}

fn is_live(c: Fmi2Component) -> bool {
    !c.is_null() && live().contains(&(c as usize))
}

/// The message of a caught panic.
fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic".into())
}

/// Runs `f` on the instance `c`: `fmi2Error` when `c` is not a live instance, `fmi2Fatal` when
/// `f` panics (the instance then is in the error state).
fn with_instance(
    c: Fmi2Component,
    func: &str,
    f: impl FnOnce(&mut Instance) -> Fmi2Status,
) -> Fmi2Status {
    if !is_live(c) {
        return Fmi2Status::Error;
    }
    let ptr = c.cast::<Instance>();
    let result = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: `c` is in LIVE, so it is a `Box<Instance>` made by fmi2Instantiate and not yet
        // freed; the standard forbids two calls on one instance at once, so this is the only
        // reference to it for the duration of the call.
        let instance = unsafe { &mut *ptr };
        f(instance)
    }));
    match result {
        Ok(status) => status,
        Err(payload) => {
            let message = panic_message(&*payload);
            catch_unwind(AssertUnwindSafe(|| {
                // SAFETY: as above; the closure that panicked no longer holds its reference.
                let instance = unsafe { &mut *ptr };
                instance.fatal(func, &message);
            }))
            .ok();
            Fmi2Status::Fatal
        }
    }
}

/// `n` elements at `ptr` as a slice; None when `ptr` is null and `n > 0`.
///
/// # Safety
/// When `n > 0` and `ptr` is not null, `ptr` must be valid for reads of `n` elements for `'a`.
unsafe fn slice<'a, T>(ptr: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        Some(&[])
    } else if ptr.is_null() {
        None
    } else {
        // SAFETY: the caller's contract.
        Some(unsafe { std::slice::from_raw_parts(ptr, n) })
    }
}

/// `n` elements at `ptr` as a mutable slice; None when `ptr` is null and `n > 0`.
///
/// # Safety
/// When `n > 0` and `ptr` is not null, `ptr` must be valid for writes of `n` elements for `'a`,
/// and not aliased.
unsafe fn slice_mut<'a, T>(ptr: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        Some(&mut [])
    } else if ptr.is_null() {
        None
    } else {
        // SAFETY: the caller's contract.
        Some(unsafe { std::slice::from_raw_parts_mut(ptr, n) })
    }
}

/// A NUL-terminated string; None when null or not UTF-8.
///
/// # Safety
/// `p` must be null or point to a NUL-terminated string that lives for `'a`.
unsafe fn string<'a>(p: *const c_char) -> Option<&'a str> {
    if p.is_null() {
        return None;
    }
    // SAFETY: the caller's contract.
    unsafe { CStr::from_ptr(p) }.to_str().ok()
}

// ---------------------------------------------------------------------------------------------
// Inquire the platform and version

/// `fmi2GetTypesPlatform`: `"default"`.
#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    TYPES_PLATFORM.as_ptr()
}

/// `fmi2GetVersion`: `"2.0"`.
#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    VERSION.as_ptr()
}

/// `fmi2SetDebugLogging`: logging on or off for the categories given (all when none).
#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: Fmi2Component,
    logging_on: Fmi2Boolean,
    n_categories: usize,
    categories: *const Fmi2String,
) -> Fmi2Status {
    const F: &str = "fmi2SetDebugLogging";
    with_instance(c, F, |i| {
        // SAFETY: the standard's contract: `categories` has `n_categories` entries.
        let Some(pointers) = (unsafe { slice(categories, n_categories) }) else {
            return i.refuse(F, "categories is null");
        };
        let mut names = Vec::with_capacity(pointers.len());
        for &p in pointers {
            // SAFETY: each entry is a NUL-terminated string (the standard's contract) or null.
            match unsafe { string(p) } {
                Some(name) => names.push(name),
                None => return i.refuse(F, "a category is null or not UTF-8"),
            }
        }
        i.set_debug_logging(logging_on != FMI2_FALSE, &names)
    })
}

// ---------------------------------------------------------------------------------------------
// Creation and destruction of instances

/// `fmi2Instantiate`: a co-simulation instance of the FMU whose resources are at
/// `resource_location`, if its GUID is `guid`; null (with the reason logged) otherwise.
#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    instance_name: Fmi2String,
    fmu_type: c_int,
    guid: Fmi2String,
    resource_location: Fmi2String,
    functions: *const Fmi2CallbackFunctions,
    _visible: Fmi2Boolean,
    logging_on: Fmi2Boolean,
) -> Fmi2Component {
    catch_unwind(AssertUnwindSafe(|| {
        if functions.is_null() {
            return std::ptr::null_mut();
        }
        // SAFETY: not null, and the standard's contract: a valid fmi2CallbackFunctions. It is
        // copied, so the master's struct need not outlive this call.
        let callbacks = unsafe { *functions };
        // SAFETY: the standard's contract: a NUL-terminated string or null.
        let name = unsafe { string(instance_name) };
        let logger = Logger::new(
            callbacks.logger,
            callbacks.component_environment,
            name.unwrap_or(""),
            logging_on != FMI2_FALSE,
        );
        let fail = |message: &str| {
            logger.error(&format!("fmi2Instantiate: {message}"));
            std::ptr::null_mut()
        };
        let Some(name) = name else {
            return fail("instanceName is null or not UTF-8");
        };
        if fmu_type != FMI2_CO_SIMULATION {
            return fail(&format!(
                "fmuType {fmu_type}: this FMU supports co-simulation (fmi2CoSimulation = 1) only"
            ));
        }
        // SAFETY: as for the instance name.
        let Some(guid) = (unsafe { string(guid) }) else {
            return fail("fmuGUID is null or not UTF-8");
        };
        // SAFETY: as for the instance name.
        let Some(location) = (unsafe { string(resource_location) }) else {
            return fail("fmuResourceLocation is null or not UTF-8; this FMU reads its scenario from resources/");
        };
        let export = match resource_dir(location).and_then(|dir| Export::from_resources(&dir)) {
            Ok(e) => e,
            Err(e) => return fail(&e.to_string()),
        };
        let expected = export.guid();
        if guid != expected {
            return fail(&format!(
                "fmuGUID {guid} is not this FMU's: its resources give {expected} (is the model description from another FMU, or the library from another build of amfc?)"
            ));
        }
        logger.call(|| format!("fmi2Instantiate: {name}, {}", export.model_identifier()));
        let instance = Box::into_raw(Box::new(Instance::new(export, logger.clone())));
        live().push(instance as usize);
        instance.cast::<c_void>()
    }))
    .unwrap_or(std::ptr::null_mut())
}

/// `fmi2FreeInstance`: frees the instance and the FMU states saved from it. A component that is
/// not a live instance is ignored.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: Fmi2Component) {
    let removed = {
        let mut list = live();
        match list.iter().position(|&p| p == c as usize) {
            Some(i) => {
                list.swap_remove(i);
                true
            }
            None => false,
        }
    };
    if removed {
        catch_unwind(AssertUnwindSafe(|| {
            // SAFETY: `c` was live, so it came from Box::into_raw in fmi2Instantiate; it is now
            // out of LIVE, so no later call can reach it.
            drop(unsafe { Box::from_raw(c.cast::<Instance>()) });
        }))
        .ok();
    }
}

// ---------------------------------------------------------------------------------------------
// Initialisation, termination, reset

/// `fmi2SetupExperiment`: startTime must be 0; a stop time bounds the steps; the tolerance is
/// ignored (the RK4 step is fixed).
#[no_mangle]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: Fmi2Component,
    _tolerance_defined: Fmi2Boolean,
    _tolerance: Fmi2Real,
    start_time: Fmi2Real,
    stop_time_defined: Fmi2Boolean,
    stop_time: Fmi2Real,
) -> Fmi2Status {
    with_instance(c, "fmi2SetupExperiment", |i| {
        i.setup_experiment(
            start_time,
            (stop_time_defined != FMI2_FALSE).then_some(stop_time),
        )
    })
}

/// `fmi2EnterInitializationMode`.
#[no_mangle]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: Fmi2Component) -> Fmi2Status {
    with_instance(
        c,
        "fmi2EnterInitializationMode",
        Instance::enter_initialization_mode,
    )
}

/// `fmi2ExitInitializationMode`: builds the part with the parameters set.
#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: Fmi2Component) -> Fmi2Status {
    with_instance(
        c,
        "fmi2ExitInitializationMode",
        Instance::exit_initialization_mode,
    )
}

/// `fmi2Terminate`.
#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(c: Fmi2Component) -> Fmi2Status {
    with_instance(c, "fmi2Terminate", Instance::terminate)
}

/// `fmi2Reset`.
#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(c: Fmi2Component) -> Fmi2Status {
    with_instance(c, "fmi2Reset", Instance::reset)
}

// ---------------------------------------------------------------------------------------------
// Getting and setting values

/// `fmi2GetReal`.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetReal(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *mut Fmi2Real,
) -> Fmi2Status {
    const F: &str = "fmi2GetReal";
    with_instance(c, F, |i| {
        // SAFETY: the standard's contract: `vr` and `value` have `nvr` elements.
        let (Some(vrs), Some(out)) = (unsafe { slice(vr, nvr) }, unsafe { slice_mut(value, nvr) })
        else {
            return i.refuse(F, "vr or value is null");
        };
        i.get_real(vrs, out)
    })
}

/// `fmi2GetInteger`: the FMU has no Integer variables.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetInteger(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *mut Fmi2Integer,
) -> Fmi2Status {
    // SAFETY: the FMI master passes `vr` valid for `nvr` reads, or null, as fmi2Functions.h
    // requires; `no_variables` reads it only then.
    unsafe {
        no_variables(
            c,
            "fmi2GetInteger",
            "Integer",
            vr,
            nvr,
            value.is_null(),
            false,
        )
    }
}

/// `fmi2GetBoolean`: the FMU has no Boolean variables.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBoolean(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *mut Fmi2Boolean,
) -> Fmi2Status {
    // SAFETY: the FMI master passes `vr` valid for `nvr` reads, or null, as fmi2Functions.h
    // requires; `no_variables` reads it only then.
    unsafe {
        no_variables(
            c,
            "fmi2GetBoolean",
            "Boolean",
            vr,
            nvr,
            value.is_null(),
            false,
        )
    }
}

/// `fmi2GetString`: the FMU has no String variables.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetString(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *mut Fmi2String,
) -> Fmi2Status {
    // SAFETY: the FMI master passes `vr` valid for `nvr` reads, or null, as fmi2Functions.h
    // requires; `no_variables` reads it only then.
    unsafe {
        no_variables(
            c,
            "fmi2GetString",
            "String",
            vr,
            nvr,
            value.is_null(),
            false,
        )
    }
}

/// `fmi2SetReal`.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetReal(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *const Fmi2Real,
) -> Fmi2Status {
    const F: &str = "fmi2SetReal";
    with_instance(c, F, |i| {
        // SAFETY: the standard's contract: `vr` and `value` have `nvr` elements.
        let (Some(vrs), Some(values)) = (unsafe { slice(vr, nvr) }, unsafe { slice(value, nvr) })
        else {
            return i.refuse(F, "vr or value is null");
        };
        i.set_real(vrs, values)
    })
}

/// `fmi2SetInteger`: the FMU has no Integer variables.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetInteger(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *const Fmi2Integer,
) -> Fmi2Status {
    // SAFETY: the FMI master passes `vr` valid for `nvr` reads, or null, as fmi2Functions.h
    // requires; `no_variables` reads it only then.
    unsafe {
        no_variables(
            c,
            "fmi2SetInteger",
            "Integer",
            vr,
            nvr,
            value.is_null(),
            true,
        )
    }
}

/// `fmi2SetBoolean`: the FMU has no Boolean variables.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetBoolean(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *const Fmi2Boolean,
) -> Fmi2Status {
    // SAFETY: the FMI master passes `vr` valid for `nvr` reads, or null, as fmi2Functions.h
    // requires; `no_variables` reads it only then.
    unsafe {
        no_variables(
            c,
            "fmi2SetBoolean",
            "Boolean",
            vr,
            nvr,
            value.is_null(),
            true,
        )
    }
}

/// `fmi2SetString`: the FMU has no String variables.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetString(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *const Fmi2String,
) -> Fmi2Status {
    // SAFETY: the FMI master passes `vr` valid for `nvr` reads, or null, as fmi2Functions.h
    // requires; `no_variables` reads it only then.
    unsafe { no_variables(c, "fmi2SetString", "String", vr, nvr, value.is_null(), true) }
}

/// A get or set of a type without variables: OK for none, an error for any value reference.
///
/// # Safety
/// `vr` must be null or valid for `nvr` reads.
unsafe fn no_variables(
    c: Fmi2Component,
    func: &str,
    type_name: &str,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value_is_null: bool,
    setting: bool,
) -> Fmi2Status {
    with_instance(c, func, |i| {
        // SAFETY: the caller's contract.
        let Some(vrs) = (unsafe { slice(vr, nvr) }) else {
            return i.refuse(func, "vr is null");
        };
        if nvr > 0 && value_is_null {
            return i.refuse(func, "value is null");
        }
        i.no_variables(func, type_name, vrs, setting)
    })
}

// ---------------------------------------------------------------------------------------------
// FMU states

/// `fmi2GetFMUstate`: a copy of the instance's state (new when `*state` is null, else the
/// instance's state `*state` overwritten).
#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(c: Fmi2Component, state: *mut Fmi2FmuState) -> Fmi2Status {
    const F: &str = "fmi2GetFMUstate";
    with_instance(c, F, |i| {
        if state.is_null() {
            return i.refuse(F, "FMUstate is null");
        }
        // SAFETY: not null; the standard's contract: a valid fmi2FMUstate* to read and write.
        let existing = unsafe { *state };
        match i.get_fmu_state(existing) {
            Ok(saved) => {
                // SAFETY: as above.
                unsafe { *state = saved };
                Fmi2Status::Ok
            }
            Err(status) => status,
        }
    })
}

/// `fmi2SetFMUstate`: back to a state saved from this instance.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: Fmi2Component, state: Fmi2FmuState) -> Fmi2Status {
    with_instance(c, "fmi2SetFMUstate", |i| i.set_fmu_state(state))
}

/// `fmi2FreeFMUstate`: frees a state saved from this instance and sets `*state` to null.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(
    c: Fmi2Component,
    state: *mut Fmi2FmuState,
) -> Fmi2Status {
    const F: &str = "fmi2FreeFMUstate";
    with_instance(c, F, |i| {
        if state.is_null() {
            return i.refuse(F, "FMUstate is null");
        }
        // SAFETY: not null; the standard's contract: a valid fmi2FMUstate* to read and write.
        let existing = unsafe { *state };
        let status = i.free_fmu_state(existing);
        if status == Fmi2Status::Ok {
            // SAFETY: as above.
            unsafe { *state = std::ptr::null_mut() };
        }
        status
    })
}

const NO_SERIALIZATION: &str =
    "FMU states cannot be serialized (canSerializeFMUstate=\"false\"); copy them with fmi2GetFMUstate";

/// `fmi2SerializedFMUstateSize`: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    c: Fmi2Component,
    _state: Fmi2FmuState,
    _size: *mut usize,
) -> Fmi2Status {
    const F: &str = "fmi2SerializedFMUstateSize";
    with_instance(c, F, |i| i.unsupported(F, NO_SERIALIZATION))
}

/// `fmi2SerializeFMUstate`: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: Fmi2Component,
    _state: Fmi2FmuState,
    _serialized: *mut Fmi2Byte,
    _size: usize,
) -> Fmi2Status {
    const F: &str = "fmi2SerializeFMUstate";
    with_instance(c, F, |i| i.unsupported(F, NO_SERIALIZATION))
}

/// `fmi2DeSerializeFMUstate`: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: Fmi2Component,
    _serialized: *const Fmi2Byte,
    _size: usize,
    _state: *mut Fmi2FmuState,
) -> Fmi2Status {
    const F: &str = "fmi2DeSerializeFMUstate";
    with_instance(c, F, |i| i.unsupported(F, NO_SERIALIZATION))
}

/// `fmi2GetDirectionalDerivative`: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: Fmi2Component,
    _v_unknown_ref: *const Fmi2ValueReference,
    _n_unknown: usize,
    _v_known_ref: *const Fmi2ValueReference,
    _n_known: usize,
    _dv_known: *const Fmi2Real,
    _dv_unknown: *mut Fmi2Real,
) -> Fmi2Status {
    const F: &str = "fmi2GetDirectionalDerivative";
    with_instance(c, F, |i| {
        i.unsupported(
            F,
            "no directional derivatives (providesDirectionalDerivative=\"false\")",
        )
    })
}

// ---------------------------------------------------------------------------------------------
// Co-simulation

/// `fmi2SetRealInputDerivatives`: not supported (the inputs are held over a step).
#[no_mangle]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: Fmi2Component,
    _vr: *const Fmi2ValueReference,
    _nvr: usize,
    _order: *const Fmi2Integer,
    _value: *const Fmi2Real,
) -> Fmi2Status {
    const F: &str = "fmi2SetRealInputDerivatives";
    with_instance(c, F, |i| {
        i.unsupported(
            F,
            "inputs are held over each step (canInterpolateInputs=\"false\")",
        )
    })
}

/// `fmi2GetRealOutputDerivatives`: not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: Fmi2Component,
    _vr: *const Fmi2ValueReference,
    _nvr: usize,
    _order: *const Fmi2Integer,
    _value: *mut Fmi2Real,
) -> Fmi2Status {
    const F: &str = "fmi2GetRealOutputDerivatives";
    with_instance(c, F, |i| {
        i.unsupported(F, "no output derivatives (maxOutputDerivativeOrder=\"0\")")
    })
}

/// `fmi2DoStep`: advances the part from `current_communication_point` (the instance's time) by
/// `communication_step_size`.
#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(
    c: Fmi2Component,
    current_communication_point: Fmi2Real,
    communication_step_size: Fmi2Real,
    _no_set_fmu_state_prior_to_current_point: Fmi2Boolean,
) -> Fmi2Status {
    with_instance(c, "fmi2DoStep", |i| {
        i.do_step(current_communication_point, communication_step_size)
    })
}

const SYNCHRONOUS: &str =
    "fmi2DoStep is synchronous (canRunAsynchronuously=\"false\"): no step is ever pending";

/// `fmi2CancelStep`: not supported (steps are synchronous).
#[no_mangle]
pub unsafe extern "C" fn fmi2CancelStep(c: Fmi2Component) -> Fmi2Status {
    const F: &str = "fmi2CancelStep";
    with_instance(c, F, |i| i.unsupported(F, SYNCHRONOUS))
}

/// `fmi2GetStatus`: not supported (steps are synchronous).
#[no_mangle]
pub unsafe extern "C" fn fmi2GetStatus(
    c: Fmi2Component,
    _kind: c_int,
    _value: *mut Fmi2Status,
) -> Fmi2Status {
    const F: &str = "fmi2GetStatus";
    with_instance(c, F, |i| i.unsupported(F, SYNCHRONOUS))
}

/// `fmi2GetRealStatus`: `fmi2LastSuccessfulTime` is the instance's time; other kinds are not
/// supported.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(
    c: Fmi2Component,
    kind: c_int,
    value: *mut Fmi2Real,
) -> Fmi2Status {
    const F: &str = "fmi2GetRealStatus";
    with_instance(c, F, |i| {
        if kind != FMI2_LAST_SUCCESSFUL_TIME {
            return i.unsupported(F, "only fmi2LastSuccessfulTime is a Real status");
        }
        if value.is_null() {
            return i.refuse(F, "value is null");
        }
        match i.last_successful_time() {
            Ok(t) => {
                // SAFETY: not null; the standard's contract: a valid fmi2Real* to write.
                unsafe { *value = t };
                Fmi2Status::Ok
            }
            Err(status) => status,
        }
    })
}

/// `fmi2GetIntegerStatus`: not supported (there is no Integer status).
#[no_mangle]
pub unsafe extern "C" fn fmi2GetIntegerStatus(
    c: Fmi2Component,
    _kind: c_int,
    _value: *mut Fmi2Integer,
) -> Fmi2Status {
    const F: &str = "fmi2GetIntegerStatus";
    with_instance(c, F, |i| {
        i.unsupported(F, "FMI 2.0 defines no Integer status")
    })
}

/// `fmi2GetBooleanStatus`: `fmi2Terminated` is false (the FMU never asks to stop); other kinds
/// are not supported.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: Fmi2Component,
    kind: c_int,
    value: *mut Fmi2Boolean,
) -> Fmi2Status {
    const F: &str = "fmi2GetBooleanStatus";
    with_instance(c, F, |i| {
        if kind != FMI2_TERMINATED {
            return i.unsupported(F, "only fmi2Terminated is a Boolean status");
        }
        if value.is_null() {
            return i.refuse(F, "value is null");
        }
        match i.terminated() {
            Ok(t) => {
                // SAFETY: not null; the standard's contract: a valid fmi2Boolean* to write.
                unsafe { *value = if t { FMI2_TRUE } else { FMI2_FALSE } };
                Fmi2Status::Ok
            }
            Err(status) => status,
        }
    })
}

/// `fmi2GetStringStatus`: not supported (steps are synchronous).
#[no_mangle]
pub unsafe extern "C" fn fmi2GetStringStatus(
    c: Fmi2Component,
    _kind: c_int,
    _value: *mut Fmi2String,
) -> Fmi2Status {
    const F: &str = "fmi2GetStringStatus";
    with_instance(c, F, |i| i.unsupported(F, SYNCHRONOUS))
}

// ---------------------------------------------------------------------------------------------
// Model Exchange: not supported

const CO_SIMULATION_ONLY: &str = "this FMU is for co-simulation only (no <ModelExchange> element)";

macro_rules! model_exchange_only {
    ($( $(#[$doc:meta])* fn $name:ident($($arg:ident: $ty:ty),*); )*) => {$(
        $(#[$doc])*
        #[no_mangle]
        pub unsafe extern "C" fn $name(c: Fmi2Component, $($arg: $ty),*) -> Fmi2Status {
            with_instance(c, stringify!($name), |i| i.unsupported(stringify!($name), CO_SIMULATION_ONLY))
        }
    )*};
}

model_exchange_only! {
    /// `fmi2EnterEventMode`: Model Exchange, not supported.
    fn fmi2EnterEventMode();
    /// `fmi2NewDiscreteStates`: Model Exchange, not supported.
    fn fmi2NewDiscreteStates(_event_info: *mut Fmi2EventInfo);
    /// `fmi2EnterContinuousTimeMode`: Model Exchange, not supported.
    fn fmi2EnterContinuousTimeMode();
    /// `fmi2CompletedIntegratorStep`: Model Exchange, not supported.
    fn fmi2CompletedIntegratorStep(
        _no_set_fmu_state_prior_to_current_point: Fmi2Boolean,
        _enter_event_mode: *mut Fmi2Boolean,
        _terminate_simulation: *mut Fmi2Boolean
    );
    /// `fmi2SetTime`: Model Exchange, not supported.
    fn fmi2SetTime(_time: Fmi2Real);
    /// `fmi2SetContinuousStates`: Model Exchange, not supported.
    fn fmi2SetContinuousStates(_x: *const Fmi2Real, _nx: usize);
    /// `fmi2GetDerivatives`: Model Exchange, not supported.
    fn fmi2GetDerivatives(_derivatives: *mut Fmi2Real, _nx: usize);
    /// `fmi2GetEventIndicators`: Model Exchange, not supported.
    fn fmi2GetEventIndicators(_event_indicators: *mut Fmi2Real, _ni: usize);
    /// `fmi2GetContinuousStates`: Model Exchange, not supported.
    fn fmi2GetContinuousStates(_x: *mut Fmi2Real, _nx: usize);
    /// `fmi2GetNominalsOfContinuousStates`: Model Exchange, not supported.
    fn fmi2GetNominalsOfContinuousStates(_x_nominal: *mut Fmi2Real, _nx: usize);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::export::Part;
    use crate::instance::MachineState;
    use amfc_core::scenario::Scenario;

    #[test]
    fn a_panic_is_caught_at_the_boundary_and_is_fatal() {
        let scenario =
            Scenario::from_toml_str(include_str!("../../../scenarios/fig4a.toml")).unwrap();
        let export = Export::new(scenario, Part::Plant, None).unwrap();
        let logger = Logger::new(None, std::ptr::null_mut(), "panic", false);
        let c = Box::into_raw(Box::new(Instance::new(export, logger))).cast::<c_void>();
        live().push(c as usize);
        let status = with_instance(c, "fmi2Test", |_| panic!("boom"));
        assert_eq!(status, Fmi2Status::Fatal);
        let state = with_instance(c, "fmi2Test", |i| {
            assert_eq!(i.state(), MachineState::Error);
            Fmi2Status::Ok
        });
        assert_eq!(state, Fmi2Status::Ok);
        // SAFETY: a live instance of this library.
        unsafe { fmi2FreeInstance(c) };
        assert!(!is_live(c));
        assert_eq!(
            with_instance(c, "fmi2Test", |_| Fmi2Status::Ok),
            Fmi2Status::Error
        );
    }
}
