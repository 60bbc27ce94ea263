"""``ftc-pin report DIR``: the static HTML page of a campaign's or a simulate run's folder."""

from __future__ import annotations

from pathlib import Path

#: the option that turns the page off, on the commands that write one at their end
NO_REPORT_HELP = ("do not write DIR/report.html (the page of this folder: ftc-pin report DIR "
                  "writes it later)")


def write_page(out: Path, settings: dict) -> Path | None:
    """The page of the folder ``out`` a command just wrote, with its provenance record.

    Called inside the command's :class:`~ftc_pin._outputs.OutputFolder`, which declared
    ``report.html`` before any work. A page that cannot be made (a file of the folder edited
    meanwhile) is one warning line and None: the command's results and exit code stand.
    """
    import logging

    from ftc_pin.exceptions import FtcPinError
    from ftc_pin.provenance import write_provenance
    from ftc_pin.report import write_report

    try:
        page = write_report(out)
    except FtcPinError as exc:     # the results stand: the page is said missing, in one line
        logging.getLogger("ftc_pin").warning("no report page: %s (the results are written; "
                                             "ftc-pin report %s tries again)", exc, out)
        return None
    write_provenance(out, [page], settings={"law": "the folder's (its other records)", **settings,
                                            "page": "ftc-pin report (design.md §12)"})
    return page


def cmd_report(args) -> int:
    """Write DIR/report.html (or --out FILE); a page this command wrote is replaced with --force."""
    from ftc_pin._outputs import OutputFolder
    from ftc_pin.report import REPORT_FILE, write_report
    from ftc_pin.report.folder import result_folder

    target = Path(args.out) if args.out else result_folder(args.dir) / REPORT_FILE
    from ftc_pin.provenance import project_path, write_provenance

    with OutputFolder(target.parent, command="report", names=(target.name,), force=args.force,
                      option="--out"):
        page = write_report(args.dir, out=target)
        write_provenance(target.parent, [page], settings={
            "law": "the reported folder's (its own records)", "of": project_path(args.dir),
            "page": "ftc-pin report (design.md §12)"})
    print(f"report: {page}")
    return 0


def register(sub) -> None:
    """The ``ftc-pin report`` sub-command."""
    p = sub.add_parser("report", help="one static HTML page for a campaign's or a simulate "
                                      "run's folder: league with intervals, figures, runs")
    p.add_argument("dir", metavar="DIR", help="the --out folder of ftc-pin campaign or simulate")
    p.add_argument("--out", metavar="FILE", default=None,
                   help="where to write the page (default DIR/report.html)")
    p.add_argument("--force", action="store_true",
                   help="replace a page ftc-pin report wrote there before (any other file "
                        "is never replaced)")
    p.set_defaults(func=cmd_report)
