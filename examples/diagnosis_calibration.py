"""Where the fault diagnoser's constants come from: fault-free residuals on the calibration seed.

    python examples/diagnosis_calibration.py [--arms paper ur5 panda] [--runs 20] [--seed 1]
                                             [--duration S] [--out results/diagnosis_calibration]
                                             [--force]

FTBCESO's default-law runs on fault-free samples of each arm's default campaign (payload, force
and initial error sampled; seed 1, not the seed the campaigns report on): per joint the
deviation's noise and the residual's largest value against the diagnoser's ``fit_noise`` and
``floor`` (ftc_pin/studies/diagnosis_calibration.py). Writes OUT/calibration.md,
calibration.json and provenance.json.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys

from ftc_pin._outputs import OutputFolder, write_text
from ftc_pin._validation import number
from ftc_pin.campaign import RobotSource
from ftc_pin.exceptions import FtcPinError
from ftc_pin.provenance import command_line, markdown_note, write_provenance
from ftc_pin.sim.diagnosis import DEFAULT_DIAGNOSIS
from ftc_pin.studies.diagnosis_calibration import fault_free_noise, noise_markdown

FILES = ("calibration.md", "calibration.json")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--arms", nargs="+", default=["paper", "ur5", "panda"],
                   help="'paper' (the 2-link point-mass arm) or example-robot-data names")
    p.add_argument("--runs", type=int, default=20, help="fault-free samples per arm")
    p.add_argument("--seed", type=int, default=1, help="the calibration seed (default 1)")
    p.add_argument("--out", default="results/diagnosis_calibration", metavar="DIR")
    p.add_argument("--duration", type=float, default=None,
                   help="simulated time [s] (default: the campaign's, 30)")
    p.add_argument("--force", action="store_true", help="replace this study's own earlier files")
    p.add_argument("--no-show", action="store_true", help="(kept for CI; nothing is shown)")
    args = p.parse_args()
    try:
        number("--runs", args.runs, low=1)
        number("--seed", args.seed, low=0)
        if args.duration is not None:
            number("--duration", args.duration, low=1.5, unit="s")   # past the 1 s settle
        folder = OutputFolder(args.out, command="diagnosis-calibration", names=FILES,
                              force=args.force)
        sources = [RobotSource("paper") if a == "paper" else RobotSource("example", a)
                   for a in args.arms]
        for source in sources:
            source.load()
    except FtcPinError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    rows = []
    with folder:
        for source in sources:
            print(f"  {source.name or 'paper'}: {args.runs} fault-free runs", flush=True)
            rows += fault_free_noise(source, runs=args.runs, seed=args.seed,
                                     duration=args.duration)
        table = noise_markdown(rows)
        write_text(folder.path / "calibration.md", table)
        write_text(folder.path / "calibration.json",
                   json.dumps([dataclasses.asdict(r) for r in rows], indent=1))
        write_provenance(folder.path, FILES, settings={
            "arms": args.arms, "runs": args.runs, "seed": args.seed, "duration": args.duration,
            "controller": "ftbceso",
            "law": "default (Recovery())", "diagnosis": DEFAULT_DIAGNOSIS.as_dict()})
    print(table)
    print(markdown_note(command_line(), outputs=args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
