"""amfc.lyap, amfc.design and amfc.linearize: numpy conversions, the paper's design numbers, and
python-control's Lyapunov convention checked against scipy."""

import math
from pathlib import Path

import numpy as np
import pytest

import amfc

ROOT = Path(__file__).resolve().parents[3]
FIG4A = ROOT / "scenarios" / "fig4a.toml"


def random_stable(n: int, rng: np.random.Generator) -> np.ndarray:
    """A real n x n matrix with eigenvalues (real, or complex pairs) whose real parts are in
    [-10, -0.1], made non-normal by a well-conditioned similarity transform."""
    t = np.zeros((n, n))
    i = 0
    while i < n:
        re = -rng.uniform(0.1, 10.0)
        if i + 1 < n and rng.random() < 0.5:
            im = rng.uniform(0.1, 10.0)
            t[i : i + 2, i : i + 2] = [[re, im], [-im, re]]
            i += 2
        else:
            t[i, i] = re
            i += 1
    t += np.triu(rng.uniform(-1.0, 1.0, (n, n)), k=2)
    u, _ = np.linalg.qr(rng.standard_normal((n, n)))
    w, _ = np.linalg.qr(rng.standard_normal((n, n)))
    s = u @ np.diag(rng.uniform(0.5, 2.0, n)) @ w
    return s @ t @ np.linalg.inv(s)


def random_spd(n: int, rng: np.random.Generator) -> np.ndarray:
    m = rng.standard_normal((n, n))
    return m @ m.T + n * np.eye(n)


@pytest.mark.parametrize("n", [2, 3, 4, 5, 6])
@pytest.mark.parametrize("seed", range(10))
def test_lyap_agrees_with_scipy(n, seed):
    scipy_linalg = pytest.importorskip("scipy.linalg")
    rng = np.random.default_rng(1000 * n + seed)
    a = random_stable(n, rng)
    re = np.linalg.eigvals(a).real
    assert np.all((re >= -10.0 - 1e-9) & (re <= -0.1 + 1e-9))
    q = random_spd(n, rng) if seed % 2 == 0 else rng.standard_normal((n, n))
    x = amfc.lyap(a, q)
    assert x.shape == (n, n) and x.dtype == np.float64
    residual = np.linalg.norm(a @ x + x @ a.T + q)
    assert residual <= 1e-9 * np.linalg.norm(q)
    # scipy solves A X + X A^H = Q, so python-control's lyap(A, Q) is scipy's (A, -Q).
    expected = scipy_linalg.solve_continuous_lyapunov(a, -q)
    assert np.linalg.norm(x - expected) <= 1e-9 * np.linalg.norm(expected)
    if seed % 2 == 0:
        assert np.allclose(x, x.T, rtol=0, atol=1e-12 * np.linalg.norm(x))
        assert np.linalg.eigvalsh((x + x.T) / 2).min() > 0


def test_lyap_takes_any_layout_and_real_dtype():
    a = np.array([[0.0, 1.0], [-2.0, -3.0]])
    x = amfc.lyap(a, np.eye(2))
    assert np.array_equal(amfc.lyap(a.tolist(), [[1, 0], [0, 1]]), x)
    assert np.array_equal(amfc.lyap(np.asfortranarray(a), np.eye(2, dtype=np.int64)), x)
    big = np.zeros((4, 4))
    big[::2, ::2] = a
    assert np.array_equal(amfc.lyap(big[::2, ::2], np.eye(2, dtype=np.float32)), x)
    # A transposed view (Fortran order underneath) is A^T, not A.
    xt = amfc.lyap(a.T, np.eye(2))
    assert np.allclose(a.T @ xt + xt @ a + np.eye(2), 0.0, atol=1e-12)


@pytest.mark.parametrize(
    "a,q,message",
    [
        (np.zeros(3), np.eye(2), r"^A must be a 2-D array \(n x n\) \(got a 1-D array of shape \(3,\)\)$"),
        (np.zeros((2, 2, 2)), np.eye(2), r"^A must be a 2-D array \(n x n\) \(got a 3-D array of shape \(2, 2, 2\)\)$"),
        (np.zeros((2, 3)), np.eye(2), r"^A must be square, n x n with 1 <= n <= 16 \(got 2 x 3\)$"),
        (-np.eye(2), np.eye(3), r"^Q must be 2 x 2 \(got 3 x 3\)$"),
        (-np.eye(2), np.ones((2, 3)), r"^Q must be 2 x 2 \(got 2 x 3\)$"),
        (-np.eye(2), np.float64(1.0), r"^Q must be a 2-D array \(n x n\) \(got a 0-D array of shape \(\)\)$"),
        (-np.eye(17), np.eye(17), r"^A must be square, n x n with 1 <= n <= 16 \(got 17 x 17\)$"),
    ],
)
def test_lyap_wrong_shapes_raise_value_error_naming_argument_and_shapes(a, q, message):
    with pytest.raises(ValueError, match=message) as e:
        amfc.lyap(a, q)
    assert type(e.value) is ValueError


def test_lyap_rejects_non_hurwitz_non_finite_and_non_real():
    with pytest.raises(amfc.ScenarioError, match=r"^A is not Hurwitz: max real part of eigenvalues is 1 \(must be < 0\)$"):
        amfc.lyap(np.eye(2), np.eye(2))
    with pytest.raises(amfc.ScenarioError, match=r"^Q must be finite in every entry \(got NaN\)$"):
        amfc.lyap(-np.eye(2), np.array([[1.0, np.nan], [0.0, 1.0]]))
    with pytest.raises(TypeError, match=r"^A must be a real array \(got dtype complex128\)$"):
        amfc.lyap(-np.eye(2) + 0j, np.eye(2))
    with pytest.raises(TypeError, match=r"^A must be a 2-D array of real numbers"):
        amfc.lyap("abc", np.eye(2))
    with pytest.raises(TypeError):
        amfc.lyap(-np.eye(2))  # Q is required


def test_design_gives_the_papers_numbers(fig4a):
    d = amfc.design(fig4a)
    assert math.isclose(d["w_p_rad_per_s"], 182.11, rel_tol=5e-5)
    assert math.isclose(d["z1_computed"], 1.1007, rel_tol=5e-5)
    assert d["z1"] == 1.1 and d["xi_b"] == 1946.1
    assert math.isclose(d["xi_b_eqn26"], 27317.0, rel_tol=1e-4)
    assert math.isclose(d["z2_min"], 0.00695, rel_tol=2e-3)
    assert math.isclose(d["q22_bound"], 1.2988, rel_tol=1e-4)
    assert math.isclose(d["fast_loop_gain"], 0.28, rel_tol=0.01)
    assert math.isclose(d["effective_gain"], 2.5424e6, rel_tol=1e-4)
    for key in ("q", "p"):
        assert isinstance(d[key], np.ndarray) and d[key].shape == (2, 2) and d[key].dtype == np.float64
    assert math.isclose(d["p"][1, 1], 2.4e-5, rel_tol=1e-10)
    assert math.isclose(d["p"][0, 1], 0.005005, rel_tol=1e-3)
    assert d["p"][0, 1] == d["p"][1, 0]
    assert np.array_equal(d["q"], np.array([[274.0, 0.0], [0.0, 0.00142439585654]]))
    # A_m^T P + P A_m = -Q, i.e. lyap(A_m^T, Q): the report's P solves it.
    w_m, z_m = d["w_m_rad_per_s"], d["z_m"]
    a_m = np.array([[0.0, 1.0], [-w_m**2, -2 * z_m * w_m]])
    assert np.allclose(amfc.lyap(a_m.T, d["q"]), d["p"], rtol=1e-12, atol=0)
    # Qtilde at Z2min, 1 and Z2max: (-0.0132, 331.54), (0.00237, 331.54), (-0.0385, 331.63).
    assert [q["z2"] for q in d["qtilde"]][1] == 1.0
    assert all(q["qtilde"].shape == (2, 2) for q in d["qtilde"])
    expected = np.array([[-0.0132, 331.54], [0.00237, 331.54], [-0.0385, 331.63]])
    eigenvalues = np.array([q["eigenvalues"] for q in d["qtilde"]])
    assert np.allclose(eigenvalues, expected, rtol=5e-3, atol=0)
    assert np.allclose([np.linalg.eigvalsh(q["qtilde"]) for q in d["qtilde"]], eigenvalues, rtol=1e-9)
    assert [q["positive_definite"] for q in d["qtilde"]] == [False, True, False]
    assert d["qtilde_positive_definite"] is False
    assert d["ultimate_bound"]["exists"] is False
    assert d["ultimate_bound"]["reason"].startswith("Qtilde is not positive definite over Z2")
    assert len(d["warnings"]) == 2 and all("not positive definite" in w["message"] for w in d["warnings"])
    assert all(w["id"] == "qtilde_not_positive_definite" for w in d["warnings"])
    # One schema with `amfc design --json` (issue 27): the scenario's name first.
    assert list(d)[0] == "scenario" and d["scenario"] == "fig4a"
    assert d["u_max_ma"] == 15.0 and d["controller_period_s"] == 5e-5


def test_design_reports_an_ultimate_bound_when_one_exists(fig4a):
    # docs/model.md §3: more damping opens the window of eqn 40; Z1 from the plant, Z2 up to 1.
    text = fig4a.to_toml().replace("z1 = 1.1\n", "")
    damped = amfc.Scenario.from_toml_str(text).with_overrides(
        {"plant.viscous_damping_n_s_per_m": 5000.0, "load.coefficient": 0.0, "amfc.z2_max": 1.0}
    )
    probe = amfc.design(damped)
    d = amfc.design(damped.with_overrides({"amfc.q22": 1.5 * probe["q22_bound"]}))
    assert d["qtilde_positive_definite"] is True
    bound = d["ultimate_bound"]
    assert set(bound) == {
        "exists", "xi_r", "xi_x", "xi_a", "c", "b_min", "lambda_min_qtilde", "rho", "v_level", "vacuous"
    }
    assert bound["exists"] is True
    assert bound["rho"] > 0 and math.isfinite(bound["rho"])
    assert bound["xi_r"] == 0.015
    assert isinstance(bound["vacuous"], bool)


def test_design_errors_name_the_scenario(fig4a):
    no_amfc = fig4a.with_overrides({"controllers": ["pid"], "amfc.z2_max": 0.001})
    with pytest.raises(amfc.ScenarioError, match=rf"^{FIG4A}: amfc.z2_max = 0.001 must be >= Z2min = "):
        amfc.design(no_amfc)


def test_linearize_gives_a_p_b_p_and_the_coefficients(fig4a):
    lin = amfc.linearize(fig4a, velocity_m_per_s=0.015)
    point = lin["operating_point"]
    assert point["velocity_m_per_s"] == 0.015
    # Steady state: P_l* = (B v + C v^2) / A.
    assert math.isclose(point["p_l_pa"], (88.2 * 0.015 + 4.9e6 * 0.015**2) / 1.52e-3, rel_tol=1e-12)
    assert 0 < point["current_ma"] < 15
    assert math.isclose(lin["w_p_rad_per_s"], 182.11, rel_tol=5e-5)
    assert math.isclose(lin["d"], 2 * 4.9e6 * 0.015, rel_tol=1e-12)
    assert math.isclose(lin["k_e"], lin["k_c"] + 2.24e-13, rel_tol=1e-12)
    a_p, b_p, a_paper = lin["a_p"], lin["b_p"], lin["a_p_paper"]
    assert a_p.shape == (2, 2) and a_paper.shape == (2, 2) and b_p.shape == (2, 1)
    assert a_p[0, 0] == 0.0 and a_p[0, 1] == 1.0
    assert math.isclose(a_paper[1, 0], -lin["w_p_rad_per_s"] ** 2, rel_tol=1e-12)
    assert math.isclose(a_paper[1, 1], -2 * lin["z_p"] * lin["w_p_rad_per_s"], rel_tol=1e-12)
    assert math.isclose(a_p[1, 0], -lin["w_p_exact_rad_per_s"] ** 2, rel_tol=1e-12)
    assert math.isclose(b_p[1, 0], lin["w_p_rad_per_s"] ** 2 * lin["k_q"] / 1.52e-3, rel_tol=1e-12)
    assert amfc.linearize(fig4a, 0.0)["d"] == 0.0


def test_linearize_errors():
    s = amfc.Scenario.from_toml(FIG4A)
    with pytest.raises(amfc.ScenarioError, match=r"^velocity_m_per_s must be finite \(got NaN\)$"):
        amfc.linearize(s, velocity_m_per_s=float("nan"))
    with pytest.raises(amfc.ScenarioError, match=r"^operating point v\* = 1 m/s is unreachable"):
        amfc.linearize(s, velocity_m_per_s=1.0)
    # Beyond what the supply can drive: the message gives the bound, not NaN.
    with pytest.raises(amfc.ScenarioError) as e:
        amfc.linearize(s, 1e3)
    assert str(e.value) == (
        "operating point v* = 1000 m/s is unreachable: it needs a load pressure P_l* = 3.2237e15 Pa, "
        "beyond the supply; the largest steady "
        "speed the supply (plant.supply_pressure_pa = 6860000 Pa) can drive against the load with the "
        "current at plant.current_limit_ma = 15 mA is 0.030753 m/s"
    )
    assert "NaN" not in str(e.value)
    # Just below the bound the current is at its limit.
    assert abs(amfc.linearize(s, 0.030752)["operating_point"]["current_ma"] - 15.0) < 1e-3
    with pytest.raises(TypeError):
        amfc.linearize(s)


def test_design_equals_the_cli_design_json(fig4a, cli):
    """One schema: the dict has the keys and values of `amfc design --json` (matrices as arrays),
    the scenario's name included (issue 27: Python's lacked it)."""
    import json

    result = cli.run("design", str(FIG4A), "--json")
    assert result.returncode == 0, result.stderr
    expected = json.loads(result.stdout)
    assert expected["scenario"] == "fig4a"
    d = amfc.design(fig4a)

    def plain(x):
        if isinstance(x, np.ndarray):
            return plain(x.tolist())
        # amfc's JSON writes an infinite number as "inf" (amfc_core::json); Python keeps the
        # float.
        if isinstance(x, float) and np.isinf(x):
            return "inf" if x > 0 else "-inf"
        if isinstance(x, dict):
            return {k: plain(v) for k, v in x.items()}
        if isinstance(x, list):
            return [plain(v) for v in x]
        return x

    assert list(d) == list(expected)
    assert plain(d) == expected
