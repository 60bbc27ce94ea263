"""Which controllers keep their funnel when the plant is not their model: the MuJoCo mismatch study.

    python examples/plant_mismatch.py [--arms paper ur5 panda] [--controllers all]
                                      [--duration 30] [--out results/mismatch] [--force]

Every registered controller, built on the arm's Pinocchio model, runs the arm's default
scenario on Pinocchio's plant and on MuJoCo plants that differ from it one effect at a time
(integrator, armature, joint damping, joint ranges: ftc_pin/experiments/plant_mismatch.py).
Writes OUT/mismatch.md (one table per arm), mismatch.json (every row), mismatch.png (the
grid figure) and provenance.json.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys

from ftc_pin._outputs import OutputFolder, write_text
from ftc_pin._validation import number
from ftc_pin.control.registry import parse_controllers
from ftc_pin.exceptions import FtcPinError
from ftc_pin.experiments.plant_mismatch import (
    DEFAULT_CASES,
    mismatch_figure,
    mismatch_markdown,
    mismatch_study,
)
from ftc_pin.model.intake import load_arm
from ftc_pin.presets.paper import paper_robot
from ftc_pin.provenance import command_line, markdown_note, write_provenance

FILES = ("mismatch.md", "mismatch.json", "mismatch.png")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--arms", nargs="+", default=["paper", "ur5", "panda"],
                   help="'paper' (the 2-link point-mass arm) or example-robot-data names")
    p.add_argument("--controllers", default="all", help="'all' or names separated by commas")
    p.add_argument("--duration", type=float, default=30.0, help="simulated time [s]")
    p.add_argument("--out", default="results/mismatch", metavar="DIR")
    p.add_argument("--force", action="store_true", help="replace this study's own earlier files")
    p.add_argument("--no-show", action="store_true", help="(kept for CI; nothing is shown)")
    args = p.parse_args()
    try:
        number("--duration", args.duration, low=0.0, low_open=True, unit="s")
        controllers = parse_controllers(args.controllers)
        folder = OutputFolder(args.out, command="plant-mismatch", names=FILES, force=args.force)
        robots = [paper_robot() if a == "paper" else load_arm(robot=a) for a in args.arms]
    except FtcPinError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    rows = []
    with folder:
        for robot in robots:
            rows += mismatch_study(robot, controllers, duration=args.duration,
                                   progress=lambda c, plant, arm=robot.name:
                                   print(f"  {arm}: {c} on {plant}", flush=True))
        table = mismatch_markdown(rows)
        out = folder.path
        write_text(out / "mismatch.md", table)
        write_text(out / "mismatch.json", json.dumps([dataclasses.asdict(r) for r in rows],
                                                     indent=1, default=float))
        mismatch_figure(rows, out / "mismatch.png")
        write_provenance(out, FILES, settings={
            "law": "default (Recovery())", "arms": args.arms, "controllers": list(controllers),
            "duration": args.duration, "scenario": "presets/arms.py default_scenario",
            "cases": [{"label": c.label, **c.options.as_dict()} for c in DEFAULT_CASES]})
    print(table)
    print(markdown_note(command_line(), outputs=args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
