"""``ftc-pin survey``: the default scenario on many arms, one table (CSV, Markdown) and a figure."""

from __future__ import annotations

import sys

from ftc_pin.exceptions import EXIT_RUN_FAILED


def cmd_survey(args) -> int:
    """Run the survey and write ``--out``/STEM.{csv,md,png} (``--name``, default survey) and provenance.json.

    Exit 0 when every arm that was loaded is "ok" (files refused at load, e.g.
    kinematics-only URDFs, are rows that say why), 1 when an arm that ran
    diverged, left the funnel or did not beat BC, or, with ``--plant mujoco``, did not run
    on MuJoCo (not imported, or diverged there).
    """
    from ftc_pin._outputs import OutputFolder
    from ftc_pin.cli.args import checked_task
    from ftc_pin.cli.report import write_page
    from ftc_pin.experiments.survey import (
        default_corpus,
        markdown,
        not_on_mujoco,
        parse_entries,
        survey,
        survey_files,
        write_table,
    )
    from ftc_pin.report import REPORT_FILE

    task = checked_task(args)
    names = survey_files(args.name) + (() if args.no_report else (REPORT_FILE,))
    folder = OutputFolder(args.out, command="survey", names=names, force=args.force)
    entries = parse_entries(args.arms) if args.arms else default_corpus()
    if args.limit:
        entries = entries[:args.limit]

    def progress(i, n, label):
        if not args.quiet:
            print(f"[{i + 1}/{n}] {label}", file=sys.stderr, flush=True)

    from ftc_pin.cli.args import mujoco_options_from_args

    mujoco = mujoco_options_from_args(args)
    controllers = tuple(dict.fromkeys(n for names in args.controllers for n in names))
    for needed in ("bc", "ftbceso"):
        if needed not in controllers:
            controllers = (needed, *controllers) if needed == "bc" else (*controllers, needed)
    on_mujoco = args.mujoco_controllers
    if on_mujoco != "ftbceso" and mujoco is None:
        from ftc_pin.exceptions import InvalidParameter

        raise InvalidParameter(f"--mujoco-controllers {on_mujoco} needs --plant mujoco (it says "
                               "which controllers run on the MuJoCo plant).")
    rows = survey(entries, duration=args.duration, engine=args.engine, progress=progress,
                  controllers=controllers, mujoco=mujoco, on_mujoco=on_mujoco, task=task)
    settings = {"duration": args.duration, "engine": args.engine, "task": task,
                "limit": args.limit, "controllers": list(controllers),
                "plant": ("mujoco " + str(mujoco.as_dict())
                          if mujoco is not None else "pinocchio only"),
                "on_mujoco": on_mujoco if mujoco is not None else None,
                "arms": [e.label for e in entries]}
    with folder:
        paths = write_table(rows, folder.path, stem=args.name, settings=settings)
        page = None if args.no_report else write_page(folder.path, settings)
    print(markdown(rows), end="")
    ok = sum(r["status"] == "ok" for r in rows)
    refused = sum(str(r["status"]).startswith("refused") for r in rows)
    loaded = len(rows) - refused
    off = [str(r["arm"]) for r in rows if not_on_mujoco(r)]
    print(f"{ok}/{loaded} arms ok{' (on Pinocchio and MuJoCo)' if mujoco is not None else ''}, "
          f"{refused} refused at load"
          + (f", {len(off)} not imported by MuJoCo (not run on it)" if mujoco is not None else "")
          + f"; wrote {paths['csv']}, {paths['md']} and {paths['png']}")
    if page is not None:
        print(f"report: {page}")
    if ok + refused == len(rows):
        return 0
    print(f"ftc-pin: {_failure_line(rows, loaded, off)}; see {paths['md']}", file=sys.stderr)
    return EXIT_RUN_FAILED


def _failure_line(rows, loaded: int, off: list) -> str:
    """What went wrong in a survey that is not all ok: MuJoCo's refusals, then the rest."""
    from ftc_pin.experiments.survey import not_on_mujoco

    def listed(names):
        return ", ".join(names[:5]) + (" ..." if len(names) > 5 else "")

    if off and len(off) == loaded:
        first = next(r for r in rows if not_on_mujoco(r))
        reason = str(first["mujoco_status"]).removeprefix("not imported: ").rstrip(".")
        return (f"none of the {loaded} arms ran on the MuJoCo plant asked for (--plant mujoco): "
                f"MuJoCo imported none of them ({listed(off)}; the first: {reason}); fix the "
                "URDF, or drop --plant mujoco to survey on Pinocchio alone")
    failed = [str(r["arm"]) for r in rows if str(r["status"]).startswith("error")]
    bad = [str(r["arm"]) for r in rows if r["status"] != "ok"
           and not str(r["status"]).startswith(("refused", "error")) and not not_on_mujoco(r)]
    parts = [f"{len(bad)} of {loaded} arms diverged, were degenerate, left the funnel or "
             "did not beat BC "
             f"({listed(bad)})"] if bad else []
    if failed:
        parts.append(f"{len(failed)} of {loaded} could not run the scenario or task (an "
                     f"'error: …' row says why: {listed(failed)})")
    if off:
        parts.append(f"{len(off)} of {loaded} did not run on the MuJoCo plant asked for "
                     f"(not imported: {listed(off)})")
    return "; ".join(parts)


def register(sub) -> None:
    """Add ``survey`` to the sub-command parser ``sub``."""
    from ftc_pin.cli.args import (
        add_force,
        add_plant_arguments,
        add_task_argument,
        controller_list,
        nonnegative_int,
        positive_float,
    )
    from ftc_pin.cli.report import NO_REPORT_HELP
    from ftc_pin.control.backstepping import PAPER_CONTROLLERS

    p = sub.add_parser("survey", help="run the default scenario on many URDFs and tabulate",
                       description="Exit 0 when every loaded arm is ok, 1 when one diverged, left "
                                   "the funnel or did not beat BC, or did not run on the plant "
                                   "asked for (--plant mujoco: MuJoCo did not import it, or it "
                                   "diverged there); refused files are table rows.")
    p.add_argument("arms", nargs="*", metavar="ARM",
                   help="URDF paths or example-robot-data names (default: the built-in corpus of "
                        "real descriptions from example-robot-data and the survey extra's "
                        "packages: pip install 'ftc-pin[survey]')")
    add_task_argument(p)
    p.add_argument("--no-report", action="store_true", help=NO_REPORT_HELP)
    p.add_argument("--duration", type=positive_float, default=30.0,
                   help="simulated time per run [s]")
    p.add_argument("--limit", type=nonnegative_int, default=0,
                   help="only the first N arms (0: all)")
    p.add_argument("--out", default="out/survey", help="output folder")
    p.add_argument("--name", default="survey", metavar="STEM",
                   help="file names STEM.csv, STEM.md, STEM.png (default survey)")
    add_force(p)
    p.add_argument("--engine", choices=["auto", "compiled", "python"], default="auto",
                   help="simulation loop (default: compiled where possible)")
    p.add_argument("--controllers", nargs="+", type=controller_list, default=[PAPER_CONTROLLERS],
                   metavar="NAMES", help="controllers run on every arm: 'all' or names "
                                         "(default the paper's three; BC and FTBCESO always)")
    p.add_argument("--mujoco-controllers", choices=["ftbceso", "best", "all"], default="ftbceso",
                   help="with --plant mujoco, which controllers run on MuJoCo too: FTBCESO "
                        "(default), 'best' (BC, FTBCESO and the arm's best baseline on "
                        "Pinocchio) or 'all' (every controller of --controllers)")
    add_plant_arguments(p)
    # -q/--quiet (no per-arm progress lines) is the global option, given before or after
    p.set_defaults(func=cmd_survey)
