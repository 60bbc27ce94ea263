"""FTBCESO (and BC, BCESO) on the UR5 with the paper's four stages scaled to it.

    python examples/ur5_ftbceso.py --out out/ur5 [--payload KG] [--snapshots]

Same as `ftc-pin simulate --robot ur5`: default scenario and the inertia-normalised
gain rule of ftc_pin.arms; gripper fingers locked where the model has them.
"""

from __future__ import annotations

import argparse

from ftc_pin.arm_runs import load_robot, run_arm, summary_table, write_outputs
from ftc_pin.arms import with_payload
from ftc_pin.reproduce import Progress


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/ur5")
    parser.add_argument("--duration", type=float, default=30.0, help="[s]")
    parser.add_argument("--payload", type=float, default=None, help="extra plant mass at the EE [kg]")
    parser.add_argument("--snapshots", action="store_true", help="key-moment PNGs + replay.html")
    parser.add_argument("--no-show", action="store_true", help="accepted for CI; nothing is shown")
    args = parser.parse_args(argv)
    robot, locked = load_robot(robot="ur5")
    if locked:
        print("locked by default:", ", ".join(locked))
    plant = with_payload(robot, args.payload) if args.payload else None
    from ftc_pin.arms import default_scenario

    run = run_arm(robot, scenario=default_scenario(robot, duration=args.duration), plant=plant,
                  progress=Progress())
    summary = write_outputs(run, robot, args.out, plant=plant)
    print(summary_table(summary))
    if args.snapshots:
        from ftc_pin import snapshots

        visual, _ = load_robot(robot="ur5", load_visuals=True)
        snapshots.write_run_snapshots(visual, run["results"]["ftbceso"], run["scenario"].stages,
                                      args.out)
    print(f"see {args.out}/")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
