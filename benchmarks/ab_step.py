"""Paired A/B of the compiled engine's cost per step between two checkouts of ftc_pin.

    python benchmarks/ab_step.py TREE_A TREE_B [--arm ur5] [--law ftbceso] [--pairs 20]
                                 [--duration 5]

One long-lived worker process per checkout (its own ``PYTHONPATH``, compiled and warmed once),
then ``--pairs`` runs of the arm's default scenario taken in turn, A B B A A B …, and the ratio
A/B formed pair by pair. These machines drift by ±15 % over minutes, which whole-process timing
(start-up, import, the disk cache) and separate runs cannot tell from a change; pairs taken a
second apart can. The median ratio and its interquartile range are printed: a change is within
X % when the whole range is.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import subprocess
import sys
import time


def worker(arm: str, law: str, duration: float) -> None:
    """Serve runs on stdin: print "ready", then one µs/step figure per line read."""
    from ftc_pin.experiments.benchmark import _arm
    from ftc_pin.sim.simulator import simulate

    robot, scenario, gains, _ = _arm(arm)
    plant = None
    if arm.endswith("_mujoco"):
        from ftc_pin.plant.mujoco_plant import MujocoPlant

        plant = MujocoPlant.from_robot(robot)
    controller = gains.controller(law, robot)
    scenario = dataclasses.replace(scenario, duration=duration, metrics_window=(0.0, duration))
    simulate(controller, dataclasses.replace(scenario, duration=0.01), plant, engine="compiled")
    print("ready", flush=True)
    for _ in sys.stdin:
        start = time.perf_counter()
        simulate(controller, scenario, plant, engine="compiled")
        print((time.perf_counter() - start) / scenario.n_steps * 1e6, flush=True)


def _start(tree: str, args) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=os.path.abspath(tree))
    proc = subprocess.Popen([sys.executable, os.path.abspath(__file__), "--worker", args.arm,
                             args.law, str(args.duration)], cwd=tree, env=env,
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    if proc.stdout.readline().strip() != "ready":
        raise SystemExit(f"the worker in {tree} did not start (run it alone to see why)")
    return proc


def _one(proc: subprocess.Popen) -> float:
    proc.stdin.write("go\n")
    proc.stdin.flush()
    return float(proc.stdout.readline())


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--worker":
        worker(sys.argv[2], sys.argv[3], float(sys.argv[4]))
        return
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("tree_a")
    parser.add_argument("tree_b")
    parser.add_argument("--arm", default="ur5")
    parser.add_argument("--law", default="ftbceso")
    parser.add_argument("--pairs", type=int, default=20)
    parser.add_argument("--duration", type=float, default=5.0)
    args = parser.parse_args()
    a, b = _start(args.tree_a, args), _start(args.tree_b, args)
    times_a, times_b = [], []
    for i in range(args.pairs):
        first, second = (a, b) if i % 2 == 0 else (b, a)
        t_first, t_second = _one(first), _one(second)
        times_a.append(t_first if first is a else t_second)
        times_b.append(t_second if first is a else t_first)
    ratios = sorted(x / y for x, y in zip(times_a, times_b))
    quart = len(ratios) // 4
    print(f"{args.arm} {args.law}: A {statistics.median(times_a):.2f} us/step, "
          f"B {statistics.median(times_b):.2f} us/step; A/B {statistics.median(ratios):.3f} "
          f"[{ratios[quart]:.3f}, {ratios[-1 - quart]:.3f}] over {args.pairs} pairs")
    for proc in (a, b):
        proc.stdin.close()
        proc.wait()


if __name__ == "__main__":
    main()
