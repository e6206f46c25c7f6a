"""Python as a first-class way in (issue 19): the paper's scenarios without files, scenarios as
dicts, equality, pickled runs with read-only arrays, tuning, python-control and Bode tables,
plots and notebook views."""

import json
import pickle
import signal
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

import amfc

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11: the same parser, as a package (scripts/test.sh)
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[3]
PAPER = ["fig4a", "fig4b", "fig4c", "fig5"]

# fig4a's AMFC design has two warnings, which every "amfc" run issues once.
pytestmark = pytest.mark.filterwarnings("ignore::amfc.DesignWarning")


# 1. Scenarios without files ------------------------------------------------------------------


@pytest.mark.parametrize("name", PAPER)
def test_paper_scenarios_equal_the_repositorys_files(name):
    s = amfc.Scenario.paper(name)
    from_file = amfc.Scenario.from_toml(ROOT / "scenarios" / f"{name}.toml")
    assert s == from_file
    assert s.to_toml() == from_file.to_toml()
    assert s.name == name
    assert s.origin == f"scenarios/{name}.toml"
    assert amfc.simulate(s, "pid").metrics == amfc.simulate(from_file, "pid").metrics


def test_an_unknown_paper_scenario_lists_the_names():
    with pytest.raises(amfc.ScenarioError) as e:
        amfc.Scenario.paper("fig6")
    assert str(e.value) == 'unknown paper scenario "fig6"; expected one of fig4a, fig4b, fig4c, fig5'
    assert isinstance(e.value, ValueError)


@pytest.mark.parametrize(
    "path", sorted(p.name for p in (ROOT / "scenarios").glob("*.toml") if "base =" not in p.read_text())
)
def test_to_dict_round_trips_exactly_and_is_the_toml(path):
    s = amfc.Scenario.from_toml(ROOT / "scenarios" / path)
    d = s.to_dict()
    assert d == tomllib.loads(s.to_toml())
    again = amfc.Scenario.from_dict(d)
    assert again == s
    assert again.to_dict() == d
    assert again.to_toml() == s.to_toml()
    assert again.origin == "<dict>"
    # The dict is a copy: changing it changes nothing.
    d["plant"]["mass_kg"] = 1.0
    assert s.to_dict()["plant"]["mass_kg"] != 1.0


def test_to_dict_reads_back_every_parameter_with_the_defaults_filled_in(fig4a):
    d = fig4a.to_dict()
    assert set(d) >= {"name", "controllers", "plant", "load", "reference", "model", "amfc", "pid", "open_loop", "simulation"}
    assert d["plant"] == {
        "piston_area_m2": 1.52e-3,
        "viscous_damping_n_s_per_m": 88.2,
        "leakage_m5_per_n_s": 2.24e-13,
        "flow_gain": 1.62e-9,
        "current_limit_ma": 15.0,
        "mass_kg": 53.4,
        "supply_pressure_pa": 6.86e6,
        "total_volume_m3": 1.79e-3,
        "bulk_modulus_pa": 3.43e8,
    }
    # Keys the file leaves out, at their defaults.
    assert d["pid"] == {"kp": 5.2175e5, "ki": 5.455e4, "kd": 0.66736, "anti_windup": False}
    assert d["amfc"]["q12"] == 0.0 and d["amfc"]["xi_b"] == 1946.1
    assert d["simulation"]["record_every"] == 1 and isinstance(d["simulation"]["record_every"], int)
    assert d["simulation"]["sampling"] == "held"
    assert d["reference"]["start_s"] == 0.0
    assert d["load"]["exponent"] == 2.0
    assert d["open_loop"] == {"current_ma": 0.0}
    assert d["controllers"] == ["model", "amfc", "pid"]


def test_equality_is_by_value_not_origin(fig4a):
    from_text = amfc.Scenario.from_toml_str((ROOT / "scenarios" / "fig4a.toml").read_text())
    assert from_text.origin != fig4a.origin
    assert from_text == fig4a and not (from_text != fig4a)
    assert hash(from_text) == hash(fig4a)
    assert amfc.Scenario.from_toml(ROOT / "scenarios" / "fig4a.toml") == fig4a
    heavy = fig4a.with_overrides({"plant.mass_kg": 60.0})
    assert heavy != fig4a
    assert fig4a.with_overrides({"plant.mass_kg": 53.4}) == fig4a
    assert fig4a != amfc.Scenario.paper("fig4b")
    assert fig4a != "fig4a" and fig4a != 1
    assert len({fig4a, from_text, heavy}) == 2


def _fig4a_dict():
    return amfc.Scenario.paper("fig4a").to_dict()


def _error(d):
    with pytest.raises(amfc.ScenarioError) as e:
        amfc.Scenario.from_dict(d)
    return str(e.value)


def _file_error(d):
    """The message of the same table written as TOML text, after its origin."""
    with pytest.raises(amfc.ScenarioError) as e:
        amfc.Scenario.from_toml_str(_toml(d))
    return str(e.value).removeprefix("<string>")


def _toml(d):
    # TOML text of a scenario dict: top-level keys, then one [table] each (no deeper nesting).
    lines = []

    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(v)

    for k, v in d.items():
        if not isinstance(v, dict):
            lines.append(f"{k} = {value(v)}")
    for k, v in d.items():
        if isinstance(v, dict):
            lines.append(f"[{k}]")
            lines.extend(f"{kk} = {value(vv)}" for kk, vv in v.items())
    return "\n".join(lines) + "\n"


def test_from_dict_errors_name_the_dotted_key_like_a_file():
    unknown = _fig4a_dict()
    unknown["plant"]["mas_kg"] = 1.0
    wrong_type = _fig4a_dict()
    wrong_type["plant"]["mass_kg"] = "heavy"
    out_of_range = _fig4a_dict()
    out_of_range["plant"]["mass_kg"] = -1.0
    missing = _fig4a_dict()
    del missing["plant"]["mass_kg"]
    unknown_table = _fig4a_dict()
    unknown_table["plants"] = {"mass_kg": 1.0}
    for d, start in [
        (unknown, "<dict>: plant.mas_kg: unknown field `mas_kg`, expected one of `piston_area_m2`"),
        (wrong_type, "<dict>: plant.mass_kg: invalid type: string \"heavy\""),
        (out_of_range, "<dict>: plant.mass_kg must be finite and > 0 (got -1)"),
        (missing, "<dict>: plant: missing field `mass_kg`"),
        (unknown_table, "<dict>: plants: unknown field `plants`, expected one of `name`"),
    ]:
        message = _error(d)
        assert message.startswith(start), message
        # The same words as a file with that table (after the origin).
        assert message.removeprefix("<dict>") == _file_error(d)


def test_from_dict_takes_numpy_and_rejects_what_it_cannot_convert():
    d = _fig4a_dict()
    d["plant"]["mass_kg"] = np.float32(60.0)
    d["reference"] = {
        "kind": "table",
        "times_s": np.array([0.0, 0.05, 0.2]),
        "values_m_per_s": np.array([0.0, 0.015, 0.015]),
    }
    s = amfc.Scenario.from_dict(d)
    assert s.to_dict()["plant"]["mass_kg"] == 60.0
    assert s.to_dict()["reference"]["times_s"] == [0.0, 0.05, 0.2]
    d["plant"]["mass_kg"] = object()
    with pytest.raises(TypeError, match="mass_kg"):
        amfc.Scenario.from_dict(d)
    with pytest.raises(TypeError, match="keys must be str"):
        amfc.Scenario.from_dict({1: 2})
    with pytest.raises(TypeError):
        amfc.Scenario.from_dict("fig4a")


def test_from_dict_reads_table_files_relative_to_base_dir(tmp_path):
    (tmp_path / "r.csv").write_text("t_s,r_m_per_s\n0,0\n0.05,0.015\n0.2,0.015\n")
    d = _fig4a_dict()
    d["reference"] = {"kind": "table", "file": "r.csv"}
    s = amfc.Scenario.from_dict(d, base_dir=tmp_path)
    assert s.to_dict()["reference"]["values_m_per_s"] == [0.0, 0.015, 0.015]
    with pytest.raises(amfc.ScenarioError, match="reference.file"):
        amfc.Scenario.from_dict(d)


# 5. Pickling and numpy hygiene -------------------------------------------------------------


@pytest.mark.parametrize("controller", ["model", "amfc", "pid"])
def test_a_run_pickles_to_an_equal_run(fig4a, controller):
    run = amfc.simulate(fig4a, controller)
    again = pickle.loads(pickle.dumps(run))
    assert again == run and not (again != run)
    assert hash(again) == hash(run)
    assert again.metrics == run.metrics
    assert again.columns == run.columns and len(again) == len(run)
    assert again.current_limit_ma == run.current_limit_ma == 15.0
    for c in run.columns:
        assert np.array_equal(getattr(again, c), getattr(run, c))
        assert not getattr(again, c).flags.writeable


def test_a_real_loop_run_pickles_with_its_sensor_columns(root):
    run = amfc.simulate(amfc.Scenario.from_toml(root / "scenarios" / "fig4a_real.toml"), "pid")
    again = pickle.loads(pickle.dumps(run))
    assert again == run and again.columns == run.columns
    assert len(run.columns) > len(amfc.Run.COLUMNS)


def test_runs_differ_when_anything_recorded_differs(fig4a):
    pid = amfc.simulate(fig4a, "pid")
    assert pid == amfc.simulate(fig4a, "pid")
    assert pid != amfc.simulate(fig4a, "amfc")
    assert pid != amfc.simulate(fig4a.with_overrides({"plant.mass_kg": 60.0}), "pid")
    assert pid != "pid"
    # A restored run with one sample changed is a different run.
    _, args = pid.__reduce__()
    columns = [np.array(c) for c in args[3]]
    columns[3][-1] += 1e-9
    changed = amfc.Run._restore(args[0], args[1], args[2], columns, args[4], args[5])
    assert changed != pid


def test_restoring_a_run_checks_its_arguments(fig4a):
    _, args = amfc.simulate(fig4a, "pid").__reduce__()
    with pytest.raises(ValueError, match="columns must hold"):
        amfc.Run._restore(args[0], args[1], args[2], list(args[3])[:3], args[4], args[5])
    short = list(args[3])
    short[2] = short[2][:-1]
    with pytest.raises(ValueError, match="samples"):
        amfc.Run._restore(args[0], args[1], args[2], short, args[4], args[5])
    with pytest.raises(ValueError, match="metrics"):
        amfc.Run._restore(args[0], args[1], {}, list(args[3]), args[4], args[5])


def test_a_runs_arrays_are_read_only_and_to_pandas_copies(fig4a):
    pytest.importorskip("pandas")
    run = amfc.simulate(fig4a, "pid")
    assert all(not getattr(run, c).flags.writeable for c in run.columns)
    with pytest.raises(ValueError, match="read-only"):
        run.v_m_per_s[:] = 0.0
    df = run.to_pandas()
    before = float(run.v_m_per_s[-1])
    df["v_m_per_s"] = 0.0
    df.loc[0, "t_s"] = 99.0
    assert float(run.v_m_per_s[-1]) == before
    assert float(run.t_s[0]) == 0.0
    again = run.to_pandas()
    assert float(again["v_m_per_s"].iloc[-1]) == before
    # The DataFrame's own columns are writable copies, not views of the run's arrays.
    assert not np.shares_memory(again["v_m_per_s"].to_numpy(), run.v_m_per_s)


def test_run_repr_html_is_the_metrics_table(fig4a):
    run = amfc.simulate(fig4a, "pid")
    html = run._repr_html_()
    assert html.startswith("<table>") and html.endswith("</table>")
    assert "Run of fig4a by pid" in html
    for name, value in run.metrics.items():
        assert f"<td>{name}</td><td>{'none' if value is None else ''}" in html
    assert f"<td>ise</td><td>{run.metrics['ise']:.6g}".replace("e-07", "e-7") in html
    assert html.count("<tr>") == len(run.metrics) + 1


def test_the_design_report_is_a_dict_with_an_html_table(fig4a):
    d = amfc.design(fig4a)
    assert isinstance(d, dict) and isinstance(d, amfc.DesignReport)
    assert round(d["w_p_rad_per_s"], 2) == 182.11
    html = d._repr_html_()
    assert "<caption>AMFC design</caption>" in html
    assert "<td>w_p_rad_per_s</td><td>182.106</td>" in html
    assert "not positive definite" in html
    assert html.count("<li>") == len(d["warnings"]) == 2


# 3. Tuning ---------------------------------------------------------------------------------


def _short(fig4a):
    return fig4a.with_overrides({"simulation.duration_s": 0.02})


@pytest.mark.parametrize("method,cli_method", [("rosenbrock", "rosenbrock"), ("nelder-mead", "nelder-mead")])
def test_tune_returns_what_the_cli_prints(cli, method, cli_method):
    ours = amfc.tune(amfc.Scenario.paper("fig4a"), method=method)
    result = cli.run("tune", "scenarios/fig4a.toml", "--method", cli_method, "--json")
    assert result.returncode == 0, result.stderr
    assert ours == json.loads(result.stdout)
    assert ours["method"] == method.replace("-", "_")


def test_tune_bounds_are_the_clis(cli, fig4a):
    s = fig4a.with_overrides({"pid.anti_windup": True})
    ours = amfc.tune(s, bounds={"kp": (0.0, 5e3), "kd": (0.1, float("inf"))})
    result = cli.run(
        "tune", "scenarios/fig4a.toml", "--set", "pid.anti_windup=true", "--bounds", "kp=0:5e3,kd=0.1:inf", "--json"
    )
    assert result.returncode == 0, result.stderr
    theirs = json.loads(result.stdout)
    assert theirs["bounds"]["kd"] == [0.1, "inf"]
    theirs["bounds"]["kd"] = [0.1, float("inf")]
    assert ours == theirs
    assert ours["active_bounds"] == [{"gain": "kp", "side": "upper", "value": 5000.0}]
    assert ours["anti_windup"] is True and "anti_windup = true" in ours["toml"]


def test_tune_rejects_bad_bounds_and_methods_with_the_clis_messages(cli, fig4a):
    s = _short(fig4a)
    with pytest.raises(amfc.ScenarioError) as e:
        amfc.tune(s, bounds={"kq": (0.0, 1.0)})
    theirs = cli.error(cli.run("tune", "scenarios/fig4a.toml", "--bounds", "kq=0:1"))
    assert str(e.value) == 'unknown gain "kq" (expected kp, ki or kd)'
    assert theirs == f'--bounds "kq=0:1": {e.value}'
    with pytest.raises(amfc.ScenarioError) as e:
        amfc.tune(s, bounds={"kp": (5.0, 1.0)})
    theirs = cli.error(cli.run("tune", "scenarios/fig4a.toml", "--bounds", "kp=5:1"))
    assert theirs == f'--bounds "kp=5:1": {e.value}'
    with pytest.raises(amfc.ScenarioError, match="unknown tuning method"):
        amfc.tune(s, method="simplex")
    with pytest.raises(TypeError, match=r"bounds\['kp'\]|bounds\[\"kp\"\]"):
        amfc.tune(s, bounds={"kp": "0:1"})


def test_tune_releases_the_gil(fig4a):
    s = _short(fig4a)
    ticks = []
    done = threading.Event()

    def count():
        while not done.is_set():
            ticks.append(1)
            done.wait(0.001)

    t = threading.Thread(target=count)
    t.start()
    try:
        amfc.tune(s)
    finally:
        done.set()
        t.join()
    assert len(ticks) > 5


def test_ctrl_c_stops_a_tuning(fig4a):
    # A long horizon: the whole tuning would take minutes.
    s = fig4a.with_overrides({"simulation.duration_s": 20.0})
    timer = threading.Timer(0.3, lambda: signal.raise_signal(signal.SIGINT))
    timer.start()
    started = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        amfc.tune(s)
    # Far short of the minutes the whole tuning takes (not a speed target: a stop, not a finish).
    assert time.monotonic() - started < 60.0


# 4. python-control and the frequency response ---------------------------------------------


def test_statespace_is_the_linearised_plant(fig4a):
    control = pytest.importorskip("control")
    lin = amfc.linearize(fig4a, 0.015)
    plant = amfc.statespace(fig4a, 0.015)
    assert isinstance(plant, control.StateSpace)
    assert np.array_equal(plant.A, lin["a_p"])
    assert np.array_equal(plant.B, lin["b_p"])
    assert np.array_equal(plant.C, [[1.0, 0.0]]) and np.array_equal(plant.D, [[0.0]])
    assert plant.input_labels == ["i_ma"] and plant.output_labels == ["v_m_per_s"]
    assert plant.state_labels == ["v_m_per_s", "a_m_per_s2"]
    # The steady-state gain is the linearisation's: dv/di = -b_p[1] / a_p[1, 0].
    assert float(plant.dcgain()) == pytest.approx(-lin["b_p"][1, 0] / lin["a_p"][1, 0])
    with pytest.raises(amfc.ScenarioError):
        amfc.statespace(fig4a, 15.0)


def test_model_statespace_is_the_reference_model(fig4a):
    pytest.importorskip("control")
    model = amfc.model_statespace(fig4a)
    w, z = 165.44, 0.72
    assert np.allclose(model.A, [[0.0, 1.0], [-(w**2), -2 * z * w]], rtol=1e-12)
    assert float(model.dcgain()) == pytest.approx(1.0)
    # Its step response is the model run's v_m.
    run = amfc.simulate(fig4a, "model")
    import control

    t = run.t_s[::200]
    response = control.forced_response(model, T=t, U=np.interp(t, run.t_s, run.r_m_per_s))
    assert np.allclose(response.outputs, run.v_model_m_per_s[::200], atol=2e-4 * 0.015)


def test_without_python_control_the_error_names_the_extra(fig4a, monkeypatch):
    import builtins

    real = builtins.__import__

    def no_control(name, *args, **kwargs):
        if name == "control" or name.startswith("control."):
            raise ImportError("No module named 'control'")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_control)
    for call in (lambda: amfc.statespace(fig4a, 0.015), lambda: amfc.model_statespace(fig4a)):
        with pytest.raises(ImportError, match=r"pip install amfc\[control\]"):
            call()


def test_frequency_response_is_amfc_bodes_table(cli, tmp_path):
    pd = pytest.importorskip("pandas")
    s = amfc.Scenario.paper("fig4a")
    df = amfc.frequency_response(s, velocity_m_per_s=0.01, f_min_hz=1.0, f_max_hz=500.0, points=60)
    csv = tmp_path / "bode.csv"
    result = cli.run(
        "bode", "scenarios/fig4a.toml", "--velocity-m-per-s", "0.01", "--f-min-hz", "1", "--f-max-hz", "500",
        "--points", "60", "--csv", str(csv), "--json",
    )
    assert result.returncode == 0, result.stderr
    theirs = pd.read_csv(csv)
    assert list(df.columns) == list(theirs.columns)
    assert len(df) == 60
    for c in df.columns:
        assert np.array_equal(df[c].to_numpy(), theirs[c].to_numpy(), equal_nan=True), c
    doc = json.loads(result.stdout)
    assert df.attrs["scenario"] == doc["scenario"] == "fig4a"
    assert df.attrs["margins"] == doc["margins"]
    assert df.attrs["operating_point"] == doc["operating_point"]
    assert np.array_equal(df.attrs["loop_terms"]["a_p"], doc["loop_terms"]["a_p"])


def test_without_pandas_frequency_response_names_the_extra(fig4a, monkeypatch):
    import builtins

    real = builtins.__import__

    def no_pandas(name, *args, **kwargs):
        if name == "pandas" or name.startswith("pandas."):
            raise ImportError("No module named 'pandas'")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_pandas)
    with pytest.raises(ImportError, match=r"pip install amfc\[pandas\]"):
        amfc.frequency_response(fig4a)


def test_frequency_response_rejects_a_bad_grid(fig4a):
    pytest.importorskip("pandas")
    with pytest.raises(amfc.ScenarioError, match=r"f_max_hz must be > f_min_hz = 10"):
        amfc.frequency_response(fig4a, f_min_hz=10.0, f_max_hz=1.0)
    with pytest.raises(amfc.ScenarioError, match="points"):
        amfc.frequency_response(fig4a, points=1)


# 2. Plots ----------------------------------------------------------------------------------


def test_plot_draws_the_velocity_and_current_panels(fig4a):
    pytest.importorskip("matplotlib")
    from matplotlib.figure import Figure

    runs = {c: amfc.simulate(fig4a, c) for c in fig4a.controllers}
    fig = amfc.plot(runs)
    assert isinstance(fig, Figure)
    velocity, current = fig.axes
    assert velocity.get_title() == "fig4a: piston velocity"
    assert (velocity.get_ylabel(), current.get_ylabel(), current.get_xlabel()) == ("v (m/s)", "i (mA)", "t (ms)")
    labels = [line.get_label() for line in velocity.get_lines()]
    assert labels == ["command r", "model", "amfc", "pid"]
    command = velocity.get_lines()[0]
    assert command.get_linestyle() == "--"
    assert np.array_equal(command.get_xdata(), runs["model"].t_s * 1e3)
    assert np.array_equal(velocity.get_lines()[2].get_ydata(), runs["amfc"].v_m_per_s)
    # The current panel: the limits, then each controller but the model.
    lines = current.get_lines()
    assert [line.get_label() for line in lines] == ["+-15 mA limit", "_nolegend_", "amfc", "pid"]
    assert list(lines[0].get_ydata()) == [15.0, 15.0] and list(lines[1].get_ydata()) == [-15.0, -15.0]
    assert np.array_equal(lines[3].get_ydata(), runs["pid"].i_ma)
    # The SVG's colours: amfc blue, pid red.
    assert velocity.get_lines()[2].get_color() == pytest.approx((31 / 255, 119 / 255, 180 / 255))
    assert velocity.get_lines()[3].get_color() == pytest.approx((214 / 255, 39 / 255, 40 / 255))
    assert [t.get_text() for t in velocity.get_legend().get_texts()] == labels


def test_run_plot_adds_the_model_it_carries_and_user_controllers_get_colours(fig4a):
    pytest.importorskip("matplotlib")

    def mine(t_s, r, v, a):
        return 4e3 * (r - v)

    fig = amfc.simulate(fig4a, mine).plot()
    velocity, current = fig.axes
    assert [line.get_label() for line in velocity.get_lines()] == ["command r", "model", "mine"]
    assert [line.get_label() for line in current.get_lines()][-1] == "mine"
    assert velocity.get_lines()[2].get_color() == pytest.approx((1.0, 127 / 255, 14 / 255))
    with pytest.raises(ValueError, match="no run"):
        amfc.plot([])
    with pytest.raises(TypeError, match="amfc.Run"):
        amfc.plot(["pid"])


def test_without_matplotlib_plot_names_the_extra(fig4a, monkeypatch):
    import builtins

    real = builtins.__import__

    def no_matplotlib(name, *args, **kwargs):
        if name == "matplotlib" or name.startswith("matplotlib."):
            raise ImportError("No module named 'matplotlib'")
        return real(name, *args, **kwargs)

    run = amfc.simulate(fig4a, "pid")
    monkeypatch.setattr(builtins, "__import__", no_matplotlib)
    for call in (run.plot, lambda: amfc.plot([run])):
        with pytest.raises(ImportError, match=r"pip install amfc\[plot\]"):
            call()


def test_the_paper_scenario_and_its_dict_issue_no_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        amfc.Scenario.paper("fig4a")
        amfc.Scenario.from_dict(amfc.Scenario.paper("fig4a").to_dict())
