"""``ftc-pin simulate``: BC / BCESO / FTBCESO on any URDF arm, with the paper's stages scaled.

Writes the same artefacts as ``ftc-pin reproduce`` (``metrics.json``,
``<controller>.npz``, ``fig4.png`` … ``fig8.png``) into ``--out``. Output is
written to a temporary folder and moved into place only when every run
succeeded, so a failed run never leaves files that look like a result.
"""

from __future__ import annotations

import json
import logging
import shutil
import tempfile
import time
from pathlib import Path

from .arms import DEFAULT_LOCKED, default_gains, default_scenario, with_payload
from .controllers import CONTROLLER_KINDS, GainSet
from .exceptions import InvalidParameter
from .metrics import run_metrics
from .robot_model import RobotModel
from .scenario import Scenario
from .simulator import simulate

logger = logging.getLogger(__name__)


def run_arm(robot, *, controllers=("bc", "bceso", "ftbceso"), scenario: Scenario | None = None,
            gains: GainSet | None = None, plant=None, progress=None,
            engine: str = "auto") -> dict:
    """Run the chosen controllers on ``robot`` (the controller's model).

    Args:
        robot: the nominal model (RobotModel or TwoLinkPointMass).
        controllers: any of "bc", "bceso", "ftbceso".
        scenario: default :func:`~ftc_pin.arms.default_scenario`.
        gains: default :func:`~ftc_pin.arms.default_gains` (inertia-normalised rule).
        plant: the simulated model (e.g. :func:`~ftc_pin.arms.with_payload`); default robot.
        progress: callable(controller, fraction) or None.
        engine: the simulator's engine (see :func:`~ftc_pin.simulator.simulate`).

    Returns:
        {"scenario": ..., "gains": ..., "results": {kind: SimResult}}.
    """
    scenario = default_scenario(robot) if scenario is None else scenario
    gains = default_gains(robot, scenario) if gains is None else gains
    results = {}
    for kind in controllers:
        cb = None if progress is None else (lambda x, kind=kind: progress(kind, x))
        results[kind] = simulate(gains.controller(kind, robot), scenario, plant=plant, progress=cb,
                                 engine=engine)
    return {"scenario": scenario, "gains": gains, "results": results}


def write_outputs(run: dict, robot, out_dir, *, plant=None, figures=True, extra=None) -> dict:
    """Write metrics.json, the npz files and figures atomically into ``out_dir``."""
    from .plots import write_paper_figures

    out = Path(out_dir)
    out.parent.mkdir(parents=True, exist_ok=True)
    scenario, gains, results = run["scenario"], run["gains"], run["results"]
    summary = {
        "robot": robot.name,
        "urdf": str(getattr(robot, "urdf_path", None)),
        "joint_names": list(robot.joint_names),
        "locked_joints": list(getattr(robot, "locked_joints", ())),
        "end_effector": robot.end_effector,
        "window": list(scenario.metrics_window),
        "dt": scenario.dt, "integrator": scenario.integrator, "duration": scenario.duration,
        "gains": gains.as_dict(),
        "controller_model_mass": robot.total_mass,
        "plant_mass": (plant or robot).total_mass,
        "controllers": {k: run_metrics(r, scenario.metrics_window).as_dict()
                        for k, r in results.items()},
    }
    if extra:
        summary.update(extra)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}-", dir=out.parent))
    try:
        for kind, result in results.items():
            result.to_npz(tmp / f"{kind}.npz")
        (tmp / "metrics.json").write_text(json.dumps(summary, indent=2))
        if figures:
            write_paper_figures(results, tmp, stages=[s.start for s in scenario.stages],
                                observer_run="ftbceso" if "ftbceso" in results else next(iter(results)))
        out.mkdir(parents=True, exist_ok=True)
        for item in tmp.iterdir():
            item.replace(out / item.name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return summary


def summary_table(summary: dict) -> str:
    """Terminal table of one arm's runs."""
    lines = [f"{summary['robot']}: {len(summary['joint_names'])} joints, end-effector "
             f"{summary['end_effector']}, window {summary['window'][0]:g}–{summary['window'][1]:g} s",
             f"{'controller':10s}{'ISE [rad²]':>13s}{'IAE [rad]':>11s}{'max|e| [rad]':>14s}"
             f"{'funnel exits':>14s}{'sat. time [s]':>15s}"]
    for kind, m in summary["controllers"].items():
        lines.append(f"{kind:10s}{m['ise']:13.5f}{m['iae']:11.3f}{m['max_abs_error']:14.2e}"
                     f"{m['funnel_violations']:14d}{m['saturation_time']:15.3f}")
    return "\n".join(lines)


def load_robot(urdf=None, robot=None, *, lock=None, ee=None, load_visuals=False):
    """Load the nominal model; example arms get their gripper joints locked by default."""
    if (urdf is None) == (robot is None):
        raise InvalidParameter("give exactly one of --urdf PATH or --robot NAME.")
    if urdf is not None:
        return RobotModel.from_urdf(urdf, locked_joints=lock or (), end_effector=ee,
                                    load_visuals=load_visuals), ()
    default_lock = DEFAULT_LOCKED.get(robot, ())
    locked = list(lock) if lock is not None else list(default_lock)
    model = RobotModel.from_example(robot, locked_joints=locked, end_effector=ee,
                                    load_visuals=load_visuals)
    return model, (tuple(locked) if lock is None else ())


def add_robot_arguments(parser) -> None:
    """--urdf | --robot, --lock, --ee: how every sub-command names its arm."""
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--urdf", metavar="PATH", help="URDF file of a fixed-base arm")
    group.add_argument("--robot", metavar="NAME", help="example-robot-data name (ur5, panda, ...)")
    parser.add_argument("--lock", nargs="*", metavar="JOINT", default=None,
                        help="joints held at neutral (default: the arm's gripper joints)")
    parser.add_argument("--ee", metavar="FRAME", help="end-effector frame (default: a tool frame)")


def robot_from_args(args, *, load_visuals: bool = False):
    """(RobotModel, joints locked by default) from the arguments of :func:`add_robot_arguments`."""
    return load_robot(args.urdf, args.robot, lock=args.lock, ee=args.ee,
                      load_visuals=load_visuals)


def showcase(arm: str, argv=None, description: str = "") -> int:
    """The body of the per-arm example scripts: all three controllers, outputs, a table."""
    import argparse

    from .reproduce import Progress

    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--out", default=f"out/{arm}")
    parser.add_argument("--duration", type=float, default=30.0, help="[s]")
    parser.add_argument("--payload", type=float, default=None, help="extra plant mass at the EE [kg]")
    parser.add_argument("--snapshots", action="store_true", help="key-moment PNGs + replay.html")
    parser.add_argument("--no-show", action="store_true", help="accepted for CI; nothing is shown")
    args = parser.parse_args(argv)
    robot, locked = load_robot(robot=arm)
    if locked:
        print("locked by default:", ", ".join(locked))
    plant = with_payload(robot, args.payload) if args.payload else None
    run = run_arm(robot, scenario=default_scenario(robot, duration=args.duration), plant=plant,
                  progress=Progress())
    print(summary_table(write_outputs(run, robot, args.out, plant=plant)))
    if args.snapshots:
        from . import snapshots

        visual, _ = load_robot(robot=arm, load_visuals=True)
        snapshots.write_run_snapshots(visual, run["results"]["ftbceso"], run["scenario"].stages,
                                      args.out)
    print(f"see {args.out}/")
    return 0


def cmd_simulate(args) -> int:
    from .reproduce import Progress
    from .scenario_file import load_scenario_file

    robot, auto_locked = robot_from_args(args)
    if auto_locked:
        print(f"{robot.name}: gripper joints locked by default: {', '.join(auto_locked)} "
              "(use --lock to choose)")
    scenario = default_scenario(robot, duration=args.duration, dt=args.dt,
                                effort_limit=args.effort_limit)
    gains = default_gains(robot, scenario)
    if args.scenario:
        scenario, gains = load_scenario_file(args.scenario, scenario, gains)
    plant = None
    if args.payload:
        plant = with_payload(robot, args.payload)
        print(f"plant: {plant.name} ({plant.total_mass:.3f} kg) vs controller model "
              f"{robot.name} ({robot.total_mass:.3f} kg)")
    kinds = CONTROLLER_KINDS if args.controller == "all" else (args.controller,)
    start = time.perf_counter()
    run = run_arm(robot, controllers=kinds, scenario=scenario, gains=gains, plant=plant,
                  progress=None if args.quiet else Progress(), engine=args.engine)
    summary = write_outputs(run, robot, args.out, plant=plant,
                            extra={"wall_time_s": time.perf_counter() - start,
                                   "payload_kg": args.payload or 0.0})
    print(summary_table(summary))
    print(f"wrote {args.out}/metrics.json, npz and fig4-8.png "
          f"({summary['wall_time_s']:.1f} s)")
    if getattr(args, "snapshots", False):
        from . import snapshots as snap

        visual, _ = robot_from_args(args, load_visuals=True)
        snap.write_run_snapshots(visual, run["results"][kinds[-1]], scenario.stages,
                                 Path(args.out))
        print(f"wrote {args.out}/snapshots.png (key moments), {args.out}/snapshots/*.png and "
              f"{args.out}/replay.html")
    return 0


def register(sub) -> None:
    p = sub.add_parser("simulate", help="run BC / BCESO / FTBCESO on any URDF arm")
    add_robot_arguments(p)
    p.add_argument("--controller", choices=[*CONTROLLER_KINDS, "all"], default="all")
    p.add_argument("--scenario", metavar="FILE.toml", help="override scenario/gain fields")
    p.add_argument("--duration", type=float, default=30.0, help="[s] (default 30)")
    p.add_argument("--dt", type=float, default=1e-3, help="[s] (default 0.001)")
    p.add_argument("--payload", type=float, default=None, metavar="KG",
                   help="extra point mass at the plant's end-effector (model mismatch)")
    p.add_argument("--effort-limit", type=float, default=None, metavar="NM",
                   help="saturation for every joint when the URDF has no effort limits")
    p.add_argument("--out", default="out/simulate", help="output folder")
    p.add_argument("--snapshots", action="store_true", help="also render key-moment PNGs")
    p.add_argument("--quiet", action="store_true")
    p.add_argument("--engine", choices=["auto", "compiled", "python"], default="auto",
                   help="simulation loop: compiled where possible (default), or Python")
    p.set_defaults(func=cmd_simulate)
