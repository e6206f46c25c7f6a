//! # amfc-py
//!
//! The Python module `amfc` (this crate builds its native part, `amfc._amfc`): the engine of
//! [`amfc_core`] with numpy arrays in and out, and nothing else. Every function here converts
//! types, calls core and converts back; validation, physics and messages all live in core, so a
//! Python user and a CLI user see the same numbers and the same errors.
//!
//! | Python | Rust |
//! |---|---|
//! | `amfc.Scenario` | [`scenario::PyScenario`] over [`amfc_core::scenario::Scenario`] |
//! | `Scenario.paper(name)`, `Scenario.from_dict(d)`, `scenario.to_dict()` | [`amfc_core::scenario::Scenario::paper`], [`amfc_core::scenario::Scenario::from_toml_table`], [`amfc_core::scenario::Scenario::to_table`] |
//! | `amfc.simulate(scenario, controller)` -> `amfc.Run` | [`run::simulate`], [`run::PyRun`] (read-only arrays; pickles; `run.plot()` calls `amfc/_plot.py`) |
//! | `amfc.design(scenario)` | [`report::design`] over [`amfc_core::design::AmfcDesign`] |
//! | `amfc.linearize(scenario, velocity_m_per_s)` | [`report::linearize`] |
//! | `amfc.lyap(A, Q)` | [`report::lyap`] over [`amfc_core::lyap::lyap`] |
//! | `amfc.tune(scenario, method, bounds)` | [`tune::tune`] over [`amfc_core::tune::tune_pid_by`] |
//! | `amfc.frequency_response(scenario, ...)` | [`report::frequency_response_table`] over [`amfc_core::frequency::frequency_response`] |
//! | `amfc.model_statespace(scenario)`'s matrices | [`report::reference_model`] over [`amfc_core::model::ReferenceModel`] |
//! | `amfc.AmfcController`, `amfc.PidController` | [`controller::PyAmfcController`], [`controller::PyPidController`] over amfc-control's discrete controllers |
//! | `amfc.Sweep`, `sweep.run_cases(indices)` | [`sweep::PySweep`] over [`amfc_core::sweep::Sweep`] |
//! | `amfc.ScenarioError`, `amfc.SimulationError` | [`CoreError`], the one mapping of [`amfc_core::Error`] |
//! | `amfc.DesignWarning` | [`DesignWarning`], each of [`amfc_core::design::AmfcDesign::warnings`] |
//! | `amfc.SweepInterrupted` | [`SweepInterrupted`], Ctrl-C during a sweep, with the rows that finished |
//! | `amfc.ScenarioWarning` | [`ScenarioWarning`], each of [`amfc_core::scenario::Scenario::warnings`] |
//!
//! The crate is built without pyo3's `extension-module` feature: maturin (>= 1.9.4) tells pyo3 not
//! to link libpython when it builds the wheel, and `cargo test` links it to run the unit tests.

use amfc_core::scenario::describe_error;
use amfc_core::Error;
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyUserWarning, PyValueError};
use pyo3::prelude::*;

pub mod controller;
pub mod report;
pub mod run;
pub mod scenario;
pub mod sweep;
pub mod tune;

pyo3::create_exception!(
    amfc,
    ScenarioError,
    PyValueError,
    "A scenario, an override or an argument is invalid (a subclass of ValueError).\n\n\
     The message is the one the ``amfc`` command line prints, e.g.\n\
     ``scenarios/fig4a.toml: plant.mass_kg must be finite and > 0 (got -1)``."
);
pyo3::create_exception!(
    amfc,
    SimulationError,
    PyRuntimeError,
    "A run failed while running: its state diverged or became non-finite (a subclass of RuntimeError)."
);

pyo3::create_exception!(
    amfc,
    SweepInterrupted,
    PyKeyboardInterrupt,
    "Ctrl-C stopped a sweep (a subclass of KeyboardInterrupt), after the cases already running\n\
     finished; it carries what the call would have returned for the cases that finished, as\n\
     ``amfc sweep`` writes their rows and exits 130.\n\n\
     Attributes\n\
     ----------\n\
     result\n\
     \x20   The finished cases' result: for :func:`amfc.sweep` the DataFrame (or dict of\n\
     \x20   arrays) of their rows, for :meth:`Sweep.run_cases` the dict of arrays, for\n\
     \x20   :meth:`Sweep.marginal` the marginal of their rows.\n\
     finished : int\n\
     \x20   How many cases finished.\n\
     case_count : int\n\
     \x20   How many cases the call was to run."
);

pyo3::create_exception!(
    amfc,
    DesignWarning,
    PyUserWarning,
    "A warning of the AMFC design (a subclass of UserWarning), issued by :func:`simulate` the\n\
     first time a scenario runs the ``amfc`` or ``hgmfc`` controller, as ``amfc run`` prints one\n\
     ``warning: ...: AMFC design: ...`` line.\n\n\
     The message states the facts of the design's ``warnings`` (see :func:`design`), e.g.\n\
     ``scenarios/fig4a.toml: AMFC design: Qtilde is not positive definite at Z2 = 0.006953 and 5\n\
     (the Lyapunov sufficient condition is not met); details: amfc.design(scenario)[\"warnings\"]``."
);

pyo3::create_exception!(
    amfc,
    ScenarioWarning,
    PyUserWarning,
    "A plausibility warning about a valid scenario (a subclass of UserWarning): a value that is\n\
     probably not what was meant, e.g. a command beyond the largest steady speed the servo can\n\
     drive, a plant value far outside its typical range, or a frequency beyond a sampling's\n\
     Nyquist limit. Issued once when a :class:`Scenario` is built (and for a :class:`Sweep`'s\n\
     base scenario), as ``amfc check`` and ``amfc run`` print ``warning: ...``; the message is\n\
     theirs, e.g. ``scenarios/fig4a.toml: reference.velocity_m_per_s = 15 is above 0.030753\n\
     m/s, the largest steady speed the servo can drive: ...``. :attr:`Scenario.warnings` lists\n\
     them with their key, value and bound."
);

/// Issues each message as an `amfc.ScenarioWarning` (the CLI prints the same after `warning: `).
pub(crate) fn warn_scenario(
    py: Python<'_>,
    messages: impl IntoIterator<Item = String>,
) -> PyResult<()> {
    let category = py.get_type::<ScenarioWarning>();
    for m in messages {
        let message =
            std::ffi::CString::new(m).map_err(|e| PyValueError::new_err(e.to_string()))?;
        PyErr::warn(py, &category, &message, 1)?;
    }
    Ok(())
}

/// An [`amfc_core::Error`] on its way to Python, with what names it for a user: the scenario's
/// origin (its path as given, or `<string>`) and the controller whose run it stopped.
///
/// This is the one place where core errors become exceptions, with the CLI's messages:
/// - [`Error::Shape`] -> `ValueError`, `A must be square, n x n ... (got 2 x 3)`;
/// - other input errors ([`Error::is_input_error`]) -> `amfc.ScenarioError`,
///   [`describe_error`]`(origin, error)`: `scenarios/fig4a.toml: plant.mass_kg must be ...`;
/// - failed runs -> `amfc.SimulationError`, `amfc run failed: scenarios/fig4a.toml: simulation
///   diverged at t = ...`.
#[derive(Debug)]
pub struct CoreError {
    /// The error.
    pub error: Error,
    /// The scenario's origin, or None for an error about a plain argument.
    pub origin: Option<String>,
    /// The controller whose run failed, if it was a run.
    pub controller: Option<String>,
}

impl From<CoreError> for PyErr {
    fn from(e: CoreError) -> PyErr {
        let message = match &e.origin {
            Some(origin) => describe_error(origin, &e.error),
            None => e.error.to_string(),
        };
        match e.error {
            Error::Shape { .. } => PyValueError::new_err(message),
            ref err if err.is_input_error() => ScenarioError::new_err(message),
            _ => SimulationError::new_err(match e.controller {
                Some(kind) => format!("{kind} run failed: {message}"),
                None => message,
            }),
        }
    }
}

/// `?`-friendly conversion of core results to Python results, through [`CoreError`].
pub trait IntoPyResult<T> {
    /// An error about an argument, without an origin.
    fn py(self) -> PyResult<T>;
    /// An error about the scenario from `origin`.
    fn py_at(self, origin: &str) -> PyResult<T>;
    /// An error in the run of `controller` on the scenario from `origin`.
    fn py_run(self, origin: &str, controller: &str) -> PyResult<T>;
}

impl<T> IntoPyResult<T> for amfc_core::Result<T> {
    fn py(self) -> PyResult<T> {
        self.map_err(|error| {
            PyErr::from(CoreError {
                error,
                origin: None,
                controller: None,
            })
        })
    }
    fn py_at(self, origin: &str) -> PyResult<T> {
        self.map_err(|error| {
            PyErr::from(CoreError {
                error,
                origin: Some(origin.to_string()),
                controller: None,
            })
        })
    }
    fn py_run(self, origin: &str, controller: &str) -> PyResult<T> {
        self.map_err(|error| {
            PyErr::from(CoreError {
                error,
                origin: Some(origin.to_string()),
                controller: Some(controller.to_string()),
            })
        })
    }
}

/// Runs `f`, turning a panic (a bug in amfc) into `amfc.SimulationError`, so none reaches Python.
pub(crate) fn no_panic<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).unwrap_or_else(|payload| {
        let what = payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".into());
        Err(SimulationError::new_err(format!(
            "internal error in amfc (please report it): {what}"
        )))
    })
}

/// The native module `amfc._amfc`; `amfc/__init__.py` re-exports it.
#[pymodule]
fn _amfc(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("ScenarioError", py.get_type::<ScenarioError>())?;
    m.add("SimulationError", py.get_type::<SimulationError>())?;
    m.add("DesignWarning", py.get_type::<DesignWarning>())?;
    let interrupted = py.get_type::<SweepInterrupted>();
    // Class-level defaults of the attributes each instance gets (see `sweep::interrupted`).
    interrupted.setattr("result", py.None())?;
    interrupted.setattr("finished", 0)?;
    interrupted.setattr("case_count", 0)?;
    m.add("SweepInterrupted", interrupted)?;
    m.add("ScenarioWarning", py.get_type::<ScenarioWarning>())?;
    m.add_class::<scenario::PyScenario>()?;
    m.add_class::<run::PyRun>()?;
    m.add_class::<sweep::PySweep>()?;
    m.add_class::<controller::PyAmfcController>()?;
    m.add_class::<controller::PyPidController>()?;
    m.add_function(wrap_pyfunction!(run::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(report::design, m)?)?;
    m.add_function(wrap_pyfunction!(report::linearize, m)?)?;
    m.add_function(wrap_pyfunction!(report::lyap, m)?)?;
    m.add_function(wrap_pyfunction!(report::frequency_response_table, m)?)?;
    m.add_function(wrap_pyfunction!(report::reference_model, m)?)?;
    m.add_function(wrap_pyfunction!(tune::tune, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::check_jobs_py, m)?)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn raised(py: Python<'_>, err: Error, origin: Option<&str>) -> (String, String) {
        let e = PyErr::from(CoreError {
            error: err,
            origin: origin.map(str::to_string),
            controller: Some("pid".into()),
        });
        let name = e.get_type(py).name().unwrap().to_string();
        (name, e.value(py).to_string())
    }

    #[test]
    fn errors_map_to_their_exceptions_with_the_cli_message() {
        Python::initialize();
        Python::attach(|py| {
            let (name, msg) = raised(
                py,
                Error::out_of_range("plant.mass_kg", "finite and > 0", -1.0),
                Some("scenarios/fig4a.toml"),
            );
            assert_eq!(name, "ScenarioError");
            assert_eq!(
                msg,
                "scenarios/fig4a.toml: plant.mass_kg must be finite and > 0 (got -1)"
            );
            let syntax = Error::Parse {
                line: Some(3),
                column: Some(7),
                message: "expected `=`".into(),
            };
            assert_eq!(
                raised(py, syntax, Some("<string>")).1,
                "<string>:3:7: expected `=`"
            );
            let (name, msg) = raised(
                py,
                Error::Shape {
                    what: "Q".into(),
                    expected: "2 x 2".into(),
                    found: "3 x 3".into(),
                },
                None,
            );
            assert_eq!(
                (name.as_str(), msg.as_str()),
                ("ValueError", "Q must be 2 x 2 (got 3 x 3)")
            );
            let (name, msg) = raised(
                py,
                Error::NonFinite {
                    t_s: 0.1,
                    what: "v".into(),
                },
                Some("s.toml"),
            );
            assert_eq!(name, "SimulationError");
            assert!(
                msg.starts_with("pid run failed: s.toml: simulation state became non-finite"),
                "{msg}"
            );
            let value_error = py.get_type::<PyValueError>();
            assert!(py
                .get_type::<ScenarioError>()
                .is_subclass(&value_error)
                .unwrap());
            let user_warning = py.get_type::<PyUserWarning>();
            assert!(py
                .get_type::<DesignWarning>()
                .is_subclass(&user_warning)
                .unwrap());
            assert!(py
                .get_type::<ScenarioWarning>()
                .is_subclass(&user_warning)
                .unwrap());
            let runtime_error = py.get_type::<PyRuntimeError>();
            assert!(py
                .get_type::<SimulationError>()
                .is_subclass(&runtime_error)
                .unwrap());
        });
    }

    #[test]
    fn a_panic_becomes_a_simulation_error() {
        Python::initialize();
        Python::attach(|py| {
            let err = no_panic::<()>(|| panic!("boom")).unwrap_err();
            assert!(err.is_instance_of::<SimulationError>(py));
            assert!(err.value(py).to_string().contains("boom"));
        });
    }
}
