"""Where a result file came from: the command, its settings, ftc_pin's version and git commit.

Every writer of a result (``ftc-pin reproduce``, ``study``, ``survey``,
``campaign``) calls :func:`write_provenance` for the files it wrote: the folder
gets one ``provenance.json`` holding a list of records, each naming the files it
covers, so a folder written by several commands (``results/survey``: the
survey and example-robot-data's whole list) keeps one record per command. A file
copied out of its folder (a campaign's ``envelope.png`` into ``docs/figures``)
takes its record along (:func:`publish`). ``tests/test_provenance.py`` fails when
a committed result file has no record.

A record::

    {"files": ["survey.csv", ...], "command": "ftc-pin survey --out results/survey",
     "settings": {...}, "ftc_pin_version": "0.1.0", "git_commit": "<40 hex>" | null,
     "git_dirty": false | true | null, "created_utc": "2026-12-17T06:00:00Z",
     "python": "3.11.2", "note": "..." (optional)}

``git_commit`` is the commit of the source tree ftc_pin was imported from (null
outside a git checkout, e.g. an installed wheel); ``git_dirty`` says whether that
tree had uncommitted changes to tracked files outside the output folder when the file was
written.
"""

from __future__ import annotations

import datetime as _dt
import json
import logging
import platform
import shlex
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Iterable

logger = logging.getLogger(__name__)

#: The file name of a folder's provenance records.
PROVENANCE_FILE = "provenance.json"

#: The keys every record has (the test checks them).
REQUIRED_KEYS = ("files", "command", "settings", "ftc_pin_version", "git_commit", "git_dirty",
                 "created_utc")

_SOURCE_ROOT = Path(__file__).resolve().parents[1]


def ftc_pin_version() -> str:
    """ftc_pin's version: the installed distribution's, else pyproject.toml's, else "unknown"."""
    from importlib import metadata

    pyproject = _SOURCE_ROOT / "pyproject.toml"
    if pyproject.is_file():       # a source tree: its own version, not an older installed one
        for line in pyproject.read_text(encoding="utf-8").splitlines():
            if line.startswith("version"):
                return line.split("=", 1)[1].strip().strip('"')
    try:
        return metadata.version("ftc_pin")
    except metadata.PackageNotFoundError:
        return "unknown"


def _git(*args: str) -> str | None:
    try:
        proc = subprocess.run(["git", "-C", str(_SOURCE_ROOT), *args], capture_output=True,
                              text=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return proc.stdout if proc.returncode == 0 else None


def git_state(outputs=None) -> tuple[str | None, bool | None]:
    """(commit, dirty) of the source tree ftc_pin runs from; (None, None) outside a git checkout.

    Args:
        outputs: a folder whose changes do not count (the result files being written there
            are tracked files a regeneration necessarily changes).
    """
    head = _git("rev-parse", "HEAD")
    if head is None:
        return None, None
    status = _git("status", "--porcelain", "--untracked-files=no")
    if status is None:
        return head.strip(), None
    skip = None
    if outputs is not None:
        try:
            skip = Path(outputs).resolve().relative_to(_SOURCE_ROOT).as_posix().rstrip("/") + "/"
        except ValueError:
            skip = None
    changed = [line[3:] for line in status.splitlines() if line.strip()]
    return head.strip(), any(not (skip and path.startswith(skip)) for path in changed)


def command_line(argv: Iterable[str] | None = None) -> str:
    """The command that is running, as a user would type it.

    ``ftc-pin …`` for the console script and ``python -m ftc_pin``, ``python PATH …``
    for a script (the path relative to the source tree when inside it).
    """
    args = list(sys.argv if argv is None else argv)
    if not args:
        return "python"
    head = Path(args[0])
    if head.name in ("ftc-pin", "__main__.py") or head.name.startswith("ftc_pin"):
        return shlex.join(["ftc-pin", *args[1:]])
    try:
        shown = str(head.resolve().relative_to(_SOURCE_ROOT))
    except ValueError:
        shown = str(head)
    return shlex.join(["python", shown, *args[1:]])


def record(command: str, settings: dict, files: Iterable[str], *, note: str | None = None,
           folder=None) -> dict:
    """One provenance record (module docstring) for ``files`` (names inside ``folder``)."""
    commit, dirty = git_state(folder)
    rec = {"files": sorted({str(f) for f in files}), "command": str(command),
           "settings": dict(settings), "ftc_pin_version": ftc_pin_version(),
           "git_commit": commit, "git_dirty": dirty,
           "created_utc": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
           "python": platform.python_version()}
    if note:
        rec["note"] = note
    return rec


def read_provenance(folder) -> list[dict]:
    """The records of ``folder/provenance.json`` ([] when there is none)."""
    path = Path(folder) / PROVENANCE_FILE
    if not path.is_file():
        return []
    return list(json.loads(path.read_text(encoding="utf-8")).get("records", []))


def record_for(path) -> dict | None:
    """The record covering the file ``path``, or None.

    Looked up in the provenance.json of its folder, then of the folders above it (up to
    three levels: ``out/snapshots/t_000.000s.png`` is ``snapshots/t_000.000s.png`` in
    ``out/provenance.json``).
    """
    p = Path(path).resolve()
    for folder in list(p.parents)[:4]:
        name = p.relative_to(folder).as_posix()
        for rec in read_provenance(folder):
            if name in rec.get("files", ()):
                return rec
    return None


def _name(folder: Path, f) -> str:
    """``f`` as a name inside ``folder`` (a relative path is taken as already inside it)."""
    p = Path(f)
    if p.is_absolute():
        try:
            return p.resolve().relative_to(Path(folder).resolve()).as_posix()
        except ValueError:
            return p.name
    try:
        return p.resolve().relative_to(Path(folder).resolve()).as_posix()
    except ValueError:
        return p.as_posix()


def add_record(folder, rec: dict) -> Path:
    """Add ``rec`` to ``folder/provenance.json``; records it replaces (any shared file) go."""
    folder = Path(folder)
    files = set(rec["files"])
    kept = []
    for old in read_provenance(folder):
        rest = [f for f in old.get("files", ()) if f not in files]
        if rest:
            kept.append({**old, "files": rest})
    from ftc_pin._outputs import write_text

    # atomic, and under the output rule of the folder's command (a user's provenance.json is
    # never replaced; ftc_pin's is shared by every command writing into the folder)
    return write_text(folder / PROVENANCE_FILE,
                      json.dumps({"records": kept + [rec]}, indent=1, default=str) + "\n")


def write_provenance(folder, files: Iterable, *, command: str | None = None,
                     settings: dict | None = None, note: str | None = None) -> Path:
    """Record that ``files`` (paths or names inside ``folder``) were written now, by ``command``.

    Args:
        folder: the folder holding the files (gets ``provenance.json``).
        files: the files just written.
        command: the command line (default :func:`command_line` of this process).
        settings: everything else that decides the content (gains, law, seeds, durations).
        note: free text (e.g. why a record was reconstructed).

    Returns:
        The path of ``provenance.json``.
    """
    names = [_name(Path(folder), f) for f in files]
    rec = record(command_line() if command is None else command, settings or {}, names, note=note,
                 folder=folder)
    return add_record(folder, rec)


def markdown_note(command: str, *, commit: str | None = None, version: str | None = None,
                  when: str | None = None, outputs=None) -> str:
    """The one-line provenance note a Markdown table of results carries (README, docs).

    ``Provenance: `COMMAND` — ftc_pin VERSION, commit 0123456789 (DATE).`` with this
    process's version and commit unless given (``tests/test_provenance.py`` looks for it
    after every table of measured numbers); changes inside ``outputs`` (the folder the
    command just wrote) do not count as uncommitted changes.
    """
    if commit is None:
        commit, dirty = git_state(outputs)
    else:
        dirty = False
    version = ftc_pin_version() if version is None else version
    when = when or _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d")
    where = (f"commit {commit[:10]}" + (" + uncommitted changes" if dirty else "")
             if commit else "no git commit")
    return f"Provenance: `{command}` — ftc_pin {version}, {where} ({when})."


def publish(src, dst) -> Path:
    """Copy the result file ``src`` to ``dst`` and its provenance record with it.

    The copy is atomic and follows the output rule (``ftc_pin._outputs``): called directly it
    replaces only a file ``publish`` wrote there before and never a user's; under the
    ``ftc-pin publish`` command an earlier published file is replaced only with ``--force``.

    Raises:
        ProvenanceMissing: ``src`` is missing or has no record (a file without one must not be
            published).
        OutputPathError: ``dst`` holds a file ``publish`` did not write (or, under the command
            without ``--force``, one it did).
    """
    from ftc_pin.exceptions import ProvenanceMissing

    src, dst = Path(src), Path(dst)
    rec = record_for(src)
    if rec is None:
        raise ProvenanceMissing(f"{src} has no provenance record in {src.parent / PROVENANCE_FILE}: "
                                "regenerate it with the ftc_pin command that writes it.")
    if not src.is_file():
        raise ProvenanceMissing(f"{src} does not exist: regenerate it first.")
    from ftc_pin._outputs import atomic_write, writing_into

    with writing_into(dst.parent, "publish", names=(dst.name, PROVENANCE_FILE)):
        atomic_write(dst, lambda tmp: shutil.copyfile(src, tmp))
        return add_record(dst.parent, {**rec, "files": [dst.name],
                                       "note": f"copied from {src.name} of that command's output"
                                       + (f"; {rec['note']}" if rec.get("note") else "")})
