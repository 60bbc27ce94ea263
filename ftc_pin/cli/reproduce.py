"""``ftc-pin reproduce``: Table 3 and Figures 4–8 of the paper, under the paper's law.

Table 3, the ratios, Figs. 4–8 and the snapshots are ``Recovery.strict()`` (the law as the
paper prints it) with the shipped gains; ftc_pin's default law (every recovery mechanism)
is the extension table below it (``--no-extension`` skips its three runs). ``--strict`` is
accepted and changes nothing: the paper's law is the default.
"""

from __future__ import annotations

from ftc_pin.cli.progress import Progress
from ftc_pin.control.backstepping import PAPER_CONTROLLERS
from ftc_pin.experiments.reproduce import reproduce, table3_text


def cmd_reproduce(args) -> int:
    """``ftc-pin reproduce``: the output folder is checked before the 30 s runs start."""
    from ftc_pin._outputs import OutputFolder
    from ftc_pin.experiments.reproduce import REPRODUCE_FILES, SNAPSHOT_PATTERNS

    folder = OutputFolder(args.out, command="reproduce", names=REPRODUCE_FILES,
                          patterns=SNAPSHOT_PATTERNS, force=args.force, require_empty=True)
    out = folder.path
    print(f"Reproducing the paper's Section IV (BC, BCESO, FTBCESO; 30 s at 1 ms, ODE3) under the "
          f"paper's law into {out}/", flush=True)
    with folder:
        summary = reproduce(out, progress=None if args.quiet else Progress(),
                            snapshots=args.snapshots, engine=args.engine, extension=args.extension)
    print(table3_text(summary))
    print(f"wrote metrics.json, {', '.join(k + '.npz' for k in PAPER_CONTROLLERS)}, fig4-8.png, "
          f"REPORT.md ({summary['wall_time_s']:.1f} s of simulation)")
    if summary.get("snapshots"):
        print(f"wrote snapshots.png (key moments), snapshots/*.png and replay.html into {out}/"
              if "skipped" not in summary["snapshots"] else
              "pose snapshots skipped (no headless Chromium); replay.html written — see REPORT.md")
    return 0


def register(sub) -> None:
    """The ``ftc-pin reproduce`` sub-command."""
    from ftc_pin.cli.args import add_force

    p = sub.add_parser("reproduce", help="regenerate the paper's Table 3 and Figures 4-8")
    p.add_argument("--out", default="out/paper", metavar="DIR",
                   help="output folder (default out/paper; must be empty, or --force)")
    add_force(p)
    p.add_argument("--no-snapshots", dest="snapshots", action="store_false",
                   help="skip the pose snapshots, contact sheet and replay.html")
    p.add_argument("--strict", action="store_true",
                   help="accepted for old scripts: Table 3 is the paper's literal law "
                        "(Recovery.strict()) by default now")
    p.add_argument("--no-extension", dest="extension", action="store_false",
                   help="skip the extension table (ftc_pin's default law with every recovery "
                        "mechanism: three more 30 s runs)")
    p.add_argument("--engine", choices=["auto", "compiled", "python"], default="auto",
                   help="simulation loop: compiled where possible (default), or Python")
    p.set_defaults(func=cmd_reproduce)
