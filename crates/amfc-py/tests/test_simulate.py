"""amfc.simulate and amfc.Run: the arrays equal the CLI's CSV, the metrics its --json, and the
fig4a numbers those of docs/model.md §6."""

import csv
import json
import math
import subprocess
import sys
import threading
import time
import warnings
from decimal import Decimal
from pathlib import Path

import numpy as np
import pytest

import amfc

ROOT = Path(__file__).resolve().parents[3]
FIG4A = ROOT / "scenarios" / "fig4a.toml"
METRIC_NAMES = [
    "final_velocity_m_per_s",
    "ss_error_pct",
    "rise_time_ms",
    "overshoot_pct",
    "settling_time_ms",
    "ise",
    "ise_model",
    "iae",
    "saturated_fraction",
    "ripple_pct",
    "rms_error_m_per_s",
    "max_abs_error_m_per_s",
    "gain_db",
    "phase_deg",
]


QTILDE_SUMMARY = (
    "Qtilde is not positive definite at Z2 = 0.006953 and 5 (the Lyapunov sufficient condition is not met)"
)
QTILDE_WARNING = (
    r"^.*fig4a\.toml: AMFC design: Qtilde is not positive definite at Z2 = .* \(the Lyapunov sufficient"
    r" condition is not met\); details: amfc\.design\(scenario\)\[\"warnings\"\]$"
)


def as_users(scenario):
    """The scenario as a user's own copy of the paper's design would be: without the paper's
    `amfc.expect_warnings`, so its design warns (issue 27)."""
    return scenario.with_overrides({"amfc.expect_warnings": None})


@pytest.fixture(scope="module")
def runs(fig4a):
    # The session's fig4a may have issued its one design warning already.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", amfc.DesignWarning)
        return {c: amfc.simulate(fig4a, c) for c in fig4a.controllers}


@pytest.fixture(scope="module")
def cli_fig4a(cli, tmp_path_factory):
    """The CLI's CSV files and --json for fig4a: (out_dir, parsed json)."""
    out = tmp_path_factory.mktemp("cli_fig4a")
    result = cli.run("run", str(FIG4A), "--json", "--format", "csv", "--out-dir", str(out))
    assert result.returncode == 0, result.stderr
    return out, json.loads(result.stdout)


def same_to_last_digit(text: str, value: float) -> bool:
    """True when `value` printed with `text`'s digits is `text`: |value - text| <= half a unit
    of text's last digit."""
    printed = Decimal(text)
    half_unit = Decimal(1).scaleb(printed.as_tuple().exponent) / 2
    return abs(Decimal(value) - printed) <= half_unit


def test_run_has_one_float64_array_per_csv_column(runs):
    run = runs["amfc"]
    assert amfc.Run.COLUMNS == (
        "t_s",
        "r_m_per_s",
        "v_model_m_per_s",
        "v_m_per_s",
        "a_m_per_s2",
        "p_l_pa",
        "i_ma",
        "f_load_n",
        "a_model_m_per_s2",
    )
    assert len(run) == 4001
    for name in amfc.Run.COLUMNS:
        a = getattr(run, name)
        assert isinstance(a, np.ndarray) and a.dtype == np.float64 and a.shape == (4001,), name
    assert run.t_s[0] == 0.0 and math.isclose(run.t_s[-1], 0.2, rel_tol=1e-12)
    assert run.controller == "amfc" and run.scenario == "fig4a"
    assert repr(run) == "Run(scenario='fig4a', controller='amfc', samples=4001)"
    assert list(run.metrics) == METRIC_NAMES


def test_the_default_controller_is_amfc(runs):
    # The paper's scenario expects its design's warning: none is issued (issue 27).
    with warnings.catch_warnings():
        warnings.simplefilter("error", amfc.DesignWarning)
        run = amfc.simulate(amfc.Scenario.from_toml(FIG4A))
    assert run.controller == "amfc"
    assert np.array_equal(run.v_m_per_s, runs["amfc"].v_m_per_s)


def test_arrays_equal_the_cli_csv_to_the_last_digit(runs, cli_fig4a):
    out, _ = cli_fig4a
    for controller, run in runs.items():
        with open(out / f"fig4a-{controller}.csv", newline="") as f:
            rows = list(csv.reader(f))
        header, body = rows[0], rows[1:]
        assert header[: len(amfc.Run.COLUMNS)] == list(amfc.Run.COLUMNS)
        assert len(body) == len(run)
        for j, name in enumerate(header):
            values = getattr(run, name)
            bad = [
                (k, row[j], repr(values[k]))
                for k, row in enumerate(body)
                if not same_to_last_digit(row[j], float(values[k]))
            ]
            assert not bad, f"{controller}.{name}: first mismatches {bad[:3]}"


def test_decimated_arrays_equal_the_cli_csv(fig4a, cli, tmp_path):
    s = fig4a.with_overrides({"simulation.record_every": 7, "controllers": ["pid"]})
    run = amfc.simulate(s, "pid")
    result = cli.run(
        "run", str(FIG4A), "--set", "simulation.record_every=7", "--set", 'controllers=["pid"]',
        "--format", "csv", "--out-dir", str(tmp_path),
    )
    assert result.returncode == 0, result.stderr
    with open(tmp_path / "fig4a-pid.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(run) == 4000 // 7 + 2  # every 7th sample and the last
    for name in amfc.Run.COLUMNS:
        values = getattr(run, name)
        assert all(same_to_last_digit(r[name], float(v)) for r, v in zip(rows, values)), name
    # Decimation is of the arrays only: the metrics use every sample.
    assert run.metrics == amfc.simulate(fig4a, "pid").metrics


def test_metrics_equal_the_cli_json(runs, cli_fig4a):
    _, report = cli_fig4a
    assert report["scenario"] == "fig4a"
    assert [r["controller"] for r in report["runs"]] == list(runs)
    for r in report["runs"]:
        assert runs[r["controller"]].metrics == r["metrics"], r["controller"]


# docs/model.md §6, fig4a, to the digits printed there.
SECTION_6 = {
    "model": {
        "final_velocity_m_per_s": (0.0150000, 1e-7),
        "ss_error_pct": (0.0, 1e-4),
        "rise_time_ms": (13.20, 0.005),
        "overshoot_pct": (3.8411, 1e-4),
        "ise": (1.4571e-06, 1e-10),
    },
    "amfc": {
        "final_velocity_m_per_s": (0.0145649, 1e-7),
        "ss_error_pct": (2.9008, 1e-4),
        "rise_time_ms": (17.55, 0.005),
        "overshoot_pct": (0.0, 1e-4),
        "ise": (1.6403e-06, 1e-10),
        "ise_model": (7.1941e-08, 1e-12),
        "saturated_fraction": (0.05374, 1e-5),
        "ripple_pct": (0.0, 1e-4),
    },
    "pid": {
        "final_velocity_m_per_s": (0.0150000, 1e-7),
        "ss_error_pct": (0.0002, 1e-4),
        "rise_time_ms": (14.55, 0.005),
        "overshoot_pct": (0.2345, 1e-4),
        "ise": (9.0111e-07, 1e-11),
        "ise_model": (1.0525e-07, 1e-11),
        "saturated_fraction": (0.10447, 1e-5),
        "ripple_pct": (0.0, 1e-4),
    },
}


@pytest.mark.parametrize("controller", list(SECTION_6))
def test_fig4a_metrics_match_reconstruction_section_6(runs, controller):
    m = runs[controller].metrics
    for name, (expected, half_unit) in SECTION_6[controller].items():
        assert abs(m[name] - expected) <= half_unit, (name, m[name], expected)
    if controller == "model":
        assert m["ise_model"] is None and m["saturated_fraction"] is None
    assert runs[controller].metrics["settling_time_ms"] is None or controller != "amfc"


def test_amfc_final_velocity_matches_the_c_implementation(runs):
    # docs/model.md §6: an independent C implementation gives 0.014564872744 at fig4a.
    assert abs(runs["amfc"].v_m_per_s[-1] - 0.014564872744) <= 5e-13


def test_unknown_controller_is_a_scenario_error(fig4a):
    with pytest.raises(amfc.ScenarioError, match=r'unknown controller "lqr"; expected one of model, amfc'):
        amfc.simulate(fig4a, "lqr")


def test_any_controller_runs_even_if_not_listed(fig4a):
    s = as_users(fig4a).with_overrides({"controllers": ["model"], "open_loop.current_ma": 3.0})
    assert amfc.simulate(s, "open_loop").controller == "open_loop"
    with pytest.warns(amfc.DesignWarning, match="AMFC design: Qtilde is not positive definite"):
        assert amfc.simulate(s, "hgmfc").controller == "hgmfc"


def test_a_failed_run_raises_simulation_error_with_the_cli_message(fig4a, cli):
    sets = {"simulation.dt_s": 2e-3, "controllers": ["open_loop"], "open_loop.current_ma": 15}
    s = fig4a.with_overrides(sets)
    with pytest.raises(amfc.SimulationError) as e:
        amfc.simulate(s, "open_loop")
    assert str(e.value).startswith(f"open_loop run failed: {FIG4A}: simulation diverged at t = ")
    result = cli.run(
        "run", str(FIG4A), "--set", "simulation.dt_s=2e-3", "--set", 'controllers=["open_loop"]',
        "--set", "open_loop.current_ma=15",
    )
    assert result.returncode == 1
    assert str(e.value) == cli.error(result)


def test_to_pandas_has_the_csv_columns(runs, cli_fig4a):
    pd = pytest.importorskip("pandas")
    out, _ = cli_fig4a
    df = runs["pid"].to_pandas()
    assert list(df.columns) == list(amfc.Run.COLUMNS)
    assert np.array_equal(df["v_m_per_s"].to_numpy(), runs["pid"].v_m_per_s)
    from_csv = pd.read_csv(out / "fig4a-pid.csv")
    pd.testing.assert_frame_equal(df, from_csv[list(amfc.Run.COLUMNS)], check_exact=False, rtol=1e-15)


def test_simulate_releases_the_gil(fig4a):
    long = fig4a.with_overrides(
        {"simulation.duration_s": 5.0, "simulation.record_every": 1000, "controllers": ["pid"]}
    )
    window = []

    def work():
        t0 = time.perf_counter()
        amfc.simulate(long, "pid")
        window.extend([t0, time.perf_counter()])

    ticks = []
    worker = threading.Thread(target=work)
    worker.start()
    while worker.is_alive():
        ticks.append(time.perf_counter())
    worker.join()
    t0, t1 = window
    inside = sum(t0 < t < t1 for t in ticks)
    # With the GIL held for the whole run, this thread could not tick while it ran.
    assert inside > 100, (inside, t1 - t0)


@pytest.mark.filterwarnings("ignore::amfc.DesignWarning")
def test_runs_in_threads_give_the_same_numbers(fig4a, runs):
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(lambda c: amfc.simulate(fig4a, c), ["amfc", "pid", "amfc", "pid"]))
    for r in results:
        assert np.array_equal(r.v_m_per_s, runs[r.controller].v_m_per_s)


def _design_warnings(scenario, controller):
    """The messages of the DesignWarnings that simulate(scenario, controller) issues."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        amfc.simulate(scenario, controller)
    assert all(w.category is amfc.DesignWarning for w in caught), [w.category for w in caught]
    return [str(w.message) for w in caught]


def test_fig4a_amfc_warns_of_the_design_once_like_the_cli(cli):
    assert issubclass(amfc.DesignWarning, UserWarning) and amfc.DesignWarning.__module__ == "amfc"
    # The paper's design in a user's scenario (no amfc.expect_warnings).
    fig4a = as_users(amfc.Scenario.from_toml(FIG4A))
    # One warning for the scenario: the facts of the design's two warnings, in one line.
    messages = _design_warnings(fig4a, "amfc")
    assert messages == [f'{FIG4A}: AMFC design: {QTILDE_SUMMARY}; details: amfc.design(scenario)["warnings"]']
    assert len(amfc.design(fig4a)["warnings"]) == 2
    # Once per scenario: not again for the same scenario, with either law.
    assert _design_warnings(fig4a, "amfc") == []
    assert _design_warnings(fig4a, "hgmfc") == []
    # A scenario changed by overrides is a new scenario, and warns again.
    assert len(_design_warnings(fig4a.with_overrides({"amfc.theta": 100.0}), "hgmfc")) == 1
    # The CLI prints the same facts as one line per run, and nothing with --quiet.
    result = cli.run("run", str(FIG4A), "--unset", "amfc.expect_warnings")
    assert result.returncode == 0, result.stderr
    printed = [line for line in result.stderr.splitlines() if line.startswith("warning:")]
    assert printed == [
        f"warning: {FIG4A}: AMFC design: {QTILDE_SUMMARY}; details: amfc design {FIG4A} --unset amfc.expect_warnings"
    ]
    quiet = cli.run("run", str(FIG4A), "--quiet", "--unset", "amfc.expect_warnings")
    assert quiet.returncode == 0 and quiet.stderr == "", quiet.stderr


def test_an_expected_design_warning_is_a_note_not_a_warning(cli):
    """Issue 27, item 7: the paper's scenario states its design's warning (amfc.expect_warnings):
    Python issues no DesignWarning and the CLI prints one note, not a warning."""
    fig4a = amfc.Scenario.from_toml(FIG4A)
    assert _design_warnings(fig4a, "amfc") == []
    assert [w["id"] for w in amfc.design(fig4a)["warnings"]] == ["qtilde_not_positive_definite"] * 2
    result = cli.run("run", str(FIG4A))
    assert result.returncode == 0, result.stderr
    assert result.stderr.splitlines() == [
        f"note: {FIG4A}: AMFC design: {QTILDE_SUMMARY}, as the scenario expects (amfc.expect_warnings)"
    ]
    # A warning the scenario does not expect still warns.
    other = fig4a.with_overrides({"amfc.expect_warnings": ["z1_beyond_eqn_31"]})
    assert len(_design_warnings(other, "amfc")) == 1
    with pytest.raises(amfc.ScenarioError, match='amfc.expect_warnings: unknown warning "qtilde"; the design warnings are'):
        fig4a.with_overrides({"amfc.expect_warnings": ["qtilde"]})


def test_pid_model_and_open_loop_do_not_warn():
    fig4a = amfc.Scenario.from_toml(FIG4A)
    assert _design_warnings(fig4a, "pid") == []
    assert _design_warnings(fig4a, "model") == []
    s = fig4a.with_overrides({"open_loop.current_ma": 3.0, "simulation.duration_s": 0.01})
    assert _design_warnings(s, "open_loop") == []
    # None of them used up the scenario's one design warning.
    assert len(_design_warnings(as_users(fig4a), "amfc")) == 1


def test_design_warnings_follow_pythons_filters():
    fig4a = as_users(amfc.Scenario.from_toml(FIG4A))
    with warnings.catch_warnings():
        warnings.simplefilter("error", amfc.DesignWarning)
        with pytest.raises(amfc.DesignWarning, match=QTILDE_WARNING):
            amfc.simulate(fig4a, "amfc")
    # Raised as an error, it was not issued: the next run warns.
    assert len(_design_warnings(fig4a, "amfc")) == 1
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", amfc.DesignWarning)
        assert amfc.simulate(amfc.Scenario.from_toml(FIG4A), "amfc").controller == "amfc"


def test_the_readme_one_liner_works(root):
    code = "import amfc; print(amfc.simulate(amfc.Scenario.from_toml('scenarios/fig4a.toml')).metrics)"
    result = subprocess.run(
        [sys.executable, "-c", code], cwd=root, capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("{'final_velocity_m_per_s': 0.0145648727")


def test_ctrl_c_interrupts_a_long_run(fig4a):
    import os
    import signal

    if threading.current_thread() is not threading.main_thread():
        pytest.skip("signals are handled in the main thread only")
    # 8e6 steps: seconds of work, interrupted after 0.3 s.
    long = fig4a.with_overrides(
        {"simulation.duration_s": 400.0, "simulation.record_every": 100000, "controllers": ["pid"]}
    )
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT))
    try:
        t0 = time.perf_counter()
        timer.start()
        with pytest.raises(KeyboardInterrupt):
            amfc.simulate(long, "pid")
        assert time.perf_counter() - t0 < 2.0
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)


# --- the real loop (docs/model.md §11)

FIG4A_REAL = ROOT / "scenarios" / "fig4a_real.toml"
SENSOR_COLUMNS = ("v_meas_m_per_s", "a_meas_m_per_s2", "i_spool_ma")


def test_the_ideal_loops_sensor_arrays_are_v_a_and_i(runs):
    for controller, run in runs.items():
        assert run.columns == amfc.Run.COLUMNS, controller
        assert np.array_equal(run.v_meas_m_per_s, run.v_m_per_s)
        assert np.array_equal(run.a_meas_m_per_s2, run.a_m_per_s2)
        if controller != "model":
            assert np.array_equal(run.i_spool_ma, run.i_ma)
        else:
            assert not run.i_spool_ma.any()


@pytest.fixture(scope="module")
def real_runs():
    s = amfc.Scenario.from_toml(FIG4A_REAL)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", amfc.DesignWarning)
        return {c: amfc.simulate(s, c) for c in s.controllers}


def test_a_real_loop_has_the_sensor_columns_and_equals_the_cli_csv(real_runs, cli, tmp_path):
    result = cli.run("run", str(FIG4A_REAL), "--format", "csv", "--out-dir", str(tmp_path))
    assert result.returncode == 0, result.stderr
    for controller, run in real_runs.items():
        assert run.columns == amfc.Run.COLUMNS + SENSOR_COLUMNS
        with open(tmp_path / f"fig4a_real-{controller}.csv", newline="") as f:
            rows = list(csv.reader(f))
        header, body = rows[0], rows[1:]
        assert tuple(header) == run.columns
        for j, name in enumerate(header):
            values = getattr(run, name)
            assert all(same_to_last_digit(row[j], float(values[k])) for k, row in enumerate(body)), (
                controller,
                name,
            )
    amfc_run = real_runs["amfc"]
    # The controller read a delayed, noisy, quantised velocity; the metrics are of the true one.
    assert not np.array_equal(amfc_run.v_meas_m_per_s, amfc_run.v_m_per_s)
    assert amfc_run.v_meas_m_per_s[0] == 0.0
    assert not np.array_equal(amfc_run.i_spool_ma, amfc_run.i_ma)


def test_a_real_loops_dataframe_has_its_columns(real_runs):
    pytest.importorskip("pandas")
    df = real_runs["pid"].to_pandas()
    assert tuple(df.columns) == amfc.Run.COLUMNS + SENSOR_COLUMNS


def test_the_same_seed_gives_the_same_run_and_another_seed_another(fig4a):
    noisy = fig4a.with_overrides({"sensor.velocity_noise_std_m_per_s": 2e-5, "sensor.seed": 3})
    a = amfc.simulate(noisy, "pid")
    b = amfc.simulate(noisy, "pid")
    c = amfc.simulate(noisy.with_overrides({"sensor.seed": 4}), "pid")
    assert np.array_equal(a.v_m_per_s, b.v_m_per_s)
    assert not np.array_equal(a.v_m_per_s, c.v_m_per_s)
    noise = a.v_meas_m_per_s - a.v_m_per_s
    n = len(noise)
    assert abs(noise.mean()) < 5 * 2e-5 / math.sqrt(n)
    assert abs(noise.std(ddof=1) - 2e-5) < 5 * 2e-5 / math.sqrt(2 * (n - 1))


def test_a_real_loops_bad_keys_raise_scenario_error_with_the_cli_message(fig4a):
    with pytest.raises(amfc.ScenarioError, match=r"sensor\.delay_s: must be a whole number of controller periods"):
        fig4a.with_overrides({"sensor.delay_s": 7e-5})
    with pytest.raises(amfc.ScenarioError, match=r"valve\.damping_ratio: not used by a first_order valve"):
        fig4a.with_overrides(
            {"valve.model": "first_order", "valve.time_constant_s": 1e-3, "valve.damping_ratio": 0.7}
        )
    with pytest.raises(amfc.ScenarioError, match=r"simulation\.sampling: per_stage has no sampled sensor reading"):
        fig4a.with_overrides({"sensor.delay_s": 5e-5, "simulation.sampling": "per_stage"})


def test_a_python_controller_reads_the_sensors(fig4a):
    seen = []

    def constant(t_s, r_m_per_s, v_m_per_s, a_m_per_s2):
        seen.append(v_m_per_s)
        return 5.0

    s = fig4a.with_overrides({"sensor.delay_s": 1e-4, "sensor.velocity_resolution_m_per_s": 1e-4})
    run = amfc.simulate(s, constant)
    assert seen[:2] == [0.0, 0.0]  # two periods late: zero before t = 0
    assert np.array_equal(np.array(seen), run.v_meas_m_per_s)
    assert all(abs(v / 1e-4 - round(v / 1e-4)) < 1e-9 for v in seen)
