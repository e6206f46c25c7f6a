//! `amfc.tune`: core's PID tuning ([`amfc_core::tune::tune_pid_by`]) with the GIL released,
//! stopped by Ctrl-C, returning core's [`amfc_core::tune::TuneReport`]: the document
//! `amfc tune --json` prints.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use amfc_core::tune::{tune_pid_by, Gain, GainBound, TuneMethod, TuneSettings};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::report::serialized_to_plain_py;
use crate::scenario::PyScenario;
use crate::{no_panic, IntoPyResult};

/// How often the calling thread looks for Ctrl-C while the tuning runs.
const SIGNAL_CHECK_PERIOD: Duration = Duration::from_millis(50);

/// Tunes the scenario's PID for the least ISE of r - v over its horizon, as ``amfc tune``.
///
/// Every trial runs the scenario's PID (its plant, load, reference, time grid, sampling and
/// anti-windup) with the trial gains; the search works on log10(Kp, KI, Kd) from (1e3, 1e4, 1)
/// (docs/model.md §5). The GIL is released while it runs; Ctrl-C stops it (the running trial
/// within a few thousand steps) and raises KeyboardInterrupt.
///
/// Parameters
/// ----------
/// scenario : Scenario
/// method : str, default "rosenbrock"
///     ``"rosenbrock"`` (Rosenbrock's rotating coordinates, as the paper) or ``"nelder-mead"``
///     (the Nelder-Mead simplex with SciPy's defaults, a cross-check), as ``--method``.
/// bounds : dict of str to (float, float), optional
///     Bounds of the gains, as ``--bounds kp=LO:HI,...``: ``{"kp": (0.0, 1e6), "ki": (0.0,
///     float("inf"))}``. A gain left out keeps its default, 0 to 10^4 times its start.
/// seeds : int, default 1
///     Noise seeds per trial, as ``--seeds``: the cost is the mean ISE of the true velocity
///     over seeds ``sensor.seed`` to ``sensor.seed + seeds - 1``, each a full run in the
///     scenario's loop (more than one needs sensor noise).
///
/// Returns
/// -------
/// dict
///     What ``amfc tune --json`` prints, the same numbers: ``scenario``, ``method``,
///     ``duration_s``, ``gains`` (``kp``, ``ki``, ``kd``), ``ise`` ((m/s)^2 s),
///     ``evaluations``, ``stages``, ``stop``, ``converged``, ``anti_windup``, ``bounds`` (each
///     gain's ``[min, max]``), ``active_bounds`` (a list of dicts ``gain``, ``side``,
///     ``value``: the gains that ended at a bound) and ``toml`` (the ``[pid]`` block to paste
///     into a scenario file), and ``seeds`` when more than one. An infinite bound is
///     ``float("inf")`` (``"inf"`` in the JSON).
///
/// Raises
/// ------
/// ScenarioError
///     For an unknown method or gain, or a bound out of range (the message of ``--bounds``,
///     e.g. ``tune.bounds.kp (lower) must be ...``), or a scenario whose PID cannot run.
/// SimulationError
///     When no trial ran to the end (with the first trial's failure).
/// TypeError
///     When a bound is not a pair of numbers.
/// KeyboardInterrupt
///     On Ctrl-C.
///
/// Examples
/// --------
/// >>> import amfc
/// >>> t = amfc.tune(amfc.Scenario.paper("fig4a"))
/// >>> t["method"], t["evaluations"], t["stages"], t["converged"]
/// ('rosenbrock', 259, 7, True)
/// >>> gains = t["gains"]
/// >>> round(gains["kp"]), f'{t["ise"]:.5g}'
/// (521749, '9.0111e-07')
/// >>> amfc.tune(amfc.Scenario.paper("fig4a"), bounds={"kp": (0.0, 5e3)})["active_bounds"]
/// [{'gain': 'kp', 'side': 'upper', 'value': 5000.0}]
#[pyfunction]
#[pyo3(signature = (scenario, method = "rosenbrock", bounds = None, seeds = 1))]
pub fn tune<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyScenario>,
    method: &str,
    bounds: Option<&Bound<'py, PyDict>>,
    seeds: usize,
) -> PyResult<Bound<'py, PyAny>> {
    let s = scenario.get();
    let method = TuneMethod::from_name(method).py()?;
    let settings = settings(bounds)?.with_seeds(seeds).py()?;
    let cancel = AtomicBool::new(false);
    let (result, pending) = py.detach(|| {
        let waiter = std::thread::current();
        let (inner, settings, cancel) = (&s.inner, &settings, &cancel);
        std::thread::scope(|scope| {
            let worker = scope.spawn(|| {
                let result = no_panic(|| Ok(tune_pid_by(inner, settings, method, cancel)));
                waiter.unpark();
                result
            });
            let mut pending: Option<PyErr> = None;
            while !worker.is_finished() {
                if pending.is_none() {
                    if let Err(e) = Python::attach(|py| py.check_signals()) {
                        pending = Some(e);
                        cancel.store(true, Ordering::Relaxed);
                    }
                }
                std::thread::park_timeout(SIGNAL_CHECK_PERIOD);
            }
            let result = worker.join().unwrap_or_else(|panic| {
                no_panic(|| -> PyResult<_> { std::panic::resume_unwind(panic) })
            });
            (result, pending)
        })
    });
    if let Some(interrupt) = pending {
        return Err(interrupt);
    }
    let tuning = result?.py_at(&s.origin)?;
    serialized_to_plain_py(py, &tuning.report(s.inner.timing().duration_s))
}

/// `TuneSettings::paper()` with the bounds of `bounds` (gain name -> (low, high)).
fn settings(bounds: Option<&Bound<'_, PyDict>>) -> PyResult<TuneSettings> {
    let mut given = Vec::new();
    for (name, range) in bounds.iter().flat_map(|d| d.iter()) {
        let name: String = name
            .extract()
            .map_err(|_| PyTypeError::new_err("bounds: keys must be the gains' names, str"))?;
        let gain = Gain::from_name(&name).py()?;
        let (lo, hi): (f64, f64) = range.extract().map_err(|_| {
            PyTypeError::new_err(format!(
                "bounds[{}] must be a (low, high) pair of numbers (got {})",
                amfc_core::echo::quoted(&name),
                range.repr().map_or_else(
                    |_| "?".into(),
                    |r| amfc_core::echo::clip(&r.to_string()).into_owned()
                )
            ))
        })?;
        given.push((gain, GainBound::new(gain, lo, hi).py()?));
    }
    TuneSettings::paper().with_bounds(&given).py()
}
