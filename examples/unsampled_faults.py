"""Faults the campaign sampler does not draw, diagnosed and accommodated (issue 26).

    python examples/unsampled_faults.py [--robot NAME] [--payload KG] [--out out/unsampled]

On the paper's arm (or ``--robot``, its default scenario and gains), the scenario's own faults
replaced by one case at a time — two faults in a row on different joints, a loss of
effectiveness 20 ms before the end-effector force switches on, a hard-over and a float at once
on two joints, large permanent biases of opposite sign on two joints — with a payload the model
lacks (default 1 kg; 0 on other arms). For BC and FTBCESO, observe-only and accommodated
(``Recovery.accommodating()``): the diagnoses (joint, kind, time, α̂, ũ̂) and max |e| over the
last 10 s. Writes OUT/unsampled.md and provenance.json.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace

import numpy as np

from ftc_pin._outputs import OutputFolder, write_text
from ftc_pin._validation import number
from ftc_pin.campaign import RobotSource
from ftc_pin.control.recovery import Recovery
from ftc_pin.exceptions import FtcPinError
from ftc_pin.plant.actuators import BiasFault, FloatFault, HardOver, LossOfEffectiveness
from ftc_pin.presets.arms import default_gains, default_scenario
from ftc_pin.presets.paper import PAPER_GAINS
from ftc_pin.provenance import command_line, markdown_note, write_provenance
from ftc_pin.sim.scenario import paper_scenario
from ftc_pin.sim.simulator import simulate

FILES = ("unsampled.md",)


def cases(names, limits, force_onset):
    """(label, faults) on the arm's first two joints (the shoulder and the elbow on the paper's)."""
    a, b = names[0], names[1]
    ua, ub = float(limits[0]), float(limits[1])
    return [
        ("two in a row: float of j2 0.3 s, then α = 0.6 on j1 1.5 s later",
         (FloatFault(onset=12.2, end=12.5, joints=(b,)),
          LossOfEffectiveness(onset=14.0, joints=(a,), effectiveness=0.6))),
        ("α = 0.5 on j1, 20 ms before the force switches on",
         (LossOfEffectiveness(onset=force_onset - 0.02, joints=(a,), effectiveness=0.5),)),
        ("at once: hard-over of j1 and float of j2, 0.2 s",
         (HardOver(onset=12.0, end=12.2, direction=1.0, joints=(a,)),
          FloatFault(onset=12.0, end=12.2, joints=(b,)))),
        ("large permanent biases: +30 % u_m on j1, -15 % u_m on j2",
         (BiasFault(onset=12.0, joints=(a,), bias=0.3 * ua),
          BiasFault(onset=12.0, joints=(b,), bias=-0.15 * ub))),
    ]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robot", default=None, help="example-robot-data arm (default: the paper's)")
    p.add_argument("--payload", type=float, default=None, help="payload the model lacks [kg]")
    p.add_argument("--out", default="out/unsampled", metavar="DIR")
    p.add_argument("--force", action="store_true", help="replace this study's own earlier files")
    p.add_argument("--no-show", action="store_true", help="(kept for CI; nothing is shown)")
    args = p.parse_args()
    try:
        source = RobotSource("paper") if args.robot is None else RobotSource("example", args.robot)
        robot = source.load()
        payload = ((1.0 if args.robot is None else 0.0) if args.payload is None
                   else number("--payload", args.payload, low=0.0, unit="kg"))
        plant = source.plant(payload) if payload > 0 else robot
        folder = OutputFolder(args.out, command="unsampled-faults", names=FILES, force=args.force)
    except FtcPinError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.robot is None:
        base, gains = paper_scenario(), PAPER_GAINS
    else:
        base = default_scenario(robot)
        gains = default_gains(robot, base)
    limits = base.saturation.resolve(robot)
    onset = base.external_force.onset if base.external_force is not None else 10.0
    lines = [f"Unsampled faults on {robot.name} ({payload:g} kg payload the model lacks); max |e| "
             "over the last 10 s [rad]", "",
             "| case | controller | law | max abs e | diagnoses (joint kind @ t: α̂, ũ̂) |",
             "|---|---|---|---:|---|"]
    with folder:
        for label, faults in cases(robot.joint_names, limits, onset):
            scenario = replace(base, faults=faults)
            for kind in ("bc", "ftbceso"):
                for law, recovery in (("observe", Recovery()),
                                      ("accommodate", Recovery.accommodating())):
                    result = simulate(gains.controller(kind, robot, recovery=recovery), scenario,
                                      None if plant is robot else plant,
                                      on_divergence="record")
                    late = result.t >= result.t[-1] - 10.0
                    worst = float(np.abs(result.e[late]).max())
                    found = "; ".join(f"{e['joint']} {e['kind']} @ {e['t']:.3f}: "
                                      f"{e['effectiveness']:.2f}, {e['bias']:.1f}"
                                      for e in result.diagnoses if e["kind"] != "pending")
                    div = "" if result.divergence is None else " (diverged)"
                    lines.append(f"| {label} | {kind} | {law} | {worst:.3g}{div} | {found} |")
                    print(lines[-1], flush=True)
        table = "\n".join(lines) + "\n"
        write_text(folder.path / "unsampled.md", table)
        write_provenance(folder.path, FILES, settings={
            "robot": args.robot or "paper", "payload_kg": payload,
            "cases": [c[0] for c in cases(robot.joint_names, limits, onset)]})
    print(markdown_note(command_line(), outputs=args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
