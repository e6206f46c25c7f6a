"""python-control and pandas views of core's linear analysis: :func:`statespace` (the plant
linearised at a steady velocity), :func:`model_statespace` (the reference model) and
:func:`frequency_response` (``amfc bode``'s table). python-control is the optional extra
``amfc[control]``, pandas ``amfc[pandas]``; each is imported only when it is needed. The numbers
all come from amfc's core: these functions only change their shape."""

from typing import Any, Optional

from amfc._amfc import Scenario, _frequency_response, _reference_model, linearize


def _control(what: str) -> Any:
    try:
        import control
    except ImportError as e:
        raise ImportError(
            f"{what} needs python-control: pip install amfc[control] (or pip install control)"
        ) from e
    return control


def statespace(scenario: Scenario, velocity_m_per_s: float) -> Any:
    """The scenario's plant linearised at a steady velocity, as a python-control ``StateSpace``.

    The state is x_p = [v, dv/dt] (m/s, m/s^2), the input the valve current i (mA) and the
    output v (m/s): ``A`` is :func:`linearize`'s ``a_p``, ``B`` its ``b_p``, ``C = [[1, 0]]``,
    ``D = [[0]]``, continuous time.

    Parameters
    ----------
    scenario : Scenario
    velocity_m_per_s : float
        The operating point's velocity v* (m/s).

    Returns
    -------
    control.StateSpace
        Named ``{scenario.name}_plant``, with inputs ``["i_ma"]``, outputs ``["v_m_per_s"]``
        and states ``["v_m_per_s", "a_m_per_s2"]``.

    Raises
    ------
    ImportError
        When python-control is not installed: ``pip install amfc[control]``.
    ScenarioError
        When no current within the limit holds the velocity (see :func:`linearize`).

    Examples
    --------
    >>> import amfc, numpy as np
    >>> s = amfc.Scenario.paper("fig4a")
    >>> plant = amfc.statespace(s, 0.015)
    >>> bool(np.array_equal(plant.A, amfc.linearize(s, 0.015)["a_p"]))
    True
    >>> plant.ninputs, plant.noutputs, plant.nstates
    (1, 1, 2)
    """
    control = _control("amfc.statespace")
    lin = linearize(scenario, velocity_m_per_s)
    return control.ss(
        lin["a_p"],
        lin["b_p"],
        [[1.0, 0.0]],
        [[0.0]],
        inputs=["i_ma"],
        outputs=["v_m_per_s"],
        states=["v_m_per_s", "a_m_per_s2"],
        name=f"{scenario.name}_plant",
    )


def model_statespace(scenario: Scenario) -> Any:
    """The scenario's reference model (eqn 12) as a python-control ``StateSpace``.

    The state is x_m = [v_m, dv_m/dt], the input the command r (m/s) and the output v_m (m/s):
    a second-order lag with the model's natural frequency and damping ratio, unit gain at
    steady state.

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    control.StateSpace
        Named ``{scenario.name}_model``, with inputs ``["r_m_per_s"]``, outputs
        ``["v_model_m_per_s"]`` and states ``["v_model_m_per_s", "a_model_m_per_s2"]``.

    Raises
    ------
    ImportError
        When python-control is not installed: ``pip install amfc[control]``.

    Examples
    --------
    >>> import amfc
    >>> model = amfc.model_statespace(amfc.Scenario.paper("fig4a"))
    >>> round(float(model.dcgain()), 12)
    1.0
    """
    control = _control("amfc.model_statespace")
    m = _reference_model(scenario)
    return control.ss(
        m["a_m"],
        m["b_m"],
        [[1.0, 0.0]],
        [[0.0]],
        inputs=["r_m_per_s"],
        outputs=["v_model_m_per_s"],
        states=["v_model_m_per_s", "a_model_m_per_s2"],
        name=f"{scenario.name}_model",
    )


def frequency_response(
    scenario: Scenario,
    velocity_m_per_s: Optional[float] = None,
    f_min_hz: float = 0.1,
    f_max_hz: float = 1000.0,
    points: int = 200,
) -> Any:
    """``amfc bode``'s table: the frequency responses of the scenario's loop linearised at v*.

    The plant i -> v (with the valve and the sensor delay), the reference model r -> v_m, and
    the PID's and the AMFC's closed loops r -> v, computed by the same code as ``amfc bode``
    (docs/model.md §12), so the numbers are its CSV's.

    Parameters
    ----------
    scenario : Scenario
    velocity_m_per_s : float, optional
        The operating point v* (m/s); default: the command's nominal value.
    f_min_hz, f_max_hz : float, default 0.1 and 1000
        The frequency range (Hz).
    points : int, default 200
        Frequencies, log-spaced from ``f_min_hz`` to ``f_max_hz`` (2 to 100000).

    Returns
    -------
    pandas.DataFrame
        One row per frequency, the columns of ``amfc bode --csv``: ``f_hz``,
        ``plant_gain_db``, ``plant_phase_deg``, ``model_gain_db``, ``model_phase_deg``,
        ``pid_loop_gain_db``, ``pid_loop_phase_deg``, ``amfc_loop_gain_db``,
        ``amfc_loop_phase_deg`` (NaN where the CSV's cell is empty). ``df.attrs`` holds the
        rest of ``amfc bode --json``: ``scenario``, ``operating_point``, ``loop_terms`` and
        ``margins`` (the PID open loop's).

    Raises
    ------
    ImportError
        When pandas is not installed: ``pip install amfc[pandas]``.
    ScenarioError
        For a bad grid (``f_max_hz must be > f_min_hz = ...``) or a velocity the plant cannot
        hold.

    Examples
    --------
    >>> import amfc
    >>> df = amfc.frequency_response(amfc.Scenario.paper("fig4a"), points=50)
    >>> len(df), list(df.columns[:3])
    (50, ['f_hz', 'plant_gain_db', 'plant_phase_deg'])
    >>> sorted(df.attrs["margins"])[:2]
    ['gain_crossover_hz', 'gain_margin_db']
    """
    import numpy

    try:
        import pandas
    except ImportError as e:
        raise ImportError(
            "amfc.frequency_response needs pandas: pip install amfc[pandas] (or pip install pandas)"
        ) from e
    d = _frequency_response(scenario, velocity_m_per_s, f_min_hz, f_max_hz, points)
    columns = list(d["columns"])
    df = pandas.DataFrame({c: numpy.asarray(d[c], dtype=float) for c in columns}, columns=columns)
    df.attrs.update({k: d[k] for k in ("scenario", "operating_point", "loop_terms", "margins")})
    return df
