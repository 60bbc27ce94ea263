"""Reading a recorded joint trajectory from a file: CSV, NPZ or a ROS 2 bag (docs/design.md §10).

Each reader gives a :class:`Recording` (times, joint names, positions, optional velocities and
accelerations); :class:`~ftc_pin.control.recorded.RecordedReference` checks the samples.

* **CSV** (``.csv``): a header row, then one row per sample, comma-separated; lines starting with
  ``#`` and blank lines are skipped. The first column is ``t`` [s]; every other column is a
  joint's position, named by the joint (``shoulder_pan_joint``) [rad or m]; a column
  ``<joint>.v`` is that joint's velocity, ``<joint>.a`` its acceleration. Velocity (or
  acceleration) columns are given for every joint or for none.
* **NPZ** (``.npz``, ``numpy.savez``): arrays ``t`` (m,), ``q`` (m, n), ``names`` (n,) strings,
  optional ``v`` and ``a`` (m, n).
* **ROS 2 bag** (a rosbag2 folder, MCAP or sqlite3 storage; its ``.mcap``/``.db3`` file names
  its folder), read with ``rosbags.highlevel.AnyReader`` (no ROS installation): a topic of
  ``sensor_msgs/msg/JointState`` (name, position, velocity; one sample per message, timed by
  ``header.stamp``, or by the bag's receive time when stamps are zero), or one
  ``trajectory_msgs/msg/JointTrajectory`` message (joint_names; points with positions,
  velocities, accelerations and ``time_from_start``). ``topic`` picks one when the bag has
  several such topics. Times are taken relative to the first sample in integer nanoseconds.
"""

from __future__ import annotations

import csv
import zipfile
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ftc_pin.exceptions import ReferenceFileError

JOINT_STATE = "sensor_msgs/msg/JointState"
JOINT_TRAJECTORY = "trajectory_msgs/msg/JointTrajectory"
#: The message types a bag topic may carry.
BAG_TYPES = (JOINT_STATE, JOINT_TRAJECTORY)


class Recording(NamedTuple):
    """What a file holds (shapes: m samples, n joints).

    times (m,) [s]; names (n,); positions (m, n); velocities and accelerations (m, n) or
    None; source, what messages call it; topic, the bag topic read (None for a file).
    """

    times: np.ndarray
    names: tuple[str, ...]
    positions: np.ndarray
    velocities: np.ndarray | None
    accelerations: np.ndarray | None
    source: str
    topic: str | None = None


def read_recording(path, *, topic: str | None = None) -> Recording:
    """The recording in ``path`` (module docstring), by its kind.

    Raises:
        ReferenceFileError: the path is empty or missing, of an unknown kind, unreadable, or
            (a bag) without the topic or message type.
    """
    if path is None or not str(path).strip():
        raise ReferenceFileError("the reference file name is empty; give a .csv, .npz or a "
                                 "rosbag2 folder.")
    path = Path(path)
    if not path.exists():
        raise ReferenceFileError(f"reference file not found: '{path}'. Check the path.")
    suffix = path.suffix.lower()
    if topic is not None and not (path.is_dir() or suffix in (".mcap", ".db3")):
        raise ReferenceFileError(f"topic '{topic}' is for a ROS 2 bag; '{path}' is a "
                                 f"{suffix or 'plain'} file: drop the topic.")
    try:
        if path.is_dir() or suffix in (".mcap", ".db3"):
            return _bag(path, topic)
        if suffix == ".csv":
            return _csv(path)
        if suffix == ".npz":
            return _npz(path)
    except ReferenceFileError:
        raise
    except (OSError, UnicodeDecodeError, ValueError, KeyError, EOFError,
            zipfile.BadZipFile) as exc:
        raise ReferenceFileError(f"cannot read reference file '{path}': "
                                 f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}"
                                 ". Check that it is the file meant, written completely.") from exc
    raise ReferenceFileError(f"reference file '{path}' is of an unknown kind ('{suffix}'): give "
                             "a .csv, an .npz, or a rosbag2 folder (MCAP or sqlite3).")


def _float(text: str, line: int, column: str, source: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ReferenceFileError(f"{source}: line {line}, column '{column}' is {text.strip()!r}, "
                                 "not a number.") from None


def _csv(path: Path) -> Recording:
    source = f"'{path}'"
    with path.open(newline="", encoding="utf-8-sig") as handle:
        rows = [(i + 1, row) for i, row in enumerate(csv.reader(handle))
                if row and any(c.strip() for c in row) and not row[0].lstrip().startswith("#")]
    if not rows:
        raise ReferenceFileError(f"{source} is empty; give a header row (t, then joint names) "
                                 "and one row per sample.")
    header = [c.strip() for c in rows[0][1]]
    if header[0] != "t":
        raise ReferenceFileError(f"{source}: the first column must be 't' (time [s]), got "
                                 f"{header[0]!r}; the header row is t, then one column per joint.")
    width = len(header)
    table = np.empty((len(rows) - 1, width))
    for r, (line, row) in enumerate(rows[1:]):
        if len(row) != width:
            raise ReferenceFileError(f"{source}: line {line} has {len(row)} values; the header "
                                     f"has {width}.")
        table[r] = [_float(x, line, header[c], source) for c, x in enumerate(row)]
    joints = [h for h in header[1:] if not h.endswith((".v", ".a"))]
    columns = {h: c for c, h in enumerate(header)}
    if len(columns) != width:
        twice = next(h for h in header if header.count(h) > 1)
        raise ReferenceFileError(f"{source}: column '{twice}' appears twice in the header.")
    derived = []
    for suffix in (".v", ".a"):
        named = [h for h in header[1:] if h.endswith(suffix)]
        stray = [h for h in named if h[:-2] not in joints]
        if stray:
            raise ReferenceFileError(f"{source}: column '{stray[0]}' names no joint column "
                                     f"'{stray[0][:-2]}'.")
        lacking = [j for j in joints if j + suffix not in columns]
        if named and lacking:
            raise ReferenceFileError(f"{source}: '{suffix}' columns for some joints but not "
                                     f"{', '.join(lacking)}; give them for every joint or none.")
        derived.append(table[:, [columns[j + suffix] for j in joints]] if named else None)
    return Recording(table[:, 0], tuple(joints), table[:, [columns[j] for j in joints]],
                     derived[0], derived[1], source)


def _npz(path: Path) -> Recording:
    source = f"'{path}'"
    with np.load(path, allow_pickle=False) as data:
        keys = set(data.files)
        missing = [k for k in ("t", "q", "names") if k not in keys]
        if missing:
            raise ReferenceFileError(f"{source} has no array {', '.join(missing)}; an .npz "
                                     "recording holds t (m,), q (m, n), names (n,) and optional "
                                     f"v, a (it has {', '.join(sorted(keys)) or 'none'}).")
        names = data["names"]
        if names.dtype.kind not in "US":
            raise ReferenceFileError(f"{source}: 'names' must be strings (the joint names), "
                                     f"got dtype {names.dtype}.")
        return Recording(data["t"], tuple(str(n) for n in np.ravel(names)), data["q"],
                         data["v"] if "v" in keys else None,
                         data["a"] if "a" in keys else None, source)


def _bag(path: Path, topic: str | None) -> Recording:
    from rosbags.highlevel import AnyReader, AnyReaderError

    folder = path.parent if path.is_file() and (path.parent / "metadata.yaml").is_file() else path
    if folder.is_dir() and not (folder / "metadata.yaml").is_file():
        raise ReferenceFileError(f"'{folder}' is a folder but not a ROS 2 bag (no metadata.yaml); "
                                 "give a rosbag2 folder, a .csv or an .npz.")
    try:
        with AnyReader([folder]) as reader:
            conns = _topic(reader, folder, topic)
            messages = [(stamp, reader.deserialize(raw, conn.msgtype))
                        for conn, stamp, raw in reader.messages(connections=conns)]
            kind, name = conns[0].msgtype, conns[0].topic
    except ReferenceFileError:
        raise
    except Exception as exc:   # rosbags' own errors (reader, storage, serde) have no common base
        if not (isinstance(exc, AnyReaderError) or type(exc).__module__.startswith("rosbags")):
            raise
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ReferenceFileError(f"cannot read ROS 2 bag '{folder}': {first}. Give a rosbag2 "
                                 "folder (metadata.yaml and its .mcap or .db3).") from exc
    source = f"'{folder}' topic {name}"
    if not messages:
        raise ReferenceFileError(f"{source} has no messages.")
    rec = _joint_states(messages, source) if kind == JOINT_STATE else _trajectory(messages, source)
    return rec._replace(topic=name)


def _topic(reader, folder: Path, topic: str | None) -> list:
    """The connections of the one trajectory topic (``topic``, or the only one)."""
    found = {c.topic: c.msgtype for c in reader.connections}
    listed = ", ".join(f"{t} ({m})" for t, m in sorted(found.items())) or "none"
    if topic is not None:
        if topic not in found:
            raise ReferenceFileError(f"ROS 2 bag '{folder}' has no topic {topic}; its topics: "
                                     f"{listed}.")
        if found[topic] not in BAG_TYPES:
            raise ReferenceFileError(f"ROS 2 bag '{folder}': topic {topic} carries "
                                     f"{found[topic]}; a reference is read from "
                                     f"{' or '.join(BAG_TYPES)}.")
    else:
        usable = sorted(t for t, m in found.items() if m in BAG_TYPES)
        if not usable:
            raise ReferenceFileError(f"ROS 2 bag '{folder}' has no {' or '.join(BAG_TYPES)} "
                                     f"topic (its topics: {listed}).")
        if len(usable) > 1:
            raise ReferenceFileError(f"ROS 2 bag '{folder}' has {len(usable)} trajectory topics "
                                     f"({', '.join(usable)}); give the one to follow (topic = "
                                     "\"...\", --reference-topic).")
        topic = usable[0]
    return [c for c in reader.connections if c.topic == topic]


def _ns(sec, nanosec) -> int:
    return int(sec) * 1_000_000_000 + int(nanosec)


def _joint_states(messages, source: str) -> Recording:
    names = tuple(str(n) for n in messages[0][1].name)
    stamps = [_ns(m.header.stamp.sec, m.header.stamp.nanosec) for _, m in messages]
    ticks = stamps if all(stamps) else [int(t) for t, _ in messages]
    q = np.empty((len(messages), len(names)))
    v = np.empty_like(q)
    has_v = True
    for k, (_, msg) in enumerate(messages):
        order = [str(n) for n in msg.name]
        if sorted(order) != sorted(names) or len(msg.position) != len(order):
            raise ReferenceFileError(
                f"{source}: message {k} names joints {', '.join(order)} with "
                f"{len(msg.position)} positions; message 0 names {', '.join(names)}: every "
                "JointState of the topic must carry the same joints, one position each.")
        index = [order.index(n) for n in names]
        q[k] = np.asarray(msg.position, dtype=float)[index]
        if len(msg.velocity) == len(order):
            v[k] = np.asarray(msg.velocity, dtype=float)[index]
        else:
            has_v = False
    t = np.array([(x - ticks[0]) * 1e-9 for x in ticks])
    return Recording(t, names, q, v if has_v else None, None, source)


def _trajectory(messages, source: str) -> Recording:
    if len(messages) != 1:
        raise ReferenceFileError(f"{source} holds {len(messages)} JointTrajectory messages; a "
                                 "reference follows one: give a bag (or topic) with one.")
    msg = messages[0][1]
    names = tuple(str(n) for n in msg.joint_names)
    points = list(msg.points)
    n = len(names)
    bad = [k for k, p in enumerate(points) if len(p.positions) != n]
    if bad:
        raise ReferenceFileError(f"{source}: point {bad[0]} has {len(points[bad[0]].positions)} "
                                 f"positions for {n} joints ({', '.join(names)}).")
    ticks = [_ns(p.time_from_start.sec, p.time_from_start.nanosec) for p in points]
    t = np.array([(x - ticks[0]) * 1e-9 for x in ticks]) if ticks else np.zeros(0)
    q = np.array([np.asarray(p.positions, dtype=float) for p in points]).reshape(len(points), n)

    def optional(attr):
        rows = [np.asarray(getattr(p, attr), dtype=float) for p in points]
        return np.array(rows) if rows and all(len(r) == n for r in rows) else None

    v = optional("velocities")
    return Recording(t, names, q, v, optional("accelerations") if v is not None else None,
                     source)
