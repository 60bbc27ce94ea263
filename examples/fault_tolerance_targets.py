"""Issue 26's targets read off finished fault campaigns: recovery, paired ISE against BC, diagnosis.

    python examples/fault_tolerance_targets.py DIR [DIR ...] [--controller ftbceso]
                                               [--baseline bc]

Each DIR is an ``ftc-pin campaign`` output folder whose runs.csv holds the controller and the
baseline on the same samples (e.g. ``--controllers bc ftbceso``). Prints one markdown row per
folder (ftc_pin/campaign/targets.py): transient faults recovered by the issue's rule (2 s; 2 s +
3 d after a hard-over of d), the share of samples with ISE ≤ 1.1 × the baseline's, the medians,
divergences, and the diagnosis rates; nothing is written.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ftc_pin.campaign.table import read_table
from ftc_pin.campaign.targets import fault_tolerance_targets, targets_markdown
from ftc_pin.exceptions import FtcPinError
from ftc_pin.provenance import command_line, markdown_note


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("folders", nargs="+", metavar="DIR", help="campaign output folders")
    p.add_argument("--controller", default="ftbceso")
    p.add_argument("--baseline", default="bc")
    p.add_argument("--no-show", action="store_true", help="(kept for CI; nothing is shown)")
    args = p.parse_args()
    named = {}
    for folder in args.folders:
        table = Path(folder) / "runs.csv"
        if not table.is_file():
            print(f"error: {table} not found: give the output folder of an ftc-pin campaign.",
                  file=sys.stderr)
            return 2
        try:
            rows = read_table(table)
        except FtcPinError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        present = {r["controller"] for r in rows}
        missing = [c for c in (args.controller, args.baseline) if c not in present]
        if missing:
            print(f"error: {table} has no rows of {', '.join(missing)} (it has "
                  f"{', '.join(sorted(present))}); run the campaign with --controllers "
                  f"{args.baseline} {args.controller}.", file=sys.stderr)
            return 2
        named[Path(folder).name] = fault_tolerance_targets(rows, args.controller, args.baseline)
    print(targets_markdown(named))
    print(markdown_note(command_line(), inputs=args.folders))
    return 0


if __name__ == "__main__":
    sys.exit(main())
