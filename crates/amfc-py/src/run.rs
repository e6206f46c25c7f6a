//! `amfc.simulate` and `amfc.Run`: one controller's run of a scenario, recorded in memory by
//! core's [`MemoryRecorder`] (decimated by the scenario's `record_every`, as the CLI's files are)
//! and handed to Python as one numpy array per column ([`Sample::ALL_COLUMNS`]: the CSV's, and
//! the sensor columns, which a real loop's CSV adds and the ideal loop's equal v, a and i).

use std::ffi::CString;
use std::sync::atomic::Ordering;

use amfc_core::metrics::Metrics;
use amfc_core::observe::{Every, MemoryRecorder, Observer, Sample};
use amfc_core::scenario::ControllerKind;
use amfc_core::Error;
use numpy::{PyArray1, PyArrayMethods};
use pyo3::exceptions::{PyImportError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use crate::controller::PyControllerAdapter;
use crate::scenario::{py_repr, PyScenario};
use crate::{no_panic, DesignWarning, IntoPyResult};

/// How many samples pass between two checks for Ctrl-C while a run holds no GIL.
const SIGNAL_CHECK_EVERY: usize = 1 << 14;

/// One controller's run of a scenario: the recorded samples as numpy arrays named like the CSV
/// columns of the command line, and the run's metrics.
///
/// Returned by :func:`simulate`. Every array has one float64 entry per recorded sample (every
/// sample, or every ``simulation.record_every``-th one and the last). The arrays
/// ``v_meas_m_per_s``, ``a_meas_m_per_s2`` and ``i_spool_ma`` (what the controller read and the
/// valve spool) are always there; in the paper's ideal loop they equal ``v_m_per_s``,
/// ``a_m_per_s2`` and ``i_ma``, and only a real loop's CSV has them (``run.columns``).
///
/// Examples
/// --------
/// >>> import amfc
/// >>> run = amfc.simulate(amfc.Scenario.from_toml("scenarios/fig4a.toml"), "amfc")
/// >>> len(run), float(run.t_s[-1])
/// (4001, 0.2)
/// >>> round(run.metrics["ss_error_pct"], 2)
/// 2.9
/// >>> bool((run.v_meas_m_per_s == run.v_m_per_s).all()), run.columns == amfc.Run.COLUMNS
/// (True, True)
/// >>> real = amfc.simulate(amfc.Scenario.from_toml("scenarios/fig4a_real.toml"), "amfc")
/// >>> real.columns[len(amfc.Run.COLUMNS):]
/// ('v_meas_m_per_s', 'a_meas_m_per_s2', 'i_spool_ma')
#[pyclass(module = "amfc", name = "Run", frozen)]
pub struct PyRun {
    scenario: String,
    controller: String,
    /// The values of [`Metrics::NAMES`], in that order.
    metrics: Vec<Option<f64>>,
    /// One read-only array per [`Sample::ALL_COLUMNS`].
    columns: Vec<Py<PyArray1<f64>>>,
    len: usize,
    /// The scenario is a real loop: its CSV has the sensor columns.
    real_loop: bool,
    /// The valve's current limit (mA), which the plots draw.
    current_limit_ma: f64,
}

impl PyRun {
    fn column(&self, py: Python<'_>, i: usize) -> Py<PyArray1<f64>> {
        self.columns[i].clone_ref(py)
    }

    /// The values of column `i`.
    fn values(&self, py: Python<'_>, i: usize) -> PyResult<Vec<f64>> {
        self.columns[i]
            .bind(py)
            .to_vec()
            .map_err(|e| PyValueError::new_err(e.to_string()))
    }
}

/// A new read-only float64 array of `values` (numpy's `writeable` flag off: a Run's arrays are
/// its record, shared by every read of the attribute).
fn read_only(py: Python<'_>, values: Vec<f64>) -> PyResult<Py<PyArray1<f64>>> {
    let array = PyArray1::from_vec(py, values);
    array.getattr("flags")?.setattr("writeable", false)?;
    Ok(array.unbind())
}

#[pymethods]
impl PyRun {
    /// The column names of the paper's ideal loop, in the command line's CSV order (a real
    /// loop's CSV adds ``v_meas_m_per_s``, ``a_meas_m_per_s2``, ``i_spool_ma``: ``run.columns``).
    #[classattr]
    #[pyo3(name = "COLUMNS")]
    fn columns_attr(py: Python<'_>) -> PyResult<Py<PyTuple>> {
        Ok(PyTuple::new(py, Sample::COLUMNS)?.unbind())
    }

    /// This run's column names: the header of its CSV from the command line (``Run.COLUMNS``
    /// in the ideal loop, with the three sensor columns after them in a real loop).
    #[getter]
    fn columns<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        PyTuple::new(py, Sample::columns(self.real_loop))
    }

    /// The name of the scenario that was run.
    #[getter]
    fn scenario(&self) -> &str {
        &self.scenario
    }

    /// The controller that was run (``"amfc"``, ``"pid"``, ``"model"``, ...); for a Python
    /// controller, its class name (a function's ``__name__``).
    #[getter]
    fn controller(&self) -> &str {
        &self.controller
    }

    /// The run's metrics, with the keys of the command line's ``--json``; a metric that does not
    /// exist (no rise, never settles, not defined for the model) is None.
    ///
    /// Keys: ``final_velocity_m_per_s`` (m/s), ``ss_error_pct`` (% of r), ``rise_time_ms``,
    /// ``overshoot_pct``, ``settling_time_ms``, ``ise`` ((m/s)^2 s), ``ise_model``, ``iae`` (m),
    /// ``saturated_fraction``, ``ripple_pct``.
    #[getter]
    fn metrics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (name, value) in Metrics::NAMES.iter().zip(&self.metrics) {
            d.set_item(name, value)?;
        }
        Ok(d)
    }

    /// The valve's current limit (mA) in the run's scenario, ``plant.current_limit_ma``: the
    /// current stays within plus or minus it.
    #[getter]
    fn current_limit_ma(&self) -> f64 {
        self.current_limit_ma
    }

    /// Time t (s).
    #[getter]
    fn t_s(&self, py: Python<'_>) -> Py<PyArray1<f64>> {
        self.column(py, 0)
    }

    /// Reference velocity r (m/s).
    #[getter]
    fn r_m_per_s(&self, py: Python<'_>) -> Py<PyArray1<f64>> {
        self.column(py, 1)
    }

    /// Reference-model velocity v_m (m/s).
    #[getter]
    fn v_model_m_per_s(&self, py: Python<'_>) -> Py<PyArray1<f64>> {
        self.column(py, 2)
    }

    /// Piston velocity v (m/s); the model's velocity in the model's own run.
    #[getter]
    fn v_m_per_s(&self, py: Python<'_>) -> Py<PyArray1<f64>> {
        self.column(py, 3)
    }

    /// Piston acceleration dv/dt (m/s^2).
    #[getter]
    fn a_m_per_s2(&self, py: Python<'_>) -> Py<PyArray1<f64>> {
        self.column(py, 4)
    }

    /// Load pressure P_l (Pa).
    #[getter]
    fn p_l_pa(&self, py: Python<'_>) -> Py<PyArray1<f64>> {
        self.column(py, 5)
    }

    /// Valve current i (mA), applied over the step that starts at the sample.
    #[getter]
    fn i_ma(&self, py: Python<'_>) -> Py<PyArray1<f64>> {
        self.column(py, 6)
    }

    /// Load force F_l (N).
    #[getter]
    fn f_load_n(&self, py: Python<'_>) -> Py<PyArray1<f64>> {
        self.column(py, 7)
    }

    /// Reference-model acceleration dv_m/dt (m/s^2).
    #[getter]
    fn a_model_m_per_s2(&self, py: Python<'_>) -> Py<PyArray1<f64>> {
        self.column(py, 8)
    }

    /// The velocity the controller read, v_meas (m/s): delayed, noisy and quantised in a real
    /// loop; equal to ``v_m_per_s`` in the ideal loop.
    #[getter]
    fn v_meas_m_per_s(&self, py: Python<'_>) -> Py<PyArray1<f64>> {
        self.column(py, 9)
    }

    /// The acceleration the controller read, a_meas (m/s^2); equal to ``a_m_per_s2`` in the
    /// ideal loop.
    #[getter]
    fn a_meas_m_per_s2(&self, py: Python<'_>) -> Py<PyArray1<f64>> {
        self.column(py, 10)
    }

    /// The valve spool's current-equivalent position i_s (mA); equal to ``i_ma`` for an ideal
    /// valve.
    #[getter]
    fn i_spool_ma(&self, py: Python<'_>) -> Py<PyArray1<f64>> {
        self.column(py, 11)
    }

    /// The samples as a pandas DataFrame, one column per name in :attr:`Run.columns` order
    /// (the command line's CSV, read with ``pandas.read_csv``, has the same columns).
    ///
    /// The DataFrame holds copies of the run's (read-only) arrays: changing it changes neither
    /// the run nor another DataFrame of it.
    ///
    /// Returns
    /// -------
    /// pandas.DataFrame
    ///
    /// Raises
    /// ------
    /// ImportError
    ///     When pandas is not installed (``pip install pandas``).
    ///
    /// Examples
    /// --------
    /// >>> import amfc
    /// >>> run = amfc.simulate(amfc.Scenario.from_toml("scenarios/fig4a.toml"), "pid")
    /// >>> df = run.to_pandas()
    /// >>> list(df.columns) == list(run.columns) == list(amfc.Run.COLUMNS)
    /// True
    fn to_pandas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let pandas = py.import("pandas").map_err(|e| {
            PyImportError::new_err(format!(
                "Run.to_pandas() needs pandas (pip install pandas): {e}"
            ))
        })?;
        let data = PyDict::new(py);
        for (name, column) in Sample::columns(self.real_loop).iter().zip(&self.columns) {
            data.set_item(name, column.bind(py))?;
        }
        let kwargs = PyDict::new(py);
        kwargs.set_item("copy", true)?;
        pandas.call_method("DataFrame", (data,), Some(&kwargs))
    }

    fn __len__(&self) -> usize {
        self.len
    }

    /// Equal when everything recorded is: the scenario's name, the controller, the metrics and
    /// every sample of every column, bit for bit.
    fn __eq__(&self, py: Python<'_>, other: &Bound<'_, PyRun>) -> PyResult<bool> {
        let o = other.get();
        let same_metrics = self.metrics.len() == o.metrics.len()
            && self
                .metrics
                .iter()
                .zip(&o.metrics)
                .all(|(a, b)| a.map(f64::to_bits) == b.map(f64::to_bits));
        if !(self.scenario == o.scenario
            && self.controller == o.controller
            && self.len == o.len
            && self.real_loop == o.real_loop
            && self.current_limit_ma.to_bits() == o.current_limit_ma.to_bits()
            && same_metrics)
        {
            return Ok(false);
        }
        for i in 0..self.columns.len() {
            let (a, b) = (self.values(py, i)?, o.values(py, i)?);
            if a.iter()
                .map(|x| x.to_bits())
                .ne(b.iter().map(|x| x.to_bits()))
            {
                return Ok(false);
            }
        }
        Ok(true)
    }

    /// A hash of the scenario's name, the controller, the length and the metrics, so equal runs
    /// hash alike (a run is immutable: its arrays are read-only).
    fn __hash__(&self) -> u64 {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        (&self.scenario, &self.controller, self.len).hash(&mut h);
        for m in &self.metrics {
            m.map(f64::to_bits).hash(&mut h);
        }
        h.finish()
    }

    /// Pickles as its name, controller, metrics, columns and limit: an unpickled run is equal
    /// to this one.
    #[allow(clippy::type_complexity)]
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(
        Bound<'py, PyAny>,
        (
            String,
            String,
            Bound<'py, PyDict>,
            Vec<Py<PyArray1<f64>>>,
            bool,
            f64,
        ),
    )> {
        let py = slf.py();
        let r = slf.get();
        let restore = slf.get_type().getattr("_restore")?;
        let columns = r.columns.iter().map(|c| c.clone_ref(py)).collect();
        Ok((
            restore,
            (
                r.scenario.clone(),
                r.controller.clone(),
                r.metrics(py)?,
                columns,
                r.real_loop,
                r.current_limit_ma,
            ),
        ))
    }

    /// Rebuilds a pickled run (:meth:`Run.__reduce__`); the arguments are checked.
    #[staticmethod]
    fn _restore(
        py: Python<'_>,
        scenario: String,
        controller: String,
        metrics: &Bound<'_, PyDict>,
        columns: Vec<Bound<'_, PyAny>>,
        real_loop: bool,
        current_limit_ma: f64,
    ) -> PyResult<Self> {
        if metrics.len() != Metrics::NAMES.len() {
            return Err(PyValueError::new_err(format!(
                "Run: metrics must have the {} keys of Run.metrics (got {})",
                Metrics::NAMES.len(),
                metrics.len()
            )));
        }
        let metrics = Metrics::NAMES
            .iter()
            .map(|name| match metrics.get_item(name)? {
                Some(v) => v.extract::<Option<f64>>(),
                None => Err(PyValueError::new_err(format!(
                    "Run: metrics has no {name:?}"
                ))),
            })
            .collect::<PyResult<Vec<_>>>()?;
        if columns.len() != Sample::ALL_COLUMNS.len() {
            return Err(PyValueError::new_err(format!(
                "Run: columns must hold {} arrays (got {})",
                Sample::ALL_COLUMNS.len(),
                columns.len()
            )));
        }
        let mut arrays = Vec::new();
        let mut len = None;
        for (name, column) in Sample::ALL_COLUMNS.iter().zip(&columns) {
            let values: Vec<f64> = column
                .extract::<numpy::PyReadonlyArray1<'_, f64>>()
                .map_err(|_| {
                    PyValueError::new_err(format!("Run: {name} must be a 1-D float64 array"))
                })?
                .as_array()
                .to_vec();
            if *len.get_or_insert(values.len()) != values.len() {
                return Err(PyValueError::new_err(format!(
                    "Run: {name} has {} samples, the columns before it {}",
                    values.len(),
                    len.unwrap_or(0)
                )));
            }
            arrays.push(read_only(py, values)?);
        }
        Ok(PyRun {
            scenario,
            controller,
            metrics,
            columns: arrays,
            len: len.unwrap_or(0),
            real_loop,
            current_limit_ma,
        })
    }

    /// Plots this run: :func:`amfc.plot` of it (the velocity with the command and the model,
    /// and the current with its limits, like ``amfc run --plot``).
    ///
    /// Returns
    /// -------
    /// matplotlib.figure.Figure
    ///
    /// Raises
    /// ------
    /// ImportError
    ///     When matplotlib is not installed: ``pip install amfc[plot]``.
    ///
    /// Examples
    /// --------
    /// >>> import amfc
    /// >>> fig = amfc.simulate(amfc.Scenario.paper("fig4a"), "pid").plot()
    /// >>> len(fig.axes), fig.axes[0].get_title()
    /// (2, 'fig4a: piston velocity')
    fn plot<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        slf.py().import("amfc._plot")?.call_method1("plot", (slf,))
    }

    /// The metrics as an HTML table, for notebooks.
    fn _repr_html_(&self) -> String {
        let mut html = format!(
            "<table><caption>Run of {} by {} ({} samples)</caption>\
             <thead><tr><th>metric</th><th>value</th></tr></thead><tbody>",
            escape_html(&self.scenario),
            escape_html(&self.controller),
            self.len
        );
        for (name, value) in Metrics::NAMES.iter().zip(&self.metrics) {
            let shown = value.map_or_else(
                || "none".to_string(),
                |x| amfc_core::format::significant(x, 6, -4..7),
            );
            html.push_str(&format!("<tr><td>{name}</td><td>{shown}</td></tr>"));
        }
        html.push_str("</tbody></table>");
        html
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        Ok(format!(
            "Run(scenario={}, controller={}, samples={})",
            py_repr(py, &self.scenario)?,
            py_repr(py, &self.controller)?,
            self.len
        ))
    }
}

/// Checks for Ctrl-C now and then during a run that holds no GIL, and stops the run if Python
/// has a pending signal exception.
#[derive(Default)]
struct SignalCheck {
    pending: Option<PyErr>,
}

impl Observer for SignalCheck {
    fn on_sample(&mut self, k: usize, sample: &Sample) -> amfc_core::Result<()> {
        if k > 0 && k.is_multiple_of(SIGNAL_CHECK_EVERY) {
            if let Err(e) = Python::attach(|py| py.check_signals()) {
                self.pending = Some(e);
                return Err(Error::Interrupted { t_s: sample.t_s });
            }
        }
        Ok(())
    }
}

/// Issues the AMFC design's warnings as one `amfc.DesignWarning`, the first time a run of this
/// scenario uses the design: the facts of
/// [`amfc_core::design::AmfcDesign::warning_summary`], as `amfc run` prints them once per run,
/// without those the scenario expects (`amfc.expect_warnings`, a note in the CLI: none here).
/// A design that fails is left to the run, which raises its error.
fn warn_design(py: Python<'_>, s: &PyScenario) -> PyResult<()> {
    if s.design_warned.load(Ordering::Relaxed) {
        return Ok(());
    }
    let Ok(design) = no_panic(|| Ok(s.inner.design()))? else {
        return Ok(());
    };
    if let Some(summary) = design.warning_summary(s.inner.expected_warnings()) {
        let message = format!(
            "{}: AMFC design: {summary}; details: amfc.design(scenario)[\"warnings\"]",
            s.origin
        );
        let message = CString::new(message).map_err(|e| PyValueError::new_err(e.to_string()))?;
        // A warning turned into an exception by a filter was not issued: not marked.
        PyErr::warn(py, &py.get_type::<DesignWarning>(), &message, 1)?;
    }
    s.design_warned.store(true, Ordering::Relaxed);
    Ok(())
}

/// Issues the loop check's warning for `kind`'s loop as an `amfc.DesignWarning` when its verdict
/// is unstable ([`amfc_core::scenario::Scenario::loop_warnings`]: the AMFC's fast loop for
/// `amfc`, the PID's loop for `pid`), the first time a run of this scenario uses that loop, as
/// `amfc run` prints one `warning:` line per unstable loop.
fn warn_loop(py: Python<'_>, s: &PyScenario, kind: ControllerKind) -> PyResult<()> {
    let flag = match kind {
        ControllerKind::Amfc => &s.loop_warned[0],
        ControllerKind::Pid => &s.loop_warned[1],
        _ => return Ok(()),
    };
    if flag.load(Ordering::Relaxed) {
        return Ok(());
    }
    let warnings = py.detach(|| no_panic(|| Ok(s.inner.loop_warnings(&[kind]))))?;
    let expected = s.inner.expected_warnings();
    // A warning the scenario expects (amfc.expect_warnings) is not issued, as for the design's.
    for w in warnings.into_iter().filter(|w| !expected.contains(&w.id)) {
        let message = format!(
            "{}: {}; details: amfc.design(scenario)[\"loop_check\"]",
            s.origin, w.message
        );
        let message = CString::new(message).map_err(|e| PyValueError::new_err(e.to_string()))?;
        // A warning turned into an exception by a filter was not issued: not marked.
        PyErr::warn(py, &py.get_type::<DesignWarning>(), &message, 1)?;
    }
    flag.store(true, Ordering::Relaxed);
    Ok(())
}

/// Simulates one controller on a scenario.
///
/// The run uses the scenario's plant, load, reference and time grid, exactly as
/// ``amfc run`` does. A built-in controller (a name) runs with the GIL released, so runs in
/// threads go in parallel.
///
/// Parameters
/// ----------
/// scenario : Scenario
///     The scenario to run.
/// controller : str or object, default "amfc"
///     One of ``"model"`` (the reference model's own response), ``"amfc"``, ``"hgmfc"``,
///     ``"pid"`` or ``"open_loop"`` (it need not be among ``scenario.controllers``); or your own
///     controller: any object with a method ``update(t_s, r_m_per_s, v_m_per_s, a_m_per_s2)``
///     returning the valve current in mA (an :class:`AmfcController` or :class:`PidController`
///     among them), or a callable with those arguments. It is called once per controller
///     period with the time, the command and the measured velocity and acceleration; its return
///     value is limited to the valve's ``plant.current_limit_ma`` and held over the period.
///
/// Returns
/// -------
/// Run
///     The recorded arrays (``run.t_s``, ``run.v_m_per_s``, ...) and ``run.metrics``;
///     ``run.controller`` is the name, or your controller's class name.
///
/// Warns
/// -----
/// DesignWarning
///     For ``"amfc"`` and ``"hgmfc"``, the first time a scenario is run with them: one warning
///     that states what the AMFC design's ``warnings`` (see :func:`design`) are about, as
///     ``amfc run`` prints one ``warning: ...: AMFC design: ...`` line; a warning whose id the
///     scenario's ``amfc.expect_warnings`` names (the paper's scenarios name
///     ``qtilde_not_positive_definite``) is left out. For ``"amfc"`` and ``"pid"``, the first
///     time a scenario is run with them, one more when the loop check
///     (``amfc.design(scenario)["loop_check"]``) finds that controller's loop unstable (unless
///     its id is expected): its message names the loop, the gain margin and the valve bandwidth
///     that would give 6 dB, as ``amfc run`` prints it. Silence them with
///     ``warnings.simplefilter("ignore", amfc.DesignWarning)``.
///
/// Raises
/// ------
/// ScenarioError
///     For an unknown controller name, or a design that the controller cannot use.
/// SimulationError
///     When the run diverges or its state becomes non-finite, or your controller returns NaN or
///     an infinite current (the message names the time).
/// TypeError
///     When your controller returns something that is not a number (the message names the time
///     and the value), or ``controller`` is neither a name nor a controller.
/// Exception
///     Whatever your controller raises comes out as itself; the run is abandoned.
///
/// Examples
/// --------
/// >>> import amfc
/// >>> s = amfc.Scenario.from_toml("scenarios/fig4a.toml")
/// >>> run = amfc.simulate(s, controller="amfc")
/// >>> round(run.metrics["final_velocity_m_per_s"], 7)
/// 0.0145649
/// >>> [amfc.simulate(s, c).controller for c in s.controllers]
/// ['model', 'amfc', 'pid']
/// >>> own = amfc.simulate(s, controller=amfc.AmfcController.from_scenario(s))
/// >>> own.controller, round(own.metrics["final_velocity_m_per_s"], 7)
/// ('AmfcController', 0.0145649)
#[pyfunction]
#[pyo3(signature = (scenario, controller = None))]
pub fn simulate(
    py: Python<'_>,
    scenario: &Bound<'_, PyScenario>,
    controller: Option<&Bound<'_, PyAny>>,
) -> PyResult<PyRun> {
    let name = match controller {
        None => "amfc".to_string(),
        Some(obj) => match obj.extract::<String>() {
            Ok(name) => name,
            Err(_) => return simulate_python(py, scenario.get(), obj),
        },
    };
    let kind: ControllerKind = name.parse::<ControllerKind>().py()?;
    let s = scenario.get();
    if matches!(kind, ControllerKind::Amfc | ControllerKind::Hgmfc) {
        warn_design(py, s)?;
    }
    warn_loop(py, s, kind)?;
    let (result, samples, pending) = py.detach(|| {
        no_panic(|| {
            let mut observer = (
                Every::new(s.inner.record_every(), MemoryRecorder::new()),
                SignalCheck::default(),
            );
            let result = s.inner.simulate(kind, &mut observer);
            let (every, signal) = observer;
            Ok((result, every.into_inner().samples, signal.pending))
        })
    })?;
    if let Some(interrupt) = pending {
        return Err(interrupt);
    }
    let result = result.py_run(&s.origin, kind.name())?;
    PyRun::new(py, s, kind.name().to_string(), result.metrics, &samples)
}

/// `simulate` with a Python controller, sampled with the GIL held.
fn simulate_python(py: Python<'_>, s: &PyScenario, obj: &Bound<'_, PyAny>) -> PyResult<PyRun> {
    let (mut adapter, name) = PyControllerAdapter::new(obj)?;
    let mut observer = (
        Every::new(s.inner.record_every(), MemoryRecorder::new()),
        SignalCheck::default(),
    );
    let result = no_panic(|| Ok(s.inner.simulate_with(&mut adapter, &mut observer)))?;
    if let Some(raised) = adapter.raised.take() {
        return Err(raised);
    }
    let (every, signal) = observer;
    if let Some(interrupt) = signal.pending {
        return Err(interrupt);
    }
    let metrics = result.py_run(&s.origin, &name)?;
    let samples = every.into_inner().samples;
    PyRun::new(py, s, name, metrics, &samples)
}

/// `text` with HTML's special characters escaped.
pub(crate) fn escape_html(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

impl PyRun {
    fn new(
        py: Python<'_>,
        s: &PyScenario,
        controller: String,
        metrics: Metrics,
        samples: &[Sample],
    ) -> PyResult<Self> {
        let columns = (0..Sample::ALL_COLUMNS.len())
            .map(|i| read_only(py, samples.iter().map(|x| x.all_values()[i]).collect()))
            .collect::<PyResult<_>>()?;
        Ok(PyRun {
            scenario: s.inner.name().to_string(),
            controller,
            metrics: metrics.values().to_vec(),
            columns,
            len: samples.len(),
            real_loop: !s.inner.is_ideal_loop(),
            current_limit_ma: s.inner.servo().params.current_limit_ma,
        })
    }
}
