"""``ftc-pin campaign``: sampled fault campaigns, local or on a Dask cluster."""

from __future__ import annotations

import logging
import sys
from typing import Any

from ftc_pin.campaign.campaign import MAX_RUNS, Campaign
from ftc_pin.campaign.envelope import fault_summary_text
from ftc_pin.campaign.run import run_campaign
from ftc_pin.campaign.source import RobotSource
from ftc_pin.campaign.spec import CAMPAIGN_FAULT_KINDS, CampaignSpec
from ftc_pin.campaign.table import summary_text
from ftc_pin.cli.args import (
    add_fractional,
    add_lock_and_ee,
    add_plant_arguments,
    add_reference_arguments,
    add_task_argument,
    bounded_int,
    check_plant_arguments,
    check_run_memory,
    checked_task,
    controller_list,
    finite_float,
    fractional_choice,
    max_workers,
    mujoco_options_from_args,
    nonnegative_float,
    note_task,
    note_unreached,
    positive_float,
    positive_int,
    read_reference,
    require_module,
    seed_int,
    with_reference,
    workers_int,
)
from ftc_pin.cli.report import NO_REPORT_HELP
from ftc_pin.control.backstepping import PAPER_CONTROLLERS
from ftc_pin.control.registry import controller_names
from ftc_pin.exceptions import RunFailed, UsageError

logger = logging.getLogger("ftc_pin")


def add_arm_arguments(p) -> None:
    """--paper | --robot NAME | --urdf PATH, --lock, --ee, --duration, --dt, --scenario, --reference."""
    group = p.add_mutually_exclusive_group(required=True)
    group.add_argument("--paper", action="store_true",
                       help="the paper's 2-link arm, scenario (Section IV) and gains")
    group.add_argument("--robot", metavar="NAME", help="example-robot-data arm (ur5, panda, ...)")
    group.add_argument("--urdf", metavar="PATH", help="URDF file of a fixed-base arm")
    add_lock_and_ee(p, note="; not with --paper")
    p.add_argument("--duration", type=positive_float, default=30.0, metavar="S",
                   help="simulated time [s] (default 30)")
    p.add_argument("--dt", type=positive_float, default=1e-3, metavar="S",
                   help="step [s] (default 0.001)")
    p.add_argument("--effort-limit", type=positive_float, default=None, metavar="NM",
                   help="saturation for every joint when the URDF has no effort limits "
                        "(not with --paper: its u_m is 100 N·m)")
    p.add_argument("--scenario", metavar="FILE.toml",
                   help="override scenario fields and [gains] (e.g. the output of ftc-pin "
                        "tune); in a campaign (and tune --controllers) the file's [[faults]] "
                        "act in every run in addition to each sample's fault (with "
                        "--fault-kinds none: they are the only faults); without [[faults]] a "
                        "run has only its sampled fault")
    add_reference_arguments(p)
    add_task_argument(p)


def arm_from_args(args):
    """(RobotSource, model, base scenario, gains) from :func:`add_arm_arguments`' options."""
    from ftc_pin._validation import names
    from ftc_pin.sim.scenario_file import load_scenario_file, read_scenario_file

    if args.paper:
        ignored = [opt for opt, value in (("--lock", args.lock), ("--ee", args.ee),
                                          ("--effort-limit", args.effort_limit))
                   if value is not None]
        if ignored:
            raise UsageError(f"{' and '.join(ignored)} cannot be used with --paper (the paper's arm "
                             "has no gripper, a fixed end-effector and u_m = 100 N·m); drop "
                             f"{'it' if len(ignored) == 1 else 'them'}, or use --urdf with the "
                             "paper's URDF to change them.")
    if args.scenario is not None:
        read_scenario_file(args.scenario)   # a missing or broken file fails before any loading
    reference = read_reference(args)
    task = checked_task(args)
    lock = None if args.lock is None else names("--lock", args.lock)
    if args.paper:
        source = RobotSource("paper")
    elif args.robot:
        source = RobotSource("example", args.robot, lock, args.ee)
    else:
        if not args.urdf.strip():
            raise UsageError("--urdf is empty; give the path of a URDF file.")
        source = RobotSource("urdf", args.urdf, lock, args.ee)   # None: the intake's rules
    model = source.load()
    T = float(args.duration)
    window = (min(2.0, 0.5 * T), T)
    if source.kind == "paper":
        from ftc_pin.presets.paper import PAPER_GAINS
        from ftc_pin.sim.scenario import paper_scenario

        scenario = paper_scenario(duration=T, dt=args.dt, metrics_window=window)
        gains = PAPER_GAINS
    else:
        from ftc_pin.presets.arms import default_gains, default_scenario

        scenario = default_scenario(model, duration=T, dt=args.dt, effort_limit=args.effort_limit,
                                    task=task)
        gains = default_gains(model, scenario)
        note_task(scenario, model, task)
    if args.scenario:
        scenario, gains = load_scenario_file(args.scenario, scenario, gains)
        scenario.check_joints(model)
    scenario = with_reference(scenario, reference, model)
    note_unreached(scenario)
    return source, model, scenario, gains


def file_faults(args) -> bool:
    """Whether the ``--scenario`` file sets ``faults``: then a campaign's runs keep them.

    A campaign samples one fault per run and drops the base scenario's faults (the arm's
    preset ones); faults the user wrote into the file are applied in every run in addition
    to the sampled one (:attr:`~ftc_pin.campaign.spec.CampaignSpec.keep_base_faults`).
    """
    from ftc_pin.sim.scenario_file import read_scenario_file

    return args.scenario is not None and "faults" in read_scenario_file(args.scenario)


def fixed_faults_note(scenario, args) -> None:
    """Print which of the file's faults act in every run (nothing when it sets none)."""
    if file_faults(args) and scenario.faults:
        listed = "; ".join(_fault_text(f) for f in scenario.faults)
        print(f"every run also carries the {len(scenario.faults)} fault(s) of {args.scenario}: "
              f"{listed}", flush=True)


def _fault_text(fault) -> str:
    from ftc_pin.plant.actuators import FAULT_KINDS

    kind = next((k for k, cls in FAULT_KINDS.items() if type(fault) is cls), type(fault).__name__)
    joints = "every joint" if fault.joints is None else ", ".join(fault.joints)
    return f"{kind} on {joints}, {fault.onset:g}-{fault.end:g} s"


def check_scheduler(address: str | None) -> None:
    """--scheduler: needs dask.distributed and an address such as tcp://HOST:PORT."""
    if address is None:
        return
    require_module("distributed", "--scheduler", "cluster")
    scheme, sep, rest = address.partition("://")
    host, colon, port = rest.rpartition(":")
    if not (sep and scheme in ("tcp", "tls", "inproc", "ws", "wss") and host and colon
            and port.isdigit()):
        raise UsageError(f"--scheduler must be a Dask scheduler address such as "
                         f"tcp://HOST:8786, got {address!r}.")


def cmd_campaign(args) -> int:
    """``ftc-pin campaign``: output folder, options and dependencies checked before any run."""
    from ftc_pin._outputs import OutputFolder
    from ftc_pin.campaign.run import CAMPAIGN_FILES
    from ftc_pin.control.recovery import check_accommodation

    check_plant_arguments(args)
    bags = bag_runs(args)
    # a campaign resumes in its own folder; a file there it did not write is refused
    from ftc_pin.report.folder import REPORT_FILE

    files = CAMPAIGN_FILES + (() if args.no_report else (REPORT_FILE,))
    folder = OutputFolder(args.out, command="campaign", names=files, resume=True,
                          folders=[name for _, name in bags])
    if args.parquet:
        require_module("pyarrow", "--parquet", "parquet")
    check_accommodation(args.accommodate, not args.no_diagnosis,
                        ("--accommodate", "--no-diagnosis"), UsageError)
    check_scheduler(args.scheduler)
    if args.workers > 1 and args.scheduler is None:
        from ftc_pin.campaign.executors import prestart_pool

        prestart_pool()         # a fork server (if the pool needs one) warms up while the arm loads
    source, model, scenario, gains = arm_from_args(args)
    check_run_memory(scenario, model, runs_held=args.workers)
    spec_kw: dict[str, Any] = {}
    if args.fault_kinds:
        spec_kw["fault_kinds"] = tuple(args.fault_kinds)
    if args.fault_magnitude:
        lo, hi = args.fault_magnitude
        if not lo <= hi:
            raise UsageError(f"--fault-magnitude LO HI needs LO <= HI, got {lo:g} {hi:g}.")
        spec_kw["fault_magnitude"] = tuple(args.fault_magnitude)
    if args.payloads is not None:
        spec_kw["payloads"] = tuple(args.payloads)
    if args.initial_error is not None:
        spec_kw["initial_error"] = args.initial_error
    if file_faults(args):       # the user's faults act in every run (file_faults)
        spec_kw["keep_base_faults"] = True
    spec = CampaignSpec(fault_joints=args.fault_joints, **spec_kw)
    campaign = Campaign.create(source, scenario=scenario, gains=gains, spec=spec,
                               controllers=tuple(dict.fromkeys(
                                   n for names in args.controllers for n in names)),
                               runs=args.runs, seed=args.seed,
                               mujoco=mujoco_options_from_args(args),
                               batch_size=args.batch_size, accommodate=args.accommodate,
                               diagnose=not args.no_diagnosis,
                               implicit_fractional=fractional_choice(args))
    campaign.check_plants()     # MuJoCo refuses the arm: one line (exit 2), before any run
    where = (f"Dask scheduler {args.scheduler}" if args.scheduler
             else f"{args.workers} local worker processes" if args.workers > 1
             else "this process")
    print(f"campaign: {model.name}, {campaign.runs} samples × {len(campaign.controllers)} "
          f"controllers, {scenario.duration:g} s each, seed {campaign.seed}, on {where} "
          f"-> {args.out}/runs.csv", flush=True)
    fixed_faults_note(scenario, args)
    with folder:
        result = run_campaign(campaign, folder.path, workers=args.workers,
                              scheduler=args.scheduler, progress=not args.quiet,
                              parquet=args.parquet, plots=not args.no_plots,
                              league_command="ftc-pin " + " ".join(sys.argv[1:]))
        if bags:
            write_sample_bags(campaign, bags, model, folder.path)
        page = campaign_page(result, folder.path, campaign) if not args.no_report else None
    print(summary_text(result.rows, campaign.controllers))
    print(fault_summary_text(result.rows, campaign.controllers))
    failed = [r for r in result.rows if r["status"] == "error"]
    if result.rows and len(failed) == len(result.rows):
        raise RunFailed(f"campaign: all {len(failed)} runs failed before simulating anything "
                        f"(status error; the first: {failed[0].get('error') or '?'}); see the "
                        f"'error' column of {result.table}, fix the cause and run again.")
    print(f"{result.new_runs} runs in {result.wall_time:.2f} s "
          f"({result.runs_per_second():.2f} runs/s); table: {result.table}")
    if page is not None:
        print(f"report: {page}")
    if failed:
        logger.warning("%d of %d runs failed before simulating (status error; the first: %s); "
                       "see the 'error' column of %s", len(failed), len(result.rows),
                       failed[0].get("error") or "?", result.table)
    degenerate = [r for r in result.rows if r["status"] == "degenerate"]
    if degenerate:
        first = degenerate[0]
        logger.warning("%d of %d runs are degenerate: finished but no evidence about the "
                       "controller (the first: %s, %s); they are scored as they ran and counted "
                       "apart; see the 'status' and 'error' columns of %s", len(degenerate),
                       len(result.rows), first["controller"], first.get("error") or "?",
                       result.table)
    if not result.complete:
        for line in result.errors:
            print(f"  task failed: {line}", file=sys.stderr)
        raise RunFailed(f"campaign incomplete: unfinished samples {result.unfinished}; run the "
                        "same command again to resume.")
    return 0


def campaign_page(result, out, campaign):
    """The folder's report page, once the campaign is complete (None before: nothing to show)."""
    from ftc_pin.cli.report import write_page

    if not result.complete or not result.rows:
        return None
    return write_page(out, {"campaign": campaign.describe(),
                            "fingerprint": campaign.fingerprint()})


def sample_ids(text: str) -> tuple[int, ...]:
    """--bag-runs IDS: sample ids separated by commas ("0,7")."""
    import argparse

    try:
        ids = tuple(int(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"sample ids are whole numbers separated by commas "
                                         f"(e.g. 0,7), got {text!r}") from None
    if any(i < 0 for i in ids):
        raise argparse.ArgumentTypeError(f"sample ids are 0 or more, got {text!r}")
    return tuple(dict.fromkeys(ids))


sample_ids.__name__ = "sample ids"


def bag_runs(args) -> list[tuple[int, str]]:
    """(sample id, bag folder name) per --bag-runs sample and controller, checked before any run."""
    if not args.bag_runs:
        return []
    from ftc_pin.sim.bag import require_bag_writer

    outside = [i for i in args.bag_runs if i >= args.runs]
    if outside:
        raise UsageError(f"--bag-runs {outside[0]} is not a sample of --runs {args.runs} "
                         f"(ids 0..{args.runs - 1}); choose ids below {args.runs}.")
    require_bag_writer()
    kinds = dict.fromkeys(n for names in args.controllers for n in names)
    return [(i, sample_bag_name(i, kind)) for i in args.bag_runs for kind in kinds]


def sample_bag_name(sample: int, controller: str) -> str:
    """The bag folder of one campaign run: ``sample<ID>_<controller>_bag``."""
    from ftc_pin.sim.bag import bag_name

    return f"sample{sample}_{bag_name(controller)}"


def write_sample_bags(campaign, bags, model, out) -> None:
    """--bag-runs: the chosen samples simulated again, each controller's run a ROS 2 bag."""
    from ftc_pin.provenance import write_provenance
    from ftc_pin.sim.bag import write_bag

    written, count = [], 0
    for i in dict.fromkeys(i for i, _ in bags):
        for kind, result in campaign.sample_results(i).items():
            bag = write_bag(result, out / sample_bag_name(i, kind), model=model)
            written += sorted(p for p in bag.rglob("*") if p.is_file())
            count += 1
    if written:
        write_provenance(out, written, settings={
            "bag_runs": sorted({i for i, _ in bags}), "campaign": campaign.describe(),
            "fingerprint": campaign.fingerprint(),
            "bag": "rosbag2 (MCAP, ROS 2 Humble types): docs/design.md §13"})
        print(f"wrote {count} ROS 2 bags: {out}/sample<ID>_<controller>_bag/")


def register(sub) -> None:
    """The ``ftc-pin campaign`` sub-command."""
    p = sub.add_parser("campaign", help="fault campaign: sampled faults, payloads, forces; "
                                        "one CSV row per run")
    add_arm_arguments(p)
    add_plant_arguments(p)
    p.add_argument("--runs", type=bounded_int("runs", 1, MAX_RUNS), required=True, metavar="N",
                   help=f"number of sampled scenarios, 1 .. {MAX_RUNS} (each run with every "
                        "--controllers)")
    p.add_argument("--seed", type=seed_int, default=0, metavar="S",
                   help="sampling seed (0 .. 2^32-1, default 0)")
    p.add_argument("--workers", type=workers_int, default=1, metavar="K",
                   help=f"local worker processes (1 .. {max_workers()}, default 1)")
    p.add_argument("--scheduler", metavar="ADDR", help="Dask scheduler, e.g. tcp://HOST:8786")
    p.add_argument("--out", default="out/campaign", metavar="DIR",
                   help="output folder (an existing one of the same campaign is resumed)")
    p.add_argument("--controllers", nargs="+", type=controller_list, default=[PAPER_CONTROLLERS],
                   metavar="NAMES",
                   help="controllers run on every sample: 'all' (" + ", ".join(controller_names())
                        + ") or names, separated by spaces or commas (default the paper's "
                        "three); with "
                        "ftbceso and another, the campaign also writes a league table "
                        "(league.md, league.json, league.png)")
    p.add_argument("--batch-size", type=positive_int, default=8, metavar="B",
                   help="at most B samples per task sent to a worker (default 8; the last "
                        "tasks are smaller, so that no worker waits long for another)")
    p.add_argument("--fault-kinds", nargs="+", choices=CAMPAIGN_FAULT_KINDS, default=None,
                   help="fault kinds sampled (default all)")
    p.add_argument("--fault-joints", choices=("one", "all", "mixed"), default="mixed",
                   help="which joints a fault hits: one, all, or mixed (all with probability "
                        "1/4; default)")
    p.add_argument("--fault-magnitude", nargs=2, type=finite_float, metavar=("LO", "HI"),
                   default=None, help="range of the sampled fault magnitude")
    p.add_argument("--payloads", nargs="*", type=nonnegative_float, metavar="KG", default=None,
                   help="payload masses to choose from (default 0, ½, 1 × rated)")
    p.add_argument("--initial-error", type=nonnegative_float, metavar="RAD", default=None,
                   help="half-width of the initial-error perturbation (default 0.05 rad)")
    p.add_argument("--no-report", action="store_true", help=NO_REPORT_HELP)
    p.add_argument("--parquet", action="store_true", help="also write runs.parquet (pyarrow)")
    p.add_argument("--bag-runs", type=sample_ids, default=None, metavar="IDS",
                   help="also write these samples' runs (ids separated by commas, e.g. 0,7) as "
                        "ROS 2 bags, sample<ID>_<controller>_bag/ (simulated again after the "
                        "campaign; docs/design.md §13)")
    p.add_argument("--accommodate", action="store_true",
                   help="every controller acts on the fault diagnoser's findings (scaled "
                        "effectiveness, lost joints out of the model; docs/recovery.md §7); "
                        "FTBCESO's fractional term implicit (§8)")
    add_fractional(p)
    p.add_argument("--no-diagnosis", action="store_true",
                   help="leave the fault diagnoser out (its per-step cost saved; the diag_* "
                        "columns stay empty); not with --accommodate")
    p.add_argument("--no-plots", action="store_true",
                   help="skip the campaign's summary figures")
    p.set_defaults(func=cmd_campaign)
