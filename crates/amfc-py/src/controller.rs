//! `amfc.AmfcController` and `amfc.PidController`: the discrete controllers of amfc-control,
//! built from a scenario, for a user's own loop (their own plant model, a hardware bridge); and
//! [`PyControllerAdapter`], which lets `amfc.simulate` sample any Python object with an `update`
//! method (or a callable) once per controller period.

use amfc_core::control::{AmfcController, AmfcLaw, Controller, Measurement, PidController};
use amfc_core::scenario::ControllerKind;
use amfc_core::sim::SampledController;
use amfc_core::Error;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

use crate::scenario::PyScenario;
use crate::IntoPyResult;

/// The `#[pymethods]` of a discrete controller class `$ty` (named `$name` in Python, wrapping a
/// [`Controller`] in its `inner` field): `update`, `output`, `advance` and `reset`, the same for
/// every class, then the class's own methods `$own`.
macro_rules! discrete_controller {
    ($ty:ident, $name:literal, { $($own:tt)* }) => {
        #[pymethods]
        impl $ty {
            #[doc = concat!(
                "The valve current for this sample, then the state advanced over one period\n",
                "(``output`` then ``advance``).\n\n",
                measurement_params!(),
                "\nReturns\n-------\nfloat\n    The valve current (mA), within +-``plant.current_limit_ma``.\n",
                example!($name),
                ">>> u = c.update(0.0, 0.015, 0.0, 0.0)\n>>> abs(u) <= 15.0\nTrue\n",
            )]
            fn update(&mut self, t_s: f64, r_m_per_s: f64, v_m_per_s: f64, a_m_per_s2: f64) -> f64 {
                self.inner
                    .update(&Measurement::new(t_s, r_m_per_s, v_m_per_s, a_m_per_s2))
            }

            #[doc = concat!(
                "The valve current for this sample; the state does not change.\n\n",
                measurement_params!(),
                "\nReturns\n-------\nfloat\n    The valve current (mA), within +-``plant.current_limit_ma``.\n",
                example!($name),
                ">>> c.output(0.0, 0.015, 0.0, 0.0) == c.output(0.0, 0.015, 0.0, 0.0)\nTrue\n",
            )]
            fn output(&self, t_s: f64, r_m_per_s: f64, v_m_per_s: f64, a_m_per_s2: f64) -> f64 {
                self.inner
                    .output(&Measurement::new(t_s, r_m_per_s, v_m_per_s, a_m_per_s2))
            }

            #[doc = concat!(
                "Advances the state over one period from this sample, ``u_ma`` being the current\n",
                "applied over it.\n\n",
                measurement_params!(),
                "u_ma : float\n    The current applied over the period (mA).\n",
                "\nReturns\n-------\nNone\n",
                example!($name),
                ">>> u = c.output(0.0, 0.015, 0.0, 0.0)\n>>> c.advance(0.0, 0.015, 0.0, 0.0, u)\n",
                ">>> twin = amfc.", $name, ".from_scenario(s)\n",
                ">>> twin.update(0.0, 0.015, 0.0, 0.0) == u\nTrue\n",
                ">>> twin.output(5e-5, 0.015, 1e-4, 0.0) == c.output(5e-5, 0.015, 1e-4, 0.0)\nTrue\n",
            )]
            fn advance(
                &mut self,
                t_s: f64,
                r_m_per_s: f64,
                v_m_per_s: f64,
                a_m_per_s2: f64,
                u_ma: f64,
            ) {
                self.inner.advance(
                    &Measurement::new(t_s, r_m_per_s, v_m_per_s, a_m_per_s2),
                    u_ma,
                );
            }

            #[doc = concat!(
                "Back to rest: the states as at construction, the held output 0.\n",
                "\nReturns\n-------\nNone\n",
                example!($name),
                ">>> u = c.update(0.0, 0.015, 0.0, 0.0)\n>>> c.reset()\n",
                ">>> c.update(0.0, 0.015, 0.0, 0.0) == u\nTrue\n",
            )]
            fn reset(&mut self) {
                self.inner.reset();
            }

            $($own)*
        }
    };
}

/// The numpydoc `Parameters` of a measurement.
macro_rules! measurement_params {
    () => {
        "Parameters\n----------\n\
         t_s : float\n    Time of the sample (s); information only, the controller advances by its period.\n\
         r_m_per_s : float\n    Velocity command r (m/s).\n\
         v_m_per_s : float\n    Measured piston velocity v (m/s).\n\
         a_m_per_s2 : float\n    Measured piston acceleration dv/dt (m/s^2).\n"
    };
}

/// The start of an `Examples` section: the fig4a scenario and the controller `c` of class `$name`.
macro_rules! example {
    ($name:literal) => {
        concat!(
            "\nExamples\n--------\n>>> import amfc\n",
            ">>> s = amfc.Scenario.from_toml(\"scenarios/fig4a.toml\")\n",
            ">>> c = amfc.",
            $name,
            ".from_scenario(s)\n"
        )
    };
}

/// The discrete AMFC (eqn 28) or HGMFC relay (eqn 27) of a scenario: it owns the reference
/// model's state and advances it over each controller period.
///
/// Call :meth:`update` once per controller period (``scenario``'s
/// ``simulation.controller_period_s``, default ``dt_s``) with the time, the command and what the
/// sensors read; it returns the valve current (mA, within the valve's limit). :meth:`output`
/// and :meth:`advance` are its two halves, for a loop that reads the output at one call and
/// advances at another (as an FMU does).
///
/// A measurement with a NaN or infinite value is dropped: the output holds the last one (0
/// before the first) and the state does not move.
///
/// Examples
/// --------
/// >>> import amfc
/// >>> s = amfc.Scenario.from_toml("scenarios/fig4a.toml")
/// >>> c = amfc.AmfcController.from_scenario(s)
/// >>> c.update(0.0, 0.015, 0.0, 0.0)
/// 0.0
/// >>> round(c.update(5e-5, 0.015, 0.0, 0.0), 4)
/// 1.2516
#[pyclass(module = "amfc", name = "AmfcController")]
#[derive(Clone)]
pub struct PyAmfcController {
    inner: AmfcController,
    law: AmfcLaw,
}

discrete_controller! { PyAmfcController, "AmfcController", {
    /// The scenario's AMFC (``law="linear"``, eqn 28) or HGMFC relay (``law="relay"``, eqn 27),
    /// designed from its parameters, at its controller period, from rest.
    ///
    /// Parameters
    /// ----------
    /// scenario : Scenario
    ///     The scenario whose design (:func:`design`), reference model and controller period
    ///     the controller takes.
    /// law : str, default "linear"
    ///     ``"linear"`` for the AMFC, ``"relay"`` for the HGMFC.
    ///
    /// Returns
    /// -------
    /// AmfcController
    ///
    /// Raises
    /// ------
    /// ScenarioError
    ///     When the scenario's design is impossible.
    /// ValueError
    ///     For a law other than ``"linear"`` or ``"relay"``.
    ///
    /// Examples
    /// --------
    /// >>> import amfc
    /// >>> s = amfc.Scenario.from_toml("scenarios/fig4a.toml")
    /// >>> amfc.AmfcController.from_scenario(s, law="relay").law
    /// 'relay'
    #[staticmethod]
    #[pyo3(signature = (scenario, law = "linear"))]
    fn from_scenario(scenario: &Bound<'_, PyScenario>, law: &str) -> PyResult<Self> {
        let law = match law {
            "linear" => AmfcLaw::Linear,
            "relay" => AmfcLaw::Relay,
            other => {
                return Err(PyValueError::new_err(format!(
                    "law must be \"linear\" (the AMFC, eqn 28) or \"relay\" (the HGMFC, eqn 27) (got {})",
                    amfc_core::echo::quoted(other)
                )))
            }
        };
        let s = scenario.get();
        let amfc = s.inner.amfc(law).py_at(&s.origin)?;
        let period = s.inner.timing().period().py_at(&s.origin)?;
        Ok(PyAmfcController {
            inner: AmfcController::new(amfc, period),
            law,
        })
    }

    /// The reference model's state ``(v_m (m/s), dv_m/dt (m/s^2))`` at this instant.
    #[getter]
    fn model_state(&self) -> (f64, f64) {
        let x = self.inner.model_state();
        (x[0], x[1])
    }

    /// The controller period (s).
    #[getter]
    fn period_s(&self) -> f64 {
        self.inner.period().period_s()
    }

    /// ``"linear"`` (AMFC) or ``"relay"`` (HGMFC).
    #[getter]
    fn law(&self) -> &'static str {
        match self.law {
            AmfcLaw::Linear => "linear",
            AmfcLaw::Relay => "relay",
        }
    }

    fn __repr__(&self) -> String {
        let x = self.inner.model_state();
        format!(
            "AmfcController(law={:?}, period_s={}, model_state=({}, {}))",
            self.law(),
            self.period_s(),
            x[0],
            x[1]
        )
    }
}}

/// The discrete PID (eqn 46) of a scenario: ``u = sat(Kp e + KI I - Kd a)``, the integral
/// ``I`` of the measured error ``e = r - v`` taken by the trapezoidal rule over its period.
///
/// Used like :class:`AmfcController`; a measurement with a NaN or infinite value is dropped
/// (the output holds the last one).
///
/// Examples
/// --------
/// >>> import amfc
/// >>> s = amfc.Scenario.from_toml("scenarios/fig4a.toml")
/// >>> c = amfc.PidController.from_scenario(s)
/// >>> c.update(0.0, 0.015, 0.0, 0.0)
/// 15.0
#[pyclass(module = "amfc", name = "PidController")]
#[derive(Clone)]
pub struct PyPidController {
    inner: PidController,
}

discrete_controller! { PyPidController, "PidController", {
    /// The scenario's PID (its ``[pid]`` gains, anti-windup and derivative filter, the valve's
    /// limit) at its controller period, from rest.
    ///
    /// Parameters
    /// ----------
    /// scenario : Scenario
    ///     The scenario whose ``[pid]`` table and controller period the controller takes.
    ///
    /// Returns
    /// -------
    /// PidController
    ///
    /// Raises
    /// ------
    /// ScenarioError
    ///     When the controller period is out of range.
    ///
    /// Examples
    /// --------
    /// >>> import amfc
    /// >>> s = amfc.Scenario.from_toml("scenarios/fig4a.toml")
    /// >>> amfc.PidController.from_scenario(s).integral_m
    /// 0.0
    #[staticmethod]
    fn from_scenario(scenario: &Bound<'_, PyScenario>) -> PyResult<Self> {
        let s = scenario.get();
        let inner = s
            .inner
            .pid_controller_with(s.inner.pid_gains())
            .py_at(&s.origin)?;
        Ok(PyPidController { inner })
    }

    /// The integral of the error ∫(r - v) dt (m) up to the last sample advanced over.
    #[getter]
    fn integral_m(&self) -> f64 {
        self.inner.integral_m()
    }

    fn __repr__(&self) -> String {
        let g = self.inner.pid().gains;
        format!(
            "PidController(kp={}, ki={}, kd={}, integral_m={})",
            g.kp,
            g.ki,
            g.kd,
            self.inner.integral_m()
        )
    }
}}

/// A Python controller as the simulation samples it: `obj.update(t_s, r_m_per_s, v_m_per_s,
/// a_m_per_s2)`, or `obj(...)` for a callable, called with the GIL held. An exception it raises
/// is kept and ends the run (raised again as itself by `amfc.simulate`); a return value that is
/// not a number is a `TypeError` naming the time and the value.
pub struct PyControllerAdapter<'py> {
    target: Bound<'py, PyAny>,
    /// The error that ended the run, to raise in place of the core error.
    pub raised: Option<PyErr>,
}

impl<'py> PyControllerAdapter<'py> {
    /// The adapter of `obj`, and the name `run.controller` reports: the class name of an
    /// object with an `update` method, the `__name__` of a function.
    pub fn new(obj: &Bound<'py, PyAny>) -> PyResult<(Self, String)> {
        let class_name = obj.get_type().name()?.to_string();
        if let Ok(update) = obj.getattr("update") {
            if update.is_callable() {
                return Ok((
                    PyControllerAdapter {
                        target: update,
                        raised: None,
                    },
                    class_name,
                ));
            }
        }
        if obj.is_callable() {
            let name = obj
                .getattr("__name__")
                .and_then(|n| n.extract::<String>())
                .unwrap_or(class_name);
            return Ok((
                PyControllerAdapter {
                    target: obj.clone(),
                    raised: None,
                },
                name,
            ));
        }
        Err(PyTypeError::new_err(format!(
            "controller must be one of {}, an object with an update(t_s, r_m_per_s, v_m_per_s, a_m_per_s2) method, or a callable with those arguments (got a {class_name})",
            ControllerKind::ALL.map(|k| format!("{:?}", k.name())).join(", ")
        )))
    }

    fn fail(&mut self, t_s: f64, err: PyErr) -> Error {
        let message = Python::attach(|py| err.value(py).to_string());
        self.raised = Some(err);
        Error::ControllerFailed { t_s, message }
    }
}

impl SampledController for PyControllerAdapter<'_> {
    fn sample(&mut self, m: &Measurement) -> amfc_core::Result<f64> {
        let result = self
            .target
            .call1((m.t_s, m.r_m_per_s, m.v_m_per_s, m.a_m_per_s2));
        let value = match result {
            Ok(v) => v,
            Err(e) => return Err(self.fail(m.t_s, e)),
        };
        match value.extract::<f64>() {
            Ok(u) => Ok(u),
            Err(_) => {
                let shown = value
                    .repr()
                    .map(|r| r.to_string())
                    .unwrap_or_else(|_| "<unprintable>".into());
                let err = PyTypeError::new_err(format!(
                    "the controller returned {shown} at t = {} s: expected a number (the current in mA)",
                    amfc_core::Num(m.t_s)
                ));
                Err(self.fail(m.t_s, err))
            }
        }
    }
}
