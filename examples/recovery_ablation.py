"""Ablation of the fault-recovery mechanisms on the paper's arm (docs/recovery.md).

    python examples/recovery_ablation.py [--controller ftbceso] [--gains shipped|legacy] [--out DIR]

Runs PAPER_GAINS (``--gains shipped``) or the paper gains before issue 14 (``--gains legacy``,
ω = 4 rad/s: the gains under which each mechanism is necessary) on the paper scenario plus
one transient fault (issue 15's hard-over of joint 1, its 0.3 s float of joint 2, and a 0.93 s
float of joint 2) with every mechanism on, with each one off, and with the twins off together,
and prints max |e1| over the last 10 s [rad] ("inf": the run diverged) and, in brackets, the
time from the fault's end until e1 is back inside the nominal funnel for good [s], and writes
the table as ``ablation.csv`` (with ``provenance.json``) into ``--out``; last, the table in
Markdown with its provenance line, as docs/results/fault_tolerance.md and docs/recovery.md quote it.
"""

from __future__ import annotations

import argparse
import csv
from dataclasses import replace
from pathlib import Path

import numpy as np

import ftc_pin
from ftc_pin.control.funnel import Funnel
from ftc_pin.control.gains import GainSet
from ftc_pin.control.recovery import Recovery
from ftc_pin.plant.actuators import FloatFault, HardOver
from ftc_pin.presets.paper import PAPER_GAINS
from ftc_pin.provenance import command_line, markdown_note, write_provenance
from ftc_pin.sim.fault_metrics import recovery_time
from ftc_pin.sim.scenario import paper_scenario
from ftc_pin.sim.simulator import simulate

FAULTS = {
    "hard-over j1 0.2 s": HardOver(onset=7.4, end=7.6, direction=1.0, joints=("joint1",)),
    "float j2 0.3 s": FloatFault(onset=12.2, end=12.5, joints=("joint2",)),
    "float j2 0.93 s": FloatFault(onset=12.2, end=13.13, joints=("joint2",)),
}
#: The paper gains before issue 14 changed the shipped point (K10 37.7, K20 6.28, ω 3.99 rad/s).
LEGACY_GAINS = GainSet(k10=37.7, k20=6.28, k11=0.144, k21=2.41, beta=0.429, eso_bandwidth=3.99,
                       funnel=Funnel(mu0=0.8, mu_inf=0.0257, decay=1.31))
VARIANTS = {
    "all on": Recovery(),
    "no saturated command": Recovery(saturate_command=False),
    "no ESO reset at exit": Recovery(reset_observer_on_exit=False),
    "no saturation, no ESO reset": Recovery(saturate_command=False, reset_observer_on_exit=False),
    "no exit rule, no funnel reset": Recovery(consistent_exit=False, funnel_reset=False),
    "no damping injection": Recovery(damping=0.0),
    "strict (all off)": Recovery.strict(),
}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--controller", default="ftbceso", choices=("bc", "bceso", "ftbceso"),
                        help="which law to ablate (default ftbceso)")
    parser.add_argument("--gains", default="shipped", choices=("shipped", "legacy"),
                        help="PAPER_GAINS (default) or the gains before issue 14")
    parser.add_argument("--out", default="out/ablation", help="folder for ablation.csv")
    parser.add_argument("--no-show", action="store_true", help="accepted for CI; nothing is shown")
    args = parser.parse_args(argv)
    rows = []
    arm = ftc_pin.RobotModel.from_urdf(ftc_pin.two_link_urdf())
    gains = PAPER_GAINS if args.gains == "shipped" else LEGACY_GAINS
    print(f"{'':32s}" + "".join(f"{name:>24s}" for name in FAULTS))
    for vname, recovery in VARIANTS.items():
        cells = []
        for fault in FAULTS.values():
            base = paper_scenario()
            scenario = replace(base, faults=base.faults + (fault,))
            r = simulate(gains.controller(args.controller, arm, recovery=recovery), scenario,
                         on_divergence="record")
            err = np.inf if r.divergence else float(np.abs(r.e[r.t >= 20.0]).max())
            cells.append(f"{err:.3g} ({recovery_time(r, fault.end):.2f} s)".rjust(24))
        print(f"{vname:32s}" + "".join(cells), flush=True)
        rows.append([vname] + [c.strip() for c in cells])
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with (out / "ablation.csv").open("w", newline="") as fh:
        csv.writer(fh).writerows([["variant", *FAULTS], *rows])
    write_provenance(out, ["ablation.csv"], settings={
        "law": "one Recovery per row (VARIANTS)", "controller": args.controller,
        "gains": gains.as_dict(), "faults": list(FAULTS)})
    print(f"wrote {out / 'ablation.csv'} and provenance.json")
    print()
    print(f"| variant | {' | '.join(FAULTS)} |")
    print("|---|" + "---:|" * len(FAULTS))
    for row in rows:
        print(f"| {' | '.join(row)} |")
    print()
    print(markdown_note(command_line()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
