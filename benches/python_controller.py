"""Times a controller written in Python under amfc.simulate against the built-in one (fig4a).

    python benches/python_controller.py [--repeat N]

``amfc.simulate(scenario, controller=obj)`` calls ``obj.update(t_s, r, v, a)`` once per
controller period (4001 times on fig4a) with the GIL held. This measures what a call costs:

* the built-in AMFC (``controller="amfc"``, no Python in the loop);
* ``amfc.AmfcController`` driven from Python (a Python call into Rust per period); it must give
  the built-in run to 1e-9, which is checked before timing;
* a callable that returns 0.0 (the bare cost of the call and of the float coming back);
* a plain-Python proportional controller (a call plus a little arithmetic).

Prints the median of several runs of each and the overhead per call, (t - t_builtin) / calls.
The figures go in docs/performance.md.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import warnings

import numpy as np

import amfc
from python_peers import median_time  # benches/ is the script's directory, so on sys.path

ROOT = pathlib.Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "fig4a.toml"


class Proportional:
    def update(self, t_s, r_m_per_s, v_m_per_s, a_m_per_s2):
        return 4e3 * (r_m_per_s - v_m_per_s)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=21, help="runs per case (median reported)")
    args = parser.parse_args(argv)
    warnings.simplefilter("ignore", amfc.DesignWarning)
    s = amfc.Scenario.from_toml(str(SCENARIO))

    builtin = amfc.simulate(s, "amfc")
    driven = amfc.simulate(s, controller=amfc.AmfcController.from_scenario(s))
    worst = float(np.max(np.abs(driven.v_m_per_s - builtin.v_m_per_s)) / 0.015)
    print(f"AmfcController from Python vs built-in: max |dv| / r = {worst:.2e}")
    if worst > 1e-9:
        sys.exit("the Python-driven AmfcController does not reproduce the built-in run; not timing")
    calls = len(builtin)

    cases = [
        ("built-in amfc (no Python)", lambda: amfc.simulate(s, "amfc")),
        ("AmfcController via Python", lambda: amfc.simulate(s, amfc.AmfcController.from_scenario(s))),
        ("callable returning 0.0", lambda: amfc.simulate(s, lambda t, r, v, a: 0.0)),
        ("Python P controller class", lambda: amfc.simulate(s, Proportional())),
    ]
    times = [(name, median_time(fn, args.repeat)) for name, fn in cases]
    t_builtin = times[0][1]
    print(f"{calls} controller calls per run (fig4a, 50 us period, 0.2 s)")
    print(f"{'case':<30}{'median per run':>16}{'overhead per call':>20}")
    for name, t in times:
        per_call = (t - t_builtin) / calls * 1e9
        shown = "-" if name.startswith("built-in") else f"{per_call:.0f} ns"
        print(f"{name:<30}{t * 1e3:>13.3f} ms{shown:>20}")


if __name__ == "__main__":
    main()
