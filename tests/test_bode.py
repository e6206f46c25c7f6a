"""``amfc bode`` against python-control on the same linearisation.

The loop of docs/model.md §12 is built again with python-control from the numbers the Python
module gives for the scenario: the plant's state-space pair (``amfc.linearize``), the AMFC's P,
theta and xi_b (``amfc.design``), the PID's gains and the reference model (the scenario's TOML),
the valve and the sensor delay. Without a delay the loops are python-control transfer functions
and their interconnections; with one, python-control's frequency response data (``FRD``) of the
same transfer functions times e^(-j w D T). Every column of ``amfc bode --json`` (gain in dB,
unwrapped phase in degrees) and the PID open loop's margins must agree.

The binary is ``$AMFC_BIN`` (``scripts/test.sh`` builds it), else ``target/release/amfc`` or
``target/debug/amfc``; none is a failure.
"""

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

ct = pytest.importorskip("control")
amfc = pytest.importorskip("amfc")
# The scenario's TOML, read back: the standard library's from Python 3.11, tomli before.
try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib

ROOT = Path(__file__).resolve().parent.parent

# Agreement: gains and phases of every column, and the margins. Measured here: gains within
# 3e-9 dB, phases within 3e-8 degrees (python-control's polynomials against core's resolvent),
# margins within 4e-9 degrees / 1e-9 dB, crossovers within 3e-11 relative.
GAIN_DB_TOL = 1e-7
PHASE_DEG_TOL = 1e-6
MARGIN_REL_TOL = 1e-7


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
    pytest.fail("no amfc binary: run `cargo build -p amfc-cli` or set AMFC_BIN")


# (scenario file, --set overrides): the paper's ideal loop at three loads, and real loops with
# each valve, a sensor delay and a differentiated acceleration.
CASES = [
    ("fig4a.toml", []),
    ("fig4b.toml", []),
    ("fig4c.toml", []),
    ("fig4a.toml", ["valve.model=\"first_order\"", "valve.time_constant_s=2e-3"]),
    ("fig4a_real.toml", []),
    ("fig4a.toml", ["sensor.delay_s=1e-4"]),
    ("fig4a.toml", ["sensor.acceleration=\"differentiate\"", "sensor.differentiator_time_constant_s=5e-4"]),
    ("my_servo.toml", []),
]


def bode(path, sets, *extra):
    args = [amfc_bin(), "bode", str(ROOT / "scenarios" / path), "--json", *extra]
    for s in sets:
        args += ["--set", s]
    done = subprocess.run(args, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def scenario(path, sets):
    s = amfc.Scenario.from_toml(ROOT / "scenarios" / path)
    overrides = {}
    for a in sets:
        key, value = a.split("=", 1)
        overrides[key] = tomllib.loads(f"v = {value}")["v"]
    return s.with_overrides(overrides) if overrides else s


def python_control_loops(s, v_star):
    """The plant, model, PID-loop and AMFC-loop responses and the PID open loop, built with
    python-control: (transfer functions, the delay D T (s), the AMFC's existence)."""
    file = tomllib.loads(s.to_toml())
    lin = amfc.linearize(s, v_star)
    g_p = ct.ss2tf(ct.ss(lin["a_p"], lin["b_p"], [[1.0, 0.0]], [[0.0]]))
    valve = file.get("valve", {"model": "ideal"})
    if valve["model"] == "first_order":
        v_tf = ct.tf([1.0], [valve["time_constant_s"], 1.0])
    elif valve["model"] == "second_order":
        w, z = valve["natural_frequency_rad_per_s"], valve["damping_ratio"]
        v_tf = ct.tf([w * w], [1.0, 2.0 * z * w, w * w])
    else:
        v_tf = ct.tf([1.0], [1.0])
    g = v_tf * g_p
    sensor = file.get("sensor", {})
    delay_s = sensor.get("delay_s", 0.0)
    s_tf = ct.tf([1.0, 0.0], [1.0])
    if sensor.get("acceleration", "plant") == "differentiate":
        accel = ct.tf([1.0, 0.0], [sensor["differentiator_time_constant_s"], 1.0])
    else:
        accel = s_tf
    w_m = file["model"]["natural_frequency_rad_per_s"]
    z_m = file["model"]["damping_ratio"]
    model = ct.tf([w_m * w_m], [1.0, 2.0 * z_m * w_m, w_m * w_m])
    pid = file["pid"]
    c_r = ct.tf([pid["kp"], pid["ki"]], [1.0, 0.0])
    c_y = c_r + pid["kd"] * accel
    d = amfc.design(s)
    k = d["theta"] * (w_m * w_m - d["xi_b"])
    p12, p22 = d["p"][0][1], d["p"][1][1]
    return {
        "g": g,
        "model": model,
        "c_r": c_r,
        "c_y": c_y,
        "amfc_forward": k * (p12 + p22 * s_tf) * model,
        "amfc_feedback": k * (p12 + p22 * accel),
        "amfc_exists": np.isfinite(k) and k > 0,
        "delay_s": delay_s,
    }


def response(sys, omega):
    """The complex frequency response of a transfer function or FRD at omega (rad/s)."""
    r = ct.frequency_response(sys, omega)
    return np.asarray(r.magnitude).ravel() * np.exp(1j * np.asarray(r.phase).ravel())


def gain_db(h):
    return 20.0 * np.log10(np.abs(h))


def phase_deg(h):
    return np.degrees(np.unwrap(np.angle(h)))


@pytest.mark.parametrize("path, sets", CASES, ids=[f"{p} {' '.join(s)}" for p, s in CASES])
def test_bode_columns_and_margins_match_python_control(path, sets):
    out = bode(path, sets, "--points", "300", "--f-min-hz", "0.05", "--f-max-hz", "5000")
    s = scenario(path, sets)
    v_star = out["operating_point"]["velocity_m_per_s"]
    loops = python_control_loops(s, v_star)
    f = np.asarray(out["f_hz"])
    omega = 2.0 * np.pi * f
    np.testing.assert_allclose(
        np.asarray(out["loop_terms"]["a_p"]), amfc.linearize(s, v_star)["a_p"], rtol=1e-15
    )
    h_delay = np.exp(-1j * omega * loops["delay_s"])
    g = response(loops["g"], omega)
    c_r = response(loops["c_r"], omega)
    c_y = response(loops["c_y"], omega)
    if loops["delay_s"] == 0.0:
        # python-control's own interconnection of the transfer functions.
        pid_loop = response(ct.feedback(loops["g"] * loops["c_r"], loops["c_y"] / loops["c_r"]), omega)
        amfc_loop = response(
            ct.feedback(loops["g"] * loops["amfc_forward"], loops["amfc_feedback"] / loops["amfc_forward"]),
            omega,
        )
    else:
        # The delay has no transfer function: FRD objects of the same systems, then their algebra.
        frd = lambda h: ct.frd(h, omega)  # noqa: E731
        gh = frd(g * h_delay)
        pid_loop = response(frd(g * c_r) / (1 + gh * frd(c_y)), omega)
        amfc_loop = response(
            frd(g) * frd(response(loops["amfc_forward"], omega))
            / (1 + gh * frd(response(loops["amfc_feedback"], omega))),
            omega,
        )
    expected = {
        "plant": g * h_delay,
        "model": response(loops["model"], omega),
        "pid_loop": pid_loop,
        "amfc_loop": amfc_loop,
    }
    worst = {}
    for name, h in expected.items():
        if name == "amfc_loop" and not loops["amfc_exists"]:
            assert all(x is None for x in out["amfc_loop_gain_db"])
            continue
        got_gain = np.asarray(out[f"{name}_gain_db"], dtype=float)
        got_phase = np.asarray(out[f"{name}_phase_deg"], dtype=float)
        np.testing.assert_allclose(got_gain, gain_db(h), rtol=0, atol=GAIN_DB_TOL, err_msg=name)
        np.testing.assert_allclose(got_phase, phase_deg(h), rtol=0, atol=PHASE_DEG_TOL, err_msg=name)
        worst[name] = (
            float(np.max(np.abs(got_gain - gain_db(h)))),
            float(np.max(np.abs(got_phase - phase_deg(h)))),
        )

    # The PID open loop's margins: python-control's on a dense grid (an FRD with a delay).
    m = out["margins"]
    if loops["delay_s"] == 0.0:
        open_loop = loops["g"] * loops["c_y"]
    else:
        dense = 2.0 * np.pi * np.logspace(-3, 6, 20000)
        open_loop = ct.frd(
            response(loops["g"] * loops["c_y"], dense) * np.exp(-1j * dense * loops["delay_s"]),
            dense,
        )
    gm, pm, _, wpc, wgc, _ = ct.stability_margins(open_loop, returnall=True)
    gm, pm, wpc, wgc = map(np.atleast_1d, (gm, pm, wpc, wgc))
    keep = np.isfinite(gm) & (wpc > 2 * np.pi * 1e-3) & (wpc < 2 * np.pi * 1e6)
    if keep.any():
        i = np.argmin(np.abs(np.log(gm[keep])))
        assert m["gain_margin_db"] == pytest.approx(20 * np.log10(gm[keep][i]), rel=MARGIN_REL_TOL, abs=1e-7)
        assert 2 * np.pi * m["phase_crossover_hz"] == pytest.approx(wpc[keep][i], rel=MARGIN_REL_TOL)
        worst["gain_margin_db"] = abs(m["gain_margin_db"] - 20 * np.log10(gm[keep][i]))
    else:
        assert m["gain_margin_db"] is None and m["phase_crossover_hz"] is None
    pm = (pm + 180.0) % 360.0 - 180.0  # python-control's 180 + arg L in (-180, 180]
    keep = (wgc > 2 * np.pi * 1e-3) & (wgc < 2 * np.pi * 1e6)
    j = np.argmin(np.abs(pm[keep]))
    assert m["phase_margin_deg"] == pytest.approx(pm[keep][j], rel=MARGIN_REL_TOL, abs=1e-7)
    assert 2 * np.pi * m["gain_crossover_hz"] == pytest.approx(wgc[keep][j], rel=MARGIN_REL_TOL)
    worst["phase_margin_deg"] = abs(m["phase_margin_deg"] - pm[keep][j])
    worst["gain_crossover_rel"] = abs(2 * np.pi * m["gain_crossover_hz"] / wgc[keep][j] - 1)
    print(f"{path} {sets}: differences from python-control {worst}")


def test_the_default_operating_point_is_the_commands_nominal_value():
    out = bode("fig4a_profile.toml", [])
    # The profile ends at 0.008 m/s, and its load step (300 N) is in the operating point.
    assert out["operating_point"]["velocity_m_per_s"] == 0.008
    s = amfc.Scenario.from_toml(ROOT / "scenarios" / "fig4a_profile.toml")
    lin = amfc.linearize(s, 0.008)
    assert out["operating_point"]["p_l_pa"] == pytest.approx(lin["operating_point"]["p_l_pa"], rel=1e-15)
    a = 1.52e-3
    expected = (88.2 * 0.008 + 4.9e6 * 0.008**2 + 300.0) / a
    assert lin["operating_point"]["p_l_pa"] == pytest.approx(expected, rel=1e-12)
