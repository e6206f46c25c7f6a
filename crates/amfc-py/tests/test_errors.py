"""Every error path of the Python API raises the exception its docstring documents.

One table of (what is called, the call, the exception, the message): each call raises exactly
that exception type (not a subclass or a parent), with the message, and the callable's numpydoc
``Raises`` section names it. ScenarioError is a ValueError and SimulationError a RuntimeError, so
``except ValueError`` catches every bad input and ``except RuntimeError`` every failed run.
"""

import inspect
import re
import sys
from pathlib import Path

import numpy as np
import pytest

import amfc

ROOT = Path(__file__).resolve().parents[3]
FIG4A = ROOT / "scenarios" / "fig4a.toml"
GRID = Path(__file__).resolve().parent / "data" / "sweep_grid.toml"


@pytest.fixture(scope="module")
def s():
    return amfc.Scenario.from_toml(FIG4A)


def _diverging(s):
    return s.with_overrides(
        {"simulation.dt_s": 2e-3, "controllers": ["open_loop"], "open_loop.current_ma": 15}
    )


# (id, documented in, call(s, tmp_path), exception, message regex)
CASES = [
    # Reading scenarios.
    ("scenario_missing", amfc.Scenario.from_toml, lambda s, d: amfc.Scenario.from_toml(d / "nope.toml"),
     amfc.ScenarioError, r"nope\.toml: cannot read scenario: No such file"),
    ("scenario_directory", amfc.Scenario.from_toml, lambda s, d: amfc.Scenario.from_toml(d),
     amfc.ScenarioError, r": cannot read scenario: Is a directory"),
    ("scenario_not_utf8", amfc.Scenario.from_toml,
     lambda s, d: (d / "x.toml").write_bytes(b'name = "\xff"\n') and amfc.Scenario.from_toml(d / "x.toml"),
     amfc.ScenarioError, r"x\.toml: cannot read scenario: stream did not contain valid UTF-8"),
    ("scenario_syntax", amfc.Scenario.from_toml_str, lambda s, d: amfc.Scenario.from_toml_str("name = = 1"),
     amfc.ScenarioError, r"^<string>:1:\d+: "),
    ("scenario_invalid", amfc.Scenario.from_toml_str,
     lambda s, d: amfc.Scenario.from_toml_str(FIG4A.read_text().replace("mass_kg = 53.4", "mass_kg = -1.0")),
     amfc.ScenarioError, r"^<string>: plant.mass_kg must be finite and > 0 \(got -1\)$"),
    # Overrides: a bad value is ScenarioError; a value of no scenario type TypeError.
    ("override_wrong_toml_type", amfc.Scenario.with_overrides, lambda s, d: s.with_overrides({"plant.mass_kg": "abc"}),
     amfc.ScenarioError, r"plant.mass_kg"),
    ("override_unknown_key", amfc.Scenario.with_overrides, lambda s, d: s.with_overrides({"plant.mas_kg": 1.0}),
     amfc.ScenarioError, r"unknown field `mas_kg`"),
    ("override_out_of_range", amfc.Scenario.with_overrides, lambda s, d: s.with_overrides({"plant.mass_kg": -1}),
     amfc.ScenarioError, r"plant.mass_kg must be finite and > 0 \(got -1\)$"),
    ("override_python_type", amfc.Scenario.with_overrides, lambda s, d: s.with_overrides({"plant.mass_kg": object()}),
     TypeError, r"^plant.mass_kg: cannot use a object as a scenario value"),
    ("override_key_type", amfc.Scenario.with_overrides, lambda s, d: s.with_overrides({1: 2.0}),
     TypeError, r"dotted str paths"),
    ("override_int_overflow", amfc.Scenario.with_overrides,
     lambda s, d: s.with_overrides({"simulation.record_every": 2**70}),
     amfc.ScenarioError, r"fig4a\.toml: simulation\.record_every: integer 1180591620717411303424 does not fit in 64 bits$"),
    ("override_contains_itself", amfc.Scenario.with_overrides,
     lambda s, d: s.with_overrides({"controllers": (lambda x: x.append(x) or x)([])}),
     amfc.ScenarioError, r"fig4a\.toml: controllers: lists and dicts nest more than 64 levels deep"),
    # Runs.
    ("simulate_unknown_controller", amfc.simulate, lambda s, d: amfc.simulate(s, "lqr"),
     amfc.ScenarioError, r'unknown controller "lqr"'),
    ("simulate_bad_design", amfc.simulate,
     lambda s, d: amfc.simulate(s.with_overrides({"controllers": ["pid"], "amfc.z2_max": 0.001}), "amfc"),
     amfc.ScenarioError, r"amfc.z2_max = 0.001 must be >= Z2min = z_p,min / z_m"),
    ("simulate_diverges", amfc.simulate, lambda s, d: amfc.simulate(_diverging(s), "open_loop"),
     amfc.SimulationError, r"^open_loop run failed: .*fig4a\.toml: simulation diverged at t = .* \(try simulation\.dt_s <= "),
    # Reports.
    ("design_impossible", amfc.design,
     lambda s, d: amfc.design(s.with_overrides({"controllers": ["pid"], "amfc.z2_max": 0.001})),
     amfc.ScenarioError, r"amfc.z2_max = 0.001 must be >= Z2min = z_p,min / z_m"),
    ("linearize_unreachable", amfc.linearize, lambda s, d: amfc.linearize(s, 1.0),
     amfc.ScenarioError, r"^operating point v\* = 1 m/s is unreachable"),
    ("linearize_nan", amfc.linearize, lambda s, d: amfc.linearize(s, float("nan")),
     amfc.ScenarioError, r"^velocity_m_per_s must be finite \(got NaN\)$"),
    ("lyap_not_square", amfc.lyap, lambda s, d: amfc.lyap(np.zeros((2, 3)), np.eye(2)),
     ValueError, r"^A must be square, n x n with 1 <= n <= 16 \(got 2 x 3\)$"),
    ("lyap_q_mismatch", amfc.lyap, lambda s, d: amfc.lyap(-np.eye(2), np.eye(3)),
     ValueError, r"^Q must be 2 x 2 \(got 3 x 3\)$"),
    ("lyap_1d", amfc.lyap, lambda s, d: amfc.lyap(np.ones(3), np.eye(3)),
     ValueError, r"^A must be a 2-D array \(n x n\) \(got a 1-D array of shape \(3,\)\)$"),
    ("lyap_not_hurwitz", amfc.lyap, lambda s, d: amfc.lyap(np.array([[0.0, 1.0], [-1.0, 0.0]]), np.eye(2)),
     amfc.ScenarioError, r"^A is not Hurwitz: max real part of eigenvalues is 0 \(must be < 0\)$"),
    ("lyap_non_finite", amfc.lyap, lambda s, d: amfc.lyap(-np.eye(2), np.full((2, 2), np.inf)),
     amfc.ScenarioError, r"^Q must be finite in every entry"),
    ("lyap_complex", amfc.lyap, lambda s, d: amfc.lyap(-np.eye(2) + 0j, np.eye(2)),
     TypeError, r"^A must be a real array \(got dtype complex128\)$"),
    # Sweeps.
    ("sweep_missing", amfc.Sweep.from_toml, lambda s, d: amfc.Sweep.from_toml(d / "nope.toml"),
     amfc.ScenarioError, r"nope\.toml: cannot read sweep file: No such file"),
    ("sweep_directory", amfc.sweep, lambda s, d: amfc.sweep(d),
     amfc.ScenarioError, r": cannot read sweep file: Is a directory"),
    ("sweep_bad_base", amfc.Sweep.from_toml_str, lambda s, d: amfc.Sweep.from_toml_str('base = "nope.toml"\n', d),
     amfc.ScenarioError, r"^<string>: base: cannot read scenario .*nope\.toml: "),
    ("sweep_bad_axis", amfc.Sweep.from_toml_str,
     lambda s, d: amfc.Sweep.from_toml_str('base = "fig4a.toml"\n[grid]\n"amfc.theta" = { values = [] }\n', ROOT / "scenarios"),
     amfc.ScenarioError, r"^<string>: grid.amfc.theta: values must not be empty$"),
    ("sweep_override_type", amfc.Sweep.from_toml, lambda s, d: amfc.Sweep.from_toml(GRID, overrides={"plant.mass_kg": [object()]}),
     TypeError, r"^plant.mass_kg\[0\]: cannot use a object"),
    ("sweep_override_value", amfc.Sweep.from_toml, lambda s, d: amfc.Sweep.from_toml(GRID, overrides={"plant.mass_kg": -2.0}),
     amfc.ScenarioError, r"sweep_grid\.toml: base scenario .*fig4a\.toml: plant.mass_kg must be finite and > 0 \(got -2\)$"),
    ("sweep_case_out_of_range", amfc.Sweep.run_cases, lambda s, d: amfc.Sweep.from_toml(GRID).run_cases([99]),
     IndexError, r"^case 99 is out of range: the sweep has 12 cases$"),
    ("sweep_negative_jobs", amfc.sweep, lambda s, d: amfc.sweep(GRID, jobs=-1),
     ValueError, r"^jobs must be 0 \(one per core\) or 1 to 1024 \(got -1\)$"),
    ("sweep_too_many_jobs", amfc.sweep, lambda s, d: amfc.sweep(GRID, jobs=1025),
     ValueError, r"^jobs must be 0 \(one per core\) or 1 to 1024 \(got 1025\)$"),
    ("sweep_str_jobs", amfc.sweep, lambda s, d: amfc.sweep(GRID, jobs="2"),
     TypeError, r"^jobs must be an int \(got '2', a str\)$"),
    ("run_cases_negative_jobs", amfc.Sweep.run_cases, lambda s, d: amfc.Sweep.from_toml(GRID).run_cases([0], jobs=-1),
     ValueError, r"^jobs must be 0 \(one per core\) or 1 to 1024 \(got -1\)$"),
    ("run_cases_too_many_jobs", amfc.Sweep.run_cases, lambda s, d: amfc.Sweep.from_toml(GRID).run_cases([0], 2**70),
     ValueError, r"^jobs must be 0 \(one per core\) or 1 to 1024 \(got 9\.223372036854776e18\)$"),
]


def raises_section(obj) -> str:
    doc = inspect.getdoc(obj) or ""
    match = re.search(r"Raises\n------\n(.*?)(?:\n\n[A-Z][a-z]+\n-+\n|\Z)", doc, re.S)
    assert match, f"{obj.__qualname__} has no Raises section"
    return match.group(1)


@pytest.mark.parametrize("name,documented_in,call,exception,message", CASES, ids=[c[0] for c in CASES])
def test_every_error_path_raises_the_documented_exception(s, tmp_path, name, documented_in, call, exception, message):
    with pytest.raises(Exception) as e:
        call(s, tmp_path)
    assert type(e.value) is exception, f"{name}: {type(e.value).__name__}: {e.value}"
    assert re.search(message, str(e.value)), f"{name}: {e.value}"
    names = re.findall(r"^(\w+(?:, \w+)*)$", raises_section(documented_in), re.M)
    documented = {n for line in names for n in line.split(", ")}
    assert exception.__name__ in documented, (documented_in.__qualname__, documented)


def test_input_errors_are_value_errors_and_run_failures_runtime_errors(s):
    with pytest.raises(ValueError):
        s.with_overrides({"plant.mass_kg": -1})
    with pytest.raises(RuntimeError):
        amfc.simulate(_diverging(s), "open_loop")


def test_to_pandas_without_pandas_is_an_import_error(s, monkeypatch):
    run = amfc.simulate(s.with_overrides({"simulation.duration_s": 0.01}), "pid")
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(ImportError, match=r"^Run\.to_pandas\(\) needs pandas \(pip install pandas\)"):
        run.to_pandas()
    assert "ImportError" in raises_section(amfc.Run.to_pandas)


def test_the_cli_and_python_agree_on_a_directory_given_as_scenario(cli, tmp_path):
    with pytest.raises(amfc.ScenarioError) as e:
        amfc.Scenario.from_toml(tmp_path)
    result = cli.run("check", str(tmp_path))
    assert result.returncode == 2, result.stderr
    assert str(e.value) == cli.error(result)
