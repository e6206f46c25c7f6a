"""amfc: simulator and controllers for electrohydraulic velocity servos (Yun & Cho 1988).

The same engine as the ``amfc`` command line, with numpy arrays in and out:

- :class:`Scenario`: a validated TOML scenario (``Scenario.paper("fig4a")``, the paper's, built
  in; ``Scenario.from_toml(path)``, ``Scenario.from_toml_str(text)``, ``Scenario.from_dict(d)``;
  ``scenario.with_overrides({...})``, ``scenario.to_toml()``, ``scenario.to_dict()``).
- :func:`simulate`: one controller's run, a :class:`Run` with one array per CSV column
  (``run.t_s``, ``run.v_m_per_s``, ...), ``run.metrics`` and ``run.to_pandas()``; the
  controller is a built-in one by name, or your own (any object with an ``update`` method, or
  a callable).
- :class:`AmfcController` and :class:`PidController`: the discrete controllers of a scenario,
  with ``update``, ``output``, ``advance`` and ``reset``, for your own loop.
- :func:`plot` and ``run.plot()``: the runs' velocity and current as a matplotlib figure, like
  ``amfc run --plot`` (the extra ``amfc[plot]``).
- :func:`tune`: the PID tuned for least ISE, what ``amfc tune --json`` prints.
- :func:`design`: the AMFC design report as a dict of floats and arrays.
- :func:`linearize`: A_p, B_p and the linearised coefficients at a steady velocity.
- :func:`lyap`: ``A X + X A^T + Q = 0`` (python-control's convention).
- :func:`statespace` and :func:`model_statespace`: the linearised plant and the reference model
  as python-control ``StateSpace`` objects (the extra ``amfc[control]``);
  :func:`frequency_response`: ``amfc bode``'s table as a DataFrame.
- :class:`Sweep` and :func:`sweep`: a grid and/or Monte Carlo draws over scenario keys, run on
  threads or a Dask cluster, as a DataFrame with the columns of ``amfc sweep``'s CSV; Ctrl-C
  raises :class:`SweepInterrupted` (a KeyboardInterrupt) with the rows that finished.
- :class:`ScenarioError` (a ValueError) for bad input, :class:`SimulationError` (a RuntimeError)
  for a failed run, :class:`DesignWarning` (a UserWarning), which :func:`simulate` issues once
  per scenario when its AMFC design has warnings, as ``amfc run`` prints one line, and
  :class:`ScenarioWarning` (a UserWarning), issued when a scenario is built for each of its
  plausibility warnings (:attr:`Scenario.warnings`), as ``amfc check`` prints them.

Examples
--------
>>> import amfc
>>> s = amfc.Scenario.from_toml("scenarios/fig4a.toml")
>>> runs = {c: amfc.simulate(s, c) for c in s.controllers}
>>> round(runs["pid"].metrics["ise"], 11)
9.0111e-07
"""

import functools

from amfc import _amfc
from amfc._amfc import (
    AmfcController,
    DesignWarning,
    PidController,
    Run,
    Scenario,
    ScenarioError,
    ScenarioWarning,
    SimulationError,
    Sweep,
    SweepInterrupted,
    __version__,
    linearize,
    lyap,
    simulate,
    tune,
)
from amfc._control import frequency_response, model_statespace, statespace
from amfc._plot import DesignReport, plot
from amfc._sweep import sweep, sweep_chunks


@functools.wraps(_amfc.design)
def design(scenario: Scenario) -> DesignReport:
    return DesignReport(_amfc.design(scenario))


__all__ = [
    "AmfcController",
    "DesignReport",
    "DesignWarning",
    "PidController",
    "Run",
    "Scenario",
    "ScenarioError",
    "ScenarioWarning",
    "SimulationError",
    "Sweep",
    "SweepInterrupted",
    "__version__",
    "design",
    "frequency_response",
    "linearize",
    "lyap",
    "model_statespace",
    "plot",
    "simulate",
    "statespace",
    "sweep",
    "sweep_chunks",
    "tune",
]
