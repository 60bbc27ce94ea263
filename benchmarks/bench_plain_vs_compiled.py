"""Per-step cost of a plain-Python law against its compiled twin (docs/your_controller.md).

PD + gravity, τ = G − Kp e − Kd (v − ẋd), written once as a plain function: registered as is
(the Python engine runs it) and compiled with numba's njit (the compiled engine). Both run the
UR5's default scenario in this one process, after a warm-up run each; the best of three runs.

    python benchmarks/bench_plain_vs_compiled.py [--duration S]
"""

from __future__ import annotations

import argparse
import time
from typing import NamedTuple

from numba import njit

import ftc_pin
from ftc_pin.presets.arms import default_gains, default_scenario


class PlainPDG(NamedTuple):
    kp: float = 100.0
    kd: float = 20.0


class CompiledPDG(NamedTuple):
    kp: float = 100.0
    kd: float = 20.0


def pdg(x, p, memory, out):
    out[0] = x.G - p.kp * x.e - p.kd * (x.v - x.v_ref)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0, help="simulated time [s]")
    args = parser.parse_args()
    ftc_pin.register_law("bench_pdg_plain", pdg, PlainPDG(), summary="plain")
    ftc_pin.register_law("bench_pdg_compiled", njit(cache=True)(pdg), CompiledPDG(),
                         summary="compiled")
    ur5 = ftc_pin.RobotModel.from_example("ur5", load_visuals=False)
    scenario = default_scenario(ur5, duration=args.duration)
    gains = default_gains(ur5, scenario)
    steps = len(scenario.times())
    cost = {}
    for name, engine in (("bench_pdg_plain", "python"), ("bench_pdg_compiled", "compiled")):
        controller = gains.controller(name, ur5)
        ftc_pin.simulate(controller, default_scenario(ur5, duration=0.1), engine=engine)
        best = float("inf")
        for _ in range(3):
            start = time.perf_counter()
            ftc_pin.simulate(gains.controller(name, ur5), scenario, engine=engine)
            best = min(best, time.perf_counter() - start)
        cost[engine] = best / steps * 1e6
        print(f"{engine:9s} {best:7.3f} s  {cost[engine]:8.2f} us/step")
    print(f"plain / compiled per step: {cost['python'] / cost['compiled']:.1f}")


if __name__ == "__main__":
    main()
