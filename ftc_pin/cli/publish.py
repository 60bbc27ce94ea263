"""``ftc-pin publish SRC DST``: copy a result file into a published folder with its provenance record."""

from __future__ import annotations

from ftc_pin.provenance import PROVENANCE_FILE, publish, publish_target


def cmd_publish(args) -> int:
    """Copy SRC to DST (DST/SRC's name for a folder) and SRC's provenance record with it.

    Everything is checked before anything is copied (exit 2, one line): a SRC without a
    record, or changed since ftc_pin wrote it, is refused, and so is a DST (or its folder's
    provenance.json) that already holds a file: one this command published before is
    replaced with ``--force``, any other never. Prints the published file's path.
    """
    from ftc_pin._outputs import OutputFolder

    dst = publish_target(args.src, args.dst)
    with OutputFolder(dst.parent, command="publish", names=(dst.name, PROVENANCE_FILE),
                      force=args.force, option="DST"):
        published = publish(args.src, dst)
    print(f"published {published} (from {args.src}; its record in "
          f"{published.parent / PROVENANCE_FILE})")
    return 0


def register(sub) -> None:
    """The ``ftc-pin publish`` sub-command."""
    p = sub.add_parser("publish", help="copy a result file to DST with its provenance record "
                                       "(a file without one is refused)")
    p.add_argument("src", metavar="SRC", help="a file an ftc_pin command wrote")
    p.add_argument("dst", metavar="DST", help="where to publish it (e.g. results/x.png, or a folder "
                                              "results/: the same name there); a file "
                                              "already there is replaced only with --force, and "
                                              "only if ftc-pin publish wrote it")
    p.add_argument("--force", action="store_true",
                   help="replace the file ftc-pin publish wrote at DST before (any other file "
                        "there is never replaced)")
    p.set_defaults(func=cmd_publish)
