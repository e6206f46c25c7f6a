//! `amfc.design`, `amfc.linearize` and `amfc.lyap`: core's design report, linearisation and
//! Lyapunov solver, with nalgebra matrices converted to and from numpy arrays.
//!
//! The dict keys are core's field names ([`DesignReport`], [`Linearization`]), so one name serves
//! Rust, the command line's reports and Python.

use amfc_core::design::{DesignReport, NamedDesign};
use amfc_core::frequency::{frequency_response, BodeSettings, FrequencyResponse};
use amfc_core::linearize::Linearization;
use amfc_core::model::ModelMatrices;
use amfc_core::Error;
use nalgebra::{DMatrix, Dim, Matrix, RawStorage};
use numpy::ndarray::Array2;
use numpy::{
    AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayDescrMethods, PyArrayLikeDyn,
    PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::scenario::PyScenario;
use crate::{no_panic, IntoPyResult};

/// A nalgebra matrix as a new 2-D float64 numpy array.
pub fn matrix_to_py<'py, R: Dim, C: Dim, S: RawStorage<f64, R, C>>(
    py: Python<'py>,
    m: &Matrix<f64, R, C, S>,
) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((m.nrows(), m.ncols()), |(i, j)| m[(i, j)]).into_pyarray(py)
}

/// A 2-D array-like argument (numpy array of any real dtype, nested lists) as a matrix.
/// A complex array is a TypeError; any other number of dimensions is a ValueError (through
/// [`Error::Shape`]) naming the argument, the shape expected and the shape found.
pub fn matrix_arg(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<DMatrix<f64>> {
    if let Ok(array) = obj.cast::<PyUntypedArray>() {
        if array.dtype().kind() == b'c' {
            return Err(PyTypeError::new_err(format!(
                "{name} must be a real array (got dtype {})",
                array.dtype()
            )));
        }
    }
    let array: PyArrayLikeDyn<'_, f64, AllowTypeChange> = obj.extract().map_err(|e: PyErr| {
        PyTypeError::new_err(format!(
            "{name} must be a 2-D array of real numbers: {}",
            e.value(obj.py())
        ))
    })?;
    let view = array.as_array();
    let shape = view.shape();
    if shape.len() != 2 {
        let dims: Vec<String> = shape.iter().map(usize::to_string).collect();
        let tuple = if dims.len() == 1 {
            format!("({},)", dims[0])
        } else {
            format!("({})", dims.join(", "))
        };
        return Err(Error::Shape {
            what: name.into(),
            expected: "a 2-D array (n x n)".into(),
            found: format!("a {}-D array of shape {tuple}", shape.len()),
        })
        .py();
    }
    Ok(DMatrix::from_fn(shape[0], shape[1], |i, j| view[[i, j]]))
}

/// Solves the continuous Lyapunov equation ``A X + X A^T + Q = 0`` for X.
///
/// The convention is python-control's ``lyap(A, Q)``; scipy's
/// ``solve_continuous_lyapunov(A, -Q)`` solves the same equation. The AMFC's
/// ``A_m^T P + P A_m = -Q`` is ``lyap(A_m.T, Q)``.
///
/// Parameters
/// ----------
/// A : array_like, shape (n, n)
///     A Hurwitz matrix (every eigenvalue with negative real part), 1 <= n <= 16.
/// Q : array_like, shape (n, n)
///     The right-hand side, usually symmetric positive definite.
///
/// Returns
/// -------
/// X : numpy.ndarray, shape (n, n)
///
/// Raises
/// ------
/// ValueError
///     When A or Q is not 2-D, A is not square or Q does not match it; the message names the
///     argument, the shape expected and the shape found.
/// ScenarioError
///     When A is not Hurwitz, or an entry is not finite (a subclass of ValueError).
/// TypeError
///     When an argument is not a real array.
///
/// Examples
/// --------
/// >>> import numpy as np, amfc
/// >>> A = np.array([[0.0, 1.0], [-2.0, -3.0]])
/// >>> X = amfc.lyap(A, np.eye(2))
/// >>> bool(np.allclose(A @ X + X @ A.T + np.eye(2), 0.0))
/// True
#[pyfunction]
#[pyo3(signature = (A, Q))]
#[allow(non_snake_case)]
pub fn lyap<'py>(
    py: Python<'py>,
    A: &Bound<'py, PyAny>,
    Q: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let a = matrix_arg("A", A)?;
    let q = matrix_arg("Q", Q)?;
    let x = no_panic(|| amfc_core::lyap::lyap(&a, &q).py())?;
    Ok(matrix_to_py(py, &x))
}

/// Linearises the scenario's plant at a steady velocity (eqns 5-7 of the paper).
///
/// Parameters
/// ----------
/// scenario : Scenario
///     Its plant and load law (the load's mean coefficient) are linearised.
/// velocity_m_per_s : float
///     The operating point's velocity v* (m/s).
///
/// Returns
/// -------
/// dict
///     ``operating_point`` (dict: ``velocity_m_per_s``, ``p_l_pa``, ``current_ma``), the
///     coefficients ``k_q`` (m^3/(s mA)), ``k_c``, ``k_e`` (m^5/(N s)), ``d`` (N s/m),
///     ``w_p_rad_per_s`` (the paper's w_p), ``w_p_exact_rad_per_s``, ``z_p``, and the
///     state-space pair for x = [v, dv/dt], u = i (mA): ``a_p`` (2, 2), ``a_p_paper`` (2, 2)
///     and ``b_p`` (2, 1), in python-control's shapes (``control.ss(a_p, b_p, C, D)``).
///
/// Raises
/// ------
/// ScenarioError
///     When the velocity is not finite, or no current within the limit holds it: beyond the
///     largest steady speed the supply can drive at the current limit against the load, which
///     the message gives.
///
/// Examples
/// --------
/// >>> import amfc
/// >>> s = amfc.Scenario.from_toml("scenarios/fig4a.toml")
/// >>> lin = amfc.linearize(s, velocity_m_per_s=0.015)
/// >>> round(lin["w_p_rad_per_s"], 2), lin["a_p"].shape, lin["b_p"].shape
/// (182.11, (2, 2), (2, 1))
#[pyfunction]
#[pyo3(signature = (scenario, velocity_m_per_s))]
pub fn linearize<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyScenario>,
    velocity_m_per_s: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let lin: Linearization = no_panic(|| scenario.get().inner.linearize(velocity_m_per_s).py())?;
    let d = PyDict::new(py);
    let point = PyDict::new(py);
    point.set_item("velocity_m_per_s", lin.point.velocity_m_per_s)?;
    point.set_item("p_l_pa", lin.point.p_l_pa)?;
    point.set_item("current_ma", lin.point.current_ma)?;
    d.set_item("operating_point", point)?;
    d.set_item("k_q", lin.k_q)?;
    d.set_item("k_c", lin.k_c)?;
    d.set_item("k_e", lin.k_e)?;
    d.set_item("d", lin.d)?;
    d.set_item("w_p_rad_per_s", lin.w_p_rad_per_s)?;
    d.set_item("w_p_exact_rad_per_s", lin.w_p_exact_rad_per_s)?;
    d.set_item("z_p", lin.z_p)?;
    d.set_item("a_p", matrix_to_py(py, &lin.a_p))?;
    d.set_item("a_p_paper", matrix_to_py(py, &lin.a_p_paper))?;
    d.set_item("b_p", matrix_to_py(py, &lin.b_p))?;
    Ok(d)
}

/// A core value in its one serialisation (`serde::Serialize`, the schema of the command line's
/// `--json`) as Python objects, keys in the schema's order: null -> None, numbers -> float or
/// int (the JSON's `"inf"`, `"-inf"` and `"nan"` -> float), maps -> dict, lists of numbers ->
/// 1-D numpy arrays (a null among numbers is NaN), lists of such lists of one length -> 2-D
/// numpy arrays, other lists -> list.
pub fn serialized_to_py<'py, T: serde::Serialize>(
    py: Python<'py>,
    value: &T,
) -> PyResult<Bound<'py, PyAny>> {
    let text = amfc_core::json::to_string(value)
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
    let parsed = py.import("json")?.call_method1("loads", (text,))?;
    numpyify(py, parsed)
}

/// A core value in its one serialisation as plain Python objects, as `json.loads` reads the
/// command line's `--json` (lists stay lists), but for the JSON's `"inf"`, `"-inf"` and
/// `"nan"`, which become floats.
pub fn serialized_to_plain_py<'py, T: serde::Serialize>(
    py: Python<'py>,
    value: &T,
) -> PyResult<Bound<'py, PyAny>> {
    let text = amfc_core::json::to_string(value)
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
    let parsed = py.import("json")?.call_method1("loads", (text,))?;
    floats(py, parsed)
}

/// `obj` (parsed JSON) with the strings of non-finite numbers as floats.
fn floats<'py>(py: Python<'py>, obj: Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    use pyo3::types::{PyFloat, PyList, PyString};
    if let Ok(text) = obj.cast::<PyString>() {
        let x = match &*text.to_cow()? {
            "inf" => f64::INFINITY,
            "-inf" => f64::NEG_INFINITY,
            "nan" => f64::NAN,
            _ => return Ok(obj),
        };
        return Ok(PyFloat::new(py, x).into_any());
    }
    if let Ok(dict) = obj.cast::<PyDict>() {
        for (k, v) in dict.iter() {
            dict.set_item(k, floats(py, v)?)?;
        }
    } else if let Ok(list) = obj.cast::<PyList>() {
        for i in 0..list.len() {
            list.set_item(i, floats(py, list.get_item(i)?)?)?;
        }
    }
    Ok(obj)
}

/// The numbers of `obj` (parsed JSON) as numpy arrays, as [`serialized_to_py`] describes.
fn numpyify<'py>(py: Python<'py>, obj: Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    use pyo3::types::{PyBool, PyFloat, PyInt, PyList, PyString};
    // amfc_core::json writes a non-finite number as one of these strings.
    let non_finite = |x: &Bound<'py, PyAny>| -> Option<f64> {
        let text = x.cast::<PyString>().ok()?.to_cow().ok()?;
        match &*text {
            "inf" => Some(f64::INFINITY),
            "-inf" => Some(f64::NEG_INFINITY),
            "nan" => Some(f64::NAN),
            _ => None,
        }
    };
    if let Some(x) = non_finite(&obj) {
        return Ok(PyFloat::new(py, x).into_any());
    }
    let number = |x: &Bound<'py, PyAny>| -> Option<f64> {
        let is_number = (x.is_instance_of::<PyFloat>() || x.is_instance_of::<PyInt>())
            && !x.is_instance_of::<PyBool>();
        is_number
            .then(|| x.extract::<f64>().ok())
            .flatten()
            .or_else(|| non_finite(x))
    };
    if let Ok(dict) = obj.cast::<PyDict>() {
        for (k, v) in dict.iter() {
            dict.set_item(k, numpyify(py, v)?)?;
        }
        return Ok(obj);
    }
    let Ok(list) = obj.cast::<PyList>() else {
        return Ok(obj);
    };
    if list.is_empty() {
        return Ok(obj);
    }
    // A number, or None (a non-finite value, null in the JSON) as NaN among numbers.
    let number_or_nan = |x: &Bound<'py, PyAny>| {
        if x.is_none() {
            Some(f64::NAN)
        } else {
            number(x)
        }
    };
    let numbers = |xs: &[Bound<'py, PyAny>]| -> Option<Vec<f64>> {
        let v = xs.iter().map(number_or_nan).collect::<Option<Vec<f64>>>()?;
        xs.iter().any(|x| !x.is_none()).then_some(v)
    };
    let items: Vec<Bound<'py, PyAny>> = list.iter().collect();
    if let Some(xs) = numbers(&items) {
        return Ok(PyArray1::from_vec(py, xs).into_any());
    }
    let rows: Option<Vec<Vec<f64>>> = items
        .iter()
        .map(|r| {
            r.cast::<PyList>()
                .ok()
                .and_then(|r| numbers(&r.iter().collect::<Vec<_>>()))
        })
        .collect();
    if let Some(rows) = rows {
        let n = rows[0].len();
        if n > 0 && rows.iter().all(|r| r.len() == n) {
            return Ok(Array2::from_shape_fn((rows.len(), n), |(i, j)| rows[i][j])
                .into_pyarray(py)
                .into_any());
        }
    }
    let out = PyList::empty(py);
    for item in items {
        out.append(numpyify(py, item)?)?;
    }
    Ok(out.into_any())
}

/// The AMFC design report of a scenario (eqns 26-43 and 29 of the paper), computed from its
/// parameters, with the loop check of its AMFC's fast loop and its PID's loop: the keys and
/// values of ``amfc design --json`` (one schema, core's), matrices as numpy arrays.
///
/// A design whose Qtilde is not positive definite (the paper's own) is reported, not rejected:
/// look at ``warnings``.
///
/// Parameters
/// ----------
/// scenario : Scenario
///
/// Returns
/// -------
/// dict
///     The keys of ``amfc design --json``: ``scenario`` (its name); floats: ``w_p_rad_per_s``, ``w_m_rad_per_s``, ``z_m``, ``z1_computed`` (w_p / w_m),
///     ``z1`` (used), ``z1_limit``, ``k_q_min``, ``k_q_max`` (m^3/(s mA)), ``xi_b_eqn26``,
///     ``xi_b`` (1/s^2), ``z_p_min``, ``z2_min``, ``z2_max``, ``q22_bound`` (eqn 41), ``theta``,
///     ``effective_gain`` (theta (w_m^2 - xi_b), mA), ``b_nominal``, ``controller_period_s``,
///     ``fast_loop_gain`` (G = b k p22 dt), ``u_max_ma``. Arrays (2, 2): ``q``, ``p``.
///     ``qtilde``: a list of three dicts, at Z2min, Z2 = 1 and Z2max, each with ``z2``,
///     ``qtilde`` (2, 2), ``eigenvalues`` (2,, ascending) and ``positive_definite``;
///     ``qtilde_positive_definite`` (bool, over the whole Z2 range); ``ultimate_bound``, a dict
///     with ``exists`` and either ``reason`` or ``xi_r``, ``xi_x``, ``xi_a``, ``c``, ``b_min``,
///     ``lambda_min_qtilde``, ``rho``, ``v_level``, ``vacuous``; ``warnings`` (a list of dicts
///     with ``id``, the stable id ``amfc.expect_warnings`` names, and ``message``).
///     ``observer``: the observer section (docs/model.md §13), a dict with
///     ``operating_velocity_m_per_s``, ``input_gain`` (b0, None where the linearisation
///     fails), ``model_natural_frequency_rad_per_s``, ``controller_period_s``,
///     ``delay_periods``, ``velocity_noise_std_m_per_s``, ``window`` (``lower_rad_per_s``,
///     ``sampling_rad_per_s``, ``delay_rad_per_s``, ``noise_rad_per_s``, ``upper_rad_per_s``,
///     ``upper_bound``, ``empty``, ``bandwidth_rad_per_s``: the chosen w_o),
///     ``acceleration_noise_std_m_per_s2`` and its ``..._exact_...``, ``in_use`` (the
///     scenario's observer: ``kind`` and its values, a Kalman filter's ``gain`` and
///     ``covariance``; None unless ``sensor.acceleration = "observer"``) and ``warnings``.
///     ``loop_check`` (docs/model.md §14), a dict: ``operating_point``, ``controller_period_s``,
///     ``hold_delay_s``, ``sensor_delay_s``, ``pade_order``, ``phase_crossover_limit_rad_per_s``;
///     ``amfc_fast_loop`` and ``pid_loop``, each a dict with ``exists`` and either ``reason`` or
///     ``gain_margin_db``, ``phase_crossover_rad_per_s``, ``phase_margin_deg``,
///     ``gain_crossover_rad_per_s``, ``encirclements``, ``rightmost_pole_re_per_s``,
///     ``rightmost_pole_im_rad_per_s``, ``right_half_plane_poles``, ``verdict`` (``"stable"``,
///     ``"small_margin"`` or ``"unstable"``), ``verdict_text``, ``note`` and
///     ``valve_for_6_db`` (the second-order valves that give a 6 dB gain margin); ``warnings``,
///     a list of dicts with ``id`` and ``message``, one per unstable loop.
///
/// Raises
/// ------
/// ScenarioError
///     When the scenario's AMFC settings cannot give a design (e.g. Z2max < Z2min).
///
/// Examples
/// --------
/// >>> import amfc
/// >>> d = amfc.design(amfc.Scenario.from_toml("scenarios/fig4a.toml"))
/// >>> round(d["w_p_rad_per_s"], 2), round(d["q22_bound"], 4), round(d["fast_loop_gain"], 2)
/// (182.11, 1.2988, 0.28)
/// >>> d["qtilde_positive_definite"], d["ultimate_bound"].get("exists")
/// (False, False)
/// >>> fast, pid = (d["loop_check"].get(k) for k in ("amfc_fast_loop", "pid_loop"))
/// >>> fast.get("verdict"), pid.get("verdict")
/// ('stable', 'small_margin')
#[pyfunction]
pub fn design<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyScenario>,
) -> PyResult<Bound<'py, PyDict>> {
    let s = scenario.get();
    let report: DesignReport =
        py.detach(|| no_panic(|| s.inner.design_report().py_at(&s.origin)))?;
    // The schema of `amfc design --json`: the scenario's name, then the report.
    let named = NamedDesign {
        scenario: s.inner.name(),
        report: &report,
    };
    Ok(serialized_to_py(py, &named)?.cast_into::<PyDict>()?)
}

/// The frequency responses of `amfc bode` as a dict (the keys of ``amfc bode --json``, the
/// columns as float arrays with NaN where a value does not exist, and ``columns``, the CSV's
/// header); :func:`amfc.frequency_response` makes its DataFrame.
#[pyfunction]
#[pyo3(
    name = "_frequency_response",
    signature = (scenario, velocity_m_per_s = None, f_min_hz = 0.1, f_max_hz = 1000.0, points = 200)
)]
pub fn frequency_response_table<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyScenario>,
    velocity_m_per_s: Option<f64>,
    f_min_hz: f64,
    f_max_hz: f64,
    points: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let s = scenario.get();
    let settings = BodeSettings {
        velocity_m_per_s,
        f_min_hz,
        f_max_hz,
        points,
    };
    settings.validate().py()?;
    let response: FrequencyResponse =
        py.detach(|| no_panic(|| frequency_response(&s.inner, &settings).py_at(&s.origin)))?;
    let d = PyDict::new(py);
    d.set_item("scenario", s.inner.name())?;
    for (k, v) in serialized_to_py(py, &response)?
        .cast_into::<PyDict>()?
        .iter()
    {
        d.set_item(k, v)?;
    }
    d.set_item(
        "columns",
        pyo3::types::PyTuple::new(py, FrequencyResponse::COLUMNS)?,
    )?;
    Ok(d)
}

/// The scenario's reference model (eqn 12) as matrices: ``a_m`` (2, 2), ``b_m`` (2, 1) for the
/// state x_m = [v_m, dv_m/dt] and the input r, with its ``natural_frequency_rad_per_s`` and
/// ``damping_ratio``; :func:`amfc.model_statespace` makes its StateSpace.
#[pyfunction]
#[pyo3(name = "_reference_model")]
pub fn reference_model<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyScenario>,
) -> PyResult<Bound<'py, PyDict>> {
    let model = scenario.get().inner.model();
    let d = PyDict::new(py);
    d.set_item("a_m", matrix_to_py(py, &model.a_m()))?;
    d.set_item("b_m", matrix_to_py(py, &model.b_m()))?;
    d.set_item(
        "natural_frequency_rad_per_s",
        model.natural_frequency_rad_per_s(),
    )?;
    d.set_item("damping_ratio", model.damping_ratio())?;
    Ok(d)
}
