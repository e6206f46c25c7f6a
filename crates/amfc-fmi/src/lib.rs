//! # amfc-fmi
//!
//! FMI 2.0 co-simulation FMUs of an amfc scenario: the servo (plant), a discrete controller
//! (AMFC, HGMFC or PID) and the closed loop. One C library serves every FMU: it is copied into
//! the FMU as `binaries/linux64/<modelIdentifier>.so`, and the FMU's `resources/` say which
//! scenario and part it is (read at `fmi2Instantiate`). `amfc fmu` (amfc-cli) writes the FMU with
//! this crate's [`Export`]: the model description and the resources.
//!
//! The library is a thin shell: it maps value references to scenario keys and signals, checks
//! the call sequence, and calls amfc-core (`PlantStepper` on the plant of the scenario's valve,
//! `Sensors`, `Scenario::with_overrides`) and amfc-control (the discrete controllers). The semantics are in `docs/fmi.md`.
//!
//! | module | what |
//! |---|---|
//! | [`boundary`] | the exported `fmi2*` functions: pointers checked, panics caught |
//! | [`ffi`] | the C types of `fmi2TypesPlatform.h` and `fmi2FunctionTypes.h` |
//! | [`instance`] | one instance: the state machine, values set, FMU states |
//! | [`variables`] | the variable table: names, value references, units, starts |
//! | [`description`] | `modelDescription.xml` from the table |
//! | [`export`] | scenario + part + controller: resources, GUID, model identifier |
//! | [`parts`] | the plant, controller and loop parts over core and control |
//! | [`log`] | the master's logger and the log categories |
#![warn(missing_docs)]
// The C ABI needs raw pointers and exported (`no_mangle`) symbols, which the workspace denies:
// this crate is the exception. The unsafe code is the boundary's use of the master's pointers and
// the call of its logger; every block says why it is sound.
#![allow(unsafe_code)]
// `!(x > 0.0)` is deliberate: it rejects NaN as well as the out-of-range values.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod boundary;
pub mod description;
mod error;
pub mod export;
pub mod ffi;
pub mod instance;
pub mod log;
pub mod parts;
pub mod variables;

pub use error::{Error, Result};
pub use export::{
    part_controllers, resource_dir, Export, Part, CONTROLLERS, PART_FILE, SCENARIO_FILE,
};
pub use variables::{Causality, Signal, Variable, VariableTable};

/// The FMI platform folder the library is built for (`binaries/<platform>/`), and the file
/// extension of a shared library there.
pub const PLATFORM: (&str, &str) = if cfg!(target_os = "windows") {
    ("win64", "dll")
} else if cfg!(target_os = "macos") {
    ("darwin64", "dylib")
} else {
    ("linux64", "so")
};
