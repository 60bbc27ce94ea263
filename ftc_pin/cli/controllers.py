"""``ftc-pin controllers``: every controller ftc_pin can run — built-in, plugin, file or module."""

from __future__ import annotations

import json


def controller_rows(extra=()) -> list[dict]:
    """One row per registered controller: name, family, compiled, origin, summary, tunable.

    ``compiled`` is read off the law built for the paper's arm (True: a numba kernel, the
    compiled engine's kind; False: plain Python, run by the Python engine; None: the builder
    failed on that arm, its error in ``note``). ``extra``: specs to load first (FILE.py:NAME).
    """
    from ftc_pin.control.port import is_compiled
    from ftc_pin.control.registry import controller_entry, controller_names, parse_controller
    from ftc_pin.presets.paper import PAPER_GAINS, paper_robot

    for spec in extra:
        parse_controller(spec)
    arm = paper_robot()
    rows = []
    for name in controller_names():
        entry = controller_entry(name)
        row = {"name": name, "family": entry.family, "compiled": None, "origin": entry.origin,
               "summary": entry.summary, "tunable": entry.tuning_space is not None, "note": ""}
        try:
            law = entry.build(arm, PAPER_GAINS, None)
            row["compiled"] = is_compiled(type(law.law_params))
        except Exception as exc:  # noqa: BLE001 - a plugin's builder: said in its row, the rest listed
            row["note"] = " ".join(str(exc).split()) or type(exc).__name__
        rows.append(row)
    return rows


def cmd_controllers(args) -> int:
    """Print the table (or JSON with --json)."""
    rows = controller_rows(args.load or ())
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    kind = {True: "compiled", False: "python", None: "?"}
    width = max(len(r["name"]) for r in rows)
    print(f"{'name':<{width}}  {'family':<9} {'kernel':<9} {'tune':<5} origin / summary")
    for r in rows:
        print(f"{r['name']:<{width}}  {r['family']:<9} {kind[r['compiled']]:<9} "
              f"{'yes' if r['tunable'] else 'no':<5} {r['origin']}: {r['summary']}"
              + (f" [{r['note']}]" if r["note"] else ""))
    return 0


def register(sub) -> None:
    """The ``ftc-pin controllers`` sub-command."""
    p = sub.add_parser("controllers",
                       help="list every controller: the built-in laws, installed plugins' "
                            "(entry-point group ftc_pin.controllers) and --load FILE.py:NAME")
    p.add_argument("--load", nargs="+", metavar="SPEC", default=None,
                   help="also load these (path/to/file.py:NAME or package.module:NAME)")
    p.add_argument("--json", action="store_true", help="print JSON rows instead of a table")
    p.set_defaults(func=cmd_controllers)
