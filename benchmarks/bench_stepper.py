"""The step API's cost per call (issue 25): µs per ControllerStepper.step on the UR5 and the paper arm.

    python benchmarks/bench_stepper.py [--calls 20000] [--repeats 5]

Times FTBCESO's step (compiled) over the states of a sampled-ESO simulation, after one warm-up
pass, and prints the median of the repeats; the simulator's own per-step cost (the same run's
wall time / steps) is printed beside it, measured in the same process.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import ftc_pin
from ftc_pin.presets.setting import arm_setting
from ftc_pin.sim.stepper import ControllerStepper


def arm(name):
    """The arm's default setting: (robot, scenario, gains)."""
    return arm_setting(name)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--calls", type=int, default=20000)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--arms", nargs="+", default=["ur5", "paper"])
    args = p.parse_args()
    for name in args.arms:
        robot, scenario, gains = arm(name)
        controller = gains.controller("ftbceso", robot)
        start = time.perf_counter()
        run = ftc_pin.simulate(controller, scenario, observer="sampled")
        sim_us = (time.perf_counter() - start) / len(run.t) * 1e6
        n = min(args.calls, len(run.t))
        t, q, v = run.t[:n], np.ascontiguousarray(run.q[:n]), np.ascontiguousarray(run.v[:n])
        per_call = []
        for _ in range(args.repeats + 1):
            stepper = ControllerStepper(controller, scenario)
            start = time.perf_counter()
            for k in range(n):
                stepper.step(t[k], q[k], v[k])
            per_call.append((time.perf_counter() - start) / n * 1e6)
        med = statistics.median(per_call[1:])
        print(f"{name:6s} nv={robot.nv}: step {med:.1f} us/call (min {min(per_call[1:]):.1f}, "
              f"max {max(per_call[1:]):.1f}; {n} calls x {args.repeats}); simulate() "
              f"{sim_us:.1f} us/step incl. plant")


if __name__ == "__main__":
    main()
