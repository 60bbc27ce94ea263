"""docs/results/fault_tolerance.md's campaign table from campaign folders (``campaign --out DIR``).

    python examples/campaign_table.py "paper 2-link=out/campaign_paper" UR5=out/campaign_ur5 \\
        Panda=out/campaign_panda
    python examples/campaign_table.py --demo --out out/demo   # a 3-sample, 0.5 s campaign, tabulated

Per arm and controller: diverged runs, median and p90 ISE [rad²], the share of samples with a
lower ISE than BC on the same sample and the median ISE / BC (paired), the transient faults
(float, lock-in-place, hard-over that end) back inside the nominal funnel within 2 s, their
median recovery time, and the 2 s rate without the hard-overs longer than 0.6 s (which no law
bounded by u_m can undo in 2 s, docs/recovery.md). Then one provenance line built from the
folders' ``provenance.json`` (the campaigns' commands, version and commit).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from ftc_pin.campaign.table import read_table
from ftc_pin.provenance import markdown_note, record_for

TRANSIENT = ("lock_in_place", "float", "hard_over")
LONG_HARD_OVER = 0.6   # [s]


def _rate(times) -> float:
    return float(np.mean([t is not None and t <= 2.0 for t in times])) if times else math.nan


def rows_for(label: str, folder: Path) -> list[str]:
    """The table rows of one campaign folder."""
    rows = read_table(folder / "runs.csv")
    summary = json.loads((folder / "summary.json").read_text())
    out = []
    for c in ("bc", "bceso", "ftbceso"):
        rs = [r for r in rows if r["controller"] == c]
        ok = np.array([r["ise"] for r in rs if r["status"] == "ok"], dtype=float)
        tr = [r for r in rs if r["fault_kind"] in TRANSIENT and not r["permanent"]]
        short = [r for r in tr if not (r["fault_kind"] == "hard_over"
                                       and r["fault_end"] - r["fault_onset"] > LONG_HARD_OVER)]
        rec = [r["recovery_time"] for r in tr]
        finite = [t if t is not None else math.inf for t in rec]
        paired = summary.get("paired_vs_bc", {}).get(c, {}).get("all")
        share = f"{paired['share_lower']:.0%}" if paired else "—"
        ratio = f"{paired['median_ratio']:.2f}" if paired else "—"
        out.append(f"| {label} | {c} | {sum(r['status'] == 'diverged' for r in rs)} | "
                   f"{np.median(ok):.3g} | {np.quantile(ok, 0.9):.3g} | {share} | {ratio} | "
                   f"{_rate(rec):.0%} of {len(tr)} | {np.median(finite):.2f} | "
                   f"{_rate([r['recovery_time'] for r in short]):.0%} of {len(short)} |")
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("arms", nargs="*", metavar="LABEL=DIR", help="arm label and campaign folder")
    parser.add_argument("--demo", action="store_true",
                        help="run a 3-sample, 0.5 s campaign of the paper arm into --out and tabulate it")
    parser.add_argument("--out", default="out/campaign_table", help="where --demo and the table go")
    parser.add_argument("--no-show", action="store_true", help="accepted for CI; nothing is shown")
    args = parser.parse_args(argv)
    if args.demo:
        from ftc_pin.campaign import Campaign
        from ftc_pin.campaign.run import run_campaign
        from ftc_pin.campaign.source import RobotSource
        from ftc_pin.sim.scenario import paper_scenario

        demo = Path(args.out) / "demo"
        campaign = Campaign.create(RobotSource("paper"), runs=3, seed=0,
                                   scenario=paper_scenario(duration=0.5, metrics_window=(0.25, 0.5)))
        run_campaign(campaign, demo, plots=False)
        args.arms = [*args.arms, f"demo={demo}"]
    if not args.arms:
        parser.error("give LABEL=DIR campaign folders, or --demo")
    lines = ["| arm | controller | diverged | median ISE [rad²] | p90 ISE | lower ISE than BC "
             "(paired) | median ISE / BC | transient faults back in ≤ 2 s | median recovery [s] | "
             f"… excluding hard-overs > {LONG_HARD_OVER:g} s |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    records = []
    for item in args.arms:
        label, _, folder = item.partition("=")
        lines += rows_for(label, Path(folder))
        records.append(record_for(Path(folder) / "summary.json") or {})
    commits = {r.get("git_commit") for r in records}
    commit = commits.pop() if len(commits) == 1 else None
    commands = "; ".join(r.get("command", "?") for r in records)
    lines.append("")
    lines.append(markdown_note(commands, commit=commit, version=records[0].get("ftc_pin_version"),
                               when=str(records[0].get("created_utc", ""))[:10] or None,
                               inputs=[item.partition("=")[2] for item in args.arms]))
    text = "\n".join(lines) + "\n"
    print(text, end="")
    Path(args.out).mkdir(parents=True, exist_ok=True)
    (Path(args.out) / "campaign_table.md").write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
