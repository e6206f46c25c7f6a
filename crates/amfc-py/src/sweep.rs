//! `amfc.Sweep`: [`PySweep`], a newtype over core's [`Sweep`] (a base scenario, a grid and/or
//! Monte Carlo draws, expanded into cases), with the texts it was built from so that it pickles;
//! and `Sweep.run_cases`, which runs some of its cases on core's thread pool with the GIL
//! released and returns the rows as columns named like the command line's sweep CSV
//! (`case,controller,<swept keys...>,<metrics...>,error`).
//!
//! The Python function `amfc.sweep` (in `python/amfc/_sweep.py`) builds a DataFrame from these
//! columns, locally or in chunks on Dask workers.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::Duration;

use amfc_core::plausibility::describe_base_warning;
use amfc_core::scenario::{Edit, Scenario, Value};
use amfc_core::sweep::{
    check_jobs, finished_cases, read_base, Case, Cell, ColumnKind, Marginal, Row, Sweep,
};
use numpy::PyArray1;
use pyo3::exceptions::{PyIndexError, PyKeyboardInterrupt, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyList, PyTuple};

use crate::scenario::{
    absolute_base_dir, edits_arg, pickled_tables, py_repr, unpickled_tables, PickledTable,
    PyScenario, STRING_ORIGIN,
};
use crate::{no_panic, warn_scenario, IntoPyResult, SweepInterrupted};

/// What `Sweep.__reduce__` returns: `Sweep._from_texts` and its arguments.
type Reduced<'py> = (
    Bound<'py, PyAny>,
    (
        String,
        String,
        String,
        String,
        Option<String>,
        Vec<PickledTable>,
    ),
);

/// How often the thread waiting for a sweep checks for Ctrl-C.
const SIGNAL_CHECK_PERIOD: Duration = Duration::from_millis(50);

/// A validated sweep: a base scenario, a grid over scenario keys and/or Monte Carlo draws, the
/// controllers to run on every case and the metrics to keep, read from a TOML sweep file (the
/// format of ``amfc sweep``, described in docs/sweep.md).
///
/// Build one with :meth:`Sweep.from_toml` or :meth:`Sweep.from_toml_str`, and run it with
/// :func:`amfc.sweep`. A Sweep is immutable, validated when it is built (with the command line's
/// checks and messages), and pickles, so it can be sent to worker processes.
///
/// Examples
/// --------
/// >>> import amfc
/// >>> sw = amfc.Sweep.from_toml("scenarios/sweep_load_theta.toml")
/// >>> sw.case_count, sw.swept_keys, sw.controllers
/// (117, ['load.coefficient', 'amfc.theta'], ['amfc', 'pid'])
#[pyclass(module = "amfc", name = "Sweep", frozen)]
#[derive(Debug)]
pub struct PySweep {
    /// The core sweep.
    pub inner: Sweep,
    /// Where it came from: the sweep file's path as given, or `<string>`.
    pub origin: String,
    /// The sweep file's text, kept for pickling.
    text: String,
    /// The cases, expanded once on first use.
    cases: OnceLock<Vec<Case>>,
}

impl From<PySweep> for Sweep {
    fn from(s: PySweep) -> Self {
        s.inner
    }
}

impl PySweep {
    fn new(inner: Sweep, origin: String, text: String) -> Self {
        PySweep {
            inner,
            origin,
            text,
            cases: OnceLock::new(),
        }
    }

    /// Parses `text` from `origin`, reading the base scenario relative to `dir`.
    fn parse(text: String, origin: String, dir: &Path, edits: &[Edit]) -> PyResult<Self> {
        let inner = no_panic(|| {
            Sweep::parse_edited(&text, |base| read_base(dir, base), edits).py_at(&origin)
        })?;
        // The base scenario's plausibility warnings, once (as `amfc sweep` prints them).
        let messages = inner
            .base
            .warnings()
            .iter()
            .map(|w| describe_base_warning(&origin, inner.base.name(), w))
            .collect::<Vec<_>>();
        Python::attach(|py| warn_scenario(py, messages))?;
        Ok(PySweep::new(inner, origin, text))
    }

    /// The expanded cases, in case order.
    pub fn all_cases(&self) -> &[Case] {
        self.cases.get_or_init(|| self.inner.cases())
    }

    /// The column names of the command line's sweep CSV.
    fn column_names(&self) -> Vec<&str> {
        let mut names = vec!["case", "controller"];
        names.extend(self.inner.swept_keys());
        names.extend(self.inner.metrics.iter().copied());
        names.push("error");
        names
    }
}

/// The `jobs` argument as a thread count, checked as the command line's `--jobs`
/// ([`check_jobs`]: 0 for one per core, otherwise 1 to 1024): an int (a Python int or a numpy
/// integer, not a bool, a float or a str), else TypeError; out of range, ValueError.
pub fn jobs_arg(jobs: &Bound<'_, PyAny>) -> PyResult<usize> {
    let is_int = !jobs.is_instance_of::<PyBool>()
        && jobs.hasattr("__index__")?
        && !jobs.is_instance_of::<PyFloat>();
    if !is_int {
        return Err(PyTypeError::new_err(format!(
            "jobs must be an int (got {}, a {})",
            jobs.repr()?,
            jobs.get_type().name()?
        )));
    }
    // Beyond 64 bits: out of range all the same.
    let n = jobs
        .call_method0("__index__")?
        .extract::<i64>()
        .unwrap_or(i64::MAX);
    check_jobs(n).map_err(|e| PyValueError::new_err(e.to_string()))
}

/// Checks a `jobs` argument as ``amfc sweep --jobs`` does and returns it (for :func:`sweep`).
#[pyfunction]
#[pyo3(name = "_check_jobs")]
pub fn check_jobs_py(jobs: &Bound<'_, PyAny>) -> PyResult<usize> {
    jobs_arg(jobs)
}

/// A TOML value as the Python value a scenario file's key would read as.
fn value_to_py<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::Float(x) => x.into_pyobject(py)?.into_any(),
        Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        Value::Boolean(b) => b.into_pyobject(py)?.to_owned().into_any(),
        Value::String(s) => s.into_pyobject(py)?.into_any(),
        Value::Array(items) => {
            let list = PyList::empty(py);
            for item in items {
                list.append(value_to_py(py, item)?)?;
            }
            list.into_any()
        }
        Value::Table(t) => {
            let d = PyDict::new(py);
            for (k, item) in t {
                d.set_item(k, value_to_py(py, item)?)?;
            }
            d.into_any()
        }
        other => other.to_string().into_pyobject(py)?.into_any(),
    })
}

/// The rows of the cases that ran, and the exception a signal handler raised meanwhile (Ctrl-C's
/// KeyboardInterrupt), if one did.
struct Ran {
    rows: Vec<Row>,
    pending: Option<PyErr>,
}

impl Ran {
    /// `result`, built from [`Ran::rows`], is what the call returns, unless a signal handler
    /// raised: a KeyboardInterrupt becomes [`SweepInterrupted`] carrying `result` (the finished
    /// cases', as `amfc sweep` writes their rows on Ctrl-C), any other exception is raised as it
    /// is. `cases` is how many cases the call was to run; `where_` says where the result is.
    fn finish(
        self,
        py: Python<'_>,
        cases: usize,
        result: &Bound<'_, PyAny>,
        where_: &str,
    ) -> PyResult<()> {
        let Some(err) = self.pending else {
            return Ok(());
        };
        if !err.is_instance_of::<PyKeyboardInterrupt>(py) {
            return Err(err);
        }
        let finished = finished_cases(&self.rows);
        let interrupted = SweepInterrupted::new_err(format!(
            "interrupted: {finished} of {cases} cases finished; {where_} .result",
        ));
        let value = interrupted.value(py);
        value.setattr("result", result)?;
        value.setattr("finished", finished)?;
        value.setattr("case_count", cases)?;
        Err(interrupted)
    }
}

/// Runs `cases` on core's thread pool with the GIL released, while this thread checks for
/// Ctrl-C every [`SIGNAL_CHECK_PERIOD`] (core's [`Sweep::run_watched`]). On Ctrl-C no further
/// case starts; the running ones finish, and their rows come back with the signal's exception
/// ([`Ran::finish`] decides what to raise).
fn run_interruptibly(py: Python<'_>, sweep: &Sweep, cases: &[Case], jobs: usize) -> PyResult<Ran> {
    let (rows, pending) = py.detach(|| {
        no_panic(|| {
            let mut pending = None;
            let rows = sweep.run_watched(cases, jobs, SIGNAL_CHECK_PERIOD, |_| {
                if let Err(e) = Python::attach(|py| py.check_signals()) {
                    pending = Some(e);
                }
                pending.is_some()
            });
            Ok((rows, pending))
        })
    })?;
    // An input error (AMFC_SIMD's value) is a ScenarioError, a failed run a SimulationError,
    // each with core's message, as the command line prints it.
    let rows = rows.py()?;
    Ok(Ran { rows, pending })
}

#[pymethods]
impl PySweep {
    /// Reads and validates a sweep file and its base scenario.
    ///
    /// Parameters
    /// ----------
    /// path : str or os.PathLike
    ///     The TOML sweep file; its ``base`` scenario is read relative to the file's directory.
    /// overrides : dict of str to value, optional
    ///     Keys of the base scenario to change first, like the command line's
    ///     ``amfc sweep --set key.path=value`` (see :meth:`Scenario.with_overrides`).
    ///
    /// Returns
    /// -------
    /// Sweep
    ///
    /// Raises
    /// ------
    /// ScenarioError
    ///     When the sweep file or its base scenario cannot be read or is invalid; the message
    ///     names the sweep file as given, like the command line's
    ///     (``sweep.toml: grid.plant.mas_kg: plant.mas_kg: unknown field ...``).
    /// TypeError
    ///     When an override value cannot be a scenario value.
    /// ValueError
    ///     When an override int does not fit in 64 bits.
    ///
    /// Warns
    /// -----
    /// ScenarioWarning
    ///     Once for each plausibility warning of the base scenario, as ``amfc sweep`` prints them.
    ///
    /// Examples
    /// --------
    /// >>> import amfc
    /// >>> sw = amfc.Sweep.from_toml("scenarios/sweep_monte_carlo.toml")
    /// >>> sw.case_count, sw.swept_keys[0]
    /// (1000, 'plant.mass_kg')
    /// >>> amfc.Sweep.from_toml("scenarios/sweep_load_theta.toml",
    /// ...                      overrides={"load.exponent": 1.5}).case_count
    /// 117
    #[staticmethod]
    #[pyo3(signature = (path, overrides = None))]
    fn from_toml(path: PathBuf, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let origin = path.display().to_string();
        let overrides = edits_arg(&origin, overrides)?;
        let text = amfc_core::files::read_text(&path, "sweep file").py_at(&origin)?;
        let dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        PySweep::parse(text, origin, &dir, &overrides)
    }

    /// Parses and validates a sweep from TOML text.
    ///
    /// Parameters
    /// ----------
    /// text : str
    ///     The sweep, as in a file.
    /// base_dir : str or os.PathLike, default "."
    ///     The directory its ``base`` scenario path is relative to.
    /// overrides : dict of str to value, optional
    ///     Keys of the base scenario to change first, as in :meth:`Sweep.from_toml`.
    ///
    /// Returns
    /// -------
    /// Sweep
    ///
    /// Raises
    /// ------
    /// ScenarioError
    ///     When the text or its base scenario is invalid; the message starts with ``<string>``.
    /// TypeError, ValueError
    ///     As for :meth:`Sweep.from_toml`'s overrides.
    ///
    /// Warns
    /// -----
    /// ScenarioWarning
    ///     Once for each plausibility warning of the base scenario, as ``amfc sweep`` prints them.
    ///
    /// Examples
    /// --------
    /// >>> import amfc
    /// >>> text = '''
    /// ... base = "fig4a.toml"
    /// ... controllers = ["pid"]
    /// ... [grid]
    /// ... "plant.mass_kg" = { linspace = [40.0, 60.0], num = 3 }
    /// ... '''
    /// >>> sw = amfc.Sweep.from_toml_str(text, base_dir="scenarios")
    /// >>> sw.cases()
    /// [{'plant.mass_kg': 40.0}, {'plant.mass_kg': 50.0}, {'plant.mass_kg': 60.0}]
    #[staticmethod]
    #[pyo3(
        signature = (text, base_dir = PathBuf::from("."), overrides = None),
        text_signature = "(text, base_dir='.', overrides=None)"
    )]
    fn from_toml_str(
        text: String,
        base_dir: PathBuf,
        overrides: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let overrides = edits_arg(STRING_ORIGIN, overrides)?;
        PySweep::parse(text, STRING_ORIGIN.to_string(), &base_dir, &overrides)
    }

    /// Rebuilds a pickled sweep from its text and its base scenario's text (with any
    /// overrides already applied), without reading the sweep or base file; `base_dir` is where
    /// the base's table files are, if it names any, and `tables` the points it read from them
    /// (so they are not read again).
    #[staticmethod]
    #[pyo3(signature = (text, base_text, base_name, origin, base_dir = None, tables = None))]
    fn _from_texts(
        text: String,
        base_text: String,
        base_name: String,
        origin: String,
        base_dir: Option<std::path::PathBuf>,
        tables: Option<Vec<PickledTable>>,
    ) -> PyResult<Self> {
        let tables = unpickled_tables(&origin, tables.unwrap_or_default())?;
        let inner = no_panic(|| {
            Sweep::parse_with_base(&text, |_| {
                Scenario::parse_with_tables(&base_text, &base_name, base_dir.as_deref(), &tables)
            })
            .py_at(&origin)
        })?;
        Ok(PySweep::new(inner, origin, text))
    }

    /// The swept scenario keys, in column order: the grid axes (first the slowest), then the
    /// Monte Carlo parameters.
    #[getter]
    fn swept_keys(&self) -> Vec<&str> {
        self.inner.swept_keys()
    }

    /// The controllers run on every case (``"amfc"``, ``"pid"``, ...), in column order.
    #[getter]
    fn controllers(&self) -> Vec<&'static str> {
        self.inner.controllers.iter().map(|k| k.name()).collect()
    }

    /// The metrics kept, in column order (a subset of :attr:`Run.metrics`' keys).
    #[getter]
    fn metrics(&self) -> Vec<&'static str> {
        self.inner.metrics.clone()
    }

    /// Number of cases: grid points times Monte Carlo draws (each case runs every controller).
    #[getter]
    fn case_count(&self) -> usize {
        self.inner.case_count()
    }

    /// The result's column names, those of the command line's sweep CSV:
    /// ``case``, ``controller``, the swept keys, the metrics, ``error``.
    #[getter]
    fn columns<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        PyTuple::new(py, self.column_names())
    }

    /// The base scenario, with the sweep's controllers and any overrides applied.
    #[getter]
    fn base(&self) -> PyScenario {
        PyScenario::new(self.inner.base.clone(), self.origin.clone())
    }

    /// Where the sweep came from: the sweep file's path as given, or ``"<string>"``.
    #[getter]
    fn origin(&self) -> &str {
        &self.origin
    }

    /// The cases, in case order: for each, the swept keys and their values.
    ///
    /// Returns
    /// -------
    /// list of dict of str to value
    ///     Case ``i`` is ``cases()[i]``; ``base.with_overrides(cases()[i])`` is its scenario.
    ///
    /// Examples
    /// --------
    /// >>> import amfc
    /// >>> sw = amfc.Sweep.from_toml("scenarios/sweep_load_theta.toml")
    /// >>> sw.cases()[10]
    /// {'load.coefficient': 1000000.0, 'amfc.theta': 31.622776601683793}
    fn cases<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for case in self.all_cases() {
            let d = PyDict::new(py);
            for o in &case.overrides {
                d.set_item(&o.path, value_to_py(py, &o.value)?)?;
            }
            list.append(d)?;
        }
        Ok(list)
    }

    /// Runs some of the cases and returns their rows as columns (the low-level step of
    /// :func:`amfc.sweep`, which is what to call).
    ///
    /// The cases run on ``jobs`` threads with the GIL released. Ctrl-C stops starting cases;
    /// the running ones finish, and :class:`SweepInterrupted` (a KeyboardInterrupt) is raised
    /// with their columns as its ``result``.
    ///
    /// Parameters
    /// ----------
    /// indices : sequence of int
    ///     Case numbers, 0 <= i < :attr:`case_count`; rows come in this order.
    /// jobs : int, default 0
    ///     Worker threads: 1 to 1024, or 0 for one per core (the command line's ``--jobs``).
    ///
    /// Returns
    /// -------
    /// dict of str to numpy.ndarray
    ///     One array per name of :attr:`columns`, one entry per row (case and controller):
    ///     ``case`` int64; ``controller`` object (str); each swept key int64, float64 or
    ///     object, by its values; each metric float64, NaN where the metric does not exist or
    ///     the case failed; ``error`` object, None or the failed case's message.
    ///
    /// Raises
    /// ------
    /// IndexError
    ///     For a case number out of range (negative numbers too: they do not count from the end).
    /// TypeError
    ///     When ``jobs`` is not an int (``"2"``, ``2.0`` and ``True`` are refused).
    /// ValueError
    ///     When ``jobs`` is negative or more than 1024.
    /// SweepInterrupted
    ///     On Ctrl-C (a KeyboardInterrupt): ``result`` holds the columns of the rows of the
    ///     cases that finished (in the order asked; those never started have none),
    ///     ``finished`` their number, ``case_count`` ``len(indices)``.
    ///
    /// Examples
    /// --------
    /// >>> import amfc
    /// >>> sw = amfc.Sweep.from_toml("scenarios/sweep_load_theta.toml")
    /// >>> cols = sw.run_cases([0, 116], jobs=1)
    /// >>> cols["case"].tolist(), cols["controller"].tolist()
    /// ([0, 0, 116, 116], ['amfc', 'pid', 'amfc', 'pid'])
    /// >>> cols["load.coefficient"].tolist()
    /// [0.0, 0.0, 12000000.0, 12000000.0]
    // `jobs` is taken as any object so that an int out of range is a ValueError, not pyo3's
    // OverflowError; None (not in the signature users see) is the default.
    #[pyo3(signature = (indices, jobs = None), text_signature = "(self, indices, jobs=0)")]
    fn run_cases<'py>(
        &self,
        py: Python<'py>,
        indices: Vec<i64>,
        jobs: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let jobs = jobs.map_or(Ok(0), jobs_arg)?;
        // Each case on its own (core's `Sweep::case`), so a chunk of a huge sweep costs only its
        // own cases' memory.
        let n = self.inner.case_count();
        let cases = indices
            .iter()
            .map(|&i| {
                usize::try_from(i)
                    .ok()
                    .filter(|&i| i < n)
                    .map(|i| self.inner.case(i))
                    .ok_or_else(|| {
                        PyIndexError::new_err(format!(
                            "case {i} is out of range: the sweep has {n} cases"
                        ))
                    })
            })
            .collect::<PyResult<Vec<Case>>>()?;
        let ran = run_interruptibly(py, &self.inner, &cases, jobs)?;
        let out = PyDict::new(py);
        for (name, column) in columns(&self.inner, &cases, &ran.rows) {
            out.set_item(name, column.into_py(py)?)?;
        }
        ran.finish(py, cases.len(), &out, "the columns of their rows are in")?;
        Ok(out)
    }

    /// Runs every case and returns the heat map's data: one metric of one controller over two
    /// grid axes, each cell the mean over the cases at its two grid values (the other axes and
    /// the Monte Carlo draws), as ``amfc sweep --plot`` draws it (core's ``Marginal``). Only one
    /// accumulator per cell is kept, not the rows.
    ///
    /// Parameters
    /// ----------
    /// x, y : str, optional
    ///     Grid axes (swept keys of ``[grid]``); default the first two.
    /// metric : str, default "ss_error_pct"
    ///     One of :attr:`metrics`.
    /// controller : str, optional
    ///     One of :attr:`controllers`; default the first.
    /// jobs : int, default 0
    ///     Worker threads, as for :meth:`run_cases`.
    ///
    /// Returns
    /// -------
    /// dict
    ///     ``metric``, ``controller``, ``x`` and ``y`` (dicts: ``key``, ``values``; an axis of
    ///     more than 200 values is drawn in 200 cells at most, each over ``per_cell``
    ///     consecutive grid values, ``values`` then holding each cell's middle),
    ///     ``cases_per_cell``, ``cells`` (an array of shape (len(y values), len(x values)), NaN
    ///     where a cell has no value) and ``status`` (the same shape: ``"value"``,
    ///     ``"no_value"``, ``"failed"`` or ``"not_run"``).
    ///
    /// Raises
    /// ------
    /// ScenarioError
    ///     When the sweep has fewer than two grid axes, or an argument names something it does
    ///     not sweep or keep.
    /// SweepInterrupted
    ///     On Ctrl-C (a KeyboardInterrupt): ``result`` is the marginal of the cases that
    ///     finished, the others' cells ``"not_run"``.
    ///
    /// Examples
    /// --------
    /// >>> import amfc
    /// >>> sw = amfc.Sweep.from_toml("scenarios/sweep_load_theta.toml")
    /// >>> m = sw.marginal(metric="ss_error_pct", controller="amfc", jobs=2)
    /// >>> m["cells"].shape == (len(m["y"]["values"]), len(m["x"]["values"]))
    /// True
    #[pyo3(
        signature = (x = None, y = None, metric = "ss_error_pct", controller = None, jobs = None),
        text_signature = "(self, x=None, y=None, metric='ss_error_pct', controller=None, jobs=0)"
    )]
    fn marginal<'py>(
        &self,
        py: Python<'py>,
        x: Option<&str>,
        y: Option<&str>,
        metric: &str,
        controller: Option<&str>,
        jobs: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let jobs = jobs.map_or(Ok(0), jobs_arg)?;
        let sweep = &self.inner;
        let axis = |name: Option<&str>, default: usize| -> amfc_core::Result<usize> {
            match name {
                None => Ok(default),
                Some(key) => sweep
                    .axes
                    .iter()
                    .position(|a| a.path == key)
                    .ok_or_else(|| {
                        amfc_core::Error::parse(format!("{key}: not a [grid] axis of the sweep"))
                    }),
            }
        };
        let ix = axis(x, 0).py_at(&self.origin)?;
        let iy = axis(y, if ix == 1 { 0 } else { 1 }).py_at(&self.origin)?;
        let kind = match controller {
            None => sweep.controllers[0],
            Some(name) => name.parse().py_at(&self.origin)?,
        };
        let mut map = Marginal::new(sweep, ix, iy, metric, kind).py_at(&self.origin)?;
        let ran = run_interruptibly(py, sweep, self.all_cases(), jobs)?;
        for row in &ran.rows {
            map.add(row);
        }
        let out = crate::report::serialized_to_py(py, &map)?;
        ran.finish(
            py,
            self.all_cases().len(),
            &out,
            "the marginal of their rows (the others \"not_run\") is in",
        )?;
        Ok(out)
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        Ok(format!(
            "Sweep(origin={}, cases={}, controllers={}, swept_keys={})",
            py_repr(py, &self.origin)?,
            self.inner.case_count(),
            PyList::new(py, self.controllers())?.repr()?,
            PyList::new(py, self.swept_keys())?.repr()?,
        ))
    }

    /// Pickles as the sweep file's text, its base scenario's text (overrides applied) and the
    /// points of the base's table files, so a sweep can be sent to worker processes that cannot
    /// read its files.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Reduced<'py>> {
        let rebuild = slf.get_type().getattr("_from_texts")?;
        let s = slf.get();
        Ok((
            rebuild,
            (
                s.text.clone(),
                s.inner.base.source_toml(),
                s.inner.base.name().to_string(),
                s.origin.clone(),
                absolute_base_dir(&s.inner.base),
                pickled_tables(&s.inner.base),
            ),
        ))
    }
}

/// One result column, before it becomes a numpy array.
#[derive(Debug, Clone, PartialEq)]
pub enum Column<'a> {
    /// int64: the case numbers, and swept keys whose values are all integers.
    Int(Vec<i64>),
    /// float64: the metrics (NaN where a CSV cell is empty), and numeric swept keys.
    Float(Vec<f64>),
    /// object, str or None: the controllers and the errors.
    Text(Vec<Option<&'a str>>),
    /// object, the Python value of each: swept keys with strings, booleans or arrays.
    Cells(Vec<Cell<'a>>),
}

impl Column<'_> {
    fn into_py<'py>(self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let objects = |v: Vec<Py<PyAny>>| PyArray1::from_vec(py, v).into_any();
        Ok(match self {
            Column::Int(v) => PyArray1::from_vec(py, v).into_any(),
            Column::Float(v) => PyArray1::from_vec(py, v).into_any(),
            Column::Text(v) => objects(
                v.into_iter()
                    .map(|t| match t {
                        Some(t) => pyo3::types::PyString::new(py, t).into_any().unbind(),
                        None => py.None(),
                    })
                    .collect(),
            ),
            Column::Cells(v) => objects(
                v.into_iter()
                    .map(|c| {
                        Ok(match c {
                            Cell::Value(x) => value_to_py(py, x)?.unbind(),
                            Cell::Text(t) => pyo3::types::PyString::new(py, t).into_any().unbind(),
                            Cell::Int(i) => i.into_pyobject(py)?.into_any().unbind(),
                            Cell::Float(x) => x.into_pyobject(py)?.into_any().unbind(),
                            Cell::Empty => py.None(),
                        })
                    })
                    .collect::<PyResult<_>>()?,
            ),
        })
    }
}

/// The rows as columns, from core's sweep table: named and ordered like the command line's
/// sweep CSV (`case,controller,<swept keys...>,<metrics...>,error`) and typed by
/// [`Sweep::column_kinds`], so every chunk of a sweep gives the same dtypes; an empty cell is
/// NaN in a float column and None elsewhere. `cases` holds the case of every row (each
/// [`Row::case`] is one of their indices).
pub fn columns<'a>(
    sweep: &'a Sweep,
    cases: &'a [Case],
    rows: &'a [Row],
) -> Vec<(&'a str, Column<'a>)> {
    let by_index: std::collections::HashMap<usize, &Case> =
        cases.iter().map(|c| (c.index, c)).collect();
    let cells: Vec<Vec<Cell<'a>>> = rows
        .iter()
        .filter_map(|r| by_index.get(&r.case).map(|c| sweep.cells(c, r)))
        .collect();
    sweep
        .columns()
        .into_iter()
        .zip(sweep.column_kinds())
        .enumerate()
        .map(|(j, (name, kind))| {
            let column = cells.iter().map(|row| row[j]);
            let column = match kind {
                ColumnKind::Int => Column::Int(
                    column
                        .map(|c| match c {
                            Cell::Int(i) => i,
                            _ => 0,
                        })
                        .collect(),
                ),
                ColumnKind::Float => Column::Float(
                    column
                        .map(|c| match c {
                            Cell::Float(x) => x,
                            Cell::Int(i) => i as f64,
                            _ => f64::NAN,
                        })
                        .collect(),
                ),
                ColumnKind::Text => Column::Text(
                    column
                        .map(|c| match c {
                            Cell::Text(t) => Some(t),
                            _ => None,
                        })
                        .collect(),
                ),
                ColumnKind::Value => Column::Cells(column.collect()),
            };
            (name, column)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ScenarioError;
    use amfc_core::scenario::Override;
    use std::sync::atomic::AtomicBool;

    fn scenarios() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios")
    }

    const GRID: &str = r#"
base = "fig4a.toml"
controllers = ["pid"]
metrics = ["final_velocity_m_per_s", "rise_time_ms"]
[grid]
"plant.mass_kg" = { values = [53.4, -1.0] }
"simulation.record_every" = { values = [1, 2] }
"simulation.duration_s" = { values = [0.005] }
"#;

    #[test]
    fn rows_become_the_csv_columns() {
        let s = PySweep::parse(GRID.into(), "g.toml".into(), &scenarios(), &[]).unwrap();
        assert_eq!(
            s.column_names(),
            [
                "case",
                "controller",
                "plant.mass_kg",
                "simulation.record_every",
                "simulation.duration_s",
                "final_velocity_m_per_s",
                "rise_time_ms",
                "error"
            ]
        );
        assert_eq!(
            s.inner.column_kinds()[2..5],
            [ColumnKind::Float, ColumnKind::Int, ColumnKind::Float]
        );
        let all = s.all_cases();
        let picked = [all[3].clone(), all[0].clone()];
        let never = AtomicBool::new(false);
        let rows = s.inner.run(&picked, 1, &never, &|_, _| {}).unwrap();
        let cols = columns(&s.inner, all, &rows);
        let names: Vec<&str> = cols.iter().map(|(n, _)| *n).collect();
        assert_eq!(names, s.column_names());
        let col = |name: &str| cols.iter().find(|(n, _)| *n == name).unwrap().1.clone();
        assert_eq!(col("case"), Column::Int(vec![3, 0]));
        assert_eq!(col("controller"), Column::Text(vec![Some("pid"); 2]));
        assert_eq!(col("plant.mass_kg"), Column::Float(vec![-1.0, 53.4]));
        assert_eq!(col("simulation.record_every"), Column::Int(vec![2, 1]));
        assert_eq!(
            col("error"),
            Column::Text(vec![
                Some("plant.mass_kg must be finite and > 0 (got -1)"),
                None
            ])
        );
        let Column::Float(v) = col("final_velocity_m_per_s") else {
            panic!("a float column")
        };
        assert!(v[0].is_nan() && v[1] > 0.0);
        // A 5 ms PID run does not rise: no rise time, NaN like the CSV's empty cell.
        let Column::Float(rise) = col("rise_time_ms") else {
            panic!("a float column")
        };
        assert!(rise[1].is_nan());
        let strings = PySweep::parse(
            GRID.replace(
                "\"simulation.duration_s\" = { values = [0.005] }",
                "\"simulation.sampling\" = { values = [\"held\"] }",
            ),
            "g.toml".into(),
            &scenarios(),
            &[],
        )
        .unwrap();
        assert_eq!(strings.inner.column_kinds()[4], ColumnKind::Value);
    }

    #[test]
    fn out_of_range_case_numbers_are_an_index_error() {
        Python::initialize();
        Python::attach(|py| {
            let s = PySweep::parse(GRID.into(), "g.toml".into(), &scenarios(), &[]).unwrap();
            let one = 1i64.into_pyobject(py).unwrap().into_any();
            let err = s.run_cases(py, vec![4], Some(&one)).unwrap_err();
            assert!(err.is_instance_of::<PyIndexError>(py));
            assert_eq!(
                err.value(py).to_string(),
                "case 4 is out of range: the sweep has 4 cases"
            );
            for bad in ["-1", "1025", "2**70"] {
                let jobs = py
                    .eval(&std::ffi::CString::new(bad).unwrap(), None, None)
                    .unwrap();
                let err = s.run_cases(py, vec![0], Some(&jobs)).unwrap_err();
                assert!(err.is_instance_of::<PyValueError>(py), "{bad}");
                assert!(err
                    .value(py)
                    .to_string()
                    .starts_with("jobs must be 0 (one per core) or 1 to 1024 (got "));
            }
            // Ints only, as the command line's --jobs: not a str, a float or a bool.
            for bad in ["'2'", "2.0", "True"] {
                let jobs = py
                    .eval(&std::ffi::CString::new(bad).unwrap(), None, None)
                    .unwrap();
                let err = s.run_cases(py, vec![0], Some(&jobs)).unwrap_err();
                assert!(err.is_instance_of::<PyTypeError>(py), "{bad}");
                assert!(err
                    .value(py)
                    .to_string()
                    .starts_with("jobs must be an int (got "));
            }
        });
    }

    #[test]
    fn errors_name_the_sweep_file_like_the_cli() {
        Python::initialize();
        Python::attach(|py| {
            let bad = GRID.replace("plant.mass_kg\"", "plant.mas_kg\"");
            let err = PySweep::parse(bad, "g.toml".into(), &scenarios(), &[]).unwrap_err();
            assert!(err.is_instance_of::<ScenarioError>(py));
            assert!(err
                .value(py)
                .to_string()
                .starts_with("g.toml: grid.plant.mas_kg: plant.mas_kg: unknown field `mas_kg`"));
            let missing = GRID.replace("fig4a.toml", "nope.toml");
            let err = PySweep::parse(missing, "g.toml".into(), &scenarios(), &[]).unwrap_err();
            let msg = err.value(py).to_string();
            assert!(
                msg.starts_with("g.toml: base: cannot read scenario "),
                "{msg}"
            );
            let err = PySweep::from_toml(PathBuf::from("no/such.toml"), None).unwrap_err();
            assert!(err
                .value(py)
                .to_string()
                .starts_with("no/such.toml: cannot read sweep file: "));
        });
    }

    #[test]
    fn a_sweep_rebuilt_from_its_texts_gives_the_same_cases() {
        let s = PySweep::parse(
            std::fs::read_to_string(scenarios().join("sweep_monte_carlo.toml")).unwrap(),
            "mc.toml".into(),
            &scenarios(),
            &[Edit::Set(Override::parse("load.exponent=1.5").unwrap())],
        )
        .unwrap();
        let again = PySweep::_from_texts(
            s.text.clone(),
            s.inner.base.source_toml(),
            s.inner.base.name().to_string(),
            s.origin.clone(),
            None,
            None,
        )
        .unwrap();
        assert_eq!(again.all_cases(), s.all_cases());
        assert_eq!(again.inner.base.to_toml(), s.inner.base.to_toml());
        assert!(again.inner.base.to_toml().contains("exponent = 1.5"));
    }
}
