"""The loop check of ``amfc design`` (docs/model.md §14) against python-control.

For the three loads of the paper (C = 0, 4.9e6, 9.8e6) and five valves (ideal, and second order
with z_v = 0.7 at 5000, 2000, 1000 and 628 rad/s), the AMFC's fast loop and the PID's loop are
built again with python-control from the constants ``amfc bode --json`` states (the plant's
state-space pair at the operating point, the AMFC's k, p12, p22, the PID's gains) and the
delays ``amfc design --json`` states (the hold T/2 and the sensor delay):

    L_amfc = V G_p k (p12 + p22 s) e^(-s tau),   L_pid = V G_p (Kp + KI/s + Kd s) e^(-s tau)

python-control's ``stability_margins`` on the loop's frequency response (an ``frd`` of the
transfer function times the exact delay, on a dense grid below pi / tau, where the delays alone
lag 180 degrees) gives every crossover; the closed loop's poles are those of
``feedback(L * pade(tau, 3), 1)``. The margin reported is, for a stable loop, the crossover with
the smallest |gain margin| (and |phase margin|), for an unstable one the gain change that makes
it stable, the smallest gain margin in dB; the verdict follows from the poles and the 6 dB / 30
degree thresholds. The valve that gives 6 dB is checked by evaluating python-control's gain
margin at it.

The binary is ``$AMFC_BIN``, else ``target/ci/amfc``, ``target/release/amfc`` or
``target/debug/amfc``; without one the test fails.
"""

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

brentq = pytest.importorskip("scipy.optimize").brentq

ct = pytest.importorskip("control")

ROOT = Path(__file__).resolve().parent.parent

# Agreement, measured here (the worst over the 15 cases and both loops, printed with -s): gain
# margins within 4e-9 dB, phase margins within 4e-9 degrees, crossover frequencies within 5e-10
# relative (core bisects on its grid, scipy refines python-control's crossovers), the rightmost
# pole within 3e-11 of its modulus, and python-control's gain margin at the reported 6 dB valve
# within 5e-9 dB of 6.
GAIN_DB_TOL = 1e-7
PHASE_DEG_TOL = 1e-7
FREQ_REL_TOL = 1e-8
POLE_REL_TOL = 1e-9
VALVE_DB_TOL = 1e-6

# ss2tf of B_p = [0, b] leaves a leading zero in the numerator, which scipy reports.
pytestmark = pytest.mark.filterwarnings("ignore:Badly conditioned filter coefficients")

LOADS = [0.0, 4.9e6, 9.8e6]
VALVES = [None, 5000.0, 2000.0, 1000.0, 628.0]


def amfc_bin():
    candidates = [os.environ.get("AMFC_BIN")] + [
        str(ROOT / "target" / p / "amfc") for p in ("ci", "release", "debug")
    ]
    for c in candidates:
        if c and Path(c).is_file():
            return c
    pytest.fail("no amfc binary: run `cargo build -p amfc-cli` or set AMFC_BIN")


def sets_for(load, valve):
    sets = [f"load.coefficient={load}"]
    if valve is not None:
        sets += [
            'valve.model="second_order"',
            f"valve.natural_frequency_rad_per_s={valve}",
            "valve.damping_ratio=0.7",
        ]
    return sets


def amfc_json(command, sets):
    args = [amfc_bin(), command, str(ROOT / "scenarios" / "fig4a.toml"), "--json"]
    for s in sets:
        args += ["--set", s]
    done = subprocess.run(args, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def valve_tf(w_v, z_v=0.7):
    if w_v is None:
        return ct.tf([1.0], [1.0])
    return ct.tf([w_v * w_v], [1.0, 2.0 * z_v * w_v, w_v * w_v])


def rational_loops(terms):
    """(G_p, the AMFC's controller, the PID's controller) as python-control transfer functions."""
    g_p = ct.ss2tf(ct.ss(terms["a_p"], np.reshape(terms["b_p"], (2, 1)), [[1.0, 0.0]], [[0.0]]))
    s = ct.tf([1.0, 0.0], [1.0])
    k, p12, p22 = terms["amfc_k"], terms["amfc_p12"], terms["amfc_p22"]
    amfc = k * (p12 + p22 * s)
    pid = ct.tf([terms["pid_kd"], terms["pid_kp"], terms["pid_ki"]], [1.0, 0.0])
    return g_p, amfc, pid


def response(sys, omega):
    r = ct.frequency_response(sys, omega)
    return np.asarray(r.magnitude).ravel() * np.exp(1j * np.asarray(r.phase).ravel())


def refine(f, w, rel=2e-3):
    """The root of f near w (scipy's brentq in a bracket of +-rel around it)."""
    a, b = w * (1 - rel), w * (1 + rel)
    if np.sign(f(a)) == np.sign(f(b)):
        return w
    return brentq(f, a, b, xtol=1e-14 * w, rtol=1e-15)


def python_control_check(rational, tau, limit):
    """Margins, rightmost pole and right-half-plane count of L = rational e^(-s tau):
    python-control's crossovers on a dense frequency response of the exact loop, each refined
    by scipy's brentq on the exact loop (python-control interpolates between its points, which
    on a lightly damped resonance is off by 1e-4 dB)."""
    omega = np.logspace(np.log10(2 * np.pi * 1e-3), np.log10(0.999 * limit), 5000)
    frd = ct.frd(response(rational, omega) * np.exp(-1j * omega * tau), omega)
    gm, pm, _, wpc, wgc, _ = ct.stability_margins(frd, returnall=True)
    gm, pm, wpc, wgc = map(np.atleast_1d, (gm, pm, wpc, wgc))
    num, den = ct.pade(tau, 3)
    poles = ct.feedback(rational * ct.tf(num, den), 1).poles()
    rightmost = poles[np.argmax(poles.real)]
    rhp = int(np.sum(poles.real >= 0))

    def at(w):
        return complex(rational(1j * w)) * np.exp(-1j * w * tau)

    keep = np.isfinite(gm) & (gm > 0) & (wpc > 0)
    wpc = np.array([refine(lambda w: at(w).imag, w) for w in wpc[keep]])
    gm_db = np.array([-20 * np.log10(abs(at(w))) for w in wpc])
    if gm_db.size == 0:
        gain = None
    elif rhp == 0:
        i = np.argmin(np.abs(gm_db))
        gain = (gm_db[i], wpc[i])
    else:
        i = np.argmin(gm_db)
        gain = (gm_db[i], wpc[i])
    wgc = np.array([refine(lambda w: abs(at(w)) - 1.0, w) for w in wgc])
    pm = np.array([(180.0 + np.degrees(np.angle(at(w))) + 180.0) % 360.0 - 180.0 for w in wgc])
    j = np.argmin(np.abs(pm))
    return {
        "gain": gain,
        "phase": (pm[j], wgc[j]),
        "rightmost": complex(rightmost.real, abs(rightmost.imag)),
        "rhp": rhp,
    }


def verdict(py, gain_db, phase_deg):
    if py["rhp"] > 0:
        return "unstable"
    if (gain_db is not None and gain_db < 6.0) or phase_deg < 30.0:
        return "small_margin"
    return "stable"


WORST = {}


def record(key, value):
    WORST[key] = max(WORST.get(key, 0.0), value)


@pytest.mark.parametrize("load", LOADS)
@pytest.mark.parametrize("valve", VALVES, ids=lambda v: "ideal" if v is None else f"w_v={v:g}")
def test_margins_and_poles_match_python_control(load, valve):
    sets = sets_for(load, valve)
    design = amfc_json("design", sets)
    terms = amfc_json("bode", sets)["loop_terms"]
    check = design["loop_check"]
    tau = check["hold_delay_s"] + check["sensor_delay_s"]
    assert tau == pytest.approx(25e-6, rel=1e-12)
    limit = check["phase_crossover_limit_rad_per_s"]
    assert limit == pytest.approx(np.pi / tau, rel=1e-12)
    g_p, amfc, pid = rational_loops(terms)
    for name, controller in (("amfc_fast_loop", amfc), ("pid_loop", pid)):
        got = check[name]
        assert got["exists"] is True
        py = python_control_check(valve_tf(valve) * g_p * controller, tau, limit)
        if py["gain"] is None:
            assert got["gain_margin_db"] is None and got["phase_crossover_rad_per_s"] is None
        else:
            assert got["gain_margin_db"] == pytest.approx(py["gain"][0], abs=GAIN_DB_TOL), name
            assert got["phase_crossover_rad_per_s"] == pytest.approx(py["gain"][1], rel=FREQ_REL_TOL)
            record("gain_margin_db", abs(got["gain_margin_db"] - py["gain"][0]))
            record("phase_crossover_rel", abs(got["phase_crossover_rad_per_s"] / py["gain"][1] - 1))
        assert got["phase_margin_deg"] == pytest.approx(py["phase"][0], abs=PHASE_DEG_TOL), name
        assert got["gain_crossover_rad_per_s"] == pytest.approx(py["phase"][1], rel=FREQ_REL_TOL)
        record("phase_margin_deg", abs(got["phase_margin_deg"] - py["phase"][0]))
        record("gain_crossover_rel", abs(got["gain_crossover_rad_per_s"] / py["phase"][1] - 1))
        pole = complex(got["rightmost_pole_re_per_s"], got["rightmost_pole_im_rad_per_s"])
        assert abs(pole - py["rightmost"]) <= POLE_REL_TOL * abs(py["rightmost"]), (name, pole, py)
        record("pole_rel", abs(pole - py["rightmost"]) / abs(py["rightmost"]))
        # Nyquist: as many right-half-plane poles as encirclements of -1; both agree here.
        assert got["right_half_plane_poles"] == py["rhp"]
        assert got["encirclements"] == py["rhp"]
        assert got["note"] is None
        assert got["verdict"] == verdict(py, got["gain_margin_db"], got["phase_margin_deg"]), name
        # The 6 dB valve: python-control's gain margin of the loop with that valve is 6 dB.
        w6 = got["valve_for_6_db"]["natural_frequency_rad_per_s"]
        if valve is None and w6 is not None:
            at = python_control_check(valve_tf(w6) * g_p * controller, tau, limit)
            assert at["rhp"] == 0
            assert at["gain"][0] == pytest.approx(6.0, abs=VALVE_DB_TOL), name
            record("valve_6_db", abs(at["gain"][0] - 6.0))
    ids = [w["id"] for w in check["warnings"]]
    expected = [
        i
        for n, i in (("amfc_fast_loop", "amfc_fast_loop_unstable"), ("pid_loop", "pid_loop_unstable"))
        if check[n]["verdict"] == "unstable"
    ]
    assert ids == expected
    print(f"C = {load:g}, valve {valve}: worst differences so far {WORST}")


def test_the_numbers_checked_outside_the_project():
    # docs/model.md §14 lists them; core must land on them from the equations.
    for load, w_v, gm in [
        (0.0, 628.0, -23.1),
        (2.45e6, 628.0, -0.05),
        (4.9e6, 628.0, 9.6),
        (9.8e6, 628.0, 20.4),
        (0.0, 300.0, -55.6),
        (0.0, 1500.0, -11.0),
        (0.0, 5000.0, 0.02),
    ]:
        got = amfc_json("design", sets_for(load, w_v))["loop_check"]["amfc_fast_loop"]
        assert got["gain_margin_db"] == pytest.approx(gm, abs=0.05), (load, w_v)
