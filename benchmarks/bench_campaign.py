"""Campaign throughput against the ideal of one compiled run per core.

    python benchmarks/bench_campaign.py [--arms paper ur5] [--runs 40] [--workers 2]
                                        [--alone 5] [--json]

For each arm (``paper``: ``ftc-pin campaign --paper``, the paper's 2-link URDF, scenario and
gains; an example-robot-data name: ``--robot NAME``, its default scenario and gain rule), 30 s
at 1 ms with ODE3, it measures

* ``alone``: the median wall time t1 of one compiled ``simulate()`` of FTBCESO on the
  campaign's base scenario, in this process (after a warm-up run, so compilation is not
  counted), ``--alone`` runs before and as many after the campaign (the VM's speed drifts by
  ±15 % within minutes; both medians are printed);
* ``campaign``: the user's command itself, ``ftc-pin campaign ARM --runs N --workers W
  --controllers ftbceso --no-plots --quiet``, in a fresh interpreter: every default (the
  chunking, the pool's start) is the one a user gets. Its rate r is the runs over the time the
  command reports: the whole of ``run_campaign``, everything it pays after the arm is loaded
  (the pool's start, each worker's loading, the runs, the CSV rows, the sorted table, the
  summary). The whole process's wall time (interpreter start, imports and the arm's loading
  too) is printed beside it;

and prints the efficiency r / (workers / t1): 1.0 would be every core running compiled
simulations all the time. Issue 12's target is ≥ 0.85 on the paper arm and the UR5 on a quiet
machine (the 1-minute load average is printed: a loaded machine lowers the efficiency).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: the CLI's last line: "N runs in X s (R runs/s); table: ..."
DONE_LINE = re.compile(r"^(\d+) runs in ([0-9.]+) s ")


def campaign_argv(name: str, *, runs: int, workers: int, out: str) -> list[str]:
    """``ftc-pin campaign`` arguments of the measured campaign on arm ``name``."""
    arm = ["--paper"] if name == "paper" else ["--robot", name]
    return ["campaign", *arm, "--runs", str(runs), "--workers", str(workers),
            "--controllers", "ftbceso", "--no-plots", "--quiet", "--out", out]


def alone(argv: list[str], repeats: int) -> list[float]:
    """Wall times [s] of ``repeats`` compiled FTBCESO runs on the campaign's base scenario."""
    from ftc_pin.cli.app import build_parser
    from ftc_pin.cli.campaign import arm_from_args
    from ftc_pin.sim.simulator import simulate

    _, robot, scenario, gains = arm_from_args(build_parser().parse_args(argv))
    controller = gains.controller("ftbceso", robot)
    simulate(controller, scenario, engine="compiled")              # warm-up: JIT, kernel
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        simulate(controller, scenario, engine="compiled")
        times.append(time.perf_counter() - t)
    return times


def campaign(argv: list[str]) -> tuple[int, float, float]:
    """Run ``ftc-pin ARGV`` in a fresh interpreter: (runs, its reported wall [s], process [s])."""
    root = str(Path(__file__).resolve().parents[1])     # this checkout's ftc_pin, not another
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        p for p in (root, os.environ.get("PYTHONPATH")) if p))
    t = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "ftc_pin", *argv], capture_output=True,
                          text=True, env=env, check=False)
    process = time.perf_counter() - t
    match = next((m for m in map(DONE_LINE.match, proc.stdout.splitlines()) if m), None)
    if proc.returncode != 0 or match is None:
        raise SystemExit(f"ftc-pin {' '.join(argv)} failed ({proc.returncode}):\n"
                         f"{proc.stdout}\n{proc.stderr}")
    return int(match.group(1)), float(match.group(2)), process


def bench(name: str, *, runs: int, workers: int, repeats: int) -> dict:
    """Measure one arm (module docstring)."""
    out = tempfile.mkdtemp(prefix="ftc_pin_bench_campaign_")
    try:
        argv = campaign_argv(name, runs=runs, workers=workers, out=str(Path(out) / "c"))
        before = alone(argv, repeats)
        n, wall, process = campaign(argv)
        after = alone(argv, repeats)     # this VM drifts: the ideal brackets the campaign
    finally:
        shutil.rmtree(out, ignore_errors=True)
    times = before + after
    t1 = statistics.median(times)
    rate = n / wall
    ideal = workers / t1
    return {"arm": name, "alone_s": t1, "alone_all_s": times,
            "alone_before_s": statistics.median(before), "alone_after_s": statistics.median(after),
            "campaign_runs": n,
            "campaign_wall_s": wall, "campaign_process_s": process, "campaign_runs_per_s": rate,
            "ideal_runs_per_s": ideal, "efficiency": rate / ideal, "workers": workers}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arms", nargs="+", default=["paper", "ur5"],
                        help="'paper' and/or example-robot-data names (default: paper ur5)")
    parser.add_argument("--runs", type=int, default=40, help="campaign samples per arm")
    parser.add_argument("--workers", type=int, default=2, help="campaign worker processes")
    parser.add_argument("--alone", type=int, default=5, help="timed single runs per arm")
    parser.add_argument("--json", action="store_true", help="end with one JSON line")
    args = parser.parse_args(argv)
    print(f"load average (1 min) {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores", flush=True)
    results = []
    for name in args.arms:
        r = bench(name, runs=args.runs, workers=args.workers, repeats=args.alone)
        results.append(r)
        print(f"{name:8s} one compiled run {r['alone_s']:.3f} s (median of {args.alone} before "
              f"and {args.alone} after the campaign: {r['alone_before_s']:.3f} / "
              f"{r['alone_after_s']:.3f} s); "
              f"campaign {r['campaign_runs']} runs in {r['campaign_wall_s']:.2f} s "
              f"(process {r['campaign_process_s']:.1f} s) = {r['campaign_runs_per_s']:.2f} runs/s; "
              f"ideal {r['ideal_runs_per_s']:.2f} runs/s; efficiency {r['efficiency']:.2f}",
              flush=True)
    print(f"load average (1 min) {os.getloadavg()[0]:.2f}")
    if args.json:
        print(json.dumps(results))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
