"""The validators every boundary uses: numbers, per-joint arrays, names, states, memory, output paths.

One definition of each rule, shared by the parameter dataclasses' ``__post_init__``,
the scenario-file reader, the public API's state checks and the command line.
Every failure is an :class:`~ftc_pin.exceptions.FtcPinError` whose message names
the value, what was expected and what was given:

* a value of the wrong type (a string, a bool, a list where a number belongs)
  raises :class:`~ftc_pin.exceptions.InvalidType` (also a ``TypeError``);
* a value of the right type out of range raises ``error`` (by default
  :class:`~ftc_pin.exceptions.InvalidParameter`, also a ``ValueError``).
"""

from __future__ import annotations

import numbers
import os
import tempfile
from pathlib import Path
from typing import Iterable

import numpy as np
from numpy.typing import ArrayLike

from ftc_pin.exceptions import (
    InvalidGain,
    InvalidParameter,
    InvalidState,
    InvalidType,
    OutputPathError,
    ResourceLimit,
)


def given(value) -> str:
    """``value`` as a message shows it: its repr (shortened) and its type."""
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{text} ({type(value).__name__})"


def _is_real(value) -> bool:
    if isinstance(value, (bool, np.bool_)):
        return False
    if isinstance(value, np.ndarray):
        return value.ndim == 0 and value.dtype.kind in "iuf"
    return isinstance(value, numbers.Real)


def number(name: str, value, *, low: float | None = None, high: float | None = None,
           low_open: bool = False, integer: bool = False, allow_inf: bool = False,
           unit: str = "", error=InvalidParameter):
    """Return ``value`` as a float (an int when ``integer``), checked.

    Args:
        name: what the value is, for the message ("duration", "--seed"...).
        value: the value given.
        low: inclusive lower bound (exclusive when ``low_open``), or None.
        high: inclusive upper bound, or None.
        low_open: the lower bound itself is refused.
        integer: require a whole number (an ``int``; a float such as 2.0 is refused).
        allow_inf: accept +inf (e.g. a fault that never ends).
        unit: shown after the bounds in the message ("s", "kg"...).
        error: the class raised for a value out of range.

    Raises:
        InvalidType: not a real number (strings, bools, None, lists...).
        error: not finite, or out of range.
    """
    kind = "a whole number" if integer else "a number"
    if not _is_real(value) or (integer and not isinstance(value, (numbers.Integral, np.integer))):
        raise InvalidType(f"{name} must be {kind}{f' [{unit}]' if unit else ''}, "
                          f"got {given(value)}.")
    x = int(value) if integer else float(value)
    if not integer and not (np.isfinite(x) or (allow_inf and x == np.inf)):
        raise error(f"{name} must be a finite number, got {value!r}.")
    too_low = low is not None and (x <= low if low_open else x < low)
    if too_low or (high is not None and x > high):
        lo = "" if low is None else f"{'>' if low_open else '>='} {low:.10g}"
        hi = "" if high is None else f"<= {high:.10g}"
        bounds = " and ".join(b for b in (lo, hi) if b)
        raise error(f"{name} must be {bounds}{f' {unit}' if unit else ''}, got {value!r}.")
    return x


def positive_scalar(name: str, value, error=InvalidParameter) -> float:
    """A finite number > 0 (see :func:`number`)."""
    return number(name, value, low=0.0, low_open=True, error=error)


def boolean(name: str, value) -> bool:
    """``value`` if it is a bool (true/false); a 1 or "yes" is refused, not guessed."""
    if not isinstance(value, (bool, np.bool_)):
        raise InvalidType(f"{name} must be true or false, got {given(value)}.")
    return bool(value)


def text(name: str, value, choices: Iterable[str] | None = None) -> str:
    """``value`` if it is a string (one of ``choices`` when given)."""
    if not isinstance(value, str):
        raise InvalidType(f"{name} must be a string, got {given(value)}.")
    if choices is not None and value not in tuple(choices):
        raise InvalidParameter(f"{name} must be one of {', '.join(choices)}; got {value!r}.")
    return value


def numeric_array(name: str, value, *, error=InvalidParameter) -> np.ndarray:
    """``value`` (a number or a nested list of numbers) as a float array; anything else refused."""
    if isinstance(value, (str, bytes, dict, set)) or value is None or \
            isinstance(value, (bool, np.bool_)):
        raise InvalidType(f"{name} must be a number or a list of numbers, got {given(value)}.")
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:   # ragged lists
        raise InvalidType(f"{name} must be a number or a list of numbers, got {given(value)} "
                          f"({exc}).") from None
    if arr.dtype.kind not in "iuf":
        raise InvalidType(f"{name} must be a number or a list of numbers, got {given(value)}.")
    return arr.astype(float)


def per_joint(name: str, value, size: int | None = None, *, positive: bool = False,
              nonnegative: bool = False, error=InvalidGain) -> np.ndarray:
    """Return ``value`` as a read-only 1-D float array.

    A scalar stays a length-1 array (broadcast to nv later with :func:`broadcast`);
    when ``size`` is given the length must be 1 or ``size``.

    Raises:
        InvalidType: not a number or a list of numbers.
        error: wrong shape, not finite, or of the wrong sign.
    """
    arr = np.atleast_1d(numeric_array(name, value, error=error)).copy()
    if arr.ndim != 1:
        raise error(f"{name} must be a scalar or a 1-D per-joint array, got shape {arr.shape}.")
    if arr.size == 0:
        raise error(f"{name} must have 1 value, or one per joint; got an empty list.")
    if size is not None and arr.size not in (1, size):
        raise error(f"{name} has {arr.size} entries; this arm needs 1 or {size} "
                    "(one per joint).")
    if not np.all(np.isfinite(arr)):
        raise error(f"{name} must be finite, got {arr}.")
    if positive and np.any(arr <= 0):
        raise error(f"{name} must be > 0 for every joint, got {arr}.")
    if nonnegative and np.any(arr < 0):
        raise error(f"{name} must be >= 0 for every joint, got {arr}.")
    arr.flags.writeable = False
    return arr


def broadcast(name: str, arr: ArrayLike, size: int, error=InvalidGain) -> np.ndarray:
    """Broadcast a per-joint array of length 1 or ``size`` to ``size`` (read-only copy)."""
    arr = np.asarray(arr, dtype=float)
    if arr.size == 1:
        out = np.full(size, float(arr.reshape(-1)[0]))
    elif arr.size == size:
        out = arr.astype(float).copy()
    else:
        raise error(f"{name} has {arr.size} entries; this arm has {size} joints. "
                    "Give one value, or one per joint.")
    out.flags.writeable = False
    return out


def vector(name: str, value, size: int | None = None, *, error=InvalidState,
           what: str = "") -> np.ndarray:
    """``value`` as a finite 1-D float vector (of length ``size`` when given).

    Args:
        name: what the vector is ("q", "v"...).
        value: array-like.
        size: the length required, or None for any.
        error: the class raised for a wrong shape or a non-finite entry.
        what: what each entry is, for the message ("configuration coordinate (nq)"...).

    Raises:
        InvalidType: not numbers; error: wrong shape or not finite.
    """
    arr = numeric_array(name, value, error=error)
    if size is not None and arr.shape != (size,):
        raise error(f"{name} must have shape ({size},), got {arr.shape}."
                    + (f" Pass one value per {what}." if what else ""))
    if arr.ndim != 1:
        raise error(f"{name} must be a 1-D vector, got shape {arr.shape}.")
    if not np.all(np.isfinite(arr)):
        bad = [int(i) for i in np.flatnonzero(~np.isfinite(arr))]
        raise error(f"{name} has non-finite entries at indices {bad}: {arr}.")
    return arr


def names(name: str, value, *, allow_empty: bool = True) -> tuple[str, ...]:
    """A tuple of distinct, non-empty names from a list (a bare string is refused, not split).

    Raises:
        InvalidType: a string, a non-iterable, or an entry that is not a string.
        InvalidParameter: an empty name, a repeated name, or an empty list when not allowed.
    """
    if isinstance(value, (str, bytes)):
        raise InvalidType(f"{name} must be a list of names, got the single string {value!r}; "
                          f"write [{value!r}].")
    try:
        items = tuple(value)
    except TypeError:
        raise InvalidType(f"{name} must be a list of names, got {given(value)}.") from None
    for item in items:
        if not isinstance(item, str):
            raise InvalidType(f"{name} must be a list of names (strings), got the entry "
                              f"{given(item)}.")
        if not item.strip():
            raise InvalidParameter(f"{name} has an empty name; give each joint's name.")
    repeated = sorted({n for n in items if items.count(n) > 1})
    if repeated:
        raise InvalidParameter(f"{name} names {', '.join(repeated)} more than once; "
                               "give each name once.")
    if not items and not allow_empty:
        raise InvalidParameter(f"{name} must name at least one entry.")
    return items


# --- resources ------------------------------------------------------------------


def available_memory() -> int:
    """Bytes of memory available now (physical; a conservative 1 GiB when unknown)."""
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):   # pragma: no cover - non-POSIX
        return 1 << 30


def check_memory(what: str, n_bytes: float, fix: str, *, share: float = 0.5) -> None:
    """Refuse up front a request whose estimate exceeds ``share`` of the available memory.

    Raises:
        ResourceLimit: the estimate (in the message) is too large; ``fix`` says what to change.
    """
    budget = share * available_memory()
    if n_bytes > budget:
        raise ResourceLimit(f"{what} would need about {_bytes(n_bytes)} of memory; "
                            f"{_bytes(budget)} is available for it. {fix}")


def _bytes(n: float) -> str:
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n / 1e3:.3g} kB"


# --- output paths -----------------------------------------------------------------


def _writable_ancestor(path: Path, shown: str) -> Path:
    """The nearest existing ancestor of ``path``; raise unless it is a folder we can write in."""
    anc = path
    while not anc.exists() and anc != anc.parent:
        anc = anc.parent
    if not anc.is_dir():
        raise OutputPathError(shown, f"'{anc}' is a file, so nothing can be created under it; "
                                     "choose a path in a folder.")
    try:
        fd, probe = tempfile.mkstemp(prefix=".ftc_pin-write-test-", dir=anc)
    except OSError as exc:
        raise OutputPathError(shown, f"cannot write in folder '{anc}' ({exc.strerror}); "
                                     "choose a folder you can write to.") from None
    os.close(fd)
    os.remove(probe)
    return anc


def _nonempty(value, option: str) -> Path:
    if value is None or not str(value).strip():
        raise OutputPathError("" if value is None else str(value),
                              f"{option} is empty; give a path, e.g. {option} out/run1.")
    return Path(os.path.expanduser(str(value)))


def _refuse_broken_link(path: Path, option: str, *, any_link: bool = False) -> None:
    """Refuse ``path`` when it or a folder above it is a symbolic link that points nowhere.

    A broken link looks absent to ``exists()``, so a write would replace the link or fail
    with "File exists" after the run; ``any_link`` refuses ``path`` itself when it is any
    link (an output *file*: ftc_pin replaces only plain files it wrote).
    """
    for p in (path, *path.parents):
        if not p.is_symlink():
            continue
        try:
            target = os.readlink(p)
        except OSError:
            target = "?"
        if not p.exists():
            raise OutputPathError(p, f"is a symbolic link to '{target}', which does not exist; "
                                     "ftc-pin does not write through a broken link: remove the "
                                     f"link or create its target, or choose another {option}.")
        if any_link and p == path:
            raise OutputPathError(p, f"is a symbolic link to '{target}'; ftc-pin replaces only "
                                     "plain files it wrote, never a link: give the real path, "
                                     f"or choose another {option}.")


def output_dir(value, option: str = "--out", *, force: bool = False,
               allow_existing: bool = False) -> Path:
    """Check an output *folder* before any work starts.

    Args:
        value: the folder given.
        option: the option's name, for the message.
        force: the user asked to replace what ftc_pin wrote there before.
        allow_existing: a non-empty folder is fine (e.g. a campaign resumes in it).

    Raises:
        OutputPathError: empty, an existing file, under a file, a broken symbolic link
            (or under one), not writable, or
            (without ``force``/``allow_existing``) a folder that already holds files.
    """
    path = _nonempty(value, option)
    _refuse_broken_link(path, option)
    if path.exists() and not path.is_dir():
        raise OutputPathError(path, f"is an existing file, not a folder; give {option} a folder "
                                    "path (or move the file away).")
    _writable_ancestor(path, str(path))
    if path.is_dir() and not (force or allow_existing):
        entries = sorted(p.name for p in path.iterdir())
        if entries:
            listed = ", ".join(entries[:4]) + (", ..." if len(entries) > 4 else "")
            raise OutputPathError(path, f"the folder already holds {len(entries)} entries "
                                        f"({listed}); pass --force to replace ftc_pin's outputs "
                                        f"there, or choose a new {option} folder.")
    return path


def output_file(value, option: str = "--out", *, suffixes: Iterable[str] = (),
                force: bool = False) -> Path:
    """Check an output *file* before any work starts.

    Args:
        value: the file given.
        option: the option's name, for the message.
        suffixes: accepted suffixes (".png"...), empty for any.
        force: replace an existing file.

    Raises:
        OutputPathError: empty, a folder, a symbolic link (or under a broken one), the
            wrong suffix, under a file, not
            writable, or an existing file without ``force``.
    """
    path = _nonempty(value, option)
    _refuse_broken_link(path, option, any_link=True)
    suffixes = tuple(suffixes)
    if path.is_dir():
        raise OutputPathError(path, f"is a folder; give {option} a file name"
                                    + (f" ending in {suffixes[0]}." if suffixes else "."))
    if suffixes and path.suffix.lower() not in suffixes:
        raise OutputPathError(path, f"{option} must end in {' or '.join(suffixes)}, got "
                                    f"'{path.suffix or '(no suffix)'}'.")
    _writable_ancestor(path.parent if path.parent != Path("") else Path("."), str(path))
    if path.exists() and not force:
        raise OutputPathError(path, "the file exists; pass --force to replace it, or choose "
                                    f"another {option}.")
    return path


# --- URDF intake ------------------------------------------------------------------

#: The numeric attributes of a URDF (element tag: attributes), each a number or a list of numbers.
URDF_NUMBERS = {"mass": ("value",), "origin": ("xyz", "rpy"), "axis": ("xyz",),
                "inertia": ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"),
                "limit": ("lower", "upper", "effort", "velocity")}


def urdf_value_problems(root) -> list[str]:
    """What is wrong with the numbers of a parsed URDF (an ElementTree root); empty when fine.

    Checks what a URDF parser silently accepts: a word or NaN where a number
    belongs, a negative mass, a movable joint's zero axis, a lower limit above the upper one.
    """
    problems = []
    for tag, attributes in URDF_NUMBERS.items():
        for element in root.iter(tag):
            for attribute in attributes:
                text = element.get(attribute)
                if text is None:
                    continue
                try:
                    values = [float(x) for x in text.split()]
                except ValueError:
                    values = None
                if values is None or not all(np.isfinite(values)):
                    problems.append(f"<{tag} {attribute}=\"{text}\"> is not a finite number")
                elif tag == "mass" and values and values[0] < 0:
                    problems.append(f"<mass value=\"{text}\"> is negative")
    for joint in root.iter("joint"):
        axis = joint.find("axis")
        if axis is not None and joint.get("type") in ("revolute", "continuous", "prismatic"):
            try:
                zero = not any(float(x) != 0 for x in axis.get("xyz", "1 0 0").split())
            except ValueError:
                zero = False   # reported above
            if zero:
                problems.append(f"joint '{joint.get('name')}' has the zero vector as its axis")
        limit = joint.find("limit")
        for key in ("effort", "velocity"):
            try:
                negative = limit is not None and float(limit.get(key, 0)) < 0
            except ValueError:
                negative = False   # reported above
            if negative:
                problems.append(f"joint '{joint.get('name')}' has a negative {key} limit "
                                f"({limit.get(key)}); limits are magnitudes (>= 0)")
        if limit is not None and joint.get("type") in ("revolute", "prismatic"):
            try:
                lower, upper = float(limit.get("lower", 0)), float(limit.get("upper", 0))
            except ValueError:
                continue
            if lower > upper:
                problems.append(f"joint '{joint.get('name')}' has lower limit {lower:g} above "
                                f"its upper limit {upper:g}")
    return problems


def inertia_problems(masses, inertias, names) -> list[str]:
    """Links whose mass is negative or whose rotational inertia (3×3) is not positive semi-definite."""
    problems = []
    for mass, inertia, name in zip(masses, inertias, names):
        inertia = np.asarray(inertia, dtype=float)
        scale = max(1.0, float(np.abs(inertia).max(initial=0.0)))
        if mass < 0 or not np.all(np.isfinite(inertia)) or \
                np.linalg.eigvalsh(0.5 * (inertia + inertia.T)).min() < -1e-9 * scale:
            problems.append(f"body of joint '{name}' has mass {mass:g} kg and an inertia that "
                            "is not positive semi-definite")
    return problems
