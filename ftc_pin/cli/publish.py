"""``ftc-pin publish SRC DST``: copy a result file into a published folder with its provenance record."""

from __future__ import annotations

from ftc_pin.provenance import publish


def cmd_publish(args) -> int:
    """Copy SRC to DST and SRC's provenance record with it; a file without one is refused."""
    print(f"published {publish(args.src, args.dst)}")
    return 0


def register(sub) -> None:
    """The ``ftc-pin publish`` sub-command."""
    p = sub.add_parser("publish", help="copy a result file to DST with its provenance record "
                                       "(a file without one is refused)")
    p.add_argument("src", metavar="SRC", help="a file an ftc_pin command wrote")
    p.add_argument("dst", metavar="DST", help="where to publish it (e.g. under results/)")
    p.set_defaults(func=cmd_publish)
