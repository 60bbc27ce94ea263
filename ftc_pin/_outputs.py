"""Output files: atomic writes and a per-folder manifest of what ftc_pin wrote there.

The rule every command follows (docs/cli.md, "Output files"):

* **Atomic**: every file is written to a temporary file in its own folder and
  renamed into place (``os.replace``), so a failed write (a full disk, a
  killed process) leaves the earlier file or nothing, never a truncated or
  0-byte one.
* **A manifest**: each folder ftc_pin writes into gets ``.ftc_pin_manifest.json``,
  listing every file ftc_pin wrote there, the command that wrote it and its
  size, modification time and SHA-256 at that moment. An entry is trusted only
  for a plain file (not a link, not a folder) inside the folder whose size,
  time and hash still match (a file that grows, a campaign's ``runs.csv``: its
  first ``size`` bytes still hash alike); a hand-edited entry naming another
  file, a path outside the folder (``../x``, ``/x``) or a link is ignored, and
  that file is never replaced or removed.
* **Declared up front**: a command names the files it will write
  (:class:`OutputFolder`) and they are checked before any work starts. A path
  the command would write that holds a file ftc_pin did not write there (not in
  the manifest, written by another command, or changed since) is refused, with
  ``--force`` too: ``--force`` replaces only that command's own earlier files,
  and removes those of them this run did not write again (a ``bceso.npz`` from
  an earlier three-controller run). Anything else in the folder is never touched.
* **A folder without its manifest** (a fresh clone of the project: manifests are not
  committed) is vouched for by its provenance records instead: a record lists each file's
  SHA-256 as ftc_pin wrote it (as the manifest vouched for it when the record was written,
  ``provenance.write_provenance``; as ``publish`` copied it), and a plain file
  whose content still has that digest counts as that record's command's, unchanged. A manifest
  entry, where there is one, decides alone.
* **Folder outputs** (a rosbag2 bag: ``metadata.yaml`` and a ``.mcap`` file): declared as
  ``folders``, written whole into a temporary folder and renamed into place
  (:func:`atomic_write_tree`); each file in it is a manifest entry. Such a folder is ftc_pin's
  only when it holds at least one file and every file in it (a link included) is this command's,
  unchanged; anything else there (a user's file, an empty folder, a link, a plain file at that
  name) is refused, with ``--force`` too, and the folder is never touched.

A floor module: standard library only (no NumPy, Pinocchio or numba).
"""

from __future__ import annotations

import contextlib
import contextvars
import fnmatch
import hashlib
import json
import logging
import os
import shutil
import stat
import tempfile
from pathlib import Path
from typing import Callable, Iterable, Iterator

from ftc_pin.exceptions import OutputPathError, WriteFailed

logger = logging.getLogger(__name__)

MANIFEST = ".ftc_pin_manifest.json"
#: Files every ftc_pin command may update in a folder it writes into (records they append to).
SHARED = ("provenance.json",)
#: Files that several commands write anew from the folder's other files, so each of them may
#: replace the others' (on the usual terms: unchanged since written, and --force where the
#: command asks for it): the folder's report page, written by campaign and simulate at their
#: end and by ``ftc-pin report`` on demand.
REGENERATED = {"report.html": ("campaign", "simulate", "report")}
_TMP_PREFIX = ".ftc_pin-tmp-"


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


#: Permissions of a written file: what open() would give (mkstemp's files are 0600).
_FILE_MODE = 0o666 & ~_umask()

#: The folders whose rule applies to the writes of this context (innermost last).
_ACTIVE: contextvars.ContextVar[tuple["OutputFolder", ...]] = contextvars.ContextVar(
    "ftc_pin_output_folders", default=())


def atomic_write(path, writer: Callable[[Path], object]) -> Path:
    """Write ``path`` through ``writer(temp_path)`` and rename it into place; returns ``path``.

    The temporary file is in the same folder (so the rename is atomic) and ends
    with the target's name (so ``np.savez`` and ``savefig`` see the right
    suffix). When ``path`` lies in an active :class:`OutputFolder`, its rule is
    applied first and the write is recorded in its manifest.

    Raises:
        OutputPathError: ``path`` holds a file ftc_pin may not replace (see the module).
        WriteFailed: the write failed (disk full, permissions); nothing is left behind.
    """
    path = Path(path)
    folder = _folder_for(path)
    if folder is not None:
        folder.claim(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=_TMP_PREFIX, suffix="-" + path.name)
        os.close(fd)
    except OSError as exc:
        raise WriteFailed(path, exc) from exc
    try:
        writer(Path(tmp))
        empty = os.path.getsize(tmp) == 0
        if not empty:
            os.chmod(tmp, _FILE_MODE)
            os.replace(tmp, path)
    except OSError as exc:
        raise WriteFailed(path, exc) from exc
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    if empty:   # a full disk can also look like this: never leave a 0-byte file
        raise WriteFailed(path, "nothing was written (0 bytes)")
    if folder is not None:
        folder.record(path)
    return path


def atomic_write_tree(path, writer: Callable[[Path], object]) -> Path:
    """Write the folder ``path`` through ``writer(new_path)`` and rename it into place; returns ``path``.

    ``writer`` creates the folder ``new_path`` (absent when it is called; a temporary folder's
    child with ``path``'s name, so a rosbag2 writer names its files after it). An earlier folder
    at ``path`` is swapped out and removed only after the new one is in place. In an active
    :class:`OutputFolder`, the earlier folder must be this command's own (every file in it,
    unchanged: :meth:`OutputFolder.claim_tree`), and each new file is recorded in its manifest.

    Raises:
        OutputPathError: ``path`` holds anything ftc_pin may not replace.
        WriteFailed: the write failed or made no files; nothing is left behind.
    """
    path = Path(path)
    folder = _folder_for(path)
    if folder is None and os.path.lexists(path):
        raise OutputPathError(path, "exists; write the folder through an OutputFolder, which "
                                    "replaces only ftc_pin's own, or choose another name.")
    if folder is not None:
        folder.claim_tree(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        work = Path(tempfile.mkdtemp(dir=path.parent, prefix=_TMP_PREFIX, suffix="-" + path.name))
    except OSError as exc:
        raise WriteFailed(path, exc) from exc
    old = work / (path.name + ".old")          # never the new folder's name
    try:
        new = work / path.name
        writer(new)
        files = [p for p in new.rglob("*") if p.is_file()] if new.is_dir() else []
        if not any(p.stat().st_size for p in files):
            raise WriteFailed(path, "nothing was written (no files, or only empty ones)")
        for p in files:
            os.chmod(p, _FILE_MODE)
        if os.path.lexists(path):
            os.replace(path, old)
        os.replace(new, path)
    except WriteFailed:
        raise
    except OSError as exc:
        raise WriteFailed(path, exc) from exc
    finally:
        if not os.path.lexists(path) and os.path.lexists(old):
            os.replace(old, path)                  # interrupted between the two renames
        shutil.rmtree(work, ignore_errors=True)
    if folder is not None:
        name = _where(path).relative_to(folder.resolved).as_posix()
        folder.forget_tree(name)
        for p in sorted(path.rglob("*")):
            if p.is_file():
                folder.record(p)
    return path


def write_text(path, text: str) -> Path:
    """:func:`atomic_write` of a UTF-8 text."""
    return atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def write_bytes(path, data: bytes) -> Path:
    """:func:`atomic_write` of bytes."""
    return atomic_write(path, lambda tmp: tmp.write_bytes(data))


def save_figure(fig, path, **kwargs) -> Path:
    """``fig.savefig`` through :func:`atomic_write` (the format from the target's suffix)."""
    fmt = Path(path).suffix.lstrip(".") or "png"
    return atomic_write(path, lambda tmp: fig.savefig(tmp, format=fmt, **kwargs))


def _read_manifest(folder: Path) -> dict:
    """{name: entry} of ``folder``'s manifest; empty when there is none or it is unreadable."""
    path = folder / MANIFEST
    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        files = data["files"] if isinstance(data, dict) else None
    except (OSError, ValueError, KeyError):
        files = None
    if not isinstance(files, dict):
        logger.warning("%s is unreadable: every file there counts as not written by ftc_pin", path)
        return {}
    return {str(k): v for k, v in files.items() if isinstance(v, dict)}


def _sha256(path: Path, size: int | None = None) -> str:
    """Hex SHA-256 of ``path``'s content (its first ``size`` bytes when given)."""
    digest = hashlib.sha256()
    left = size
    with open(path, "rb") as f:
        while left is None or left > 0:
            chunk = f.read(1 << 20 if left is None else min(1 << 20, left))
            if not chunk:
                break
            digest.update(chunk)
            if left is not None:
                left -= len(chunk)
    return digest.hexdigest()


def _plain_name(name: str) -> bool:
    """True for a relative "/"-separated path with no "..", "." or empty part (``snapshots/t.png``)."""
    parts = name.split("/")
    return bool(name) and "\\" not in name and not os.path.isabs(name) and \
        all(p not in ("", ".", "..") for p in parts)


def _matches(target: Path, entry: dict, *, mtime: bool = True) -> bool:
    """True when the plain file ``target`` is what ``entry`` says ftc_pin wrote.

    Its size, SHA-256 and (``mtime``) modification time match; a growing file's first
    ``size`` bytes hash alike. An entry without an integer size and a hash is not ftc_pin's.
    """
    size, digest = entry.get("size"), entry.get("sha256")
    if not isinstance(size, int) or isinstance(size, bool) or not isinstance(digest, str):
        return False
    try:
        st = target.lstat()
        if entry.get("grows") is True:      # appended to since: the recorded start is unchanged
            return st.st_size >= size and _sha256(target, size) == digest
        return (st.st_size == size and (not mtime or st.st_mtime_ns == entry.get("mtime_ns"))
                and _sha256(target) == digest)
    except OSError:                         # unreadable: nothing vouches for it
        return False


def written_digest(path) -> str | None:
    """The SHA-256 of ``path`` when a manifest vouches that ftc_pin wrote it exactly so; None.

    What a provenance record lists (``provenance.record``): a file ftc_pin did not write, or
    one changed (appended to) since, gets no digest, so a record never vouches for it.
    """
    resolved = Path(path).resolve()
    if not resolved.is_file() or Path(path).is_symlink():
        return None
    for folder in list(resolved.parents)[:4]:
        entry = _read_manifest(folder).get(resolved.relative_to(folder).as_posix())
        if entry is not None:
            exact = {k: v for k, v in entry.items() if k != "grows"}
            return str(entry["sha256"]) if _matches(resolved, exact, mtime=False) else None
    return None


def _command_name(command) -> str | None:
    """The ftc-pin sub-command of a recorded command line ("ftc-pin report x" -> "report")."""
    words = str(command or "").split()
    return words[1] if len(words) > 1 and words[0] == "ftc-pin" else None


def recorded_digest(path) -> tuple[str | None, str | None]:
    """(SHA-256, command) the provenance record covering ``path`` lists for it; (None, None).

    The record is looked up as ``provenance.record_for`` does (the file's folder and up to three
    above it, the first record naming it); one without a digest for it, or an unreadable
    ``provenance.json``, gives (None, None).
    """
    resolved = Path(path).resolve()
    for folder in list(resolved.parents)[:4]:
        try:
            data = json.loads((folder / "provenance.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        records = data.get("records") if isinstance(data, dict) else None
        name = resolved.relative_to(folder).as_posix()
        for rec in records if isinstance(records, list) else ():
            if isinstance(rec, dict) and name in (rec.get("files") or ()):
                digests = rec.get("sha256")
                digest = digests.get(name) if isinstance(digests, dict) else None
                if not isinstance(digest, str):
                    return None, None
                return digest, str(rec.get("command", ""))
    return None, None


def _vouched_by_record(path: Path) -> str | None:
    """The command of the record whose digest of the plain file ``path`` matches it now, or None."""
    digest, command = recorded_digest(path)
    try:
        return command if digest is not None and _sha256(path) == digest else None
    except OSError:
        return None


def unchanged_since_written(path, *, grown: bool = True) -> tuple[str | None, str | None]:
    """(the command that wrote ``path``, None) when a manifest vouches for it as it is now.

    A file the manifest marks as growing (a campaign's table, appended to by ``--resume``)
    counts by its recorded start unless ``grown=False``, which asks for the recorded file
    exactly (a reader of the finished result: nothing appended by hand).

    The manifest is looked up in the file's folder and up to three folders above it
    (``out/snapshots/t.png`` is ``snapshots/t.png`` in ``out``'s manifest); the file must
    be a plain file whose size and SHA-256 match its entry (the modification time is not
    compared: a copy of the whole folder keeps the content, not always the times). A file in
    no manifest is vouched for by its provenance record's SHA-256 (:func:`recorded_digest`),
    the command then being the record's command line.

    Returns:
        (command, None) when it is vouched for; (None, why not) otherwise, one sentence.
    """
    p = Path(path)
    try:
        regular = stat.S_ISREG(p.lstat().st_mode)
    except OSError:
        return None, f"{p} does not exist"
    if not regular:
        return None, f"{p} is not a plain file (a link or a folder)"
    resolved = p.resolve()
    for folder in list(resolved.parents)[:4]:
        entry = _read_manifest(folder).get(resolved.relative_to(folder).as_posix())
        if entry is None:
            continue
        if not grown:
            entry = {k: v for k, v in entry.items() if k != "grows"}
        if _matches(resolved, entry, mtime=False):
            return str(entry.get("command")), None
        return None, (f"{p} was changed after ftc-pin {entry.get('command')} wrote it (its size "
                      f"or SHA-256 differs from {folder / MANIFEST})")
    command = _vouched_by_record(resolved)
    if command is not None:
        return command, None
    if recorded_digest(resolved)[0] is not None:
        return None, (f"{p} was changed after it was recorded (its SHA-256 differs from its "
                      f"provenance record's)")
    return None, (f"{p} is in no {MANIFEST} of its folder or those above it, and its provenance "
                  f"record lists no SHA-256 of it")


def _is_shared_record(path: Path) -> bool:
    """True when ``path`` is ftc_pin's provenance record (``{"records": [...]}``), manifest or not.

    Published folders hold records copied there before manifests existed; every command only
    adds to such a record (``provenance.add_record`` keeps the other entries), so it is shared.
    """
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(data, dict) and isinstance(data.get("records"), list)


def _where(path: Path) -> Path:
    """``path`` with its folder resolved but not itself: a link at ``path`` is the link, not its target."""
    return path.parent.resolve() / path.name


def _folder_for(path: Path) -> "OutputFolder | None":
    resolved = _where(path)
    for folder in reversed(_ACTIVE.get()):
        if resolved.parent == folder.resolved or folder.resolved in resolved.parents:
            return folder
    return None


class OutputFolder:
    """The files one command writes into one folder, checked when it is created (before any work).

    Use it as a context manager around the command's writes: every
    :func:`atomic_write` under ``path`` then follows the module's rule and is
    recorded; on a clean exit from a run folder (``require_empty``) replaced with
    ``force``, the command's earlier files there that this run did not write again
    are removed.

    Args:
        path: the folder.
        command: the command's name ("simulate", "tune", ...), kept in the manifest.
        names: files (relative paths, "/" separated) the command may write.
        patterns: ``fnmatch`` patterns for files whose names depend on the run
            ("snapshots/*.png").
        folders: folders (relative paths) the command writes whole (``ftbceso_bag``:
            :func:`atomic_write_tree`); each file in one counts as declared.
        force: replace the command's own earlier files.
        require_empty: refuse a folder that holds anything unless ``force``
            (a run folder); otherwise only the declared paths are checked.
        resume: the command continues its own earlier files (a campaign): they are
            accepted without ``force`` and nothing is removed as stale.
        option: the option that named the folder, for messages.

    Raises:
        OutputPathError: the folder is a file or not writable, or a declared path
            holds a file ftc_pin may not replace (the message lists them).
    """

    def __init__(self, path, *, command: str, names: Iterable[str] = (),
                 patterns: Iterable[str] = (), folders: Iterable[str] = (), force: bool = False,
                 require_empty: bool = False, resume: bool = False, option: str = "--out"):
        from ftc_pin._validation import output_dir

        self.path = output_dir(path, option, force=True)   # a file, under a file, unwritable
        self.resolved = self.path.resolve()
        self.command, self.force, self.option, self.resume = command, force, option, resume
        self.require_empty = require_empty
        self.names = tuple(names)
        self.patterns = tuple(patterns)
        self.folders = tuple(folders)
        self.written: list[str] = []
        self.manifest = _read_manifest(self.path)
        self._check(require_empty)

    # ----------------------------------------------------------------- the rule

    def _declared(self, name: str) -> bool:
        return name in self.names or any(fnmatch.fnmatch(name, p) for p in self.patterns) or \
            any(name == f or name.startswith(f + "/") for f in self.folders)

    def _tree(self, name: str) -> list[str]:
        """What stands at the folder output ``name``: the files (and links) in it, "/"-separated.

        ``[name]`` itself when it is not a plain folder (a file or a link, never ftc_pin's as a
        folder) or an empty one (ftc_pin never leaves one); ``[]`` when nothing is there.
        """
        target = self.path / name
        if not os.path.lexists(target):
            return []
        if target.is_symlink() or not target.is_dir():
            return [name]
        inside = sorted(p.relative_to(self.path).as_posix() for p in target.rglob("*")
                        if p.is_symlink() or not p.is_dir())
        return inside or [name]

    def _plain_file(self, name: str) -> bool:
        """True when ``name`` is a plain file inside the folder (not a link, nor under one outside)."""
        if not _plain_name(name):
            return False
        target = self.path / name
        try:
            st = target.lstat()
        except OSError:
            return False
        return stat.S_ISREG(st.st_mode) and self.resolved in target.resolve().parents

    def owned(self, name: str) -> bool:
        """True when the manifest says this command wrote ``name`` and it is unchanged since.

        Only a plain file inside the folder whose size, modification time and SHA-256 match
        the entry counts (a growing file: its first ``size`` bytes); anything else, an entry
        naming a path outside the folder or a link included, is not ftc_pin's. A file in no
        manifest entry counts when its provenance record's SHA-256 matches and the record's
        command is this one (module docstring).
        """
        entry = self.manifest.get(name)
        if not self._plain_file(name):
            return False
        if name in SHARED and (entry or _is_shared_record(self.path / name)):
            return True      # ftc_pin's shared record: any command adds to it, none replaces it
        if entry is None:           # no manifest entry (a fresh clone): the record's digest
            command = _command_name(_vouched_by_record(self.path / name))
            return command is not None and self._writer_of(name, command)
        if not isinstance(entry, dict) or not self._writer_of(name, entry.get("command")):
            return False
        return _matches(self.path / name, entry)

    def _writer_of(self, name: str, command) -> bool:
        """True when ``command``'s file ``name`` is one this command may replace."""
        return command == self.command or (
            self.command in REGENERATED.get(name, ()) and command in REGENERATED[name])

    def _existing(self) -> list[str]:
        """Declared paths that exist now (pattern matches included), "/"-separated, sorted."""
        found = {n for n in self.names if os.path.lexists(self.path / n)}
        for f in self.folders:
            found.update(self._tree(f))
        if self.patterns and self.path.is_dir():
            for p in self.path.rglob("*"):
                rel = p.relative_to(self.path).as_posix()
                if (p.is_file() or p.is_symlink()) and \
                        any(fnmatch.fnmatch(rel, pat) for pat in self.patterns):
                    found.add(rel)
        return sorted(found)

    def _check(self, require_empty: bool) -> None:
        existing = self._existing()
        foreign = [n for n in existing if not self.owned(n)]
        if foreign:
            raise OutputPathError(self.path / foreign[0], self._foreign_reason(foreign))
        if self.force or self.resume or not self.path.is_dir():
            return
        entries = sorted(p.name for p in self.path.iterdir()
                         if p.name != MANIFEST and not p.name.startswith(_TMP_PREFIX))
        if require_empty and entries:
            listed = ", ".join(entries[:4]) + (", ..." if len(entries) > 4 else "")
            raise OutputPathError(self.path, f"the folder already holds {len(entries)} entries "
                                             f"({listed}); pass --force to replace what ftc-pin "
                                             f"{self.command} wrote there (other files are kept), "
                                             f"or choose a new {self.option} folder.")
        replaced = [n for n in existing if n not in SHARED]    # a shared record is added to
        if replaced and not require_empty:
            by = (self.manifest.get(replaced[0], {}).get("command")
                  or _command_name(_vouched_by_record(self.path / replaced[0])) or self.command)
            raise OutputPathError(self.path / replaced[0],
                                  f"ftc-pin {by} wrote {', '.join(replaced[:4])} here "
                                  "before; pass --force to replace them, or choose another "
                                  f"{self.option}.")

    def _foreign_reason(self, foreign: list[str]) -> str:
        link = self.path / foreign[0]
        if link.is_symlink():
            target = os.readlink(link)
            broken = "" if link.exists() else ", which does not exist"
            return (f"is a symbolic link to '{target}'{broken}; ftc-pin never replaces a link, "
                    f"--force or not: remove it, or choose another {self.option}.")
        shown = ", ".join(foreign[:4]) + (", ..." if len(foreign) > 4 else "")
        by = {self.manifest.get(n, {}).get("command") for n in foreign
              if not self._writer_of(n, self.manifest.get(n, {}).get("command"))} - {None}
        whose = (f"written by ftc-pin {', '.join(sorted(by))}, not {self.command}" if by
                 else "not written by ftc-pin (or changed since it was)")
        return (f"{shown} {'was' if len(foreign) == 1 else 'were'} {whose}; ftc-pin never replaces "
                f"such files, --force or not: move {'it' if len(foreign) == 1 else 'them'} away, "
                f"or choose another {self.option}.")

    def claim(self, path: Path) -> None:
        """Refuse to replace ``path`` unless it is absent or this command's own file."""
        name = _where(path).relative_to(self.resolved).as_posix()
        if os.path.lexists(path) and name not in self.written and not self.owned(name):
            raise OutputPathError(path, self._foreign_reason([name]))
        if not self._declared(name):
            logger.debug("%s writes %s, which it did not declare", self.command, name)

    def claim_tree(self, path: Path) -> None:
        """Refuse to replace the folder ``path`` unless it is absent or wholly this command's."""
        name = _where(path).relative_to(self.resolved).as_posix()
        foreign = [n for n in self._tree(name) if n not in self.written and not self.owned(n)]
        if foreign:
            raise OutputPathError(self.path / foreign[0], self._foreign_reason(foreign))
        if not self._declared(name):
            logger.debug("%s writes %s/, which it did not declare", self.command, name)

    def forget_tree(self, name: str) -> None:
        """Drop the manifest's entries under the folder output ``name`` (it was just replaced)."""
        for key in [k for k in self.manifest if k.startswith(name + "/")]:
            del self.manifest[key]
        self.written[:] = [k for k in self.written if not k.startswith(name + "/")]

    # ------------------------------------------------------------- the manifest

    def record(self, path, *, grows: bool = False) -> None:
        """Note in the manifest that this command wrote ``path`` (now); ``grows``: appended to."""
        path = Path(path)
        name = _where(path).relative_to(self.resolved).as_posix()
        st = path.stat()
        self.manifest[name] = {"command": self.command, "size": st.st_size,
                               "mtime_ns": st.st_mtime_ns, "sha256": _sha256(path, st.st_size),
                               **({"grows": True} if grows else {})}
        if name not in self.written:
            self.written.append(name)
        self._save()

    def _save(self) -> None:
        data = json.dumps({"version": 1, "written_by": "ftc_pin", "files": self.manifest},
                          indent=1, sort_keys=True)
        target = self.path / MANIFEST
        self.path.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=self.path, prefix=_TMP_PREFIX, suffix="-" + MANIFEST)
        os.close(fd)
        try:
            Path(tmp).write_text(data, encoding="utf-8")
            os.chmod(tmp, _FILE_MODE)
            os.replace(tmp, target)
        except OSError as exc:
            raise WriteFailed(target, exc) from exc
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)

    def clear_stale(self) -> list[str]:
        """Remove this command's earlier files that this run did not write again; their names."""
        removed, ignored = [], []
        for name in sorted(self.manifest):
            if name in self.written or name in SHARED or \
                    self.manifest[name].get("command") != self.command:
                continue
            if self.owned(name):
                (self.path / name).unlink()
                removed.append(name)
            elif os.path.lexists(self.path / name) or not _plain_name(name):
                ignored.append(name)
            del self.manifest[name]    # gone, or no longer ftc_pin's: forget it
        for name in removed:           # sub-folders ftc_pin emptied (snapshots/), inside only
            parent = (self.path / name).parent
            while parent != self.path and self.path in parent.parents and parent.is_dir() \
                    and not parent.is_symlink() and not any(parent.iterdir()):
                parent.rmdir()
                parent = parent.parent
        if ignored:
            logger.warning("kept %s in %s: the manifest names %s, but %s not a file ftc-pin %s "
                           "wrote there unchanged", ", ".join(ignored), self.path,
                           "it" if len(ignored) == 1 else "them",
                           "it is" if len(ignored) == 1 else "they are", self.command)
        if removed:
            logger.warning("removed %s of an earlier ftc-pin %s run in %s (this run did not "
                           "write them)", ", ".join(removed), self.command, self.path)
        if self.path.is_dir():
            self._save()
        return removed

    # ---------------------------------------------------------------- context

    def __enter__(self) -> "OutputFolder":
        self._token = _ACTIVE.set(_ACTIVE.get() + (self,))
        return self

    def __exit__(self, kind, exc, tb) -> None:
        _ACTIVE.reset(self._token)
        if kind is None and self.force and self.require_empty:   # a run folder, replaced
            self.clear_stale()


@contextlib.contextmanager
def writing_into(path, command: str, **options) -> Iterator[OutputFolder]:
    """The active :class:`OutputFolder` for ``path``, or a new one (``force=True``) for an API call.

    A library writer called by a command writes into the command's folder (its
    declaration and ``--force`` apply); called directly, it replaces only its own
    earlier files there and never a user's.
    """
    path = Path(path)
    for folder in _ACTIVE.get():
        if folder.resolved == path.resolve():
            yield folder
            return
    with OutputFolder(path, command=command, force=True, **options) as folder:
        yield folder


def remove_tree(path) -> None:
    """Remove a temporary folder ftc_pin made (never a user's)."""
    shutil.rmtree(path, ignore_errors=True)


__all__ = ["MANIFEST", "OutputFolder", "atomic_write", "atomic_write_tree",
           "recorded_digest", "save_figure",
           "unchanged_since_written", "write_bytes", "write_text", "writing_into",
           "written_digest"]
