"""Cost of the fault diagnoser (issue 26) inside the compiled loop: the same run with it on and off.

    python benchmarks/bench_diagnosis.py [--arms paper ur5 panda] [--repeats 7] [--duration 30]

For each arm, its default-law FTBCESO run (the paper's scenario on the paper arm, the default
scenario elsewhere), timed with the diagnoser on (the default, ``DiagnosisSettings()``) and off
(``DiagnosisSettings(enabled=False)``) in alternation, in one process after a warm-up; prints the
medians and the median of the paired ratios on/off (the machine is shared: the pairs, timed
back to back, are the steadier figure).
"""

from __future__ import annotations

import argparse
import statistics
import time

import ftc_pin
from ftc_pin.presets.setting import arm_setting
from ftc_pin.sim.diagnosis import DiagnosisSettings


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arms", nargs="+", default=["paper", "ur5", "panda"])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--duration", type=float, default=30.0)
    args = parser.parse_args(argv)
    off = DiagnosisSettings(enabled=False)
    print(f"{'arm':8s}{'on [s]':>9s}{'off [s]':>9s}{'paired on/off':>15s}")
    for arm in args.arms:
        robot, scenario, gains = arm_setting(arm, duration=args.duration)
        controller = gains.controller("ftbceso", robot)
        for settings in (None, off):                                   # warm-up (compilation)
            ftc_pin.simulate(controller, scenario, **({} if settings is None else
                                                      {"diagnosis": settings}))
        on_t, off_t = [], []
        for _ in range(args.repeats):
            t = time.perf_counter()
            ftc_pin.simulate(controller, scenario)
            on_t.append(time.perf_counter() - t)
            t = time.perf_counter()
            ftc_pin.simulate(controller, scenario, diagnosis=off)
            off_t.append(time.perf_counter() - t)
        ratio = statistics.median(a / b for a, b in zip(on_t, off_t))
        print(f"{arm:8s}{statistics.median(on_t):9.3f}{statistics.median(off_t):9.3f}{ratio:15.3f}",
              flush=True)


if __name__ == "__main__":
    main()
