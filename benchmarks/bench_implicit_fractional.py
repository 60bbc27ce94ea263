"""Cost of the implicit fractional term (docs/recovery.md §8): FTBCESO with the e2^β term implicit
and explicit, the same 30 s run, in one process.

    python benchmarks/bench_implicit_fractional.py [--arms paper ur5 panda] [--repeats 7]

For each arm, its default-law FTBCESO run (the paper's scenario on the paper arm, the default
scenario elsewhere), timed with ``Recovery(implicit_fractional=True)`` and with the default
(explicit) in alternation after a warm-up; prints the medians, the median of the paired ratios
implicit/explicit (the machine is shared: the pairs, timed back to back, are the steadier
figure) and FTBCESO's torque variation both ways (what the implicit step is for).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import ftc_pin
from ftc_pin.control.recovery import Recovery
from ftc_pin.presets.setting import arm_setting


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arms", nargs="+", default=["paper", "ur5", "panda"])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--duration", type=float, default=30.0)
    args = parser.parse_args(argv)
    print(f"{'arm':8s}{'implicit [s]':>13s}{'explicit [s]':>13s}{'paired ratio':>14s}"
          f"{'TV implicit':>13s}{'TV explicit':>13s}  [N·m]")
    for arm in args.arms:
        robot, scenario, gains = arm_setting(arm, duration=args.duration)
        laws = {flag: gains.controller("ftbceso", robot,
                                       recovery=Recovery(implicit_fractional=flag))
                for flag in (True, False)}
        tv = {}
        for flag, controller in laws.items():                        # warm-up (compilation)
            u = ftc_pin.simulate(controller, scenario).u
            tv[flag] = float(np.abs(np.diff(u, axis=0)).sum())
        times: dict[bool, list[float]] = {True: [], False: []}
        for _ in range(args.repeats):
            for flag, controller in laws.items():
                t = time.perf_counter()
                ftc_pin.simulate(controller, scenario)
                times[flag].append(time.perf_counter() - t)
        ratio = statistics.median(a / b for a, b in zip(times[True], times[False]))
        print(f"{arm:8s}{statistics.median(times[True]):13.3f}"
              f"{statistics.median(times[False]):13.3f}{ratio:14.3f}{tv[True]:13.4g}"
              f"{tv[False]:13.4g}", flush=True)


if __name__ == "__main__":
    main()
