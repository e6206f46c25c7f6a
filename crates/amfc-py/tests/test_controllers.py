"""amfc.AmfcController, amfc.PidController and amfc.simulate(scenario, controller=obj): the
discrete controllers in a user's own loop, and a user's controller in the simulator."""

import math
import warnings

import numpy as np
import pytest

import amfc


@pytest.fixture(scope="module")
def builtin(fig4a):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", amfc.DesignWarning)
        return {c: amfc.simulate(fig4a, c) for c in ("amfc", "hgmfc", "pid")}


def relative(a, b, scale):
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b)))) / scale


@pytest.mark.parametrize("law, name", [("linear", "amfc"), ("relay", "hgmfc")])
def test_amfc_controller_driven_by_simulate_is_the_builtin_run(fig4a, builtin, law, name):
    c = amfc.AmfcController.from_scenario(fig4a, law=law)
    run = amfc.simulate(fig4a, controller=c)
    ref = builtin[name]
    assert run.controller == "AmfcController"
    assert len(run) == len(ref)
    for column in ("v_m_per_s", "p_l_pa", "i_ma", "v_model_m_per_s", "a_m_per_s2"):
        a, b = getattr(run, column), getattr(ref, column)
        scale = max(float(np.max(np.abs(b))), 1e-300)
        assert relative(a, b, scale) <= 1e-9, column
    for key, value in ref.metrics.items():
        if value is None:
            assert run.metrics[key] is None
        else:
            assert run.metrics[key] == pytest.approx(value, rel=1e-9, abs=1e-15), key
    # The object's own state advanced with the run: its model sits near r at the end.
    assert c.model_state[0] == pytest.approx(0.015, rel=1e-3)


def test_amfc_controller_in_a_users_loop_follows_the_simulators_samples(fig4a, builtin):
    """Fed the simulator's measurements sample by sample, the discrete AMFC gives its currents."""
    ref = builtin["amfc"]
    c = amfc.AmfcController.from_scenario(fig4a)
    currents = [
        c.update(t, r, v, a)
        for t, r, v, a in zip(ref.t_s, ref.r_m_per_s, ref.v_m_per_s, ref.a_m_per_s2)
    ]
    assert relative(currents, ref.i_ma, 15.0) <= 1e-9
    assert c.period_s == pytest.approx(5e-5)
    assert c.law == "linear"


def test_output_then_advance_is_update_and_reset_goes_back_to_rest(fig4a):
    a = amfc.AmfcController.from_scenario(fig4a)
    b = amfc.AmfcController.from_scenario(fig4a)
    for k in range(50):
        m = (k * 5e-5, 0.015, 0.0001 * k, 0.01 * k)
        u = a.output(*m)
        assert a.output(*m) == u  # output does not move the state
        a.advance(*m, u)
        assert b.update(*m) == u
    assert a.model_state == b.model_state
    a.reset()
    assert a.model_state == (0.0, 0.0)
    assert a.update(0.0, 0.015, 0.0, 0.0) == 0.0
    p = amfc.PidController.from_scenario(fig4a)
    q = amfc.PidController.from_scenario(fig4a)
    for k in range(50):
        m = (k * 5e-5, 0.015, 0.0003 * k, 0.0)
        u = p.output(*m)
        p.advance(*m, u)
        assert q.update(*m) == u
    assert p.integral_m == q.integral_m > 0.0
    p.reset()
    assert p.integral_m == 0.0


def test_pid_controller_is_the_continuous_pid_within_its_bound(fig4a, builtin):
    run = amfc.simulate(fig4a, controller=amfc.PidController.from_scenario(fig4a))
    assert run.controller == "PidController"
    # The trapezoidal integral against the continuous one (bound in amfc_control::pid).
    assert 0.0 < relative(run.v_m_per_s, builtin["pid"].v_m_per_s, 0.015) < 1e-8


def test_non_finite_measurements_hold_the_last_output(fig4a):
    c = amfc.AmfcController.from_scenario(fig4a)
    c.update(0.0, 0.015, 0.0, 0.0)
    u = c.update(5e-5, 0.015, 0.0, 0.0)
    state = c.model_state
    for bad in (math.nan, math.inf, -math.inf):
        assert c.update(1e-4, 0.015, bad, 0.0) == u
        assert c.output(1e-4, bad, 0.0, 0.0) == u
        assert c.model_state == state
    p = amfc.PidController.from_scenario(fig4a)
    u = p.update(0.0, 0.015, 0.0, 0.0)
    assert p.update(5e-5, 0.015, math.nan, 0.0) == u


def test_a_users_class_and_a_callable(fig4a):
    class Proportional:
        """u = Kp (r - v): a user's own controller."""

        def __init__(self):
            self.calls = []

        def update(self, t_s, r_m_per_s, v_m_per_s, a_m_per_s2):
            self.calls.append(t_s)
            return 4e3 * (r_m_per_s - v_m_per_s)

    p = Proportional()
    run = amfc.simulate(fig4a, controller=p)
    assert run.controller == "Proportional"
    # Called once per controller period, at the sample instants.
    assert len(p.calls) == len(run)
    assert p.calls[:3] == pytest.approx([0.0, 5e-5, 1e-4])
    # The valve limit applies to what it returns (60 mA asked at rest).
    assert run.i_ma[0] == 15.0
    assert np.all(np.abs(run.i_ma) <= 15.0)

    def proportional(t_s, r_m_per_s, v_m_per_s, a_m_per_s2):
        return 4e3 * (r_m_per_s - v_m_per_s)

    fn_run = amfc.simulate(fig4a, controller=proportional)
    assert fn_run.controller == "proportional"
    np.testing.assert_array_equal(fn_run.v_m_per_s, run.v_m_per_s)
    # A slower controller period: called once per period, the current held between.
    slow = fig4a.with_overrides({"simulation.controller_period_s": 2e-4})
    p = Proportional()
    run = amfc.simulate(slow, controller=p)
    assert len(p.calls) == (len(run) - 1) // 4 + 1
    assert run.i_ma[1] == run.i_ma[0] == run.i_ma[3]


def test_an_exception_in_update_comes_out_as_itself(fig4a):
    class Boom(Exception):
        pass

    class Failing:
        def __init__(self):
            self.n = 0

        def update(self, t_s, r, v, a):
            self.n += 1
            if self.n == 10:
                raise Boom(f"sensor lost at {t_s}")
            return 1.0

    f = Failing()
    with pytest.raises(Boom, match="sensor lost"):
        amfc.simulate(fig4a, controller=f)
    assert f.n == 10  # abandoned at once


def test_bad_returns_name_the_time_and_the_value(fig4a):
    def late_nan(t_s, r, v, a):
        return math.nan if t_s > 1e-3 else 1.0

    with pytest.raises(amfc.SimulationError, match=r"t = 0\.00105.* not a finite current \(got NaN\)"):
        amfc.simulate(fig4a, controller=late_nan)

    def text(t_s, r, v, a):
        return "3 mA" if t_s > 2e-4 else 1.0

    with pytest.raises(TypeError, match=r"returned '3 mA' at t = 0\.00025\d* s: expected a number"):
        amfc.simulate(fig4a, controller=text)

    with pytest.raises(TypeError, match="controller must be one of"):
        amfc.simulate(fig4a, controller=42)
    with pytest.raises(amfc.ScenarioError, match="unknown controller"):
        amfc.simulate(fig4a, controller="lqr")


def test_a_bad_law_is_a_value_error(fig4a):
    with pytest.raises(ValueError, match='law must be "linear"'):
        amfc.AmfcController.from_scenario(fig4a, law="bang-bang")
