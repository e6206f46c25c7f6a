//! `amfc.Scenario`: [`PyScenario`], a newtype over [`Scenario`] that also keeps the scenario's
//! origin (the path as given, or `<string>`), so that its errors read like the CLI's; and
//! [`to_toml_value`], which turns Python override values into TOML values (types only: core
//! type-checks and validates them like a file's).

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use amfc_core::scenario::{Edit, Override, Scenario, TableFile, Value};
use amfc_core::table::{TableKeys, TimeTable};
use amfc_core::Error;
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

use crate::{no_panic, warn_scenario, IntoPyResult};

/// The origin of a scenario parsed from a string, as it appears in messages.
pub const STRING_ORIGIN: &str = "<string>";

/// The origin of a scenario built from a dict (`Scenario.from_dict`).
pub const DICT_ORIGIN: &str = "<dict>";

/// A validated scenario: the servo, its load, the reference, the reference model, the controller
/// settings and the time grid, read from a TOML scenario file.
///
/// Build one with :meth:`Scenario.from_toml` or :meth:`Scenario.from_toml_str`; change it with
/// :meth:`Scenario.with_overrides`. A Scenario is immutable and is validated when it is built,
/// with the same checks and messages as the ``amfc`` command line.
///
/// Examples
/// --------
/// >>> import amfc
/// >>> s = amfc.Scenario.from_toml("scenarios/fig4a.toml")
/// >>> s.name, s.controllers
/// ('fig4a', ['model', 'amfc', 'pid'])
#[pyclass(module = "amfc", name = "Scenario", frozen)]
#[derive(Debug)]
pub struct PyScenario {
    /// The core scenario.
    pub inner: Scenario,
    /// Where it came from: the path as given, or `<string>`.
    pub origin: String,
    /// Whether `simulate` has issued this scenario's design warning: once per scenario.
    pub design_warned: AtomicBool,
    /// Whether `simulate` has issued the loop check's warning of the AMFC's fast loop, and of
    /// the PID's loop: once per scenario each.
    pub loop_warned: [AtomicBool; 2],
}

impl PyScenario {
    /// A scenario from `origin` that has not warned yet.
    pub fn new(inner: Scenario, origin: impl Into<String>) -> Self {
        PyScenario {
            inner,
            origin: origin.into(),
            design_warned: AtomicBool::new(false),
            loop_warned: [AtomicBool::new(false), AtomicBool::new(false)],
        }
    }
}

impl Clone for PyScenario {
    /// The same scenario, which has not warned yet.
    fn clone(&self) -> Self {
        PyScenario::new(self.inner.clone(), self.origin.clone())
    }
}

impl From<PyScenario> for Scenario {
    fn from(s: PyScenario) -> Self {
        s.inner
    }
}

#[pymethods]
impl PyScenario {
    /// Reads and validates a scenario file.
    ///
    /// Parameters
    /// ----------
    /// path : str or os.PathLike
    ///     The TOML file. Without a ``name`` key, the scenario is named after the file's stem.
    ///     Its table files (``reference.file``, ``load.file``, ``load.external_force.file``)
    ///     are read relative to the file's directory.
    ///
    /// Returns
    /// -------
    /// Scenario
    ///
    /// Raises
    /// ------
    /// ScenarioError
    ///     When the file cannot be read or is not a valid scenario; the message names the file
    ///     as given, like the command line's (``path:line:column: ...`` for a syntax error,
    ///     ``path: plant.mass_kg must be finite and > 0 (got -1)`` for a bad value).
    ///
    /// Warns
    /// -----
    /// ScenarioWarning
    ///     Once for each plausibility warning of the scenario (see :attr:`Scenario.warnings`), as
    ///     ``amfc check`` prints them on stderr.
    ///
    /// Examples
    /// --------
    /// >>> import amfc
    /// >>> amfc.Scenario.from_toml("scenarios/fig4a.toml").name
    /// 'fig4a'
    #[staticmethod]
    fn from_toml(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let origin = path.display().to_string();
        let text = amfc_core::files::read_text(&path, "scenario").py_at(&origin)?;
        let stem = path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("scenario");
        let inner =
            no_panic(|| Scenario::parse_in(&text, stem, &[], path.parent()).py_at(&origin))?;
        PyScenario::new(inner, origin).warned(py)
    }

    /// Parses and validates a scenario from TOML text.
    ///
    /// Parameters
    /// ----------
    /// text : str
    ///     The scenario, as in a file. Without a ``name`` key it is named ``"scenario"``.
    /// base_dir : str or os.PathLike, optional
    ///     The directory its table files are relative to (default: the current directory).
    ///
    /// Returns
    /// -------
    /// Scenario
    ///
    /// Raises
    /// ------
    /// ScenarioError
    ///     When the text is not a valid scenario; the message starts with ``<string>``.
    ///
    /// Warns
    /// -----
    /// ScenarioWarning
    ///     Once for each plausibility warning of the scenario (see :attr:`Scenario.warnings`), as
    ///     ``amfc check`` prints them on stderr.
    ///
    /// Examples
    /// --------
    /// >>> import amfc
    /// >>> text = amfc.Scenario.from_toml("scenarios/fig4a.toml").to_toml()
    /// >>> amfc.Scenario.from_toml_str(text).name
    /// 'fig4a'
    #[staticmethod]
    #[pyo3(signature = (text, base_dir = None))]
    fn from_toml_str(py: Python<'_>, text: &str, base_dir: Option<PathBuf>) -> PyResult<Self> {
        let inner = no_panic(|| {
            Scenario::parse_in(text, "scenario", &[], base_dir.as_deref()).py_at(STRING_ORIGIN)
        })?;
        PyScenario::new(inner, STRING_ORIGIN).warned(py)
    }

    /// One of the paper's scenarios, built into the module: no file needed.
    ///
    /// Parameters
    /// ----------
    /// name : str
    ///     ``"fig4a"``, ``"fig4b"``, ``"fig4c"`` (Fig. 4 of the paper: the step response at
    ///     three load coefficients) or ``"fig5"`` (the sinusoidal load).
    ///
    /// Returns
    /// -------
    /// Scenario
    ///     The same scenario as reading the repository's ``scenarios/{name}.toml``, whose path
    ///     is its :attr:`origin` (so messages read like the command line's on that file).
    ///
    /// Raises
    /// ------
    /// ScenarioError
    ///     For another name; the message lists the four.
    ///
    /// Examples
    /// --------
    /// >>> import amfc
    /// >>> s = amfc.Scenario.paper("fig4a")
    /// >>> s.name, s.origin, s == amfc.Scenario.from_toml("scenarios/fig4a.toml")
    /// ('fig4a', 'scenarios/fig4a.toml', True)
    #[staticmethod]
    fn paper(py: Python<'_>, name: &str) -> PyResult<Self> {
        let inner = no_panic(|| Scenario::paper(name).py())?;
        PyScenario::new(inner, format!("scenarios/{name}.toml")).warned(py)
    }

    /// Builds and validates a scenario from nested dicts with the structure of the TOML file.
    ///
    /// Parameters
    /// ----------
    /// d : dict
    ///     The file's tables as dicts: ``{"name": ..., "plant": {"mass_kg": 53.4, ...},
    ///     "load": {...}, ...}``; values as for :meth:`Scenario.with_overrides` (numbers, str,
    ///     bool, lists, numpy arrays and scalars). :meth:`Scenario.to_dict` gives one with every
    ///     key. Without a ``name`` key, the scenario is named ``"scenario"``.
    /// base_dir : str or os.PathLike, optional
    ///     The directory table files (a ``file`` key) are relative to (default: the current
    ///     directory).
    ///
    /// Returns
    /// -------
    /// Scenario
    ///     Its :attr:`origin` is ``"<dict>"``.
    ///
    /// Raises
    /// ------
    /// ScenarioError
    ///     When a key is unknown or missing, a value has the wrong type or is out of range:
    ///     the message of a file with the same tables, naming the dotted key
    ///     (``<dict>: plant.mass_kg must be finite and > 0 (got -1)``).
    /// TypeError
    ///     When a key is not a str, or a value is not one of the types above.
    ///
    /// Warns
    /// -----
    /// ScenarioWarning
    ///     Once for each plausibility warning of the scenario (see :attr:`Scenario.warnings`).
    ///
    /// Examples
    /// --------
    /// >>> import amfc
    /// >>> d = amfc.Scenario.paper("fig4a").to_dict()
    /// >>> d["plant"]["mass_kg"] = 60.0
    /// >>> heavy = amfc.Scenario.from_dict(d)
    /// >>> heavy.to_dict()["plant"]["mass_kg"], heavy.origin
    /// (60.0, '<dict>')
    #[staticmethod]
    #[pyo3(signature = (d, base_dir = None))]
    fn from_dict(
        py: Python<'_>,
        d: &Bound<'_, PyDict>,
        base_dir: Option<PathBuf>,
    ) -> PyResult<Self> {
        let mut table = toml::Table::new();
        for (key, value) in d.iter() {
            let key: String = key.extract().map_err(|_| {
                PyTypeError::new_err(format!(
                    "scenario keys must be str (got {})",
                    key.repr().map_or_else(|_| "?".into(), |r| r.to_string())
                ))
            })?;
            let value = to_toml_value(DICT_ORIGIN, &key, &value)?;
            table.insert(key, value);
        }
        let inner = no_panic(|| {
            Scenario::from_toml_table(table, "scenario", &[], base_dir.as_deref())
                .py_at(DICT_ORIGIN)
        })?;
        PyScenario::new(inner, DICT_ORIGIN).warned(py)
    }

    /// The scenario as nested dicts with the structure of its TOML file, every key at its
    /// effective value: the defaults filled in, the points of a table file written inline.
    ///
    /// It is the table :meth:`Scenario.to_toml` writes (``tomllib.loads(s.to_toml()) ==
    /// s.to_dict()``), so :meth:`Scenario.from_dict` of it gives an equal scenario. Left out,
    /// as in that text, are the keys whose default is a relation that an override keeps:
    /// ``amfc.xi_b`` (eqn 26) and ``amfc.z1`` (w_p / w_m), whose values are in
    /// :func:`design`, and ``simulation.controller_period_s`` (dt_s); ``description`` when
    /// there is none; and the ``valve`` and ``sensor`` tables of the paper's ideal loop.
    ///
    /// Returns
    /// -------
    /// dict
    ///     A new dict (changing it does not change the scenario): floats, ints, str, bools,
    ///     lists and dicts.
    ///
    /// Examples
    /// --------
    /// >>> import amfc
    /// >>> s = amfc.Scenario.paper("fig4a")
    /// >>> d = s.to_dict()
    /// >>> d["plant"]["mass_kg"], d["pid"]["anti_windup"], d["simulation"]["record_every"]
    /// (53.4, False, 1)
    /// >>> amfc.Scenario.from_dict(d) == s
    /// True
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        Ok(toml_to_py(py, &Value::Table(self.inner.to_table()))?.cast_into::<PyDict>()?)
    }

    /// Rebuilds a pickled scenario: :meth:`Scenario.from_toml_str` that keeps the origin, with
    /// the points of the table files it had read (``tables``), so none is read again.
    #[staticmethod]
    #[pyo3(signature = (text, base_dir, origin, tables = None))]
    fn _restore(
        py: Python<'_>,
        text: &str,
        base_dir: Option<PathBuf>,
        origin: String,
        tables: Option<Vec<PickledTable>>,
    ) -> PyResult<Self> {
        let tables = unpickled_tables(&origin, tables.unwrap_or_default())?;
        let inner = no_panic(|| {
            Scenario::parse_with_tables(text, "scenario", base_dir.as_deref(), &tables)
                .py_at(&origin)
        })?;
        PyScenario::new(inner, origin).warned(py)
    }

    /// Equal when the values are: every key at its effective value (:meth:`Scenario.to_dict`);
    /// the origin is not compared.
    fn __eq__(&self, other: &Bound<'_, PyScenario>) -> bool {
        self.inner == other.get().inner
    }

    /// The hash of the effective TOML, so equal scenarios hash alike.
    fn __hash__(&self) -> u64 {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        self.inner.to_toml().hash(&mut h);
        h.finish()
    }

    /// The same scenario with some keys changed, validated again.
    ///
    /// Parameters
    /// ----------
    /// overrides : dict of str to value
    ///     Dotted keys as in the file (``"plant.mass_kg"``, ``"amfc.theta"``) and their new
    ///     values: float, int, bool, str, a numpy array (a table's ``times_s`` and values), or a
    ///     list or dict of those (numpy scalars and arrays as their Python values: ``np.True_``
    ///     is True, a 2-D array a list of lists). They are applied in order, like the command
    ///     line's ``--set key.path=value``; a dict replaces a whole table
    ///     (``{"reference": {"kind": "table", "times_s": t, "values_m_per_s": r}}``). A value of
    ///     None removes the key, like ``--unset`` (so ``{"amfc.q11": None, "amfc.q22": None,
    ///     "amfc.p": P}`` swaps Q for P); removals apply before every change.
    ///
    /// Returns
    /// -------
    /// Scenario
    ///     A new scenario; this one is unchanged.
    ///
    /// Raises
    /// ------
    /// ScenarioError
    ///     When a key is unknown, a value has the wrong type or is out of range.
    ///     Also when an int does not fit in 64 bits, or lists and dicts nest more than 64
    ///     levels deep.
    /// TypeError
    ///     When a value is not one of the types above.
    ///
    /// Warns
    /// -----
    /// ScenarioWarning
    ///     Once for each plausibility warning of the scenario (see :attr:`Scenario.warnings`), as
    ///     ``amfc check`` prints them on stderr.
    ///
    /// Examples
    /// --------
    /// >>> import amfc
    /// >>> s = amfc.Scenario.from_toml("scenarios/fig4a.toml")
    /// >>> heavy = s.with_overrides({"plant.mass_kg": 60.0, "controllers": ["amfc"]})
    /// >>> heavy.controllers
    /// ['amfc']
    /// >>> 'mass_kg = 60.0' in heavy.to_toml()
    /// True
    fn with_overrides(&self, py: Python<'_>, overrides: &Bound<'_, PyDict>) -> PyResult<Self> {
        let edits = edits_arg(&self.origin, Some(overrides))?;
        let inner = no_panic(|| self.inner.with_edits(&edits).py_at(&self.origin))?;
        PyScenario::new(inner, self.origin.clone()).warned(py)
    }

    /// The scenario's plausibility warnings: values that are valid but probably not what was
    /// meant (a command beyond the largest steady speed the servo can drive, a plant value far
    /// outside its typical range, a frequency beyond a sampling's Nyquist limit). Each was
    /// issued as an :class:`amfc.ScenarioWarning` when the scenario was built.
    ///
    /// Returns
    /// -------
    /// list of dict
    ///     One per warning: ``key`` (the dotted key), ``value`` (float), ``bound`` (the bound it
    ///     is beyond, as text) and ``message`` (the line ``amfc check`` prints).
    ///
    /// Examples
    /// --------
    /// >>> import amfc, warnings
    /// >>> s = amfc.Scenario.from_toml("scenarios/fig4a.toml")
    /// >>> s.warnings
    /// []
    /// >>> with warnings.catch_warnings():
    /// ...     warnings.simplefilter("ignore", amfc.ScenarioWarning)
    /// ...     fast = s.with_overrides({"reference.velocity_m_per_s": 15.0})
    /// >>> [(w["key"], w["bound"]) for w in fast.warnings]
    /// [('reference.velocity_m_per_s', '<= 0.030753 m/s')]
    #[getter]
    fn warnings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for w in self.inner.warnings() {
            let d = PyDict::new(py);
            d.set_item("key", &w.key)?;
            d.set_item("value", w.value)?;
            d.set_item("bound", &w.bound)?;
            d.set_item("message", &w.message)?;
            list.append(d)?;
        }
        Ok(list)
    }

    /// The scenario as TOML text, with its overrides applied.
    ///
    /// Returns
    /// -------
    /// str
    ///     Text that :meth:`Scenario.from_toml_str` parses back into the same scenario.
    ///
    /// Examples
    /// --------
    /// >>> import amfc
    /// >>> s = amfc.Scenario.from_toml("scenarios/fig4a.toml")
    /// >>> 'name = "fig4a"' in s.to_toml()
    /// True
    fn to_toml(&self) -> String {
        self.inner.to_toml()
    }

    /// The scenario's name (its ``name`` key, else the file's stem).
    #[getter]
    fn name(&self) -> &str {
        self.inner.name()
    }

    /// The scenario's free-text description, or None.
    #[getter]
    fn description(&self) -> Option<&str> {
        self.inner.description()
    }

    /// The controllers the scenario compares, in order (``"model"``, ``"amfc"``, ``"hgmfc"``,
    /// ``"pid"``, ``"open_loop"``).
    #[getter]
    fn controllers(&self) -> Vec<&'static str> {
        self.inner.controllers().iter().map(|k| k.name()).collect()
    }

    /// Where the scenario came from: the path as given, or ``"<string>"``.
    #[getter]
    fn origin(&self) -> &str {
        &self.origin
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        Ok(format!(
            "Scenario(name={}, controllers={}, origin={})",
            py_repr(py, self.inner.name())?,
            PyList::new(py, self.controllers())?.repr()?,
            py_repr(py, &self.origin)?
        ))
    }

    /// Pickles as its text as written (with its overrides), the directory of its table files,
    /// its origin and the points of the table files it read, so a scenario can be sent to
    /// worker processes that cannot read its files (or after they changed), further overrides
    /// mean the same there, and its messages still name where it came from.
    #[allow(clippy::type_complexity)]
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(
        Bound<'py, PyAny>,
        (String, Option<String>, String, Vec<PickledTable>),
    )> {
        let restore = slf.get_type().getattr("_restore")?;
        let inner = &slf.get().inner;
        Ok((
            restore,
            (
                inner.source_toml(),
                absolute_base_dir(inner),
                slf.get().origin.clone(),
                pickled_tables(inner),
            ),
        ))
    }
}

impl PyScenario {
    /// Issues the scenario's plausibility warnings as `amfc.ScenarioWarning`s (with its
    /// origin, as `amfc check` prints them), and gives it back.
    fn warned(self, py: Python<'_>) -> PyResult<Self> {
        let messages = self
            .inner
            .warnings()
            .iter()
            .map(|w| amfc_core::plausibility::describe_warning(&self.origin, w))
            .collect::<Vec<_>>();
        warn_scenario(py, messages)?;
        Ok(self)
    }
}

/// A table file in a pickle: (key, path, times (s), values), as [`TableFile`].
pub(crate) type PickledTable = (String, String, Vec<f64>, Vec<f64>);

/// The scenario's base directory, absolute, so a worker in another directory reads the same
/// files (and finds the pickled tables under the same paths).
pub(crate) fn absolute_base_dir(s: &Scenario) -> Option<String> {
    s.base_dir().map(|d| {
        // An empty directory (a file named without one, `table.toml`) is the current one.
        let d = if d.as_os_str().is_empty() {
            std::path::Path::new(".")
        } else {
            d
        };
        std::path::absolute(d)
            .unwrap_or_else(|_| d.to_path_buf())
            .to_string_lossy()
            .into_owned()
    })
}

/// The table files `s` read, with their points, for a pickle: their paths absolute when the
/// base directory is given (as [`absolute_base_dir`] makes it), else as read.
pub(crate) fn pickled_tables(s: &Scenario) -> Vec<PickledTable> {
    s.table_files()
        .into_iter()
        .map(|t| {
            let path = match s.base_dir() {
                Some(_) => std::path::absolute(&t.path).unwrap_or(t.path),
                None => t.path,
            };
            (
                t.key,
                path.to_string_lossy().into_owned(),
                t.table.times_s().to_vec(),
                t.table.values().to_vec(),
            )
        })
        .collect()
}

/// The pickled tables as core's [`TableFile`]s (validated again: a pickle is input too).
pub(crate) fn unpickled_tables(
    origin: &str,
    tables: Vec<PickledTable>,
) -> PyResult<Vec<TableFile>> {
    tables
        .into_iter()
        .map(|(key, path, times, values)| {
            let table = TimeTable::new(
                times,
                values,
                TableKeys {
                    times: "t_s",
                    values: &key,
                },
            )
            .py_at(origin)?;
            Ok(TableFile {
                key,
                path: PathBuf::from(path),
                table,
            })
        })
        .collect()
}

/// Python's `repr` of a string (`'fig4a'`).
pub(crate) fn py_repr(py: Python<'_>, s: &str) -> PyResult<String> {
    Ok(PyString::new(py, s).repr()?.to_cow()?.into_owned())
}

/// How deep lists and dicts may nest in one override value (a list or dict that contains itself
/// would otherwise recurse until the stack overflows).
pub const MAX_VALUE_DEPTH: usize = 64;

/// Converts a Python override value to a TOML value: bool, int, float, str, list or tuple, dict.
/// A numpy array becomes a list of its elements (`tolist()`); other objects with `__index__` or
/// `__float__` (numpy scalars) become integers or floats.
/// `key` names the value in errors, and `origin` (the scenario's or sweep's path, or `<string>`)
/// starts the message of an `amfc.ScenarioError`: for an int that does not fit in 64 bits, or
/// lists and dicts nested more than [`MAX_VALUE_DEPTH`] levels deep.
pub fn to_toml_value(origin: &str, key: &str, obj: &Bound<'_, PyAny>) -> PyResult<Value> {
    convert(origin, key, key, obj, 0)
}

/// [`to_toml_value`] of `obj`, found at `path` inside the value of the override `key`, inside
/// `depth` lists or dicts.
fn convert(
    origin: &str,
    key: &str,
    path: &str,
    obj: &Bound<'_, PyAny>,
    depth: usize,
) -> PyResult<Value> {
    if let Ok(b) = obj.cast::<PyBool>() {
        return Ok(Value::Boolean(b.is_true()));
    }
    if obj.is_instance_of::<PyFloat>() {
        return Ok(Value::Float(obj.extract::<f64>()?));
    }
    if obj.is_instance_of::<PyInt>() {
        return match obj.extract::<i64>() {
            Ok(i) => Ok(Value::Integer(i)),
            Err(_) => Err(Error::parse(format!(
                "{path}: integer {obj} does not fit in 64 bits"
            )))
            .py_at(origin),
        };
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(Value::String(s.to_cow()?.into_owned()));
    }
    let is_list = obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>();
    let dict = obj.cast::<PyDict>().ok();
    if (is_list || dict.is_some()) && depth >= MAX_VALUE_DEPTH {
        return Err(Error::parse(format!(
            "{key}: lists and dicts nest more than {MAX_VALUE_DEPTH} levels deep \
             (does the value contain itself?)"
        )))
        .py_at(origin);
    }
    if is_list {
        let mut items = Vec::new();
        for (i, item) in obj.try_iter()?.enumerate() {
            items.push(convert(
                origin,
                key,
                &format!("{path}[{i}]"),
                &item?,
                depth + 1,
            )?);
        }
        return Ok(Value::Array(items));
    }
    if let Some(d) = dict {
        let mut table = toml::Table::new();
        for (k, v) in d.iter() {
            let k: String = k
                .extract()
                .map_err(|_| PyTypeError::new_err(format!("{path}: table keys must be str")))?;
            let v = convert(origin, key, &format!("{path}.{k}"), &v, depth + 1)?;
            table.insert(k, v);
        }
        return Ok(Value::Table(table));
    }
    // numpy scalars and arrays (np.bool_, np.int64, np.float32, a 1-D table or a 2-D amfc.p),
    // and anything array-like with `tolist`, as the Python values they stand for: np.True_ is a
    // bool, not 1.0.
    let array_like = obj.hasattr("__array__")? && obj.hasattr("tolist")? && obj.hasattr("ndim")?;
    if is_numpy(obj)? || array_like {
        if let Ok(plain) = obj.call_method0("tolist") {
            if !is_numpy(&plain)? {
                return convert(origin, key, path, &plain, depth + 1);
            }
        }
    }
    if obj.hasattr("__index__")? {
        if let Ok(i) = obj.extract::<i64>() {
            return Ok(Value::Integer(i));
        }
    }
    if obj.hasattr("__float__")? {
        if let Ok(x) = obj.extract::<f64>() {
            return Ok(Value::Float(x));
        }
    }
    Err(PyTypeError::new_err(format!(
        "{path}: cannot use a {} as a scenario value (give a float, int, bool, str, list or dict)",
        obj.get_type().name()?
    )))
}

/// Overrides from a Python mapping of dotted keys to values, as core edits: a value of None
/// removes the key (`--unset`), any other is converted by [`to_toml_value`] (`--set`).
/// `origin` (the path as given, or `<string>`) starts the message of a ScenarioError.
pub fn edits_arg(origin: &str, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Vec<Edit>> {
    let mut edits = Vec::new();
    for (key, value) in overrides.iter().flat_map(|d| d.iter()) {
        let path: String = key.extract().map_err(|_| {
            PyTypeError::new_err(format!(
                "override keys must be dotted str paths like \"plant.mass_kg\" (got {})",
                key.repr().map_or_else(|_| "?".into(), |r| r.to_string())
            ))
        })?;
        edits.push(if value.is_none() {
            Edit::unset(&path).py_at(origin)?
        } else {
            let value = to_toml_value(origin, &path, &value)?;
            Edit::Set(Override { path, value })
        });
    }
    Ok(edits)
}

/// A TOML value as a Python object: float, int, str, bool, list, dict (a date-time as its
/// text).
pub fn toml_to_py<'py>(py: Python<'py>, value: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match value {
        Value::Float(x) => PyFloat::new(py, *x).into_any(),
        Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        Value::String(s) => PyString::new(py, s).into_any(),
        Value::Boolean(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Datetime(d) => PyString::new(py, &d.to_string()).into_any(),
        Value::Array(items) => {
            let list = PyList::empty(py);
            for item in items {
                list.append(toml_to_py(py, item)?)?;
            }
            list.into_any()
        }
        Value::Table(t) => {
            let d = PyDict::new(py);
            for (k, v) in t {
                d.set_item(k, toml_to_py(py, v)?)?;
            }
            d.into_any()
        }
    })
}

/// Whether `obj` is a numpy scalar or array (its type's module is numpy's).
fn is_numpy(obj: &Bound<'_, PyAny>) -> PyResult<bool> {
    let module = obj.get_type().module()?;
    let module = module.to_cow()?;
    Ok(module == "numpy" || module.starts_with("numpy."))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ScenarioError;

    const FIG4A: &str = include_str!("../../../scenarios/fig4a.toml");

    fn value(py: Python<'_>, expr: &str) -> PyResult<Value> {
        let obj = py.eval(&std::ffi::CString::new(expr).unwrap(), None, None)?;
        to_toml_value("s.toml", "k", &obj)
    }

    #[test]
    fn python_values_become_toml_values() {
        Python::initialize();
        Python::attach(|py| {
            assert_eq!(value(py, "True").unwrap(), Value::Boolean(true));
            assert_eq!(value(py, "60").unwrap(), Value::Integer(60));
            assert_eq!(value(py, "60.5").unwrap(), Value::Float(60.5));
            assert!(
                matches!(value(py, "float('inf')").unwrap(), Value::Float(x) if x.is_infinite())
            );
            assert_eq!(value(py, "'held'").unwrap(), Value::String("held".into()));
            assert_eq!(
                value(py, "['amfc', ('pid',)]").unwrap(),
                Value::Array(vec![
                    Value::String("amfc".into()),
                    Value::Array(vec![Value::String("pid".into())])
                ])
            );
            let t = value(py, "{'kp': 1.0}").unwrap();
            assert_eq!(t.get("kp"), Some(&Value::Float(1.0)));
            let big = value(py, "2**70").unwrap_err();
            assert!(big.is_instance_of::<ScenarioError>(py));
            assert_eq!(
                big.value(py).to_string(),
                format!("s.toml: k: integer {} does not fit in 64 bits", 1u128 << 70)
            );
            let deep = format!("{}{}", "[".repeat(65), "]".repeat(65));
            let err = value(py, &deep).unwrap_err();
            assert!(err.is_instance_of::<ScenarioError>(py));
            assert_eq!(
                err.value(py).to_string(),
                "s.toml: k: lists and dicts nest more than 64 levels deep (does the value contain itself?)"
            );
            let ok = format!("{}{}", "[".repeat(64), "]".repeat(64));
            assert!(value(py, &ok).is_ok());
            let cycle = py
                .eval(c"(lambda l: (l.append(l), l)[1])([])", None, None)
                .unwrap();
            let err = to_toml_value("s.toml", "k", &cycle).unwrap_err();
            assert!(err.is_instance_of::<ScenarioError>(py));
            let bad = value(py, "[1, object()]").unwrap_err();
            assert!(bad.is_instance_of::<PyTypeError>(py));
            assert!(bad
                .value(py)
                .to_string()
                .starts_with("k[1]: cannot use a object"));
        });
    }

    #[test]
    fn overrides_give_the_cli_messages() {
        Python::initialize();
        Python::attach(|py| {
            let s = PyScenario::new(
                Scenario::parse(FIG4A, "fig4a", &[]).unwrap(),
                "scenarios/fig4a.toml",
            );
            let d = PyDict::new(py);
            d.set_item("plant.mass_kg", -1).unwrap();
            let err = s.with_overrides(py, &d).unwrap_err();
            assert!(err.is_instance_of::<ScenarioError>(py));
            assert_eq!(
                err.value(py).to_string(),
                "scenarios/fig4a.toml: plant.mass_kg must be finite and > 0 (got -1)"
            );
            let d = PyDict::new(py);
            d.set_item("plant.mass_kg", 60).unwrap();
            let heavy = s.with_overrides(py, &d).unwrap();
            assert!((heavy.inner.servo().params.mass_kg - 60.0).abs() < 1e-12);
            assert_eq!(heavy.origin, "scenarios/fig4a.toml");
            let err = PyScenario::from_toml_str(py, "name = ", None).unwrap_err();
            assert!(err.value(py).to_string().starts_with("<string>:1:"));
            let err = PyScenario::from_toml(py, PathBuf::from("no/such.toml")).unwrap_err();
            assert!(err.is_instance_of::<ScenarioError>(py));
            assert!(err
                .value(py)
                .to_string()
                .starts_with("no/such.toml: cannot read scenario: "));
        });
    }
}
