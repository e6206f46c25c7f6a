"""Times amfc.simulate against its Python peers on the same closed loop (fig4a, AMFC).

    python benches/python_peers.py [--repeat N]

Peers, on the paper's parameters and docs/model.md §1's semantics:

* ``amfc.simulate`` (Rust, held sampling, 4000 RK4 steps of 50 us);
* a plain-Python RK4 loop of the same closed loop (floats, no numpy in the loop); it must give
  the same trajectory as amfc, which is checked before timing;
* ``scipy.integrate.solve_ivp`` (RK45, rtol 1e-8) on the continuous-time closed loop (the
  controller evaluated in the right-hand side), checked against amfc's ``per_stage`` sampling.

Prints the median of several runs of each and the ratios. The machine and the figures go in
docs/performance.md.
"""

from __future__ import annotations

import argparse
import math
import pathlib
import statistics
import sys
import time

import numpy as np

import amfc

ROOT = pathlib.Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "fig4a.toml"


class ClosedLoop:
    """The fig4a AMFC loop written out in plain Python floats (eqns 1-3, 12, 28, 45)."""

    def __init__(self, scenario: amfc.Scenario):
        design = amfc.design(scenario)
        text = scenario.to_toml()
        import tomllib  # Python >= 3.11; the benchmark machine has 3.11

        s = tomllib.loads(text)
        p, load, model = s["plant"], s["load"], s["model"]
        self.area = p["piston_area_m2"]
        self.damping = p["viscous_damping_n_s_per_m"]
        self.leakage = p["leakage_m5_per_n_s"]
        self.flow_gain = p["flow_gain"]
        self.i_max = p["current_limit_ma"]
        self.mass = p["mass_kg"]
        self.ps = p["supply_pressure_pa"]
        self.stiffness = 4.0 * p["bulk_modulus_pa"] / p["total_volume_m3"]
        self.c0 = load["coefficient"]
        self.n = load.get("exponent", 2.0)
        w_m = model["natural_frequency_rad_per_s"]
        z_m = model["damping_ratio"]
        self.k_a = w_m * w_m
        self.k_b = 2.0 * z_m * w_m
        self.r = s["reference"]["velocity_m_per_s"]
        self.p12 = float(design["p"][0][1])
        self.p22 = float(design["p"][1][1])
        self.margin = self.k_a - float(design["xi_b"])
        self.theta = float(design["theta"])
        self.dt = s["simulation"]["dt_s"]
        self.steps = round(s["simulation"]["duration_s"] / self.dt)

    def load_force(self, v):
        if v == 0.0:
            return 0.0
        return self.c0 * math.copysign(abs(v) ** self.n, v)

    def accel(self, v, pl):
        return (self.area * pl - self.damping * v - self.load_force(v)) / self.mass

    def current(self, v, pl, xm1, xm2):
        f_e = self.p12 * (xm1 - v) + self.p22 * (xm2 - self.accel(v, pl))
        s = math.copysign(max(abs(f_e) * self.margin, 0.0), f_e) if f_e != 0.0 else 0.0
        return min(max(self.theta * s, -self.i_max), self.i_max)

    def rhs(self, v, pl, xm1, xm2, u):
        i = min(max(u, -self.i_max), self.i_max)
        sgn = (i > 0) - (i < 0)
        drop = self.ps - sgn * pl
        root = math.sqrt(drop) if drop >= 0.0 else -math.sqrt(-drop)
        q = self.flow_gain * i * root
        dp = self.stiffness * (q - self.area * v - self.leakage * pl)
        return (
            self.accel(v, pl),
            dp,
            xm2,
            -self.k_a * xm1 - self.k_b * xm2 + self.k_a * self.r,
        )

    def run_rk4(self):
        """Held sampling: u from the state at the start of each step, RK4 over dt."""
        dt, h = self.dt, 0.5 * self.dt
        v = pl = xm1 = xm2 = 0.0
        out = [0.0] * (self.steps + 1)
        for k in range(self.steps):
            u = self.current(v, pl, xm1, xm2)
            a1, b1, c1, d1 = self.rhs(v, pl, xm1, xm2, u)
            a2, b2, c2, d2 = self.rhs(v + h * a1, pl + h * b1, xm1 + h * c1, xm2 + h * d1, u)
            a3, b3, c3, d3 = self.rhs(v + h * a2, pl + h * b2, xm1 + h * c2, xm2 + h * d2, u)
            a4, b4, c4, d4 = self.rhs(v + dt * a3, pl + dt * b3, xm1 + dt * c3, xm2 + dt * d3, u)
            v += dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            pl += dt / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
            xm1 += dt / 6.0 * (c1 + 2.0 * c2 + 2.0 * c3 + c4)
            xm2 += dt / 6.0 * (d1 + 2.0 * d2 + 2.0 * d3 + d4)
            out[k + 1] = v
        return out

    def run_solve_ivp(self):
        """Continuous-time controller (u inside the right-hand side), RK45, rtol 1e-8."""
        from scipy.integrate import solve_ivp

        def f(_t, y):
            v, pl, xm1, xm2 = y
            return self.rhs(v, pl, xm1, xm2, self.current(v, pl, xm1, xm2))

        t_eval = np.arange(self.steps + 1) * self.dt
        sol = solve_ivp(f, (0.0, t_eval[-1]), [0.0, 0.0, 0.0, 0.0], method="RK45",
                        rtol=1e-8, atol=1e-12, t_eval=t_eval)
        if not sol.success:
            raise RuntimeError(sol.message)
        return sol.y[0]


def median_time(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7, help="runs per peer (median reported)")
    args = parser.parse_args(argv)

    scenario = amfc.Scenario.from_toml(str(SCENARIO))
    loop = ClosedLoop(scenario)

    # Check first: the same trajectory, or the timing means nothing.
    ours = amfc.simulate(scenario, controller="amfc").v_m_per_s
    plain = np.array(loop.run_rk4())
    worst = float(np.max(np.abs(plain - ours)) / np.max(np.abs(ours)))
    print(f"plain-Python RK4 vs amfc (held): max |dv| / max |v| = {worst:.2e}")
    if worst > 1e-9:
        sys.exit("the plain-Python loop does not reproduce amfc's trajectory; not timing it")
    per_stage = amfc.simulate(scenario.with_overrides({"simulation.sampling": "per_stage"}),
                              controller="amfc").v_m_per_s
    ivp = loop.run_solve_ivp()
    worst_ivp = float(np.max(np.abs(ivp - per_stage)) / np.max(np.abs(per_stage)))
    print(f"solve_ivp RK45 vs amfc (per_stage): max |dv| / max |v| = {worst_ivp:.2e}")
    if worst_ivp > 1e-4:
        sys.exit("solve_ivp does not follow the continuous-time loop; not timing it")

    steps = loop.steps
    t_amfc = median_time(lambda: amfc.simulate(scenario, controller="amfc"), max(args.repeat, 50))
    t_plain = median_time(loop.run_rk4, args.repeat)
    t_ivp = median_time(loop.run_solve_ivp, max(1, args.repeat // 2))
    print(f"{'peer':<32}{'median per run':>16}{'per step':>12}{'vs amfc':>10}")
    for name, t in [("amfc.simulate (Rust)", t_amfc), ("plain-Python RK4 loop", t_plain),
                    ("scipy solve_ivp RK45 rtol 1e-8", t_ivp)]:
        print(f"{name:<32}{t * 1e3:>13.3f} ms{t / steps * 1e9:>9.0f} ns{t / t_amfc:>9.1f}x")
    print(f"ratios: plain Python / amfc = {t_plain / t_amfc:.1f} (target >= 20), "
          f"solve_ivp / amfc = {t_ivp / t_amfc:.1f} (target >= 40)")


if __name__ == "__main__":
    main()
