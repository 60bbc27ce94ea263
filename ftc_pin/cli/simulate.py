"""``ftc-pin simulate``: BC / BCESO / FTBCESO on any URDF arm, and the per-arm example scripts."""

from __future__ import annotations

import sys
import time

from ftc_pin._outputs import OutputFolder
from ftc_pin.cli.args import (
    add_force,
    add_fractional,
    add_lock_and_ee,
    add_plant_arguments,
    add_reference_arguments,
    add_task_argument,
    check_plant_arguments,
    check_run_memory,
    checked_task,
    controller_list,
    fractional_choice,
    nonnegative_float,
    note_task,
    note_unreached,
    plant_from_args,
    positive_float,
    read_reference,
    require_browser,
    robot_from_args,
    with_reference,
)
from ftc_pin.cli.report import NO_REPORT_HELP, write_page
from ftc_pin.control.backstepping import PAPER_CONTROLLERS
from ftc_pin.control.recovery import Recovery
from ftc_pin.control.registry import controller_names
from ftc_pin.exceptions import EXIT_RUN_FAILED
from ftc_pin.experiments.arm_runs import (
    diverged,
    failure_line,
    run_arm,
    run_files,
    summary_table,
    write_outputs,
)
from ftc_pin.model.loading import load_robot
from ftc_pin.model.payload import with_payload
from ftc_pin.presets.arms import default_gains, default_scenario
from ftc_pin.provenance import PROVENANCE_FILE, write_provenance
from ftc_pin.report.folder import REPORT_FILE
from ftc_pin.sim.bag import bag_name, require_bag_writer


def showcase(arm: str, argv=None, description: str = "") -> int:
    """The body of the per-arm example scripts: all three controllers, outputs, a table."""
    import argparse

    from ftc_pin.cli.progress import Progress

    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--out", default=f"out/{arm}", help="output folder")
    parser.add_argument("--duration", type=positive_float, default=30.0, help="[s]")
    parser.add_argument("--payload", type=nonnegative_float, default=None,
                        help="extra plant mass at the EE [kg]")
    parser.add_argument("--snapshots", action="store_true", help="key-moment PNGs + replay.html")
    parser.add_argument("--no-show", action="store_true", help="accepted for CI; nothing is shown")
    args = parser.parse_args(argv)
    robot, _ = load_robot(robot=arm)
    for line in robot.intake.lines():
        print(f"{robot.name}: {line}")
    plant = with_payload(robot, args.payload) if args.payload else None
    run = run_arm(robot, scenario=default_scenario(robot, duration=args.duration), plant=plant,
                  progress=Progress())
    print(summary_table(write_outputs(run, robot, args.out, plant=plant)))
    if args.snapshots:
        import ftc_pin.render.snapshots as snapshots

        visual, _ = load_robot(robot=arm, load_visuals=True)
        snapshots.write_run_snapshots(visual, run["results"]["ftbceso"], run["scenario"].stages,
                                      args.out)
    print(f"see {args.out}/")
    return 0


def cmd_simulate(args) -> int:
    """``ftc-pin simulate``: every input and the output folder are checked before the first run.

    Returns 0 when every controller's run is "ok"; :data:`~ftc_pin.exceptions.EXIT_RUN_FAILED`
    (1) when one diverged, its law failed (``stopped_by``) or it is degenerate
    (:mod:`ftc_pin.sim.degenerate`), after writing every result and one stderr line naming
    each such controller and why (:func:`~ftc_pin.experiments.arm_runs.failure_line`).
    """
    from ftc_pin.cli.progress import Progress
    from ftc_pin.sim.scenario_file import load_scenario_file

    check_plant_arguments(args)
    kinds = PAPER_CONTROLLERS if args.controller is None else args.controller
    names, patterns = run_files(kinds, snapshots=args.snapshots)
    bags = tuple(bag_name(k) for k in kinds) if args.bag else ()
    names = names + (() if args.no_report else (REPORT_FILE,))
    folder = OutputFolder(args.out, command="simulate", names=names, patterns=patterns,
                          folders=bags, force=args.force, require_empty=True)
    if args.snapshots:
        require_browser("--snapshots")
    if args.bag:
        require_bag_writer()
    if args.scenario is not None:
        load_scenario_file_check(args.scenario)
    reference = read_reference(args)     # a bad file: one line, before the arm loads
    task = checked_task(args)
    if args.paper:
        robot, scenario, gains = paper_setting(args)
    else:
        robot, _ = robot_from_args(args)
        for line in robot.intake.lines():
            print(f"{robot.name}: {line}")
        print(f"{robot.name}: effort limits from {robot.intake.effort_source}; home "
              f"{robot.intake.home_source}; controlled joints: {', '.join(robot.joint_names)}")
        scenario = default_scenario(robot, duration=args.duration, dt=args.dt,
                                    effort_limit=args.effort_limit, task=task)
        gains = default_gains(robot, scenario)
        note_task(scenario, robot, task)
    if args.scenario:
        scenario, gains = load_scenario_file(args.scenario, scenario, gains)
        scenario.check_joints(robot)
    scenario = with_reference(scenario, reference, robot)
    check_run_memory(scenario, robot, runs_held=len(kinds))
    note_unreached(scenario)
    plant = plant_from_args(args, robot, args.payload)
    if plant is None and args.payload:
        plant = with_payload(robot, args.payload)
    if plant is not None:
        print(f"plant: {plant.name} ({plant.total_mass:.3f} kg"
              f"{', MuJoCo ' + plant.options.integrator if args.plant == 'mujoco' else ''}) vs "
              f"controller model {robot.name} ({robot.total_mass:.3f} kg)")
    start = time.perf_counter()
    if args.strict and (args.accommodate or args.fractional == "implicit"):
        from ftc_pin.exceptions import UsageError

        extra = "--accommodate" if args.accommodate else "--fractional implicit"
        raise UsageError(f"--strict is the paper's law without any mechanism; drop {extra} "
                         "or --strict.")
    recovery = Recovery.chosen(strict=args.strict, accommodate=args.accommodate,
                               implicit_fractional=fractional_choice(args))
    run = run_arm(robot, controllers=kinds, scenario=scenario, gains=gains, plant=plant,
                  progress=None if args.quiet else Progress(), engine=args.engine,
                  recovery=recovery)
    out = folder.path
    with folder:
        summary = write_outputs(run, robot, out, plant=plant,
                                extra={"wall_time_s": time.perf_counter() - start,
                                       "payload_kg": args.payload or 0.0,
                                       "intake": (None if args.paper
                                                  else robot.intake.as_dict())})
        if args.snapshots:
            import ftc_pin.render.snapshots as snap

            visual = robot if args.paper else robot_from_args(args, load_visuals=True)[0]
            snap.write_run_snapshots(visual, run["results"][kinds[-1]], scenario.stages, out)
        settings = {"robot": robot.name, "controllers": list(kinds),
                    "duration": scenario.duration, "dt": scenario.dt,
                    "integrator": scenario.integrator}
        bag_seconds = write_bags(run["results"], robot, out) if args.bag else 0.0
        write_provenance(out, [out / n for n in folder.written if n != PROVENANCE_FILE],
                         settings=settings)
        page = None if args.no_report else write_page(out, settings)
    print(summary_table(summary))
    print(f"wrote {out}/metrics.json, npz and fig4-8.png ({summary['wall_time_s']:.1f} s)")
    if args.snapshots:
        print(f"wrote {out}/snapshots.png (key moments), {out}/snapshots/*.png and "
              f"{out}/replay.html")
    if args.bag:
        print(f"wrote {', '.join(f'{out}/{bag_name(k)}/' for k in kinds)} (ROS 2 bags, MCAP; "
              f"{bag_seconds:.1f} s)")
    if page is not None:
        print(f"report: {page}")
    if diverged(summary):      # stopped or degenerate: one line naming each and why
        print(failure_line(summary), file=sys.stderr)
        return EXIT_RUN_FAILED
    return 0


def write_bags(results: dict, robot, out) -> float:
    """``--bag``: one rosbag2 bag per controller (``<controller>_bag/``, docs/design.md §13).

    Returns the wall time the bags took [s].
    """
    from ftc_pin.sim.bag import write_bag

    start = time.perf_counter()
    for kind, result in results.items():
        write_bag(result, out / bag_name(kind), model=robot)
    return time.perf_counter() - start


def paper_setting(args):
    """``--paper``: the paper's arm, its scenario (Section IV) and :data:`PAPER_GAINS`."""
    from ftc_pin.exceptions import UsageError
    from ftc_pin.presets.paper import PAPER_GAINS, paper_robot
    from ftc_pin.sim.scenario import paper_scenario

    if args.effort_limit is not None or args.lock is not None or args.ee is not None:
        raise UsageError("--paper fixes the arm (its u_m is 100 N·m); drop --effort-limit, "
                         "--lock and --ee, or use --urdf.")
    robot = paper_robot()
    duration = args.duration
    scenario = paper_scenario(duration=duration, dt=args.dt,
                              metrics_window=(min(2.0, 0.5 * duration), duration))
    print(f"{robot.name}: the paper's arm, scenario (Section IV) and gains (PAPER_GAINS)")
    return robot, scenario, PAPER_GAINS


def load_scenario_file_check(path) -> None:
    """The --scenario file exists and is TOML (read again once the arm is loaded)."""
    from ftc_pin.sim.scenario_file import read_scenario_file

    read_scenario_file(path)


def register(sub) -> None:
    """The ``ftc-pin simulate`` sub-command."""
    p = sub.add_parser("simulate", help="run BC / BCESO / FTBCESO on any URDF arm",
                       description="Run BC, BCESO and FTBCESO (or one of them) on any URDF arm "
                                   "through the paper's four stages scaled to the arm; write "
                                   "metrics.json, one .npz per controller and fig4-8.png.")
    group = p.add_mutually_exclusive_group(required=True)
    group.add_argument("--urdf", metavar="PATH", help="URDF file of a fixed-base arm")
    group.add_argument("--robot", metavar="NAME",
                       help="example-robot-data name (ur5, panda, ...)")
    group.add_argument("--paper", action="store_true",
                       help="the paper's arm, scenario (Section IV) and gains (PAPER_GAINS)")
    add_lock_and_ee(p)
    add_plant_arguments(p)
    p.add_argument("--controller", metavar="NAMES", default=None, type=controller_list,
                   help="controllers to run: 'all' (every registered one: "
                        + ", ".join(controller_names()) + ") or names separated by commas "
                        "(default the paper's three)")
    p.add_argument("--scenario", metavar="FILE.toml",
                   help="TOML file overriding scenario and [gains] fields")
    add_reference_arguments(p)
    add_task_argument(p)
    p.add_argument("--duration", type=positive_float, default=30.0, metavar="S",
                   help="simulated time [s] (default 30)")
    p.add_argument("--dt", type=positive_float, default=1e-3, metavar="S",
                   help="integration step [s] (default 0.001)")
    p.add_argument("--payload", type=nonnegative_float, default=None, metavar="KG",
                   help="extra point mass at the plant's end-effector (model mismatch)")
    p.add_argument("--effort-limit", type=positive_float, default=None, metavar="NM",
                   help="saturation for every joint when the URDF has no effort limits")
    p.add_argument("--out", default="out/simulate", metavar="DIR",
                   help="output folder (default out/simulate; must be empty, or --force)")
    add_force(p)
    p.add_argument("--snapshots", action="store_true",
                   help="also render key-moment PNGs and replay.html (needs Chromium)")
    p.add_argument("--no-report", action="store_true", help=NO_REPORT_HELP)
    p.add_argument("--bag", action="store_true",
                   help="also write each controller's run as a ROS 2 bag, <controller>_bag/ "
                        "(rosbag2, MCAP: /joint_states, /joint_states_desired, /effort_commands, "
                        "/diagnostics; docs/design.md §13)")
    p.add_argument("--strict", action="store_true",
                   help="the paper's literal law: no fault-recovery mechanism (docs/recovery.md)")
    p.add_argument("--accommodate", action="store_true",
                   help="act on the fault diagnoser's findings: scale a lost effectiveness, take "
                        "a locked or floating joint out of the model (docs/recovery.md §7); "
                        "FTBCESO's fractional term implicit (§8)")
    add_fractional(p)
    p.add_argument("--engine", choices=["auto", "compiled", "python"], default="auto",
                   help="simulation loop: compiled where possible (default), or Python")
    p.set_defaults(func=cmd_simulate)
