"""Commands and loads from tables in Python: files relative to the scenario, numpy arrays as
overrides, pickling with the table files' directory, and the metrics of any command."""

import math
import pickle
from pathlib import Path

import numpy as np
import pytest

import amfc

ROOT = Path(__file__).resolve().parents[3]
FIG4A = ROOT / "scenarios" / "fig4a.toml"
STEP = 'kind = "step"\nvelocity_m_per_s = 0.015'


def fig4a_text(reference: str) -> str:
    text = FIG4A.read_text()
    i = text.index("[reference]")
    j = text.index("[model]")
    return text[:i] + "[reference]\n" + reference + "\n\n" + text[j:]


def test_a_table_equal_to_a_step_gives_the_steps_arrays(fig4a):
    table = fig4a.with_overrides(
        {
            "reference": {
                "kind": "table",
                "times_s": np.array([0.0, 0.2]),
                "values_m_per_s": np.array([0.015, 0.015]),
            }
        }
    )
    for controller in ("model", "amfc", "pid"):
        a = amfc.simulate(fig4a, controller)
        b = amfc.simulate(table, controller)
        for column in a.columns:
            assert np.array_equal(getattr(a, column), getattr(b, column)), (controller, column)
        # The step-response metrics do not exist for a table; the others are the step's.
        assert b.metrics["rise_time_ms"] is None
        assert b.metrics["ss_error_pct"] is None
        assert b.metrics["ise"] == a.metrics["ise"]
        assert b.metrics["rms_error_m_per_s"] == a.metrics["rms_error_m_per_s"]


def test_table_files_are_relative_to_the_scenario_and_survive_a_pickle(tmp_path, fig4a):
    (tmp_path / "profiles").mkdir()
    (tmp_path / "profiles" / "p.csv").write_text("t_s,r_m_per_s\n0,0.015\n0.2,0.015\n")
    path = tmp_path / "table.toml"
    path.write_text(fig4a_text('kind = "table"\nfile = "profiles/p.csv"'))
    s = amfc.Scenario.from_toml(path)
    assert np.array_equal(amfc.simulate(s, "pid").v_m_per_s, amfc.simulate(fig4a, "pid").v_m_per_s)
    # Its TOML holds the points, so it parses anywhere.
    text = s.to_toml()
    assert "p.csv" not in text and "values_m_per_s = [0.015, 0.015]" in text
    assert amfc.Scenario.from_toml_str(text).to_toml() == text
    # A pickle keeps the directory (the source names the file).
    again = pickle.loads(pickle.dumps(s))
    assert again.with_overrides({"plant.mass_kg": 60.0}).to_toml() == s.with_overrides(
        {"plant.mass_kg": 60.0}
    ).to_toml()
    # From a string, the file is relative to base_dir (default: the current directory).
    src = fig4a_text('kind = "table"\nfile = "profiles/p.csv"')
    assert amfc.Scenario.from_toml_str(src, base_dir=tmp_path).to_toml() == text
    with pytest.raises(amfc.ScenarioError, match=r"^<string>: reference.file: cannot read profiles/p.csv: "):
        amfc.Scenario.from_toml_str(src)


def test_a_pickle_keeps_the_points_of_its_table_files(tmp_path, monkeypatch):
    """Issue 27, item 1: unpickling after os.chdir, without the file (a Dask worker), or after
    the file changed reads none of it: the pickle holds the points, and equals the original."""
    (tmp_path / "profiles").mkdir()
    csv = tmp_path / "profiles" / "p.csv"
    csv.write_text("t_s,r_m_per_s\n0,0\n0.1,0.015\n")
    path = tmp_path / "table.toml"
    path.write_text(fig4a_text('kind = "table"\nfile = "profiles/p.csv"'))
    # Relative to a base directory given relatively, and from a string in the current directory.
    monkeypatch.chdir(tmp_path)
    scenarios = [
        amfc.Scenario.from_toml("table.toml"),
        amfc.Scenario.from_toml_str(fig4a_text('kind = "table"\nfile = "profiles/p.csv"')),
    ]
    sweep = amfc.Sweep.from_toml_str(
        'base = "table.toml"\ncontrollers = ["pid"]\n[grid]\n"plant.mass_kg" = { values = [50.0, 60.0] }\n'
        '"simulation.duration_s" = { values = [0.02] }\n',
        base_dir=".",
    )
    blobs = [pickle.dumps(s) for s in scenarios]
    sweep_blob = pickle.dumps(sweep)
    rows = sweep.run_cases([0, 1], 1)
    # The file changes, the process moves, then the file goes.
    csv.write_text("t_s,r_m_per_s\n0,0\n0.1,0.03\n")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    for step in ("changed", "removed"):
        for s, blob in zip(scenarios, blobs):
            again = pickle.loads(blob)
            assert again == s, step
            assert again.to_toml() == s.to_toml()
            assert again.with_overrides({"plant.mass_kg": 60.0}) == s.with_overrides({"plant.mass_kg": 60.0})
            assert "values_m_per_s = [0.0, 0.015]" in again.to_toml()
        again = pickle.loads(sweep_blob)
        assert np.array_equal(again.run_cases([0, 1], 1)["ise"], rows["ise"]), step
        csv.unlink(missing_ok=True)
    # The same scenario read afresh sees the file's state: the pickle did not.
    with pytest.raises(amfc.ScenarioError, match="reference.file: cannot read"):
        amfc.Scenario.from_toml(path)


@pytest.mark.parametrize(
    "reference, message",
    [
        (
            'kind = "table"\ntimes_s = [0.0, 0.1, 0.2]\nvalues_m_per_s = [0.0, 0.015]',
            "reference.values_m_per_s: has 2 values but reference.times_s has 3; "
            "a table needs one value per time",
        ),
        (
            'kind = "table"\ntimes_s = [0.0, 0.2, 0.1]\nvalues_m_per_s = [0.0, 0.015, 0.015]',
            "reference.times_s[2] must be >= reference.times_s[1] = 0.2 (times must not "
            "decrease; a repeated time is a jump) (got 0.1)",
        ),
    ],
)
def test_bad_tables_raise_scenario_error_with_the_cli_message(tmp_path, cli, reference, message):
    path = tmp_path / "bad.toml"
    path.write_text(fig4a_text(reference))
    with pytest.raises(amfc.ScenarioError) as e:
        amfc.Scenario.from_toml(path)
    assert str(e.value) == f"{path}: {message}"
    assert cli.error(cli.run("check", str(path))) == str(e.value)


def test_bad_csv_files_name_the_line_and_the_column(tmp_path):
    (tmp_path / "p.csv").write_text("t_s,r_m_per_s\n0,0.015\n0.2,fast\n")
    path = tmp_path / "s.toml"
    path.write_text(fig4a_text('kind = "table"\nfile = "p.csv"'))
    with pytest.raises(amfc.ScenarioError) as e:
        amfc.Scenario.from_toml(path)
    assert str(e.value) == (
        f"{path}: reference.file: {tmp_path / 'p.csv'}, line 3, column 2 (r_m_per_s): "
        '"fast" is not a number'
    )


def test_numpy_arrays_set_load_and_force_tables(fig4a):
    t = np.linspace(0.0, 0.2, 5)
    loaded = fig4a.with_overrides(
        {
            "load": {"kind": "table", "times_s": t, "coefficients": np.full(5, 4.9e6)},
            "load.external_force": {"times_s": t, "values_n": np.zeros(5)},
        }
    )
    assert np.array_equal(
        amfc.simulate(loaded, "amfc").v_m_per_s, amfc.simulate(fig4a, "amfc").v_m_per_s
    )
    pushed = fig4a.with_overrides(
        {"load.external_force": {"times_s": [0.0, 0.1, 0.1, 0.2], "values_n": np.array([0, 0, 500, 500])}}
    )
    a = amfc.simulate(fig4a, "pid")
    b = amfc.simulate(pushed, "pid")
    assert np.array_equal(a.v_m_per_s[:2000], b.v_m_per_s[:2000])
    assert (a.v_m_per_s[2000:] - b.v_m_per_s[2000:]).max() > 1e-4
    # A 2-D array is a list of lists, which a table refuses with its key.
    with pytest.raises(amfc.ScenarioError, match=r"reference.times_s"):
        fig4a.with_overrides(
            {"reference": {"kind": "table", "times_s": np.zeros((2, 2)), "values_m_per_s": [1.0, 1.0]}}
        )


@pytest.mark.parametrize("f_hz", [5.0, 26.3, 80.0])
def test_sine_metrics_of_the_model_are_eqn_12(fig4a, f_hz):
    s = fig4a.with_overrides(
        {
            "controllers": ["model"],
            "simulation.duration_s": 1.0,
            "reference": {
                "kind": "sine",
                "offset_m_per_s": 0.015,
                "amplitude_m_per_s": 0.005,
                "frequency_hz": f_hz,
            },
        }
    )
    m = amfc.simulate(s, "model").metrics
    w_m, z_m = 165.44, 0.72
    h = w_m**2 / complex(w_m**2 - (2 * math.pi * f_hz) ** 2, 2 * z_m * w_m * 2 * math.pi * f_hz)
    assert m["gain_db"] == pytest.approx(20 * math.log10(abs(h)), abs=1e-6)
    assert m["phase_deg"] == pytest.approx(math.degrees(np.angle(h)), abs=1e-5)
    for key in ("rise_time_ms", "overshoot_pct", "settling_time_ms", "ss_error_pct"):
        assert m[key] is None, key
