//! The C API called directly, as a master would: an FMU's resources written to a temporary
//! directory, instances made with `fmi2Instantiate` from its `file://` URI, and the results
//! compared with amfc-core's own runs, bit for bit.

// These tests are a C caller: every FMI call is an unsafe call through raw pointers.
#![allow(unsafe_code)]

mod api;
mod real;
mod runs;

use std::ffi::{c_char, c_void, CStr, CString};
use std::path::PathBuf;
use std::sync::Mutex;

use amfc_core::scenario::{ControllerKind, Scenario};
use amfc_fmi::boundary::*;
use amfc_fmi::ffi::*;
use amfc_fmi::{Export, Part};

/// The repository root.
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// scenarios/fig4a.toml, validated.
pub fn fig4a() -> Scenario {
    let text = std::fs::read_to_string(repo().join("scenarios/fig4a.toml")).unwrap();
    Scenario::parse(&text, "fig4a", &[]).unwrap()
}

/// scenarios/fig4a_real.toml (a second-order valve; noisy, quantised, delayed sensors and a
/// differentiated acceleration), validated.
pub fn fig4a_real() -> Scenario {
    let text = std::fs::read_to_string(repo().join("scenarios/fig4a_real.toml")).unwrap();
    Scenario::parse(&text, "fig4a_real", &[]).unwrap()
}

/// What the logger was given: (status, category, message).
pub type Messages = Mutex<Vec<(Fmi2Status, String, String)>>;

/// The test's logger, with the fixed arguments of the FMU's only call form: format "%s" and one
/// string.
unsafe extern "C" fn record(
    env: *mut c_void,
    _instance: *const c_char,
    status: Fmi2Status,
    category: *const c_char,
    format: *const c_char,
    message: *const c_char,
) {
    // SAFETY: `env` is the `Messages` the test passed as componentEnvironment; the strings are
    // the FMU's NUL-terminated ones, alive for the call.
    unsafe {
        assert_eq!(CStr::from_ptr(format).to_str().unwrap(), "%s");
        let messages = &*(env as *const Messages);
        messages.lock().unwrap().push((
            status,
            CStr::from_ptr(category).to_string_lossy().into_owned(),
            CStr::from_ptr(message).to_string_lossy().into_owned(),
        ));
    }
}

/// The logger's type with its one string argument.
type Fixed = unsafe extern "C" fn(
    *mut c_void,
    *const c_char,
    Fmi2Status,
    *const c_char,
    *const c_char,
    *const c_char,
);

/// The logger as the variadic `fmi2CallbackLogger`. Stable Rust cannot define a C-variadic
/// function; on the System V x86-64 and AAPCS64 (Linux) ABIs a call through a variadic pointer
/// passes the leading arguments where a fixed-argument function reads them, and the FMU always
/// passes exactly one string after the format. Elsewhere the tests run without a logger.
fn logger() -> Option<Fmi2CallbackLogger> {
    if cfg!(all(
        target_os = "linux",
        any(target_arch = "x86_64", target_arch = "aarch64")
    )) {
        // SAFETY: see above: same leading argument types; the FMU passes one variadic string.
        Some(unsafe { std::mem::transmute::<Fixed, Fmi2CallbackLogger>(record) })
    } else {
        None
    }
}

/// An exported FMU's resources on disk, and its GUID.
pub struct Fmu {
    _dir: tempfile::TempDir,
    /// The resource location URI.
    pub uri: CString,
    /// The GUID.
    pub guid: CString,
    /// The export.
    pub export: Export,
    /// What the logger was given, for every instance of this FMU.
    pub messages: Box<Messages>,
    callbacks: Box<Fmi2CallbackFunctions>,
}

impl Fmu {
    /// `part` of `scenario` with `controller`, its resources written out.
    pub fn new(scenario: Scenario, part: Part, controller: Option<ControllerKind>) -> Self {
        let export = Export::new(scenario, part, controller).unwrap();
        let dir = tempfile::Builder::new()
            .prefix("amfc fmi ")
            .tempdir()
            .unwrap();
        let resources = dir.path().join("resources");
        std::fs::create_dir(&resources).unwrap();
        for (name, text) in export.resources() {
            std::fs::write(resources.join(name), text).unwrap();
        }
        // Percent-encoded, as a master makes it (the directory name has a space).
        let uri = format!("file://{}", resources.display()).replace(' ', "%20");
        let messages: Box<Messages> = Box::default();
        let callbacks = Box::new(Fmi2CallbackFunctions {
            logger: logger(),
            allocate_memory: None,
            free_memory: None,
            step_finished: None,
            component_environment: &*messages as *const Messages as *mut c_void,
        });
        Fmu {
            _dir: dir,
            uri: CString::new(uri).unwrap(),
            guid: CString::new(export.guid()).unwrap(),
            export,
            messages,
            callbacks,
        }
    }

    /// fmi2Instantiate with this FMU's GUID.
    pub fn instantiate(&self, name: &str) -> Fmi2Component {
        self.instantiate_with(name, &self.guid)
    }

    /// fmi2Instantiate with `guid`.
    pub fn instantiate_with(&self, name: &str, guid: &CStr) -> Fmi2Component {
        let name = CString::new(name).unwrap();
        // SAFETY: valid strings and callbacks that outlive the instance.
        unsafe {
            fmi2Instantiate(
                name.as_ptr(),
                FMI2_CO_SIMULATION,
                guid.as_ptr(),
                self.uri.as_ptr(),
                &*self.callbacks,
                FMI2_FALSE,
                FMI2_FALSE,
            )
        }
    }

    /// The value reference of `name`.
    pub fn vr(&self, name: &str) -> u32 {
        self.export
            .variables()
            .by_name(name)
            .unwrap_or_else(|| panic!("no variable {name}"))
            .value_reference
    }

    /// The messages logged so far, cleared.
    pub fn take_messages(&self) -> Vec<(Fmi2Status, String, String)> {
        std::mem::take(&mut *self.messages.lock().unwrap())
    }
}

/// Instantiated, set up from 0, initialised.
pub fn start(fmu: &Fmu, name: &str) -> Fmi2Component {
    let c = fmu.instantiate(name);
    assert!(!c.is_null(), "{:?}", fmu.take_messages());
    // SAFETY: a live instance.
    unsafe {
        assert_eq!(
            fmi2SetupExperiment(c, FMI2_FALSE, 0.0, 0.0, FMI2_FALSE, 0.0),
            Fmi2Status::Ok
        );
        assert_eq!(fmi2EnterInitializationMode(c), Fmi2Status::Ok);
        assert_eq!(fmi2ExitInitializationMode(c), Fmi2Status::Ok);
    }
    c
}

/// fmi2GetReal of one variable.
pub(crate) fn get(c: Fmi2Component, vr: u32) -> f64 {
    let mut x = f64::NAN;
    // SAFETY: one value reference and one value.
    let status = unsafe { fmi2GetReal(c, &vr, 1, &mut x) };
    assert_eq!(status, Fmi2Status::Ok);
    x
}

/// fmi2SetReal of one variable.
pub(crate) fn set(c: Fmi2Component, vr: u32, x: f64) -> Fmi2Status {
    // SAFETY: one value reference and one value.
    unsafe { fmi2SetReal(c, &vr, 1, &x) }
}

/// fmi2DoStep.
pub(crate) fn step(c: Fmi2Component, t_s: f64, h_s: f64) -> Fmi2Status {
    // SAFETY: a component (live or not: the FMU checks).
    unsafe { fmi2DoStep(c, t_s, h_s, FMI2_TRUE) }
}

/// fmi2FreeInstance.
pub(crate) fn free(c: Fmi2Component) {
    // SAFETY: a component (live or not: the FMU checks).
    unsafe { fmi2FreeInstance(c) }
}
