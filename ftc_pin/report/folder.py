"""What a result folder holds, read back and verified, for a report page.

Three kinds of folder are read: a **campaign** (``runs.csv``, ``league.json``, ``campaign.json``
and its figures), a **simulate** run (``metrics.json`` and its figures) and a **survey**
(``ftc-pin survey``'s tables, ``STEM.csv``: one row per arm, with its source and status). Every file the page
shows must be vouched for by the folder's manifest as ftc_pin wrote it
(:func:`ftc_pin._outputs.unchanged_since_written`): a file edited by hand, or one ftc_pin never
wrote, is refused in one line naming it, so no number on the page is one the run did not make.
"""

from __future__ import annotations

import base64
import csv
import json
from dataclasses import dataclass
from pathlib import Path

from ftc_pin._outputs import unchanged_since_written
from ftc_pin.campaign.table import read_table
from ftc_pin.exceptions import ResultFileError
from ftc_pin.provenance import PROVENANCE_FILE, project_command, read_provenance, record_for

#: the page's own file, in the folder it reports on
REPORT_FILE = "report.html"
CAMPAIGN, SIMULATE, SURVEY = "campaign", "simulate", "survey"
#: the columns that make a CSV a survey's table (one row per arm)
SURVEY_COLUMNS = ("arm", "source", "status")


@dataclass(frozen=True)
class Figure:
    """A PNG of the folder, inlined: its file name, ``data:`` URI and the command that made it.

    The command is the provenance record's naming the file, so a figure an earlier run left
    in the folder is shown as such.
    """

    name: str
    data_uri: str
    command: str


@dataclass(frozen=True)
class ResultFolder:
    """A result folder as the page shows it.

    Attributes:
        path: the folder.
        kind: CAMPAIGN or SIMULATE.
        title: one line naming what ran.
        command: the command that wrote the folder, as typed (from its provenance record).
        records: the folder's provenance records (``provenance.json``).
        figures: its PNGs, in name order.
        league: a campaign's ``league.json`` (``{"league": {...}, "command", "title"}``), or {}
            (a campaign of one controller, or without FTBCESO, has none).
        rows: a campaign's runs (``read_table``), or ().
        campaign: a campaign's ``campaign.json`` ``campaign`` table, or {}.
        metrics: a simulate run's ``metrics.json``, or {}.
        tables: a survey's tables: (file name, header, rows as lists of strings) each.
        links: (label, relative href) of the folder's other outputs to open beside the page:
            the 3-D replay (``replay.html``, vouched for by the manifest) and ROS 2 bag folders.
    """

    path: Path
    kind: str
    title: str
    command: str
    records: tuple
    figures: tuple[Figure, ...]
    league: dict
    rows: tuple
    campaign: dict
    metrics: dict
    tables: tuple = ()
    links: tuple = ()


def verified(path: Path) -> Path:
    """``path``, when a manifest vouches that ftc_pin wrote it as it is now."""
    command, why_not = unchanged_since_written(path, grown=False)
    if command is None:
        raise ResultFileError(f"{why_not}; the report shows only what ftc_pin wrote: regenerate "
                              f"the folder (or move the edited file away).")
    return path


def _json(path: Path) -> dict:
    verified(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ResultFileError(f"{path} is not JSON ftc_pin can read ({exc}); regenerate the "
                              "folder.") from exc
    if not isinstance(data, dict):
        raise ResultFileError(f"{path} is not the table ftc_pin writes; regenerate the folder.")
    return data


def _figures(folder: Path) -> tuple[Figure, ...]:
    out = []
    for png in sorted(folder.glob("*.png")):
        data = verified(png).read_bytes()
        out.append(Figure(png.name, "data:image/png;base64," + base64.b64encode(data).decode(),
                          _command(png)))
    return tuple(out)


def _command(path: Path) -> str:
    """The command of the record naming ``path`` (each file is in one record; "" in none).

    As a published result shows it (:func:`~ftc_pin.provenance.project_command`): the record
    keeps the command as the machine ran it, the page names no folder of that machine.
    """
    rec = record_for(path)
    return project_command(str(rec.get("command", ""))) if rec else ""


def _links(folder: Path) -> tuple:
    """The replay page and the bag folders of ``folder`` (module docstring of ResultFolder)."""
    out = []
    replay = folder / "replay.html"
    if replay.is_file():
        verified(replay)
        out.append(("the run in 3-D (meshcat, offline)", "replay.html"))
    for bag in sorted(p for p in folder.glob("*_bag") if p.is_dir()):
        out.append((f"ROS 2 bag of {bag.name.removesuffix('_bag')} (Foxglove, PlotJuggler)",
                    f"{bag.name}/"))
    return tuple(out)


def result_folder(path) -> Path:
    """``path`` as a folder to report on (the input, checked before the page's output path)."""
    folder = Path(path)
    if not folder.is_dir():
        raise ResultFileError(f"{folder} is not a folder; give the --out folder of an "
                              "ftc-pin campaign or simulate.")
    return folder


def read_folder(path) -> ResultFolder:
    """The result folder at ``path`` (a campaign's ``--out`` or a simulate's ``--out``).

    Raises:
        ResultFileError: not a folder, neither kind, or a file in it not vouched for.
    """
    folder = result_folder(path)
    records = read_provenance(folder)
    if (folder / "runs.csv").is_file():
        # no league.json: the campaign ran one controller, or not FTBCESO (campaign/run.py)
        league = _json(folder / "league.json") if (folder / "league.json").exists() else {}
        campaign = _json(folder / "campaign.json").get("campaign", {})
        rows = tuple(read_table(verified(folder / "runs.csv")))
        command = str(league.get("command") or _command(folder / "runs.csv"))
        title = str(league.get("title") or f"campaign: {len({r['sample'] for r in rows})} "
                                           f"samples × {', '.join(campaign.get('controllers', []))}")
        return ResultFolder(folder, CAMPAIGN, title, command,
                            tuple(records), _figures(folder), league, rows,
                            campaign if isinstance(campaign, dict) else {}, {},
                            links=_links(folder))
    if (folder / "metrics.json").is_file():
        metrics = _json(folder / "metrics.json")
        names = ", ".join(metrics.get("controllers", {}))
        title = f"{metrics.get('robot', folder.name)}: {names} for {metrics.get('duration')} s"
        return ResultFolder(folder, SIMULATE, title, _command(folder / "metrics.json"),
                            tuple(records), _figures(folder), {}, (), {}, metrics,
                            links=_links(folder))
    tables = survey_tables(folder)
    if tables:
        arms = sum(len(rows) for _, _, rows in tables)
        title = f"survey: {arms} rows in {', '.join(name for name, _, _ in tables)}"
        return ResultFolder(folder, SURVEY, title, _command(folder / tables[0][0]),
                            tuple(records), _figures(folder), {}, (), {}, {}, tables)
    raise ResultFileError(f"{folder} holds neither runs.csv (a campaign), metrics.json (a "
                          f"simulate run) nor a survey's table; give the --out folder of one of "
                          f"those commands (its {PROVENANCE_FILE} names what wrote it).")


def survey_tables(folder: Path) -> tuple:
    """The folder's survey tables: each CSV whose header has :data:`SURVEY_COLUMNS`, verified."""
    out = []
    for path in sorted(folder.glob("*.csv")):
        try:
            with path.open(newline="", encoding="utf-8") as fh:
                rows = list(csv.reader(fh))
        except (OSError, UnicodeDecodeError, csv.Error):
            continue                     # not a table of ftc_pin's: not this kind
        if not rows or not all(c in rows[0] for c in SURVEY_COLUMNS):
            continue
        verified(path)
        out.append((path.name, tuple(rows[0]), tuple(tuple(r) for r in rows[1:])))
    return tuple(out)
