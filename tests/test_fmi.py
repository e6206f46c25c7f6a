"""End-to-end: the FMUs ``amfc fmu`` writes, under FMPy.

FMPy validates the three FMUs of fig4a, simulates the loop FMU (with and without a parameter's
start value) and drives the plant and controller FMUs under the master algorithm of docs/fmi.md;
every run is compared with ``amfc run``'s CSV. The same for the real loop of fig4a_real (a valve
with spool dynamics, noisy, quantised, delayed sensors and a differentiated acceleration): its
loop FMU, and its plant FMU (where the sensors sit) under the AMFC's, give ``amfc run``'s velocity,
current and the three sensor columns at every point. Bad calls (a wrong GUID, a wrong communication point,
a bad parameter) give an error status and a logged reason, and the process goes on. The examples of
docs/fmi.md are run as written.

The binary is ``$AMFC_BIN`` (``scripts/test.sh`` builds it, and the FMU library beside it), else
``target/release/amfc`` or ``target/debug/amfc``; none is a failure.
"""

import csv
import os
import re
import subprocess
import sys
from ctypes import byref
from pathlib import Path

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")
from fmpy import calloc, extract, free, read_model_description, simulate_fmu  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import (  # noqa: E402
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.logging import addLoggerProxy  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
PARTS = ["plant", "controller", "loop"]
DT = 5e-5
RTOL = 1e-9


def amfc_bin():
    """The CLI binary: $AMFC_BIN (set by scripts/test.sh), else target/ci, target/release or
    target/debug. None found is a failure, never a skip: a test that cannot run is not a pass."""
    given = os.environ.get("AMFC_BIN")
    if given:
        if not Path(given).is_file():
            pytest.fail(f"AMFC_BIN={given} does not exist")
        return given
    for p in ("ci", "release", "debug"):
        c = ROOT / "target" / p / "amfc"
        if c.is_file():
            return str(c)
    pytest.fail("no amfc binary: run `cargo build -p amfc-cli -p amfc-fmi --release` or set AMFC_BIN")


def amfc(*args):
    return subprocess.run([amfc_bin(), *args], cwd=ROOT, capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    """The three FMUs of fig4a: {part: path}."""
    out = tmp_path_factory.mktemp("fmu")
    paths = {}
    for part in PARTS:
        path = out / f"fig4a_{part}.fmu"
        done = amfc("fmu", "scenarios/fig4a.toml", "--part", part, "--out", str(path))
        assert done.returncode == 0, done.stderr
        assert f"wrote {path}" in done.stdout
        paths[part] = path
    return paths


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    """``amfc run`` of fig4a's AMFC, optionally with --set: {column: array}."""
    cache = {}

    def run(*sets):
        if sets not in cache:
            out = tmp_path_factory.mktemp("run")
            args = ["run", "scenarios/fig4a.toml", "--out-dir", str(out), "--format", "csv"]
            for s in sets:
                args += ["--set", s]
            done = amfc(*args)
            assert done.returncode == 0, done.stderr
            cache[sets] = read_csv(out / "fig4a-amfc.csv")
        return cache[sets]

    return run


def assert_close(got, expected, name):
    """Equal to RTOL relative to the signal's largest magnitude, at every point."""
    assert got.shape == expected.shape, name
    scale = np.max(np.abs(expected))
    err = np.max(np.abs(got - expected))
    assert err <= RTOL * scale, f"{name}: max |diff| {err:.3e} > {RTOL} * {scale:.3e}"


class Log:
    """FMPy callbacks whose logger (through FMPy's native proxy, which formats the message)
    keeps every message."""

    def __init__(self):
        self.messages = []

        def logger(env, name, status, category, message):
            self.messages.append((status, category.decode(), message.decode()))

        self._logger = fmi2CallbackLoggerTYPE(logger)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._logger
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(self.callbacks))

    def errors(self):
        return [m for s, c, m in self.messages if s == 3 and c == "logStatusError"]


def slave(path, name, guid=None, log=None):
    """An instantiated FMU2Slave of `path` and its value references by name."""
    md = read_model_description(str(path))
    fmu = FMU2Slave(
        guid=guid or md.guid,
        unzipDirectory=extract(str(path)),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName=name,
    )
    fmu.instantiate(callbacks=log.callbacks if log else None)
    return fmu, {v.name: v.valueReference for v in md.modelVariables}


def initialised(path, name, log=None):
    fmu, vr = slave(path, name, log=log)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu, vr


@pytest.mark.parametrize("part", PARTS)
def test_fmpy_finds_no_problem_in_the_model_description(fmus, part):
    assert validate_fmu(str(fmus[part])) == []
    md = read_model_description(str(fmus[part]))
    assert md.fmiVersion == "2.0"
    assert md.coSimulation.canGetAndSetFMUstate
    assert float(md.defaultExperiment.stopTime) == 0.2
    assert float(md.defaultExperiment.stepSize) == DT
    names = {v.name: v for v in md.modelVariables}
    mass = names["plant.mass_kg"]
    assert (mass.causality, mass.variability, float(mass.start), mass.unit) == (
        "parameter",
        "fixed",
        53.4,
        "kg",
    )


def test_the_guids_differ_by_part_and_scenario(fmus, tmp_path):
    guids = {read_model_description(str(p)).guid for p in fmus.values()}
    assert len(guids) == 3
    other = tmp_path / "heavy.fmu"
    done = amfc("fmu", "scenarios/fig4a.toml", "--part", "loop", "--set", "plant.mass_kg=60", "--out", str(other))
    assert done.returncode == 0, done.stderr
    heavy = read_model_description(str(other))
    assert heavy.guid not in guids
    assert float({v.name: v for v in heavy.modelVariables}["plant.mass_kg"].start) == 60.0


def test_the_loop_gives_amfc_runs_velocity_at_each_50_us_point(fmus, cli_run):
    run = simulate_fmu(str(fmus["loop"]), output_interval=DT)
    expected = cli_run()
    assert len(run) == 4001
    assert np.array_equal(run["time"], expected["t_s"])
    for column in ["v_m_per_s", "i_ma", "p_l_pa", "v_model_m_per_s", "r_m_per_s"]:
        assert_close(run[column], expected[column], column)


def test_a_parameter_start_value_is_the_same_as_set(fmus, cli_run):
    heavy = simulate_fmu(str(fmus["loop"]), output_interval=DT, start_values={"plant.mass_kg": 60.0})
    assert_close(heavy["v_m_per_s"], cli_run("plant.mass_kg=60")["v_m_per_s"], "v_m_per_s, M = 60")
    assert np.max(np.abs(heavy["v_m_per_s"] - cli_run()["v_m_per_s"])) > 1e-6, "the mass changed the run"


def test_plant_and_controller_under_a_master_loop_give_amfc_run(fmus, cli_run):
    plant, p = initialised(fmus["plant"], "plant")
    amfc_, c = initialised(fmus["controller"], "amfc")
    n = 4000
    v, i = [], []
    for k in range(n + 1):
        t = k * DT
        v_meas, a_meas = plant.getReal([p["v_meas_m_per_s"], p["a_meas_m_per_s2"]])
        amfc_.setReal([c["r_m_per_s"], c["v_m_per_s"], c["a_m_per_s2"]], [0.015, v_meas, a_meas])
        [u] = amfc_.getReal([c["i_ma"]])
        plant.setReal([p["i_ma"]], [u])
        v.append(plant.getReal([p["v_m_per_s"]])[0])
        i.append(u)
        if k < n:
            amfc_.doStep(t, DT)
            plant.doStep(t, DT)
    for fmu in (plant, amfc_):
        fmu.terminate()
        fmu.freeInstance()
    expected = cli_run()
    assert_close(np.array(v), expected["v_m_per_s"], "v_m_per_s")
    assert_close(np.array(i), expected["i_ma"], "i_ma")


def test_a_wrong_guid_is_refused_with_a_reason(fmus):
    log = Log()
    with pytest.raises(Exception, match="Failed to instantiate"):
        slave(fmus["loop"], "wrong", guid="{00000000-0000-0000-0000-000000000000}", log=log)
    assert any("is not this FMU's" in m for m in log.errors()), log.messages


def test_a_wrong_communication_point_is_an_error_and_the_run_goes_on(fmus):
    log = Log()
    fmu, vr = initialised(fmus["plant"], "plant", log=log)
    with pytest.raises(FMICallException) as e:
        fmu.doStep(1.0, DT)
    assert e.value.status == 3
    assert any("is not the instance's time 0 s" in m for m in log.errors()), log.messages
    with pytest.raises(FMICallException):
        fmu.doStep(0.0, 3e-5)
    assert any("is not a whole number of RK4 steps" in m for m in log.errors()), log.messages
    fmu.setReal([vr["i_ma"]], [15.0])
    fmu.doStep(0.0, 10 * DT)
    assert fmu.getReal([vr["v_m_per_s"]])[0] > 0.0
    fmu.terminate()
    fmu.freeInstance()


def test_a_bad_parameter_is_an_error_at_initialisation_with_the_clis_message(fmus):
    log = Log()
    fmu, vr = slave(fmus["loop"], "bad", log=log)
    fmu.setupExperiment(startTime=0.0)
    fmu.setReal([vr["plant.mass_kg"]], [-1.0])
    fmu.enterInitializationMode()
    with pytest.raises(FMICallException) as e:
        fmu.exitInitializationMode()
    assert e.value.status == 3
    cli = amfc("check", "scenarios/fig4a.toml", "--set", "plant.mass_kg=-1")
    assert cli.returncode == 2
    message = cli.stderr.strip().split(": ", 2)[-1]
    assert message == "plant.mass_kg must be finite and > 0 (got -1)"
    assert any(m.endswith(message) for m in log.errors()), log.messages
    fmu.reset()
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    assert fmu.getReal([vr["plant.mass_kg"]]) == [53.4]
    fmu.freeInstance()
    # FMPy raises its own exception type for an error status; the message names the call.
    with pytest.raises(Exception, match="fmi2ExitInitializationMode"):  # noqa: B017
        simulate_fmu(str(fmus["loop"]), start_values={"plant.mass_kg": -1.0})


def test_fmu_states_round_trip_under_fmpy(fmus):
    fmu, vr = initialised(fmus["loop"], "state")
    for k in range(100):
        fmu.doStep(k * DT, DT)
    state = fmu.getFMUstate()
    fmu.doStep(100 * DT, 100 * DT)
    first = fmu.getReal([vr["v_m_per_s"], vr["i_ma"]])
    fmu.setFMUstate(state)
    fmu.doStep(100 * DT, 100 * DT)
    assert fmu.getReal([vr["v_m_per_s"], vr["i_ma"]]) == first
    fmu.freeFMUstate(state)
    fmu.freeInstance()


def test_export_needs_the_library_and_says_how_to_build_it(tmp_path):
    target = tmp_path / "x.fmu"
    done = amfc("fmu", "scenarios/fig4a.toml", "--part", "loop", "--library", str(tmp_path / "none.so"), "--out", str(target))
    assert done.returncode == 2
    assert "--library" in done.stderr
    assert not target.exists() and list(tmp_path.iterdir()) == []
    done = amfc("fmu", "scenarios/fig4a.toml", "--part", "plant", "--controller", "pid", "--out", str(target))
    assert done.returncode == 2 and "holds no controller" in done.stderr
    done = amfc("fmu", "scenarios/fig4a.toml", "--part", "loop", "--set", "plant.mass_kg=-1", "--out", str(target))
    assert done.returncode == 2 and "plant.mass_kg must be finite and > 0 (got -1)" in done.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.fixture(scope="module")
def real_fmus(tmp_path_factory):
    """The three FMUs of fig4a_real (the AMFC's controller and loop): {part: path}."""
    out = tmp_path_factory.mktemp("fmu_real")
    paths = {}
    for part in PARTS:
        path = out / f"fig4a_real_{part}.fmu"
        done = amfc("fmu", "scenarios/fig4a_real.toml", "--part", part, "--out", str(path))
        assert done.returncode == 0, done.stderr
        paths[part] = path
    return paths


@pytest.fixture(scope="module")
def cli_real_run(tmp_path_factory):
    """``amfc run`` of fig4a_real's AMFC, optionally with --set: {column: array}."""
    cache = {}

    def run(*sets):
        if sets not in cache:
            out = tmp_path_factory.mktemp("run_real")
            args = ["run", "scenarios/fig4a_real.toml", "--out-dir", str(out), "--format", "csv"]
            for s in sets:
                args += ["--set", s]
            done = amfc(*args)
            assert done.returncode == 0, done.stderr
            cache[sets] = read_csv(out / "fig4a_real-amfc.csv")
        return cache[sets]

    return run


# The columns a real loop's run compares: the true velocity, the current, and the three columns
# `amfc run` adds for a real loop.
REAL_COLUMNS = ["v_m_per_s", "i_ma", "v_meas_m_per_s", "a_meas_m_per_s2", "i_spool_ma"]


def assert_close_pointwise(got, expected, name):
    """Equal to RTOL relative at every point: |got - expected| <= RTOL |expected| (so exactly where
    the expected value is 0)."""
    assert got.shape == expected.shape, name
    err = np.abs(got - expected)
    bad = np.flatnonzero(err > RTOL * np.abs(expected))
    assert bad.size == 0, f"{name}: {bad.size} points off, the first at {bad[0]}: {got[bad[0]]!r} != {expected[bad[0]]!r}"


@pytest.mark.parametrize("part", PARTS)
def test_fmpy_finds_no_problem_in_the_real_loops_fmus(real_fmus, part):
    assert validate_fmu(str(real_fmus[part])) == []
    md = read_model_description(str(real_fmus[part]))
    names = {v.name: v for v in md.modelVariables}
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    parameters = [n for n, v in names.items() if v.causality == "parameter"]
    assert "sensor.seed" not in names and "valve.model" not in names, "fixed at export"
    if part == "controller":
        assert outputs == ["i_ma", "v_model_m_per_s", "a_model_m_per_s2"]
        assert not [n for n in parameters if n.startswith(("valve.", "sensor."))]
        return
    assert outputs[-3:] == ["v_meas_m_per_s", "a_meas_m_per_s2", "i_spool_ma"]
    assert [n for n in parameters if n.startswith(("valve.", "sensor."))] == [
        "valve.natural_frequency_rad_per_s",
        "valve.damping_ratio",
        "sensor.delay_s",
        "sensor.velocity_noise_std_m_per_s",
        "sensor.velocity_resolution_m_per_s",
        "sensor.differentiator_time_constant_s",
    ]
    w = names["valve.natural_frequency_rad_per_s"]
    assert (w.variability, float(w.start), w.unit) == ("fixed", 628.3185, "rad/s")


def test_the_real_loop_gives_amfc_runs_csv_at_every_point(real_fmus, cli_real_run):
    run = simulate_fmu(str(real_fmus["loop"]), output_interval=DT)
    expected = cli_real_run()
    assert len(run) == 4001
    assert np.array_equal(run["time"], expected["t_s"])
    assert list(expected)[-3:] == ["v_meas_m_per_s", "a_meas_m_per_s2", "i_spool_ma"]
    for column in REAL_COLUMNS + ["p_l_pa", "v_model_m_per_s", "a_m_per_s2", "f_load_n"]:
        assert_close_pointwise(run[column], expected[column], column)
    # The sensors are not the truth: noise, resolution, a delay and a differentiated acceleration.
    assert np.max(np.abs(run["v_meas_m_per_s"] - run["v_m_per_s"])) > 1e-6
    assert np.max(np.abs(run["i_spool_ma"] - run["i_ma"])) > 1.0


def test_a_sensor_parameter_start_value_is_the_same_as_set(real_fmus, cli_real_run):
    noisy = simulate_fmu(
        str(real_fmus["loop"]),
        output_interval=DT,
        start_values={"sensor.velocity_noise_std_m_per_s": 3e-5, "valve.damping_ratio": 0.5},
    )
    expected = cli_real_run("sensor.velocity_noise_std_m_per_s=3e-5", "valve.damping_ratio=0.5")
    for column in REAL_COLUMNS:
        assert_close_pointwise(noisy[column], expected[column], column)
    assert np.max(np.abs(noisy["v_meas_m_per_s"] - cli_real_run()["v_meas_m_per_s"])) > 1e-6


def test_plant_and_controller_under_a_master_loop_give_the_real_loops_amfc_run(real_fmus, cli_real_run):
    plant, p = initialised(real_fmus["plant"], "plant")
    amfc_, c = initialised(real_fmus["controller"], "amfc")
    n = 4000
    got = {column: [] for column in REAL_COLUMNS}
    for k in range(n + 1):
        t = k * DT
        # The sensors sit in the plant FMU: the controller reads its measured outputs.
        v_meas, a_meas = plant.getReal([p["v_meas_m_per_s"], p["a_meas_m_per_s2"]])
        amfc_.setReal([c["r_m_per_s"], c["v_m_per_s"], c["a_m_per_s2"]], [0.015, v_meas, a_meas])
        [u] = amfc_.getReal([c["i_ma"]])
        plant.setReal([p["i_ma"]], [u])
        v, spool = plant.getReal([p["v_m_per_s"], p["i_spool_ma"]])
        for column, x in zip(REAL_COLUMNS, [v, u, v_meas, a_meas, spool]):
            got[column].append(x)
        if k < n:
            amfc_.doStep(t, DT)
            plant.doStep(t, DT)
    for fmu in (plant, amfc_):
        fmu.terminate()
        fmu.freeInstance()
    expected = cli_real_run()
    for column in REAL_COLUMNS:
        assert_close_pointwise(np.array(got[column]), expected[column], column)


@pytest.mark.parametrize("part", ["loop", "plant"])
def test_a_real_loops_fmu_state_restores_the_spool_and_the_sensors(real_fmus, part):
    fmu, vr = initialised(real_fmus[part], "state")
    outputs = [vr[n] for n in ("v_m_per_s", "v_meas_m_per_s", "a_meas_m_per_s2", "i_spool_ma")]

    def steps(start, count):
        values = []
        for k in range(start, start + count):
            if part == "plant":
                fmu.setReal([vr["i_ma"]], [12.0 * np.sin(0.013 * k)])
            fmu.doStep(k * DT, DT)
            values.append(fmu.getReal(outputs))
        return values

    steps(0, 300)
    state = fmu.getFMUstate()
    first = steps(300, 300)
    assert first[0] != first[-1]
    fmu.setFMUstate(state)
    assert steps(300, 300) == first
    fmu.freeFMUstate(state)
    fmu.freeInstance()


def test_the_examples_of_docs_fmi_md_run(fmus, tmp_path):
    page = (ROOT / "docs" / "fmi.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", page, re.S)
    runnable = [b for b in blocks if "OMSimulator" not in b]
    assert len(runnable) == 2
    for path in fmus.values():
        (tmp_path / path.name).write_bytes(path.read_bytes())
    for code in runnable:
        done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr
        assert "v(0.2 s) = 0.01" in done.stdout, done.stdout
