"""amfc.Scenario: loading, overrides, TOML round trip, and errors identical to the CLI's."""

import json
import pickle
import warnings
from pathlib import Path

import numpy as np
import pytest

import amfc

ROOT = Path(__file__).resolve().parents[3]
FIG4A = ROOT / "scenarios" / "fig4a.toml"

FIG4A_TEXT = FIG4A.read_text()

# (file name, scenario text): each is invalid, with a different kind of mistake.
BAD_SCENARIOS = [
    ("syntax.toml", FIG4A_TEXT.replace("mass_kg = 53.4", "mass_kg = = 53.4")),
    ("unknown_key.toml", FIG4A_TEXT.replace("mass_kg = 53.4", "mas_kg = 53.4")),
    ("missing_key.toml", FIG4A_TEXT.replace("mass_kg = 53.4", "")),
    ("wrong_type.toml", FIG4A_TEXT.replace("mass_kg = 53.4", 'mass_kg = "heavy"')),
    ("negative_mass.toml", FIG4A_TEXT.replace("mass_kg = 53.4", "mass_kg = -1.0")),
    ("zero_mass.toml", FIG4A_TEXT.replace("mass_kg = 53.4", "mass_kg = 0.0")),
    ("nan_area.toml", FIG4A_TEXT.replace("piston_area_m2 = 1.52e-3", "piston_area_m2 = nan")),
    ("dt_zero.toml", FIG4A_TEXT.replace("dt_s = 5e-5", "dt_s = 0.0")),
    ("dt_too_long.toml", FIG4A_TEXT.replace("dt_s = 5e-5", "dt_s = 1.0")),
    ("theta_zero.toml", FIG4A_TEXT.replace("theta = 100.0", "theta = 0.0")),
    ("bad_controller.toml", FIG4A_TEXT.replace('"model", "amfc", "pid"', '"model", "lqr"')),
    ("negative_damping.toml", FIG4A_TEXT.replace("damping_ratio = 0.72", "damping_ratio = -0.72")),
    ("not_utf8.toml", None),
    # Issue 18: messages that name what was written.
    ("duplicate_key.toml", FIG4A_TEXT.replace("mass_kg = 53.4", "mass_kg = 53.4\nmass_kg = 60")),
    ("overflow.toml", FIG4A_TEXT.replace("mass_kg = 53.4", "mass_kg = 1e400")),
    ("p_shape.toml", FIG4A_TEXT.replace("q11 = 274.0\n", "p = [[1, 0, 0], [0, 1]]\n")),
    ("bulk_typo.toml", FIG4A_TEXT.replace("bulk_modulus_pa = 3.43e8", "bulk_modulus_pa = 343")),
    ("blank_name.toml", FIG4A_TEXT.replace('name = "fig4a"', 'name = "  "')),
    ("step_after_end.toml", FIG4A_TEXT.replace("velocity_m_per_s = 0.015", "velocity_m_per_s = 0.015\nstart_s = 10.0")),
    ("not a name.toml", FIG4A_TEXT.replace('name = "fig4a"\n', "")),
]


def test_from_toml_reads_the_paper_scenario(fig4a):
    assert fig4a.name == "fig4a"
    assert fig4a.controllers == ["model", "amfc", "pid"]
    assert fig4a.description.startswith("Fig. 4(a)")
    assert fig4a.origin == str(FIG4A)
    assert repr(fig4a) == (
        f"Scenario(name='fig4a', controllers=['model', 'amfc', 'pid'], origin={str(FIG4A)!r})"
    )


def test_from_toml_takes_str_and_pathlike_and_names_after_the_stem(tmp_path):
    assert amfc.Scenario.from_toml(str(FIG4A)).name == "fig4a"
    nameless = tmp_path / "my_rig.toml"
    nameless.write_text(FIG4A_TEXT.replace('name = "fig4a"', ""))
    s = amfc.Scenario.from_toml(nameless)
    assert s.name == "my_rig"
    assert amfc.Scenario.from_toml_str(nameless.read_text()).name == "scenario"


def test_every_shipped_scenario_loads():
    # scenarios/ also holds sweep definitions (a `base` scenario and a grid): not scenarios.
    files = [
        f
        for f in sorted((ROOT / "scenarios").glob("*.toml"))
        if not any(line.startswith("base =") for line in f.read_text().splitlines())
    ]
    names = {f.stem for f in files}
    assert {"fig4a", "fig4b", "fig4c", "fig5", "my_servo"} <= names
    for f in files:
        s = amfc.Scenario.from_toml(f)
        assert s.controllers, f


def test_to_toml_round_trips(fig4a):
    again = amfc.Scenario.from_toml_str(fig4a.to_toml())
    assert again.name == "fig4a"
    assert again.origin == "<string>"
    assert again.to_toml() == fig4a.to_toml()
    assert amfc.simulate(again, "pid").metrics == amfc.simulate(fig4a, "pid").metrics


def test_to_toml_writes_long_floats_with_an_exponent(fig4a):
    s = fig4a.with_overrides({"load.coefficient": 1e300, "pid.kd": 1e-300, "amfc.theta": float("inf")})
    text = s.to_toml()
    lines = set(text.splitlines())
    # Before: 0.000000000000224, and 1e300 as a 301-digit number.
    assert "leakage_m5_per_n_s = 2.24e-13" in lines
    assert "flow_gain = 1.62e-9" in lines
    assert "coefficient = 1e300" in lines and "kd = 1e-300" in lines
    assert "theta = inf" in lines
    # Plain where that is short, as the bundled files write them.
    assert "dt_s = 0.00005" in lines and "supply_pressure_pa = 6860000.0" in lines
    assert max(len(line) for line in text.splitlines()) < 80
    assert amfc.Scenario.from_toml_str(text).to_toml() == text


def test_pickle_round_trips_and_keeps_the_origin(fig4a):
    again = pickle.loads(pickle.dumps(fig4a))
    assert again.name == fig4a.name
    assert again.to_toml() == fig4a.to_toml()
    assert again == fig4a
    assert again.origin == fig4a.origin == str(FIG4A)
    heavy = pickle.loads(pickle.dumps(fig4a.with_overrides({"plant.mass_kg": 60.0})))
    assert heavy.origin == str(FIG4A)
    with pytest.raises(amfc.ScenarioError) as e:
        heavy.with_overrides({"plant.mass_kg": -1.0})
    assert str(e.value) == f"{FIG4A}: plant.mass_kg must be finite and > 0 (got -1)"
    for origin in ("<string>", "<dict>", "scenarios/fig4b.toml"):
        s = {
            "<string>": lambda: amfc.Scenario.from_toml_str(FIG4A_TEXT),
            "<dict>": lambda: amfc.Scenario.from_dict(fig4a.to_dict()),
            "scenarios/fig4b.toml": lambda: amfc.Scenario.paper("fig4b"),
        }[origin]()
        assert pickle.loads(pickle.dumps(s)).origin == s.origin == origin


def test_with_overrides_returns_a_new_validated_scenario(fig4a):
    heavy = fig4a.with_overrides(
        {
            "plant.mass_kg": 60,  # an int is fine for a float key, as with --set
            "amfc.theta": float("inf"),
            "pid.anti_windup": True,
            "simulation.sampling": "per_stage",
            "controllers": ["amfc", "pid"],
        }
    )
    assert heavy.controllers == ["amfc", "pid"]
    assert fig4a.controllers == ["model", "amfc", "pid"]
    text = heavy.to_toml()
    assert "mass_kg = 60" in text
    assert "theta = inf" in text
    assert "anti_windup = true" in text
    assert 'sampling = "per_stage"' in text
    assert heavy.origin == fig4a.origin
    assert heavy.name == "fig4a"
    # A table value, and a tuple for an array.
    retuned = fig4a.with_overrides({"pid": {"kp": 1e5, "ki": 1e4, "kd": 1.0}, "controllers": ("pid",)})
    assert retuned.controllers == ["pid"]
    assert "kp = 100000.0" in retuned.to_toml()


def test_with_overrides_rejects_values_it_cannot_convert(fig4a):
    with pytest.raises(TypeError, match=r"^plant.mass_kg: cannot use a object"):
        fig4a.with_overrides({"plant.mass_kg": object()})
    with pytest.raises(TypeError, match="dotted str paths"):
        fig4a.with_overrides({1: 2.0})
    with pytest.raises(amfc.ScenarioError, match="does not fit in 64 bits"):
        fig4a.with_overrides({"simulation.record_every": 2**70})


def test_an_int_too_big_is_a_scenario_error_naming_the_origin_and_key(fig4a):
    with pytest.raises(amfc.ScenarioError) as e:
        fig4a.with_overrides({"pid": {"kp": [1, 2**64]}})
    assert str(e.value) == f"{FIG4A}: pid.kp[1]: integer {2**64} does not fit in 64 bits"
    text = amfc.Scenario.from_toml_str(FIG4A_TEXT)
    with pytest.raises(amfc.ScenarioError, match=r"^<string>: simulation\.record_every: integer -\d+ does not fit"):
        text.with_overrides({"simulation.record_every": -(2**63) - 1})
    assert "record_every = -9223372036854775808" not in fig4a.to_toml()
    with pytest.raises(amfc.ScenarioError, match=r"sweep_grid\.toml: plant\.mass_kg: integer \d+ does not fit"):
        amfc.Sweep.from_toml(Path(__file__).parent / "data" / "sweep_grid.toml", overrides={"plant.mass_kg": 2**70})


def test_a_value_that_contains_itself_is_a_scenario_error_not_a_crash(fig4a):
    looped = []
    looped.append(looped)
    message = (
        f"{FIG4A}: controllers: lists and dicts nest more than 64 levels deep"
        " (does the value contain itself?)"
    )
    with pytest.raises(amfc.ScenarioError) as e:
        fig4a.with_overrides({"controllers": looped})
    assert str(e.value) == message
    table = {}
    table["pid"] = table
    with pytest.raises(amfc.ScenarioError, match=r"^.*fig4a\.toml: pid: lists and dicts nest more than 64"):
        fig4a.with_overrides({"pid": table})


def _nested(depth):
    value = []
    for _ in range(depth - 1):
        value = [value]
    return value


def test_values_may_nest_64_levels_but_not_more(fig4a):
    # 64 nested lists get to core (which rejects them as the wrong type); 65 do not, nor 100000.
    with pytest.raises(amfc.ScenarioError, match=r"controllers\[0\]: invalid type: sequence"):
        fig4a.with_overrides({"controllers": _nested(64)})
    for depth in (65, 100_000):
        with pytest.raises(amfc.ScenarioError, match=r": controllers: lists and dicts nest more than 64 levels deep"):
            fig4a.with_overrides({"controllers": _nested(depth)})
    deep_dict = {}
    for _ in range(100_000):
        deep_dict = {"x": deep_dict}
    with pytest.raises(amfc.ScenarioError, match=r": amfc: lists and dicts nest more than 64 levels deep"):
        fig4a.with_overrides({"amfc": deep_dict})


def test_numpy_scalars_are_accepted(fig4a):
    np = pytest.importorskip("numpy")
    s = fig4a.with_overrides({"plant.mass_kg": np.float32(60.0), "simulation.record_every": np.int64(10)})
    assert "record_every = 10" in s.to_toml()
    assert len(amfc.simulate(s, "pid")) == 401


def test_numpy_bools_and_arrays_are_their_python_values(fig4a):
    # np.True_ used to become 1.0 (refused for a bool key), and a 2-D array was refused.
    s = fig4a.with_overrides({"pid.anti_windup": np.True_})
    assert "anti_windup = true" in s.to_toml()
    p = np.array([[1.84935, 0.00500541], [0.00500541, 2.4e-5]])
    with_p = fig4a.with_overrides({"amfc.q11": None, "amfc.q22": None, "amfc.p": p})
    assert "p = [[1.84935, 0.00500541], [0.00500541, 0.000024]]" in with_p.to_toml()
    assert amfc.design(with_p)["p"].tolist() == p.tolist()
    listed = fig4a.with_overrides({"controllers": np.array(["amfc", "pid"])})
    assert listed.controllers == ["amfc", "pid"]


def test_none_unsets_a_key_like_the_cli(fig4a, cli):
    p = [[1.84935, 0.00500541], [0.00500541, 2.4e-5]]
    # Without removing Q, P is refused: both given.
    with pytest.raises(amfc.ScenarioError, match=r"give either P \(amfc.p\) or Q"):
        fig4a.with_overrides({"amfc.p": p})
    swapped = fig4a.with_overrides({"amfc.p": p, "amfc.q11": None, "amfc.q22": None})
    assert "q11" not in swapped.to_toml()
    sets = ["--unset", "amfc.q11", "--unset", "amfc.q22", "--set", f"amfc.p={p}"]
    result = cli.run("run", str(FIG4A), "--json", *sets)
    assert result.returncode == 0, result.stderr
    runs = {r["controller"]: r["metrics"] for r in json.loads(result.stdout)["runs"]}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", amfc.DesignWarning)
        assert amfc.simulate(swapped, "amfc").metrics["ise"] == runs["amfc"]["ise"]
    # A key the scenario does not set: the CLI's message.
    with pytest.raises(amfc.ScenarioError) as e:
        fig4a.with_overrides({"reference.start_s": None})
    bad = cli.run("check", str(FIG4A), "--unset", "reference.start_s")
    assert bad.returncode == 2 and bad.stderr == f"error: {e.value}\n"
    assert str(e.value).endswith("unset reference.start_s: the scenario does not set this key (a key that is not set takes its default)")


def test_scenario_error_is_a_value_error():
    assert issubclass(amfc.ScenarioError, ValueError)
    assert issubclass(amfc.SimulationError, RuntimeError)
    assert amfc.ScenarioError.__module__ == "amfc"


def test_from_toml_str_errors_name_the_string():
    with pytest.raises(amfc.ScenarioError) as e:
        amfc.Scenario.from_toml_str(FIG4A_TEXT.replace("mass_kg = 53.4", "mass_kg = -1.0"))
    assert str(e.value) == "<string>: plant.mass_kg must be finite and > 0 (got -1)"
    with pytest.raises(amfc.ScenarioError, match=r"^<string>:\d+:\d+: "):
        amfc.Scenario.from_toml_str("name = = 1")


def _write_bad(tmp_path: Path, name: str, text) -> Path:
    path = tmp_path / name
    if text is None:
        path.write_bytes(b"name = \"\xff\xfe\"\n")
    else:
        path.write_text(text)
    return path


@pytest.mark.parametrize("name,text", BAD_SCENARIOS, ids=[b[0] for b in BAD_SCENARIOS])
def test_bad_scenarios_raise_the_cli_message(cli, tmp_path, name, text):
    path = _write_bad(tmp_path, name, text)
    with pytest.raises(amfc.ScenarioError) as e:
        amfc.Scenario.from_toml(str(path))
    result = cli.run("check", str(path))
    assert result.returncode == 2, result.stderr
    assert str(e.value) == cli.error(result)
    assert str(e.value).startswith(f"{path}:")


def test_a_missing_file_raises_the_cli_message(cli, tmp_path):
    path = tmp_path / "no_such_scenario.toml"
    with pytest.raises(amfc.ScenarioError) as e:
        amfc.Scenario.from_toml(path)
    result = cli.run("check", str(path))
    assert result.returncode == 2
    assert str(e.value) == cli.error(result)
    assert str(e.value).startswith(f"{path}: cannot read scenario: ")


@pytest.mark.parametrize(
    "key,value,cli_value",
    [
        ("plant.mass_kg", -1, "-1"),
        ("plant.mass_kg", "abc", "abc"),
        ("plant.mas_kg", 3, "3"),
        ("plant.mass_kg.x", 1, "1"),
        ("simulation.dt_s", 3e-5, "3e-5"),
        ("controllers", ["amfc", "lqr"], '["amfc", "lqr"]'),
        ("reference.velocity_m_per_s", 0.0, "0.0"),
        ("amfc.z2_max", 0.001, "0.001"),
        ("simulation.record_every", 0, "0"),
        ("amfc.q22", -1, "-1"),
        ("plant.bulk_modulus_pa", 343.0, "343"),
        ("plant.total_volume_m3", 1790.0, "1790"),
        ("plant.mass_kg", 1e300, "1e300"),
        ("plant.mass_kg", 1e-300, "1e-300"),
        ("plant.leakage_m5_per_n_s", 1e10, "1e10"),
        ("amfc.p", [[1, 0, 0], [0, 1]], "[[1, 0, 0], [0, 1]]"),
        ("name", "  ", '"  "'),
        ("name", "a" * 300, '"' + "a" * 300 + '"'),
        ("reference.start_s", 10.0, "10"),
    ],
)
def test_bad_overrides_raise_the_cli_message(cli, fig4a, key, value, cli_value):
    with pytest.raises(amfc.ScenarioError) as e:
        fig4a.with_overrides({key: value})
    result = cli.run("check", str(FIG4A), "--set", f"{key}={cli_value}")
    assert result.returncode == 2, result.stderr
    assert str(e.value) == cli.error(result)


def _scenario_warnings(make):
    """(the result of make(), the messages of the ScenarioWarnings it issued)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = make()
    assert all(w.category is amfc.ScenarioWarning for w in caught), [w.category for w in caught]
    return result, [str(w.message) for w in caught]


def test_plausibility_warnings_are_scenario_warnings_with_the_cli_text(cli, fig4a):
    assert issubclass(amfc.ScenarioWarning, UserWarning) and amfc.ScenarioWarning.__module__ == "amfc"
    _, none = _scenario_warnings(lambda: amfc.Scenario.from_toml(FIG4A))
    assert none == [] and fig4a.warnings == []
    for key, value, cli_value in [
        ("reference.velocity_m_per_s", 15.0, "15"),
        ("plant.supply_pressure_pa", 68.6, "68.6"),
    ]:
        s, messages = _scenario_warnings(lambda k=key, v=value: fig4a.with_overrides({k: v}))
        result = cli.run("check", str(FIG4A), "--set", f"{key}={cli_value}")
        assert result.returncode == 0, result.stderr
        cli_warnings = [line[len("warning: "):] for line in result.stderr.splitlines()]
        assert messages == cli_warnings
        assert messages[0].startswith(f"{FIG4A}: {key} = ")
        assert [w["message"] for w in s.warnings] == [m[len(f"{FIG4A}: "):] for m in messages]
    fast, _ = _scenario_warnings(lambda: fig4a.with_overrides({"reference.velocity_m_per_s": 15.0}))
    (w,) = fast.warnings
    assert w["key"] == "reference.velocity_m_per_s" and w["value"] == 15.0
    assert w["bound"] == "<= 0.030753 m/s"
    # Built from a string, the origin is <string>.
    text = FIG4A_TEXT.replace("velocity_m_per_s = 0.015", "velocity_m_per_s = 15.0")
    _, messages = _scenario_warnings(lambda: amfc.Scenario.from_toml_str(text))
    assert len(messages) == 1 and messages[0].startswith("<string>: reference.velocity_m_per_s = 15 is above")


def test_a_sweep_warns_once_about_its_base_scenario():
    grid = Path(__file__).resolve().parent / "data" / "sweep_grid.toml"
    sw, messages = _scenario_warnings(
        lambda: amfc.Sweep.from_toml(grid, overrides={"reference.velocity_m_per_s": 15.0})
    )
    assert len(messages) == 1, messages
    assert messages[0].startswith(f"{grid}: base scenario fig4a: reference.velocity_m_per_s = 15 is above")
    assert sw.case_count == 12
