"""The observer section of amfc.design (docs/model.md §13): the Kalman gain against SciPy's
solve_discrete_are, b0 and the design rule's window by hand, the observer keys through
with_overrides and to_dict, the run's refusal until the loop runs an observer, and
amfc.tune's seeds."""

import warnings
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

import amfc

ROOT = Path(__file__).resolve().parents[3]
FIG4A = ROOT / "scenarios" / "fig4a.toml"


def kalman(fig4a, q, sigma, period_s=5e-5):
    s = fig4a.with_overrides(
        {
            "simulation.controller_period_s": period_s,
            "sensor.acceleration": "observer",
            "observer.kind": "kalman",
            "observer.process_noise": q,
            "observer.measurement_noise_std_m_per_s": sigma,
        }
    )
    return amfc.design(s)["observer"]["in_use"]


@pytest.mark.parametrize(
    "q, sigma, period_s",
    [
        (1e3, 7.5e-5, 5e-5),
        (1.0, 7.5e-5, 5e-5),
        (1e6, 3e-4, 5e-5),
        (1e9, 1.5e-5, 1e-4),
        (1e12, 1e-3, 5e-5),
    ],
)
def test_the_kalman_gain_is_scipys_solve_discrete_are(fig4a, q, sigma, period_s):
    k = kalman(fig4a, q, sigma, period_s)
    t = period_s
    f = np.array([[1.0, t, 0.0], [0.0, 1.0, t], [0.0, 0.0, 1.0]])
    h = np.array([[1.0, 0.0, 0.0]])
    w = np.diag([0.0, 0.0, q])
    r = np.array([[sigma**2]])
    p = scipy.linalg.solve_discrete_are(f.T, h.T, w, r)
    gain = (p @ h.T / (h @ p @ h.T + r)).ravel()
    assert k["kind"] == "kalman"
    assert k["period_s"] == t
    np.testing.assert_allclose(k["gain"], gain, rtol=1e-9)
    np.testing.assert_allclose(k["covariance"], p, rtol=1e-8)
    # The estimation error's dynamics (I - K H) F are stable.
    radius = max(abs(np.linalg.eigvals((np.eye(3) - np.outer(gain, h)) @ f)))
    assert k["spectral_radius"] == pytest.approx(radius, rel=1e-9)
    assert radius < 1.0


def test_b0_and_the_window_at_fig4a_by_hand(fig4a):
    noisy = fig4a.with_overrides({"sensor.velocity_noise_std_m_per_s": 0.005 * 0.015})
    o = amfc.design(noisy)["observer"]
    a, m, beta, vt, ki, ps, b, c0, v = 1.52e-3, 53.4, 3.43e8, 1.79e-3, 1.62e-9, 6.86e6, 88.2, 4.9e6, 0.015
    b0 = (a / m) * (4 * beta / vt) * ki * np.sqrt(ps - (b * v + c0 * v * v) / a)
    assert o["input_gain"] == pytest.approx(b0, rel=1e-12)
    assert round(o["input_gain"], 3) == 87.535
    window = o["window"]
    w_m, t, sigma, r = 165.44, 5e-5, 0.005 * 0.015, 0.015
    noise = ((0.02 * w_m * r / sigma) ** 2 / (1.75 * t)) ** (1 / 3)
    assert window["lower_rad_per_s"] == pytest.approx(3 * w_m, rel=1e-15)
    assert window["sampling_rad_per_s"] == pytest.approx(0.1 / t, rel=1e-15)
    assert window["delay_rad_per_s"] is None
    assert window["noise_rad_per_s"] == pytest.approx(noise, rel=1e-12)
    assert window["upper_bound"] == "noise"
    assert not window["empty"]
    assert window["bandwidth_rad_per_s"] == pytest.approx(noise, rel=1e-12)
    assert o["acceleration_noise_std_m_per_s2"] == pytest.approx(
        sigma * np.sqrt(1.75 * t * noise**3), rel=1e-12
    )
    assert o["in_use"] is None
    # The design report's text and dict are one: the CLI's `amfc design --json` has the same keys.
    assert "Observer design" in amfc.design(noisy)._repr_html_()


def test_the_observer_keys_round_trip_through_a_dict_and_the_loop_runs_it(fig4a):
    s = fig4a.with_overrides(
        {
            "sensor.velocity_noise_std_m_per_s": 7.5e-5,
            "sensor.acceleration": "observer",
            "observer": {"kind": "model_eso", "bandwidth_rad_per_s": 800.0},
        }
    )
    d = s.to_dict()
    assert d["observer"] == {"kind": "model_eso", "bandwidth_rad_per_s": 800.0}
    assert amfc.Scenario.from_dict(d) == s
    o = amfc.design(s)["observer"]["in_use"]
    assert (o["kind"], o["bandwidth_rad_per_s"], o["bandwidth_source"]) == ("model_eso", 800.0, "given")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", amfc.DesignWarning)
        run = amfc.simulate(s, "amfc")
    # The loop runs through the observer: the acceleration the AMFC used is its estimate, finite
    # from the first instant, and the run stays off the limit cycle of a differentiated one.
    assert np.all(np.isfinite(run.a_meas_m_per_s2))
    assert abs(run.metrics["ss_error_pct"]) < 6.0 and run.metrics["ripple_pct"] < 5.0
    with pytest.raises(amfc.ScenarioError) as e:
        fig4a.with_overrides({"sensor.acceleration": "observer", "observer.process_noise": 1e3})
    assert str(e.value) == f"{FIG4A}: observer.process_noise: not used by the eso observer"


def test_the_pid_controller_takes_the_derivative_filter(fig4a):
    filtered = amfc.PidController.from_scenario(
        fig4a.with_overrides({"pid.derivative_filter_time_constant_s": 1e-3})
    )
    plain = amfc.PidController.from_scenario(fig4a)
    # At rest with no error, the first sample's filtered acceleration is 0, the plain one reads it.
    assert filtered.update(0.0, 0.015, 0.015, 10.0) == 0.0
    assert plain.update(0.0, 0.015, 0.015, 10.0) == pytest.approx(-0.66736 * 10.0)
    # The next sample reads T / (T_f + T) of the measured acceleration.
    c = 5e-5 / (1e-3 + 5e-5)
    assert filtered.update(5e-5, 0.015, 0.015, 10.0) == pytest.approx(-0.66736 * c * 10.0)


def test_tune_seeds_need_noise(fig4a):
    with pytest.raises(amfc.ScenarioError) as e:
        amfc.tune(fig4a, seeds=3)
    assert str(e.value) == (
        f"{FIG4A}: tune.seeds: is 3, but the scenario has no noise "
        "(sensor.velocity_noise_std_m_per_s = 0): every seed gives the same run; tune with 1 seed"
    )
    with pytest.raises(amfc.ScenarioError) as e:
        amfc.tune(fig4a, seeds=0)
    assert str(e.value) == "tune.seeds must be >= 1 (got 0)"
