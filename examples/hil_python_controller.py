"""A PI controller in Python against `amfc plant-server`, over UDP in lockstep (docs/hil.md).

It starts `amfc plant-server scenarios/fig4a.toml --bind 127.0.0.1:0` (the binary: $AMFC_BIN,
else target/ci, target/release or target/debug of this checkout, else `amfc` on the PATH),
reads the address the server bound from its first line, runs the PI below over
`amfc.hil.PlantClient` for the scenario's 0.2 s (4000 periods of 50 us), and prints its v at
0.2 s next to `amfc.simulate(s, controller=the same PI)`'s. The two are equal, bit for bit: the
plant server runs the same sampled loop, and the doubles cross the wire as their exact bits.

    python examples/hil_python_controller.py
"""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import amfc
import amfc.hil

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "fig4a.toml"


class PI:
    """u = kp e + ki (integral of e dt), e = r - v; the integral advanced after the output."""

    def __init__(self, kp_ma_per_m_per_s: float, ki_ma_per_m: float, period_s: float):
        self.kp = kp_ma_per_m_per_s
        self.ki = ki_ma_per_m
        self.period_s = period_s
        self.integral_m = 0.0

    def update(self, t_s: float, r_m_per_s: float, v_m_per_s: float, a_m_per_s2: float) -> float:
        e = r_m_per_s - v_m_per_s
        u = self.kp * e + self.ki * self.integral_m
        self.integral_m += e * self.period_s
        return u


def amfc_binary() -> str:
    """$AMFC_BIN, this checkout's build, or `amfc` on the PATH."""
    if os.environ.get("AMFC_BIN"):
        return os.environ["AMFC_BIN"]
    for profile in ("ci", "release", "debug"):
        path = ROOT / "target" / profile / "amfc"
        if path.is_file():
            return str(path)
    found = shutil.which("amfc")
    if found is None:
        sys.exit("no amfc binary: build it with `cargo build --release -p amfc-cli` or set AMFC_BIN")
    return found


def main() -> None:
    s = amfc.Scenario.from_toml(SCENARIO)
    period_s = s.to_dict()["simulation"]["dt_s"]
    periods = round(s.to_dict()["simulation"]["duration_s"] / period_s)
    gains = (5.2175e5, 5.4550e4)

    server = subprocess.Popen(
        [amfc_binary(), "plant-server", str(SCENARIO), "--bind", "127.0.0.1:0", "--timeout-ms", "2000"],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        first = server.stdout.readline()
        if not first.startswith("listening on "):
            sys.exit(f"the plant server did not start: {first!r}")
        address = first.split()[-1]
        pi = PI(*gains, period_s)
        with amfc.hil.PlantClient(address, timeout_s=5.0) as plant:
            m = plant.hello()
            for _ in range(periods):
                m = plant.step(pi.update(m.t_s, m.r_m_per_s, m.v_meas_m_per_s, m.a_meas_m_per_s2))
            # The last period's command: the server records it with its sample at t = 0.2 s.
            plant.send(pi.update(m.t_s, m.r_m_per_s, m.v_meas_m_per_s, m.a_meas_m_per_s2))
        report = server.communicate(timeout=30)[0]
    finally:
        if server.poll() is None:
            server.kill()
            server.wait()
    if server.returncode != 0:
        sys.exit(f"the plant server failed (exit {server.returncode}):\n{report}")

    run = amfc.simulate(s, controller=PI(*gains, period_s))
    v_udp = m.v_meas_m_per_s
    v_sim = float(run.v_m_per_s[-1])
    print(f"v(t = {m.t_s} s) over UDP:  {v_udp!r} m/s")
    print(f"v(t = {run.t_s[-1]} s) simulated: {v_sim!r} m/s")
    if v_udp != v_sim:
        sys.exit("the two differ")
    print("equal, bit for bit")


if __name__ == "__main__":
    main()
