"""amfc.Sweep and amfc.sweep: expansion, determinism across jobs, failed cases, the CLI's CSV,
pickling, Dask, errors and Ctrl-C."""

import csv
import math
import os
import pickle
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import amfc

ROOT = Path(__file__).resolve().parents[3]
DATA = Path(__file__).resolve().parent / "data"
GRID = DATA / "sweep_grid.toml"
MONTE_CARLO = DATA / "sweep_monte_carlo.toml"
FAILURES = DATA / "sweep_failures.toml"
METRICS = [
    "final_velocity_m_per_s", "ss_error_pct", "rise_time_ms", "overshoot_pct", "settling_time_ms",
    "ise", "ise_model", "iae", "saturated_fraction", "ripple_pct",
]


def as_dict(result):
    """A sweep's result as a dict of numpy arrays, with pandas or without; in the text columns a
    missing value is None (pandas >= 3 reads a column of str and None as its str dtype, NaN for
    missing)."""
    if isinstance(result, dict):
        return result
    out = {}
    for name in result.columns:
        column = result[name]
        if column.dtype.kind in "fiub":
            out[name] = column.to_numpy()
        else:
            out[name] = np.array([None if v is None or v != v else v for v in column], dtype=object)
    return out


def assert_same_rows(a, b):
    a, b = as_dict(a), as_dict(b)
    assert list(a) == list(b)
    for name in a:
        x, y = np.asarray(a[name]), np.asarray(b[name])
        assert x.shape == y.shape, name
        if x.dtype.kind == "f":
            assert np.array_equal(x, y, equal_nan=True), name
        else:
            assert list(x) == list(y), name


@pytest.fixture(scope="module")
def grid():
    return amfc.Sweep.from_toml(GRID)


@pytest.fixture(scope="module")
def grid_rows(grid):
    return amfc.sweep(grid, jobs=1)


# --- expansion


def test_grid_expands_row_major_with_exact_ends(grid):
    assert grid.case_count == 12
    assert grid.swept_keys == [
        "load.coefficient", "amfc.theta", "plant.supply_pressure_pa", "simulation.duration_s",
    ]
    assert grid.controllers == ["amfc", "pid"]
    assert grid.metrics == METRICS
    assert grid.columns == ("case", "controller", *grid.swept_keys, *METRICS, "error")
    assert grid.origin == str(GRID)
    cases = grid.cases()
    assert len(cases) == 12
    # First axis slowest; the ends exactly as written; ints stay ints.
    assert cases[0] == {
        "load.coefficient": 0.0, "amfc.theta": 100, "plant.supply_pressure_pa": 5e6,
        "simulation.duration_s": 0.05,
    }
    assert type(cases[0]["amfc.theta"]) is int
    assert [c["plant.supply_pressure_pa"] for c in cases[:4]] == [5e6, 2e7, 5e6, 2e7]
    assert [c["amfc.theta"] for c in cases[:4]] == [100, 100, 1e3, 1e3]
    assert [c["load.coefficient"] for c in cases[::4]] == [0.0, 6e6, 1.2e7]
    assert repr(grid) == (
        f"Sweep(origin={str(GRID)!r}, cases=12, controllers=['amfc', 'pid'], swept_keys="
        "['load.coefficient', 'amfc.theta', 'plant.supply_pressure_pa', 'simulation.duration_s'])"
    )


@pytest.mark.filterwarnings("ignore::amfc.DesignWarning")
def test_a_case_is_its_base_with_the_cases_overrides(grid, grid_rows):
    rows = as_dict(grid_rows)
    case = 7
    scenario = grid.base.with_overrides(grid.cases()[case])
    assert grid.base.controllers == ["amfc", "pid"]
    for i in np.flatnonzero(rows["case"] == case):
        run = amfc.simulate(scenario, rows["controller"][i])
        for name in METRICS:
            expected = run.metrics[name]
            assert (rows[name][i] == expected) or (expected is None and math.isnan(rows[name][i])), name


def test_monte_carlo_draws_are_seeded_bounded_and_common_to_grid_points():
    sw = amfc.Sweep.from_toml(MONTE_CARLO)
    assert sw.case_count == 50
    assert sw.swept_keys == [
        "load.coefficient", "simulation.duration_s", "plant.mass_kg", "plant.bulk_modulus_pa",
        "plant.flow_gain",
    ]
    assert sw.metrics == ["final_velocity_m_per_s", "ss_error_pct", "rise_time_ms"]
    cases = sw.cases()
    assert cases == amfc.Sweep.from_toml(MONTE_CARLO).cases()
    mass = np.array([c["plant.mass_kg"] for c in cases])
    gain = np.array([c["plant.flow_gain"] for c in cases])
    beta = np.array([c["plant.bulk_modulus_pa"] for c in cases])
    assert ((42.72 <= mass) & (mass <= 64.08)).all()
    assert ((1.296e-9 <= gain) & (gain <= 1.944e-9)).all()
    assert len(set(mass[:25])) == 25 and abs(beta.mean() / 3.43e8 - 1) < 0.05
    # Draw d is the same at both grid points (common random numbers).
    for d in range(25):
        a, b = cases[d], cases[25 + d]
        assert (a["load.coefficient"], b["load.coefficient"]) == (0.0, 4.9e6)
        for key in ("plant.mass_kg", "plant.bulk_modulus_pa", "plant.flow_gain"):
            assert a[key] == b[key]
    other = amfc.Sweep.from_toml_str(MONTE_CARLO.read_text().replace("seed = 7", "seed = 8"), base_dir=DATA)
    assert other.cases() != cases
    rows = as_dict(amfc.sweep(sw, jobs=2))
    assert list(rows["case"]) == list(range(50))
    assert np.array_equal(rows["plant.mass_kg"], mass)
    assert rows["plant.mass_kg"].dtype == np.float64
    assert not np.isnan(rows["final_velocity_m_per_s"]).any()


def test_the_shipped_example_sweeps_load():
    load_theta = amfc.Sweep.from_toml(ROOT / "scenarios" / "sweep_load_theta.toml")
    assert (load_theta.case_count, load_theta.swept_keys) == (117, ["load.coefficient", "amfc.theta"])
    mc = amfc.Sweep.from_toml(ROOT / "scenarios" / "sweep_monte_carlo.toml")
    assert mc.case_count == 1000 and mc.controllers == ["amfc", "pid"]
    assert "plant.supply_pressure_pa" in mc.swept_keys


# --- rows


def test_rows_are_the_same_for_one_and_two_jobs(grid, grid_rows):
    assert_same_rows(grid_rows, amfc.sweep(grid, jobs=2))
    assert_same_rows(grid_rows, amfc.sweep(str(GRID), jobs=0))
    rows = as_dict(grid_rows)
    assert list(rows["case"]) == [c for c in range(12) for _ in range(2)]
    assert list(rows["controller"]) == ["amfc", "pid"] * 12
    assert all(e is None for e in rows["error"])


def test_result_dtypes(grid_rows):
    rows = as_dict(grid_rows)
    assert rows["case"].dtype == np.int64
    assert rows["amfc.theta"].dtype == np.float64  # 100 and 1e3: a float column, as the CSV reads
    for name in METRICS:
        assert rows[name].dtype == np.float64, name
    # A 50 ms run at no load never settles within the band for the PID: NaN, not an error.
    assert np.isnan(rows["settling_time_ms"]).any()


def test_run_cases_runs_the_given_cases_in_the_given_order(grid, grid_rows):
    rows = as_dict(grid_rows)
    cols = grid.run_cases([11, 0], jobs=2)
    assert list(cols) == list(grid.columns)
    assert list(cols["case"]) == [11, 11, 0, 0]
    for name in METRICS:
        assert np.array_equal(cols[name], rows[name][[22, 23, 0, 1]], equal_nan=True)
    empty = grid.run_cases([])
    assert list(empty) == list(grid.columns) and all(len(c) == 0 for c in empty.values())
    with pytest.raises(IndexError, match=r"^case 12 is out of range: the sweep has 12 cases$"):
        grid.run_cases([0, 12])
    with pytest.raises(IndexError, match=r"^case -1 is out of range: the sweep has 12 cases$"):
        grid.run_cases([-1])


def test_chunks_concatenate_to_the_whole_table(grid, grid_rows):
    n = grid.case_count
    for chunk_cases in (1, 4, n, n + 5):
        chunks = [as_dict(c) for c in amfc.sweep_chunks(grid, chunk_cases, jobs=2)]
        assert len(chunks) == -(-n // chunk_cases)
        assert all(len(c["case"]) <= chunk_cases * len(grid.controllers) for c in chunks)
        whole = {name: np.concatenate([c[name] for c in chunks]) for name in chunks[0]}
        assert_same_rows(whole, grid_rows)


def test_chunks_keep_their_dtypes_and_take_a_path_with_overrides(grid_rows):
    set_ = {"load.exponent": 1.5}
    chunks = list(amfc.sweep_chunks(GRID, 3, overrides=set_))
    whole = amfc.sweep(GRID, overrides=set_)
    for c in chunks[1:]:
        assert list(as_dict(c)) == list(as_dict(chunks[0]))
        if not isinstance(c, dict):
            assert list(c.dtypes) == list(chunks[0].dtypes)
    merged = {k: np.concatenate([as_dict(c)[k] for c in chunks]) for k in as_dict(whole)}
    assert_same_rows(merged, whole)


@pytest.mark.parametrize(
    ("chunk_cases", "error"),
    [(0, ValueError), (-3, ValueError), (2.0, TypeError), (True, TypeError), ("4", TypeError)],
)
def test_chunk_cases_must_be_a_positive_int(grid, chunk_cases, error):
    # Refused at the call (issue 27): not only at the first next().
    with pytest.raises(error, match="chunk_cases"):
        amfc.sweep_chunks(grid, chunk_cases)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"jobs": 2000}, ValueError, "jobs"),
        ({"jobs": "2"}, TypeError, "jobs"),
        ({"overrides": {"plant.mass_kg": -1.0}}, amfc.ScenarioError, "plant.mass_kg"),
    ],
)
def test_sweep_chunks_checks_its_arguments_at_the_call(kwargs, error, match):
    with pytest.raises(error, match=match):
        amfc.sweep_chunks(GRID, 3, **kwargs)
    with pytest.raises(TypeError, match="overrides go with a sweep file"):
        amfc.sweep_chunks(amfc.Sweep.from_toml(GRID), 3, overrides={"plant.mass_kg": 60.0})


def test_run_cases_of_a_huge_sweep_makes_only_the_cases_asked_for(tmp_path):
    # 10 million cases: expanding them all would take gigabytes; a chunk takes its own.
    text = GRID.read_text().split("[grid]")[0] + textwrap.dedent(
        """
        [grid]
        "load.coefficient" = { linspace = [0.0, 1.2e7], num = 10000 }
        "amfc.theta" = { logspace = [10.0, 1e5], num = 1000 }
        """
    )
    path = tmp_path / "huge.toml"
    path.write_text(text.replace('base = "', f'base = "{DATA}/'))
    sw = amfc.Sweep.from_toml(path, overrides={"simulation.duration_s": 0.0005})
    assert sw.case_count == 10_000_000
    first = next(amfc.sweep_chunks(sw, 3, jobs=1))
    assert as_dict(first)["case"].tolist()[:: len(sw.controllers)] == [0, 1, 2]
    cols = sw.run_cases([9_999_999], jobs=1)
    assert cols["case"].tolist()[0] == 9_999_999
    with pytest.raises(IndexError, match="10000000 cases"):
        sw.run_cases([10_000_000], jobs=1)


def test_integer_and_string_axes_keep_their_types():
    rows = as_dict(amfc.sweep(FAILURES, jobs=1))
    assert rows["open_loop.current_ma"].dtype == np.int64
    assert rows["simulation.sampling"].dtype == object
    assert list(rows["simulation.sampling"]) == ["held"] * 8


def test_failed_cases_are_rows_with_their_error_and_the_sweep_goes_on():
    rows = as_dict(amfc.sweep(FAILURES, jobs=2))
    assert list(rows["case"]) == [0, 0, 1, 1, 2, 2, 3, 3]
    errors = list(rows["error"])
    assert errors[:2] == [None, None]
    assert not np.isnan(rows["final_velocity_m_per_s"][:2]).any()
    # dt = 2 ms diverges while running.
    for e in errors[2:4]:
        assert e.startswith("simulation diverged at t = ") and "try simulation.dt_s <=" in e
    # A mass that is not > 0 is an invalid scenario, for every controller.
    assert errors[4:] == ["plant.mass_kg must be finite and > 0 (got -1)"] * 4
    for name in ("final_velocity_m_per_s", "rise_time_ms", "ise"):
        assert np.isnan(rows[name][2:]).all(), name


def test_without_pandas_the_result_is_a_dict_of_numpy_arrays(grid, grid_rows, monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)  # `import pandas` raises ImportError
    rows = amfc.sweep(grid, jobs=2)
    assert isinstance(rows, dict)
    assert list(rows) == list(grid.columns)
    assert all(isinstance(c, np.ndarray) and len(c) == 24 for c in rows.values())
    assert rows["controller"].dtype == object and rows["error"].dtype == object
    assert_same_rows(rows, grid_rows)


def test_with_pandas_the_result_is_a_dataframe(grid, grid_rows):
    pd = pytest.importorskip("pandas")
    assert isinstance(grid_rows, pd.DataFrame)
    assert list(grid_rows.columns) == list(grid.columns)
    assert grid_rows.shape == (24, len(grid.columns))
    assert list(grid_rows.index) == list(range(24))


def test_a_sweep_pickles_as_its_texts_and_gives_the_same_rows(grid, grid_rows):
    again = pickle.loads(pickle.dumps(grid))
    assert (again.origin, again.columns, again.cases()) == (grid.origin, grid.columns, grid.cases())
    assert_same_rows(amfc.sweep(again, jobs=2), grid_rows)
    # Overrides of the base travel with it; the files are not read again.
    heavy = amfc.Sweep.from_toml(GRID, overrides={"plant.mass_kg": 60.0})
    again = pickle.loads(pickle.dumps(heavy))
    assert "mass_kg = 60.0" in again.base.to_toml()
    rows = amfc.sweep(again, jobs=1)
    assert_same_rows(rows, amfc.sweep(heavy, jobs=2))
    assert not np.array_equal(as_dict(rows)["ise"], as_dict(grid_rows)["ise"])


def test_overrides_apply_to_the_base_like_set(grid_rows):
    light = amfc.sweep(GRID, overrides={"plant.mass_kg": 40}, jobs=2)
    rows, base = as_dict(light), as_dict(grid_rows)
    assert not np.array_equal(rows["ise"], base["ise"])
    with pytest.raises(TypeError, match="overrides go with a sweep file's path"):
        amfc.sweep(amfc.Sweep.from_toml(GRID), overrides={"plant.mass_kg": 40})
    with pytest.raises(ValueError, match=r"^jobs must be 0 \(one per core\) or 1 to 1024 \(got -1\)$"):
        amfc.sweep(GRID, jobs=-1)


@pytest.mark.parametrize("jobs", [-1, 1025, -(10**12)])
def test_run_cases_rejects_jobs_outside_the_cli_bound(grid, jobs, cli):
    message = f"jobs must be 0 (one per core) or 1 to 1024 (got {jobs})"
    with pytest.raises(ValueError) as e:
        grid.run_cases([0], jobs=jobs)
    assert type(e.value) is ValueError
    assert str(e.value) == message
    with pytest.raises(ValueError, match=r"^jobs must be 0 \(one per core\) or 1 to 1024 "):
        amfc.sweep(grid, jobs=jobs)
    # The command line's message, word for word.
    result = cli.run("sweep", str(GRID), "--jobs", str(jobs))
    assert result.returncode == 2 and result.stderr == f"error: {message}\n", result.stderr


@pytest.mark.parametrize("jobs", ["2", 2.0, True, None])
def test_jobs_must_be_an_int(grid, jobs):
    with pytest.raises(TypeError, match=r"^jobs must be an int \(got "):
        amfc.sweep(grid, jobs=jobs)


def test_run_cases_takes_ints_and_numpy_ints_as_jobs(grid, cli):
    for jobs in (0, 1, np.int64(2), 1024):
        assert grid.run_cases([0], jobs=jobs)["case"].tolist() == [0, 0]
    # 0 is one per core on the command line too.
    result = cli.run("sweep", str(GRID), "--jobs", "0")
    assert result.returncode == 0, result.stderr
    assert grid.run_cases([0])["case"].tolist() == [0, 0]
    with pytest.raises(TypeError):
        grid.run_cases([0], jobs=1.5)


def test_from_toml_str_reads_the_base_relative_to_base_dir():
    text = 'base = "fig4a.toml"\ncontrollers = ["pid"]\n[grid]\n"plant.mass_kg" = { values = [50.0] }\n'
    sw = amfc.Sweep.from_toml_str(text, base_dir=ROOT / "scenarios")
    assert sw.origin == "<string>" and sw.case_count == 1
    assert sw.base.name == "fig4a"
    with pytest.raises(amfc.ScenarioError, match=r"^<string>: base: cannot read scenario \./fig4a\.toml: "):
        amfc.Sweep.from_toml_str(text, base_dir=".")


# --- the CLI's CSV


def read_cli_csv(cli, path: Path, tmp_path: Path, *args: str):
    """The CLI's sweep CSV as (header, rows of str cells)."""
    out = tmp_path / f"{path.stem}.csv"
    result = cli.run("sweep", str(path), "--jobs", "2", "--out", str(out), *args)
    assert result.returncode == 0, result.stderr
    with open(out, newline="") as f:
        lines = list(csv.reader(f))
    return lines[0], lines[1:]


def assert_rows_equal_csv(rows, header, cells):
    rows = as_dict(rows)
    assert list(rows) == header
    n = len(rows["case"])
    assert len(cells) == n
    for name, column in zip(header, zip(*cells)):
        values = rows[name]
        for i, (text, value) in enumerate(zip(column, values)):
            where = f"row {i}, column {name}: CSV {text!r}, Python {value!r}"
            if text == "":
                assert value is None or (isinstance(value, float) and math.isnan(value)), where
            elif isinstance(value, (float, np.floating)):
                # The CSV's floats are the shortest text that parses back: equal to the last bit.
                assert float(text) == value, where
            elif isinstance(value, (int, np.integer)):
                assert int(text) == value, where
            else:
                assert text == value, where


SEEDS = DATA / "sweep_seeds.toml"


def test_per_draw_seeds_are_an_int_column_and_the_rows_do_not_depend_on_jobs():
    sw = amfc.Sweep.from_toml(SEEDS)
    assert sw.swept_keys[-1] == "sensor.seed" and sw.case_count == 6
    one = as_dict(amfc.sweep(sw, jobs=1))
    assert_same_rows(one, amfc.sweep(sw, jobs=2))
    seeds = one["sensor.seed"]
    assert seeds.dtype == np.int64 and (seeds >= 0).all()
    # Draw d's seed is the same at both noise levels; the three draws differ, and so do their runs.
    assert list(seeds[:6]) == list(seeds[6:])
    assert len(set(seeds[::2][:3])) == 3
    amfc_rows = one["ss_error_pct"][one["controller"] == "amfc"]
    assert len(set(amfc_rows[:3])) == 3
    assert all(e is None for e in one["error"])


def test_a_grid_over_integer_seeds_repeats_a_seed_exactly(tmp_path):
    text = textwrap.dedent(
        f"""
        base = "{(ROOT / 'scenarios' / 'fig4a.toml').as_posix()}"
        controllers = ["amfc"]
        [grid]
        "sensor.velocity_noise_std_m_per_s" = {{ values = [2e-5] }}
        "sensor.seed" = {{ values = [1, 2, 1] }}
        "simulation.duration_s" = {{ values = [0.02] }}
        """
    )
    rows = as_dict(amfc.sweep(amfc.Sweep.from_toml_str(text), jobs=2))
    assert list(rows["sensor.seed"]) == [1, 2, 1]
    assert rows["ise"][0] == rows["ise"][2] != rows["ise"][1]


@pytest.mark.parametrize("path", [GRID, MONTE_CARLO, FAILURES, SEEDS], ids=lambda p: p.stem)
def test_columns_and_values_equal_the_cli_csv(cli, tmp_path, path):
    header, cells = read_cli_csv(cli, path, tmp_path)
    sw = amfc.Sweep.from_toml(path)
    assert header == list(sw.columns)
    assert_rows_equal_csv(amfc.sweep(sw, jobs=2), header, cells)


def test_overrides_equal_the_cli_set(cli, tmp_path):
    header, cells = read_cli_csv(cli, GRID, tmp_path, "--set", "load.exponent=1.5")
    assert_rows_equal_csv(amfc.sweep(GRID, overrides={"load.exponent": 1.5}), header, cells)


def test_the_csv_read_with_pandas_equals_the_dataframe(cli, tmp_path, grid, grid_rows):
    pd = pytest.importorskip("pandas")
    out = tmp_path / "grid.csv"
    result = cli.run("sweep", str(GRID), "--out", str(out))
    assert result.returncode == 0, result.stderr
    from_csv = pd.read_csv(out)
    # The CSV's `error` column is all empty here, which pandas reads as float NaN.
    assert from_csv.pop("error").isna().all()
    df = grid_rows.drop(columns="error")
    pd.testing.assert_frame_equal(df, from_csv, check_exact=True, check_dtype=False)


# --- Dask


@pytest.fixture(scope="module")
def dask_client():
    distributed = pytest.importorskip("distributed", reason="dask[distributed] is not installed")
    cluster = distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        silence_logs=40,  # logging.ERROR
        timeout=60,
    )
    client = distributed.Client(cluster, timeout=60)
    try:
        client.wait_for_workers(2, timeout=60)
        yield client
    finally:
        client.close(timeout=30)
        cluster.close(timeout=30)


def test_dask_gives_the_same_rows_as_the_local_sweep(dask_client, grid, grid_rows):
    assert_same_rows(amfc.sweep(grid, client=dask_client), grid_rows)
    mc = amfc.Sweep.from_toml(MONTE_CARLO)
    assert_same_rows(amfc.sweep(mc, client=dask_client, jobs=2), amfc.sweep(mc, jobs=1))
    failures = amfc.Sweep.from_toml(FAILURES)
    assert_same_rows(amfc.sweep(FAILURES, client=dask_client), amfc.sweep(failures))


def test_dask_spreads_the_chunks_over_both_workers(dask_client):
    from amfc import _sweep

    # 2 workers x 1 thread x 4 chunks: 8 tasks of 6 or 7 cases.
    chunks = _sweep._chunks(50, _sweep.CHUNKS_PER_THREAD * _sweep._client_threads(dask_client))
    assert [len(c) for c in chunks] == [7, 7, 6, 6, 6, 6, 6, 6]
    assert sum(chunks, []) == list(range(50))
    mc = amfc.Sweep.from_toml(MONTE_CARLO)
    futures = [dask_client.submit(_sweep._run_chunk, mc, c, 1, pure=False) for c in chunks]
    dask_client.gather(futures)
    workers = {w for f in futures for w in dask_client.who_has(f)[f.key]}
    assert len(workers) == 2, workers
    assert _sweep._chunks(3, 8) == [[0], [1], [2]]


def test_dask_with_a_sweep_of_one_case(dask_client):
    text = 'base = "fig4a.toml"\ncontrollers = ["pid"]\n[grid]\n"simulation.duration_s" = { values = [0.01] }\n'
    sw = amfc.Sweep.from_toml_str(text, base_dir=ROOT / "scenarios")
    assert_same_rows(amfc.sweep(sw, client=dask_client), amfc.sweep(sw))


# --- errors


def test_an_amfc_simd_it_cannot_use_raises_scenario_error_with_the_cli_message(cli):
    # AMFC_SIMD is read once per process: a child interpreter with it set, beside the CLI.
    env = {**os.environ, "AMFC_SIMD": "neon"}
    child = textwrap.dedent(f"""
        import amfc
        try:
            amfc.sweep({str(GRID)!r}, jobs=1)
        except amfc.ScenarioError as e:
            print(e)
        """)
    py = subprocess.run(
        [sys.executable, "-c", child], env=env, capture_output=True, text=True, timeout=300
    )
    assert py.returncode == 0, py.stderr
    result = subprocess.run(
        [str(cli.binary), "sweep", str(GRID)],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=300,
    )
    assert result.returncode == 2, result.stderr
    assert result.stdout == ""
    assert py.stdout.strip() == cli.error(result)
    assert py.stdout.startswith('AMFC_SIMD="neon": unknown instruction set; expected sse2, avx2, avx512')


def test_sweep_file_errors_raise_scenario_error_with_the_cli_message(cli, tmp_path):
    fig4a = ROOT / "scenarios" / "fig4a.toml"
    bad = {
        "missing.toml": None,
        "syntax.toml": 'base = = "fig4a.toml"\n',
        "no_base.toml": 'base = "nope.toml"\n',
        "unknown_key.toml": f'base = "{fig4a}"\n[grid]\n"plant.mas_kg" = {{ values = [1.0] }}\n',
        "no_num.toml": f'base = "{fig4a}"\n[grid]\n"amfc.theta" = {{ linspace = [1.0, 2.0] }}\n',
        "bad_metric.toml": f'base = "{fig4a}"\nmetrics = ["nope"]\n',
        "bad_draws.toml": (
            f'base = "{fig4a}"\n[monte_carlo]\ndraws = 3\n[monte_carlo.vary]\n'
            '"plant.mass_kg" = { uniform = [2.0, 1.0] }\n'
        ),
        "bad_base.toml": f'base = "{tmp_path / "broken.toml"}"\n',
        "not_utf8.toml": b'base = "\xff"\n',
        "a_directory.toml": "dir",
    }
    (tmp_path / "broken.toml").write_text(fig4a.read_text().replace("mass_kg = 53.4", "mass_kg = -1.0"))
    for name, text in bad.items():
        path = tmp_path / name
        if isinstance(text, bytes):
            path.write_bytes(text)
        elif text == "dir":
            path.mkdir()
        elif text is not None:
            path.write_text(text)
        with pytest.raises(amfc.ScenarioError) as e:
            amfc.Sweep.from_toml(path)
        with pytest.raises(amfc.ScenarioError) as e2:
            amfc.sweep(path)
        assert str(e2.value) == str(e.value)
        assert str(e.value).startswith(f"{path}:"), (name, str(e.value))
        result = cli.run("sweep", str(path))
        assert result.returncode == 2, (name, result.stderr)
        assert str(e.value) == cli.error(result), name


def test_bad_overrides_raise_the_documented_exceptions(cli):
    with pytest.raises(amfc.ScenarioError) as e:
        amfc.Sweep.from_toml(GRID, overrides={"plant.mass_kg": "abc"})
    result = cli.run("sweep", str(GRID), "--set", "plant.mass_kg=abc")
    assert result.returncode == 2
    assert str(e.value) == cli.error(result)
    with pytest.raises(TypeError, match=r"^plant.mass_kg: cannot use a object"):
        amfc.Sweep.from_toml(GRID, overrides={"plant.mass_kg": object()})
    with pytest.raises(TypeError, match="dotted str paths"):
        amfc.sweep(GRID, overrides={3: 1.0})
    with pytest.raises(TypeError):
        amfc.sweep(12)


# --- Ctrl-C

# 20,000 cases of 1 s (20,000 steps) with two controllers: minutes of work, on the lanes too.
# The script prints "started" and goes on with the lines after it.
LONG_SWEEP_START = textwrap.dedent(
    """
    import sys, time
    import amfc
    text = '''
    base = "fig4a.toml"
    controllers = ["amfc", "pid"]
    [grid]
    "load.coefficient" = { linspace = [0.0, 1.2e7], num = 20000 }
    "simulation.duration_s" = { values = [1.0] }
    '''
    sw = amfc.Sweep.from_toml_str(text, base_dir=sys.argv[1])
    print("started", flush=True)
    """
)

LONG_SWEEP = LONG_SWEEP_START + textwrap.dedent(
    """
    t0 = time.perf_counter()
    try:
        amfc.sweep(sw, jobs=int(sys.argv[2]))
    except KeyboardInterrupt:
        print(f"interrupted after {time.perf_counter() - t0:.3f} s", flush=True)
        sys.exit(3)
    print("finished", flush=True)
    """
)


def interrupt(script, jobs, after_s):
    """Runs `script` (one of the LONG_SWEEP_START scripts) with `jobs`, sends it SIGINT
    `after_s` seconds after it started; returns its exit code, stdout, stderr and the seconds
    from the signal to its end."""
    child = subprocess.Popen(
        [sys.executable, "-c", script, str(ROOT / "scenarios"), str(jobs)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert child.stdout.readline().strip() == "started"
        time.sleep(after_s)
        sent = time.perf_counter()
        child.send_signal(signal.SIGINT)
        out, err = child.communicate(timeout=60)
        latency = time.perf_counter() - sent
    finally:
        if child.poll() is None:
            child.kill()
            child.communicate()
    return child.returncode, out, err, latency


@pytest.mark.parametrize("jobs", [1, 2])
@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT to a subprocess is POSIX")
def test_ctrl_c_interrupts_a_long_sweep(jobs):
    code, out, err, latency = interrupt(LONG_SWEEP, jobs, 1.0)
    assert code == 3, (out, err)
    assert out.startswith("interrupted after "), (out, err)
    # The running cases (each well under a second) finish; nothing new starts.
    assert latency < 5.0, latency


PARTIAL_SWEEP = LONG_SWEEP_START + textwrap.dedent(
    """
    import json
    import numpy as np
    try:
        amfc.sweep(sw, jobs=int(sys.argv[2]))
    except amfc.SweepInterrupted as stopped:
        rows = stopped.result
        cases = [int(c) for c in rows["case"]]
        first = sw.run_cases([cases[0]], jobs=1)
        same = all(
            np.array_equal(np.asarray(rows[m])[:2], first[m], equal_nan=True)
            for m in sw.metrics
        )
        print(json.dumps({
            "message": str(stopped),
            "keyboard_interrupt": isinstance(stopped, KeyboardInterrupt),
            "finished": stopped.finished,
            "case_count": stopped.case_count,
            "columns": list(rows.keys() if isinstance(rows, dict) else rows.columns),
            "cases": cases,
            "controllers": [str(c) for c in rows["controller"]],
            "same_as_a_run_of_its_own": same,
        }), flush=True)
        sys.exit(3)
    print("finished", flush=True)
    """
)


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT to a subprocess is POSIX")
def test_ctrl_c_keeps_the_rows_of_the_finished_cases():
    # As `amfc sweep` writes the finished rows and exits 130, amfc.sweep raises SweepInterrupted
    # (a KeyboardInterrupt) that carries them.
    import json

    code, out, err, _ = interrupt(PARTIAL_SWEEP, 2, 1.5)
    assert code == 3, (out, err)
    got = json.loads(out)
    assert got["keyboard_interrupt"]
    n = got["finished"]
    assert 0 < n < 20000 and got["case_count"] == 20000, got["message"]
    assert got["message"] == (
        f"interrupted: {n} of 20000 cases finished; the columns of their rows are in .result"
    )
    assert got["columns"] == [
        "case", "controller", "load.coefficient", "simulation.duration_s", *METRICS, "error",
    ]
    cases = got["cases"]
    # Whole cases only (a row per controller), in case order, each once.
    assert len(cases) == 2 * n
    assert cases[::2] == cases[1::2] and sorted(set(cases)) == cases[::2]
    assert got["controllers"] == ["amfc", "pid"] * n
    assert got["same_as_a_run_of_its_own"]
