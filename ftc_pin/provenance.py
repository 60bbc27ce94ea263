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
     "python": "3.11.2", "environment": {...}, "sha256": {"survey.csv": "<64 hex>", ...},
     "note": "..." (optional)}

``sha256`` holds each file's digest as the command wrote it (its manifest vouching for it; as
``publish`` copied it), so a folder whose manifest did not travel with it (a fresh clone:
manifests are not committed) is still vouched for, file by file
(``ftc_pin._outputs.unchanged_since_written``); records older than it carry none, or one added
later with ``sha256_note`` saying when and from what.

``command`` is the command as it ran, machine folders included; what a published result shows
is :func:`project_command` of it (the docs' provenance lines, a league's title, the report
page). Records written before that carry ``published_command``, added later, holding it.

``environment`` (:func:`environment`) holds the versions of the packages that can change a
published number, whether they are the pinned set of ``constraints.txt`` (the versions the
published tables were made with; null outside a source tree), and numpy's CPU dispatch.

``git_commit`` is the commit of the source tree ftc_pin was imported from (null
outside a git checkout, e.g. an installed wheel); ``git_dirty`` says whether that
tree had uncommitted changes to tracked files outside the output folder when the file was
written.
"""

from __future__ import annotations

import datetime as _dt
import json
import logging
import os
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


#: the commit the source tree was at when the command started (:func:`remember_start`)
_STARTED: dict[str, str | None] = {}


def remember_start() -> None:
    """Note the commit the command starts from (``ftc-pin``'s entry calls it first).

    A record is written at the end of a command; if the tree moved to another commit while it
    ran (a checkout, a merge), the files come from the code of the start, and maybe some of
    the new code imported late: :func:`git_state` then names the start's commit and says
    dirty, never the commit the tree moved to.
    """
    head = _git("rev-parse", "HEAD")
    _STARTED["head"] = None if head is None else head.strip()


def git_state(outputs=None) -> tuple[str | None, bool | None]:
    """(commit, dirty) of the source tree ftc_pin runs from; (None, None) outside a git checkout.

    Args:
        outputs: a folder whose changes do not count (the result files being written there
            are tracked files a regeneration necessarily changes).
    """
    head = _git("rev-parse", "HEAD")
    start = _STARTED.get("head")
    if head is not None and start is not None and head.strip() != start:
        return start, True             # the tree moved under the running command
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


def project_path(path) -> str:
    """``path`` as a result file names it: relative to the project's root when inside it.

    A result published from one machine must not carry that machine's folders; a path outside
    the project (a user's own URDF) is kept as given.
    """
    try:
        return Path(path).resolve().relative_to(_SOURCE_ROOT).as_posix()
    except ValueError:
        return str(path)


def project_command(command: str, *, folder=None, folders: Iterable = ()) -> str:
    """``command`` as a published result shows it: no folder of the machine that ran it.

    Each absolute path among its words (or after ``--option=``) is made relative to the
    project's root when inside it (:func:`project_path`); the command's output folder (the
    value of ``--out``, and ``folder``) and ``folders``, the result folders it read, are
    named by their names alone when they lie outside the project. Other words, relative
    paths included, are kept as they are (a user's URDF outside the project is theirs to name).
    """
    named = {Path(f).resolve() for f in (folder, *folders) if f is not None}
    words = command.split(" ")
    shown_words = []
    for i, word in enumerate(words):
        head, eq, value = word.partition("=") if word.startswith("--") else ("", "", word)
        if os.path.isabs(value):
            shown = project_path(value)
            out = head == "--out" or (not eq and i > 0 and words[i - 1] == "--out")
            if os.path.isabs(shown) and (out or Path(value).resolve() in named):
                shown = Path(value).resolve().name
            word = f"{head}{eq}{shown}"
        shown_words.append(word)
    return " ".join(shown_words)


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
    """One provenance record (module docstring) for ``files`` (names inside ``folder``).

    ``sha256`` lists the digest of each of them the manifest of ``folder`` vouches for now.
    """
    commit, dirty = git_state(folder)
    names = sorted({str(f) for f in files})
    rec = {"files": names, "command": str(command),
           "settings": dict(settings), "ftc_pin_version": ftc_pin_version(),
           "git_commit": commit, "git_dirty": dirty,
           "created_utc": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
           "python": platform.python_version(), "environment": environment(),
           "sha256": _digests(folder, names)}
    if note:
        rec["note"] = note
    return rec


#: The packages whose versions can change a number ftc_pin publishes (dynamics, the compiled
#: loop, the second engine, the robot files).
CORE_PACKAGES = ("pin", "numpy", "numba", "llvmlite", "scipy", "mujoco", "example-robot-data",
                 "yourdfpy", "meshcat", "matplotlib")

#: The pinned set the published tables were made with (the README installs it).
CONSTRAINTS_FILE = _SOURCE_ROOT / "constraints.txt"


def pinned_versions(path: Path = CONSTRAINTS_FILE) -> dict[str, str] | None:
    """The ``name==version`` pins of a constraints file that apply to this Python.

    Markers are evaluated, names lower-cased; None when the file does not exist.
    """
    from packaging.requirements import InvalidRequirement, Requirement

    if not Path(path).is_file():
        return None
    pins = {}
    for number, line in enumerate(Path(path).read_text(encoding="utf-8").splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        try:
            req = Requirement(line)
        except InvalidRequirement as exc:   # an edited file must not stop the command it records
            logger.warning("%s:%d is not a requirement (%s); that line is left out of the "
                           "comparison with the pinned set", path, number, exc)
            continue
        if req.marker is not None and not req.marker.evaluate():
            continue
        for spec in req.specifier:
            if spec.operator == "==":
                pins[req.name.lower()] = spec.version
    return pins


def environment(constraints: Path = CONSTRAINTS_FILE) -> dict:
    """The versions of :data:`CORE_PACKAGES`, their pinned set and numpy's CPU dispatch.

    What a reader needs to tell whether a number should reproduce bit for bit: how the versions
    differ from ``constraints``, and which CPU features numpy dispatched to.

    Returns:
        ``{"packages": {name: version | None}, "constraints": {"file": ..., "matches": bool,
        "differs": {name: [installed, pinned]}} | None, "numpy_cpu_dispatch": [...]}``.
    """
    from importlib import metadata

    versions: dict[str, str | None] = {}
    for name in CORE_PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    pins = pinned_versions(constraints)
    check = None
    if pins is not None:
        differs = {name: [versions[name], pins[name]] for name in CORE_PACKAGES
                   if name in pins and versions[name] != pins[name]}
        check = {"file": Path(constraints).name, "matches": not differs, "differs": differs}
    return {"packages": versions, "constraints": check, "numpy_cpu_dispatch": numpy_dispatch()}


def numpy_dispatch() -> list[str]:
    """The CPU features numpy found and dispatches to (e.g. ["X86_V3"]; docs/design.md §4.1)."""
    try:
        from numpy._core import _multiarray_umath as umath  # type: ignore[attr-defined]
    except ImportError:  # numpy 1.x
        from numpy.core import _multiarray_umath as umath  # type: ignore[no-redef]
    features = umath.__cpu_features__
    return [name for name in umath.__cpu_dispatch__ if features.get(name)]


def read_provenance(folder) -> list[dict]:
    """The records of ``folder/provenance.json`` ([] when there is none).

    Raises:
        ResultFileError: the file is not JSON holding ``{"records": [...]}`` (edited by hand,
            or cut short).
    """
    from ftc_pin.exceptions import ResultFileError, one_line

    path = Path(folder) / PROVENANCE_FILE
    if not path.is_file():
        return []
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        problem = one_line(exc)
    else:
        records = data.get("records", []) if isinstance(data, dict) else None
        if isinstance(records, list) and all(isinstance(r, dict) for r in records):
            return records
        problem = "it is not {\"records\": [tables]}"
    raise ResultFileError(f"{path} is not a provenance record ftc_pin can read ({problem}); "
                          "move it away or regenerate the results of that folder.")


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


def _digests(folder, names: Iterable[str]) -> dict:
    """{name: SHA-256} of each of ``names`` in ``folder`` its manifest vouches ftc_pin wrote so.

    A file ftc_pin did not write (or changed since) gets none: a record vouches for no such file.
    """
    from ftc_pin._outputs import written_digest

    if folder is None:
        return {}
    digests = {name: written_digest(Path(folder) / name) for name in names}
    return {name: d for name, d in digests.items() if d is not None}


def add_record(folder, rec: dict) -> Path:
    """Add ``rec`` to ``folder/provenance.json``; records it replaces (any shared file) go."""
    folder = Path(folder)
    files = set(rec["files"])
    kept = []
    for old in read_provenance(folder):
        rest = [f for f in old.get("files", ()) if f not in files]
        if rest:
            kept.append({**old, "files": rest})
            if isinstance(old.get("sha256"), dict):    # the digests of the files it keeps
                kept[-1]["sha256"] = {f: d for f, d in old["sha256"].items() if f in rest}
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
                  when: str | None = None, outputs=None, inputs: Iterable = ()) -> str:
    """The one-line provenance note a Markdown table of results carries (README, docs).

    ``Provenance: `COMMAND` — ftc_pin VERSION, commit 0123456789 (DATE).`` with this
    process's version and commit unless given (``tests/test_provenance.py`` looks for it
    after every table of measured numbers); changes inside ``outputs`` (the folder the
    command just wrote) do not count as uncommitted changes. The command is shown as a user
    of the project types it (:func:`project_command`): paths inside the project relative to
    it, ``outputs`` and ``inputs`` (the result folders it read) outside it by their names.
    """
    command = project_command(command, folder=outputs, folders=inputs)
    if commit is None:
        commit, dirty = git_state(outputs)
    else:
        dirty = False
    version = ftc_pin_version() if version is None else version
    when = when or _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d")
    where = (f"commit {commit[:10]}" + (" + uncommitted changes" if dirty else "")
             if commit else "no git commit")
    return f"Provenance: `{command}` — ftc_pin {version}, {where} ({when})."


def publish_target(src, dst) -> Path:
    """Where :func:`publish` puts ``src``: ``dst``, or ``dst/<src's name>`` for a folder.

    ``dst`` names a folder when it is one already or ends with "/" (as ``cp`` reads it).
    """
    text = str(dst)
    if text.endswith(("/", os.sep)) or Path(dst).is_dir():
        return Path(dst) / Path(src).name
    return Path(dst)


def publish(src, dst) -> Path:
    """Copy the result file ``src`` to ``dst`` and its provenance record with it; returns the copy.

    Everything is checked before anything is copied: ``src`` must be a plain file with a
    record, unchanged since the ftc_pin command wrote it (its size and SHA-256 as in the
    manifest of its folder, ``ftc_pin._outputs``), and neither ``dst`` nor the record beside
    it may be a file ``publish`` must not replace. ``dst`` may name a folder
    (:func:`publish_target`). The copy is atomic and follows the output rule: called directly
    it replaces only a file ``publish`` wrote there before and never a user's; under the
    ``ftc-pin publish`` command an earlier published file is replaced only with ``--force``.

    Raises:
        ProvenanceMissing: ``src`` is missing or has no record (a file without one must not be
            published).
        ResultFileError: ``src`` was changed after ftc_pin wrote it, or no manifest vouches
            for it (its record would describe another file).
        OutputPathError: ``dst`` or its folder's provenance.json holds a file ``publish`` did
            not write (or, under the command without ``--force``, one it did).
    """
    from ftc_pin._outputs import atomic_write, unchanged_since_written, writing_into
    from ftc_pin.exceptions import ProvenanceMissing, ResultFileError

    src = Path(src)
    dst = publish_target(src, dst)
    if not src.is_file():
        raise ProvenanceMissing(f"{src} does not exist (or is not a file): regenerate it first.")
    rec = record_for(src)
    if rec is None:
        raise ProvenanceMissing(f"{src} has no provenance record in {src.parent / PROVENANCE_FILE}: "
                                "regenerate it with the ftc_pin command that writes it.")
    _, why = unchanged_since_written(src)
    if why is not None:
        raise ResultFileError(f"{why}, so its record ({rec.get('command')!r}) may not describe "
                              "it: publish only a file as an ftc_pin command wrote it, or "
                              "regenerate it with that command.")
    with writing_into(dst.parent, "publish", names=(dst.name, PROVENANCE_FILE)) as folder:
        folder.claim(dst)                              # both refused before anything is copied
        folder.claim(dst.parent / PROVENANCE_FILE)
        read_provenance(dst.parent)                    # readable, before anything is copied
        atomic_write(dst, lambda tmp: shutil.copyfile(src, tmp))
        add_record(dst.parent, {**rec, "files": [dst.name], "sha256": _digests(dst.parent,
                                                                                [dst.name]),
                                "note": f"copied from {src.name} of that command's output"
                                + (f"; {rec['note']}" if rec.get("note") else "")})
    return dst
