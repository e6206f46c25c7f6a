//! The C types of FMI 2.0 (`fmi2TypesPlatform.h`, `fmi2FunctionTypes.h`), written out by hand
//! for the "default" types platform: what crosses the boundary in [`crate::boundary`].
//!
//! Enumerations that the master passes in (`fmi2Type`, `fmi2StatusKind`) are taken as `c_int`
//! and compared with the constants here, so an out-of-range value from C is an error, never an
//! invalid Rust enum. [`Fmi2Status`] only goes out (returned, or passed to the logger).

use std::ffi::{c_char, c_int, c_uint, c_void};

/// `fmi2Component`: the instance, opaque to the master (a `*mut Instance` here).
pub type Fmi2Component = *mut c_void;
/// `fmi2ComponentEnvironment`: the master's pointer, handed back to its logger.
pub type Fmi2ComponentEnvironment = *mut c_void;
/// `fmi2FMUstate`: a saved instance state, opaque to the master.
pub type Fmi2FmuState = *mut c_void;
/// `fmi2ValueReference`.
pub type Fmi2ValueReference = c_uint;
/// `fmi2Real`.
pub type Fmi2Real = f64;
/// `fmi2Integer`.
pub type Fmi2Integer = c_int;
/// `fmi2Boolean` (an int: 0 false, anything else true).
pub type Fmi2Boolean = c_int;
/// `fmi2String`: a NUL-terminated string.
pub type Fmi2String = *const c_char;
/// `fmi2Byte`.
pub type Fmi2Byte = c_char;

/// `fmi2True`.
pub const FMI2_TRUE: Fmi2Boolean = 1;
/// `fmi2False`.
pub const FMI2_FALSE: Fmi2Boolean = 0;

/// `fmi2Status`, a C enum (an int).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Fmi2Status {
    /// `fmi2OK`.
    Ok = 0,
    /// `fmi2Warning`.
    Warning = 1,
    /// `fmi2Discard`.
    Discard = 2,
    /// `fmi2Error`.
    Error = 3,
    /// `fmi2Fatal`.
    Fatal = 4,
    /// `fmi2Pending`.
    Pending = 5,
}

/// `fmi2Type` value `fmi2ModelExchange`.
pub const FMI2_MODEL_EXCHANGE: c_int = 0;
/// `fmi2Type` value `fmi2CoSimulation`.
pub const FMI2_CO_SIMULATION: c_int = 1;

/// `fmi2StatusKind` value `fmi2DoStepStatus`.
pub const FMI2_DO_STEP_STATUS: c_int = 0;
/// `fmi2StatusKind` value `fmi2PendingStatus`.
pub const FMI2_PENDING_STATUS: c_int = 1;
/// `fmi2StatusKind` value `fmi2LastSuccessfulTime`.
pub const FMI2_LAST_SUCCESSFUL_TIME: c_int = 2;
/// `fmi2StatusKind` value `fmi2Terminated`.
pub const FMI2_TERMINATED: c_int = 3;

/// `fmi2CallbackLogger`: `void logger(fmi2ComponentEnvironment, fmi2String instanceName,
/// fmi2Status status, fmi2String category, fmi2String message, ...)`, variadic in C; we always
/// call it with the format `"%s"` and the message as its one argument.
pub type Fmi2CallbackLogger = unsafe extern "C" fn(
    Fmi2ComponentEnvironment,
    Fmi2String,
    Fmi2Status,
    Fmi2String,
    Fmi2String,
    ...
);

/// `fmi2CallbackAllocateMemory`: `void* allocateMemory(size_t nobj, size_t size)`.
pub type Fmi2CallbackAllocateMemory = unsafe extern "C" fn(usize, usize) -> *mut c_void;
/// `fmi2CallbackFreeMemory`: `void freeMemory(void* obj)`.
pub type Fmi2CallbackFreeMemory = unsafe extern "C" fn(*mut c_void);
/// `fmi2StepFinished`: `void stepFinished(fmi2ComponentEnvironment, fmi2Status)`.
pub type Fmi2StepFinished = unsafe extern "C" fn(Fmi2ComponentEnvironment, Fmi2Status);

/// `fmi2CallbackFunctions`. Null function pointers are `None` (the same layout as C's).
///
/// The model description says `canNotUseMemoryManagementFunctions="true"`, so the memory
/// functions are never called, and `canRunAsynchronuously="false"`, so `stepFinished` is not
/// either: only the logger and the environment are used.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct Fmi2CallbackFunctions {
    /// The master's logger.
    pub logger: Option<Fmi2CallbackLogger>,
    /// The master's allocator (unused).
    pub allocate_memory: Option<Fmi2CallbackAllocateMemory>,
    /// The master's deallocator (unused).
    pub free_memory: Option<Fmi2CallbackFreeMemory>,
    /// Called when an asynchronous step ends (unused).
    pub step_finished: Option<Fmi2StepFinished>,
    /// Passed back to the logger.
    pub component_environment: Fmi2ComponentEnvironment,
}

/// `fmi2EventInfo` (Model Exchange only; `fmi2NewDiscreteStates` returns an error).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct Fmi2EventInfo {
    /// `newDiscreteStatesNeeded`.
    pub new_discrete_states_needed: Fmi2Boolean,
    /// `terminateSimulation`.
    pub terminate_simulation: Fmi2Boolean,
    /// `nominalsOfContinuousStatesChanged`.
    pub nominals_of_continuous_states_changed: Fmi2Boolean,
    /// `valuesOfContinuousStatesChanged`.
    pub values_of_continuous_states_changed: Fmi2Boolean,
    /// `nextEventTimeDefined`.
    pub next_event_time_defined: Fmi2Boolean,
    /// `nextEventTime`.
    pub next_event_time: Fmi2Real,
}

/// `fmi2TypesPlatform`, returned by `fmi2GetTypesPlatform`.
pub const TYPES_PLATFORM: &std::ffi::CStr = c"default";
/// `fmi2Version`, returned by `fmi2GetVersion`.
pub const VERSION: &std::ffi::CStr = c"2.0";
