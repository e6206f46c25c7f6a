"""amfc: simulator and controllers for electrohydraulic velocity servos (Yun & Cho 1988).

The same engine as the ``amfc`` command line, with numpy arrays in and out:

- :class:`Scenario`: a validated TOML scenario (``Scenario.from_toml(path)``,
  ``Scenario.from_toml_str(text)``, ``scenario.with_overrides({...})``, ``scenario.to_toml()``).
- :func:`simulate`: one controller's run, a :class:`Run` with one array per CSV column
  (``run.t_s``, ``run.v_m_per_s``, ...), ``run.metrics`` and ``run.to_pandas()``; the
  controller is a built-in one by name, or your own (any object with an ``update`` method, or
  a callable).
- :class:`AmfcController` and :class:`PidController`: the discrete controllers of a scenario,
  with ``update``, ``output``, ``advance`` and ``reset``, for your own loop.
- :func:`design`: the AMFC design report as a dict of floats and arrays.
- :func:`linearize`: A_p, B_p and the linearised coefficients at a steady velocity.
- :func:`lyap`: ``A X + X A^T + Q = 0`` (python-control's convention).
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
    design,
    linearize,
    lyap,
    simulate,
)
from amfc._sweep import sweep

__all__ = [
    "AmfcController",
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
    "linearize",
    "lyap",
    "simulate",
    "sweep",
]
