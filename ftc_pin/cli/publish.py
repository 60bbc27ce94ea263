"""``ftc-pin publish SRC DST``: copy a result file into a published folder with its provenance record."""

from __future__ import annotations

from pathlib import Path

from ftc_pin.provenance import publish


def cmd_publish(args) -> int:
    """Copy SRC to DST and SRC's provenance record with it.

    A file without a record is refused, and so is a DST that already holds a file: one this
    command published before is replaced with ``--force``, any other never (exit 2, one line).
    """
    from ftc_pin._outputs import OutputFolder

    dst = Path(args.dst)
    with OutputFolder(dst.parent, command="publish", names=(dst.name,), force=args.force,
                      option="DST"):
        print(f"published {publish(args.src, dst)}")
    return 0


def register(sub) -> None:
    """The ``ftc-pin publish`` sub-command."""
    p = sub.add_parser("publish", help="copy a result file to DST with its provenance record "
                                       "(a file without one is refused)")
    p.add_argument("src", metavar="SRC", help="a file an ftc_pin command wrote")
    p.add_argument("dst", metavar="DST", help="where to publish it (e.g. under results/); a file "
                                              "already there is replaced only with --force, and "
                                              "only if ftc-pin publish wrote it")
    p.add_argument("--force", action="store_true",
                   help="replace the file ftc-pin publish wrote at DST before (any other file "
                        "there is never replaced)")
    p.set_defaults(func=cmd_publish)
