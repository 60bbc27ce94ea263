"""Scenario files (TOML) that override any field of a scenario and its gains.

A file holds top-level :class:`~ftc_pin.sim.scenario.Scenario` fields and tables
for the pieces; every key must exist in the dataclass it fills, so a
misspelt key is an error that names it (never silently ignored), and every
value is type-checked against its field before the dataclass sees it (the
message names the key, the expected type and what was given). Setting
``duration`` without ``metrics_window`` moves the window's end to the new
duration (its start to at most half of it), as the command line does::

    duration = 20.0
    dt = 0.001
    integrator = "ode3"            # euler | ode3 | rk4
    initial_offset = [0.1, 0.2]    # [rad], per joint

    [reference]                    # kind = "sinusoid" (the default): SinusoidReference
    amplitude = 0.2
    frequency = 0.1

    # or a set-point (HoldReference), or timed joint waypoints (WaypointReference):
    # [reference]
    # kind = "hold"
    # offset = [0.2, -0.1]         # [rad], from the centre
    # [reference]
    # kind = "waypoints"
    # points = [[0.0, 0.0], [0.4, -0.2], [0.1, 0.3]]   # offsets (absolute = true: positions)
    # times = [0.0, 2.0, 4.0]      # [s]; or leave out and give v_max and a_max
    # profile = "quintic"          # quintic | trapezoid
    # or a recorded trajectory (RecordedReference): CSV, NPZ or a ROS 2 bag folder
    # [reference]
    # kind = "file"
    # path = "recording.csv"       # relative to this file's folder
    # topic = "/joint_states"      # a bag with several trajectory topics
    # ignore_extra = false         # true: drop recorded joints the arm does not control
    # smoothing = 0.0              # λ of a smoothing spline (0: interpolate)
    # or an end-effector path (EndEffectorPath), offsets [m] from the home end-effector point,
    # turned into joint samples by damped least-squares CLIK when bound to the arm:
    # [reference]
    # kind = "ee_path"
    # shape = "circle"             # line (start, end) | circle (centre, radius, normal) |
    # duration = 4.0               # [s]              waypoints (points, times)
    # centre = [0.0, 0.0, -0.1]    # [m]
    # radius = 0.1                 # [m]
    # normal = "x"                 # the axis normal to the circle's plane
    # seed = [0.0, 1.0]            # where the first solve starts (default: the home)
    # orientation = "free"         # free | hold (keep the home end-effector orientation)

    [saturation]                   # Saturation
    limits = 100.0

    [friction]                     # Friction (or friction = false to remove it)
    viscous = 1.0
    coulomb = 0.4

    [external_force]               # ExternalForce (or external_force = false)
    force = [5.0, 0.0, 0.0]
    onset = 10.0

    [[faults]]                     # replaces the whole fault list
    kind = "loss_of_effectiveness" # loss_of_effectiveness | bias | lock_in_place | float | hard_over
    onset = 15.0
    effectiveness = 0.6
    inclusive = false

    [gains]                        # GainSet fields (k10, k20, k11, k21, beta, eso_bandwidth, z_weight)
    k10 = 5.0
    [gains.funnel]                 # Funnel fields
    mu_inf = 0.02
    [gains.rules.ctc]              # a baseline's TuningRule constants (ftc-pin tune writes them)
    bandwidth_scale = 1.5

A ``[reference]`` without ``kind`` (or with ``kind = "sinusoid"``) changes the scenario's
sinusoid field by field, as before; one with another kind builds that kind from its keys,
keeping the scenario's reference centre (the arm's home) unless ``centre`` is given.
``kind = "file"`` reads the recording at ``path`` (relative to the TOML file's folder) and keeps
the scenario's initial tracking error (:meth:`~ftc_pin.sim.scenario.Scenario.tracking`): its
centre is its own first sample, not the arm's home. ``kind = "ee_path"`` builds an
:class:`~ftc_pin.control.ee_path.EndEffectorPath` from its keys; it needs the arm, so its
CLIK runs when the simulator binds it (:func:`~ftc_pin.control.reference.bound`), and it too
keeps the initial tracking error. An unknown kind, or a key the kind does
not have, is refused in one line that lists the valid ones.

Python 3.11's ``tomllib`` reads the file (``tomli`` on 3.10), as UTF-8; a UTF-8
byte-order mark at its start (Windows editors save one) is accepted and skipped.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path
from typing import Any

from ftc_pin._validation import boolean, given, names, number, numeric_array, text
from ftc_pin.control.baselines.tuning_rule import TuningRule
from ftc_pin.control.ee_path import EndEffectorPath
from ftc_pin.control.funnel import Funnel
from ftc_pin.control.gains import GainSet
from ftc_pin.control.recorded import RecordedReference
from ftc_pin.control.reference import SinusoidReference
from ftc_pin.control.registry import controller_entry
from ftc_pin.control.waypoints import HoldReference, WaypointReference
from ftc_pin.exceptions import FtcPinError, ScenarioError
from ftc_pin.plant.actuators import FAULT_KINDS, Saturation
from ftc_pin.plant.disturbances import ExternalForce, Friction
from ftc_pin.sim.scenario import Scenario

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

_PIECES = {"reference": SinusoidReference, "saturation": Saturation, "friction": Friction,
           "external_force": ExternalForce}
#: The ``[reference] kind = ...`` values and the dataclass each builds.
REFERENCE_KINDS = {"sinusoid": SinusoidReference, "hold": HoldReference,
                   "waypoints": WaypointReference, "file": RecordedReference,
                   "ee_path": EndEffectorPath}
#: The keys of ``[reference] kind = "file"`` and their annotations.
FILE_KEYS = {"path": "str", "topic": "str", "ignore_extra": "bool", "smoothing": "float"}
_SCALAR_FIELDS = {"duration", "dt", "integrator", "initial_offset", "initial_velocity",
                  "metrics_window", "max_velocity"}


def _fields(cls) -> dict[str, str]:
    """{field name: its annotation (a string)} of a dataclass, private fields left out."""
    return {f.name: str(f.type) for f in dataclasses.fields(cls)
            if not f.name.startswith("_") and f.init}


def _typed(key: str, value, annotation: str):
    """``value`` checked against a field's annotation; TOML lists become arrays/tuples.

    Raises:
        InvalidType: the value's type does not fit the field (the message names
            ``key``, the expected type and what was given).
    """
    if value is None:
        return value
    if annotation == "bool":
        return boolean(key, value)
    if annotation == "str":
        return text(key, value)
    if annotation.startswith("tuple[str"):
        return names(key, (value,) if isinstance(value, str) else value, allow_empty=False)
    if annotation.startswith("tuple[float, float]"):
        if not isinstance(value, list) or len(value) != 2:
            raise ScenarioError(f"{key} must be a pair [t0, t1] of numbers, got {given(value)}.")
        return tuple(number(f"{key}[{i}]", x) for i, x in enumerate(value))
    if "ndarray" in annotation:
        arr = numeric_array(key, value)
        if annotation.startswith("np.ndarray | None") and arr.ndim != 1:
            raise ScenarioError(f"{key} must be a list of numbers (one per joint), got "
                                f"{given(value)}.")
        return arr
    if annotation == "float":
        return number(key, value, allow_inf=True)
    return value


def _build(cls, mapping, where: str, base=None):
    """cls(**mapping) (or replace(base, ...)), rejecting unknown keys and ill-typed values by name."""
    if not isinstance(mapping, dict):
        raise ScenarioError(f"[{where}] must be a table, got {given(mapping)}.")
    allowed = _fields(cls)
    values = {}
    for key, value in mapping.items():
        if key not in allowed:
            raise ScenarioError(f"unknown key '{key}' in [{where}]; valid keys: "
                                + ", ".join(sorted(allowed)) + ".")
        values[key] = _typed(f"[{where}] {key}", value, allowed[key])
    try:
        if base is not None:
            return dataclasses.replace(base, **values)
        return cls(**values)
    except FtcPinError as exc:
        raise ScenarioError(f"[{where}]: {exc}") from exc
    except (TypeError, ValueError) as exc:   # pragma: no cover - a field the checks above miss
        raise ScenarioError(f"[{where}]: {exc}") from exc


def _file_reference(table: dict, folder: Path | None) -> RecordedReference:
    """``[reference] kind = "file"`` → the recording read (``path`` relative to ``folder``)."""
    where = 'reference (kind = "file")'
    values = {}
    for key, value in table.items():
        if key not in FILE_KEYS:
            raise ScenarioError(f"unknown key '{key}' in [{where}]; valid keys: "
                                + ", ".join(sorted(FILE_KEYS)) + ".")
        values[key] = _typed(f"[{where}] {key}", value, FILE_KEYS[key])
    if "path" not in values:
        raise ScenarioError(f"[{where}] needs path = \"...\" (a .csv, an .npz or a rosbag2 "
                            "folder, relative to the scenario file's folder).")
    path = Path(values.pop("path"))
    if folder is not None and not path.is_absolute():
        path = folder / path
    try:
        return RecordedReference.from_file(path, **values)
    except FtcPinError as exc:
        raise ScenarioError(f"[{where}]: {exc}") from exc


def _reference(table, base, folder: Path | None = None):
    """The [reference] table → a reference of its ``kind`` (module docstring)."""
    if not isinstance(table, dict):
        raise ScenarioError(f"[reference] must be a table, got {given(table)}.")
    table = dict(table)
    if "kind" not in table:
        if isinstance(base, SinusoidReference):
            return _build(SinusoidReference, table, "reference", base=base)
        return _build(SinusoidReference, table, "reference")
    kind = table.pop("kind")
    if not isinstance(kind, str) or kind not in REFERENCE_KINDS:
        raise ScenarioError("[reference] kind must be one of " + ", ".join(REFERENCE_KINDS)
                            + f", got {given(kind)}.")
    if kind == "file":
        return _file_reference(table, folder)
    cls = REFERENCE_KINDS[kind]
    where = f"reference (kind = \"{kind}\")"
    if kind == "ee_path":   # its centre is a circle's, not the scenario's configuration
        return _build(cls, table, where)
    if isinstance(base, cls) and kind == "sinusoid":
        return _build(cls, table, where, base=base)
    centre = getattr(base, "centre", None)
    if "centre" not in table and centre is not None and not table.get("absolute", False):
        table["centre"] = [float(x) for x in centre]
    return _build(cls, table, where)


def reference_table(reference) -> dict:
    """The ``[reference]`` mapping that :func:`apply_overrides` turns back into ``reference``.

    Raises:
        ScenarioError: the reference is not one of :data:`REFERENCE_KINDS` (a custom kind has
            no TOML form).
    """
    kinds = {cls: kind for kind, cls in REFERENCE_KINDS.items()}
    cls = type(reference)
    if cls not in kinds:
        raise ScenarioError(f"a {cls.__name__} has no [reference] table; the kinds are "
                            + ", ".join(REFERENCE_KINDS) + ".")
    kind = kinds[cls]
    if kind == "file":
        if reference.path is None:
            raise ScenarioError("a RecordedReference built from arrays has no [reference] table "
                                "(it names no file); save it (numpy.savez: t, q, names) and "
                                "read it with RecordedReference.from_file.")
        out = {"kind": "file", "path": str(Path(reference.path).resolve())}
        if reference.topic is not None:
            out["topic"] = reference.topic
        return {**out, "ignore_extra": bool(reference.ignore_extra),
                "smoothing": float(reference.smoothing)}
    table: dict[str, Any] = {"kind": kind}
    for name in _fields(cls):
        value = getattr(reference, name)
        if value is not None:
            table[name] = value.tolist() if hasattr(value, "tolist") else value
    return table


def _faults(value, source: str) -> tuple:
    if not isinstance(value, list) or not all(isinstance(e, dict) for e in value):
        raise ScenarioError(f"'faults' must be an array of tables ([[faults]] with a kind = ...) "
                            f"in {source}, got {given(value)}.")
    faults = []
    for i, entry in enumerate(value):
        entry = dict(entry)
        kind = entry.pop("kind", None)
        if kind not in FAULT_KINDS:
            raise ScenarioError(f"faults[{i}].kind must be one of "
                                + ", ".join(FAULT_KINDS) + f", got {given(kind)}.")
        faults.append(_build(FAULT_KINDS[kind], entry, f"faults[{i}] ({kind})"))
    return tuple(faults)


def _rules(table, gains: GainSet) -> tuple:
    """[gains.rules.NAME] tables → GainSet.rules (each a TuningRule over the current one)."""
    if not isinstance(table, dict):
        raise ScenarioError(f"[gains.rules] must hold one table per controller "
                            f"([gains.rules.ctc]), got {given(table)}.")
    rules = dict(gains.rules)
    for name, values in table.items():
        try:
            controller_entry(name)
        except FtcPinError as exc:
            raise ScenarioError(f"[gains.rules.{name}]: {exc}") from exc
        rules[name] = _build(TuningRule, values, f"gains.rules.{name}", base=gains.rule_for(name))
    return tuple(rules.items())


def apply_overrides(data: dict, scenario: Scenario, gains: GainSet | None = None,
                    source: str = "scenario",
                    folder=None) -> tuple[Scenario, GainSet | None]:
    """Apply a parsed TOML mapping to (scenario, gains); returns the new pair.

    ``folder``: where a relative ``[reference] path`` is found (the TOML file's folder; None:
    the working directory).

    Raises:
        ScenarioError: an unknown key (named), a value of the wrong type (key,
            expected type and the value given), or a value the dataclass refuses.
    """
    try:
        return _apply(dict(data), scenario, gains, source,
                      None if folder is None else Path(folder))
    except FtcPinError as exc:   # every message names the file once
        if isinstance(exc, ScenarioError) and source in str(exc):
            raise
        raise ScenarioError(f"{source}: {exc}") from exc


def _apply(data: dict, scenario: Scenario, gains: GainSet | None, source: str,
           folder: Path | None = None):
    gains_table = data.pop("gains", None)
    updates: dict[str, Any] = {}
    scenario_fields = _fields(Scenario)
    for key, value in data.items():
        if key == "reference":
            updates[key] = _reference(value, scenario.reference, folder)
        elif key in _PIECES:
            if value is False:
                if key in ("friction", "external_force"):
                    updates[key] = None
                    continue
                raise ScenarioError(f"'{key}' cannot be removed (false) in {source}.")
            base = getattr(scenario, key)
            updates[key] = _build(_PIECES[key], value, key, base=base)
        elif key == "faults":
            updates["faults"] = _faults(value, source)
        elif key in _SCALAR_FIELDS:
            updates[key] = _typed(key, value, scenario_fields[key])
        else:
            raise ScenarioError(f"unknown key '{key}' in {source}; valid keys: "
                                + ", ".join(sorted(_SCALAR_FIELDS | set(_PIECES)
                                                   | {"faults", "gains"})) + ".")
    if "duration" in updates and "metrics_window" not in updates:
        T = updates["duration"]
        t0 = scenario.metrics_window[0]
        updates["metrics_window"] = (min(t0, 0.5 * T), T)
    recorded = isinstance(updates.get("reference"), (RecordedReference, EndEffectorPath))
    if recorded and "initial_offset" not in updates:   # keep e(0): Scenario.tracking
        updates["initial_offset"] = scenario.tracking(updates["reference"]).initial_offset
    try:
        scenario = dataclasses.replace(scenario, **updates)
    except FtcPinError as exc:
        raise ScenarioError(f"{source}: {exc}") from exc
    if gains_table is not None:
        if not isinstance(gains_table, dict):
            raise ScenarioError(f"'gains' must be a table ([gains]) in {source}, got "
                                f"{given(gains_table)}.")
        if gains is None:
            gains = GainSet()
        gains_table = dict(gains_table)
        funnel_table = gains_table.pop("funnel", None)
        rules_table = gains_table.pop("rules", None)
        gains_values: dict[str, Any] = {}
        if funnel_table is not None:
            gains_values["funnel"] = _build(Funnel, funnel_table, "gains.funnel",
                                            base=gains.funnel)
        if rules_table is not None:
            gains_values["rules"] = _rules(rules_table, gains)
        gains = _build(GainSet, gains_table, "gains", base=dataclasses.replace(gains, **gains_values))
    return scenario, gains


def read_scenario_file(path) -> dict:
    """The parsed TOML mapping of a scenario file.

    The file is read as UTF-8, a byte-order mark at its start skipped (TOML allows none, so
    ``tomllib`` alone would stop at "line 1, column 1").

    Raises:
        ScenarioError: the name is empty, the file is missing, a folder, empty (0 bytes or
            blank), or not UTF-8 TOML.
    """
    if path is None or not str(path).strip():
        raise ScenarioError("the scenario file name is empty; give a .toml file.")
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"scenario file not found: '{path}'"
                            + (" (it is a folder)" if path.is_dir() else "")
                            + ". Check the path.")
    try:
        content = path.read_text(encoding="utf-8-sig")   # "-sig": a BOM is skipped
        if not content.strip():   # a 0-byte file is a failed write more often than a choice
            raise ScenarioError(f"scenario file '{path}' is empty ({path.stat().st_size} bytes): "
                                "it changes nothing (a failed write?); give a file with at least "
                                "one setting, or drop --scenario.")
        return tomllib.loads(content)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"scenario file '{path}' is not valid TOML: {exc}.") from exc
    except (UnicodeDecodeError, OSError) as exc:
        raise ScenarioError(f"cannot read scenario file '{path}': {exc}. It must be a "
                            "UTF-8 TOML text file.") from exc


def load_scenario_file(path, scenario: Scenario, gains: GainSet | None = None):
    """Read a TOML file and apply it to (scenario, gains) with :func:`apply_overrides`.

    Raises:
        ScenarioError: the file is missing, not TOML, or has an unknown or ill-typed key.
    """
    return apply_overrides(read_scenario_file(path), scenario, gains, source=str(path),
                           folder=Path(path).parent)
