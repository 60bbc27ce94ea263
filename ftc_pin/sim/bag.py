"""A run as a ROS 2 bag (rosbag2, MCAP storage), with standard message types only.

:func:`write_bag` writes a :class:`~ftc_pin.sim.result.SimResult` as a rosbag2 bag folder
(``metadata.yaml`` + one ``.mcap`` file) that Foxglove, PlotJuggler, ``ros2 bag`` and any
MCAP reader open without ftc_pin. The types are ROS 2 Humble's (``rosbags``' typestore);
every stamp (message log time and ``header.stamp``) is the simulated time from 0,
``round(t·1e9)`` ns. Topics (docs/design.md §13):

==========================  =========================================  =======================================
topic                       type                                       content, per sample t_k
==========================  =========================================  =======================================
``/joint_states``           ``sensor_msgs/msg/JointState``             ``name``: the joint names (nv);
                                                                       ``position``: the result's ``position``
                                                                       (q ⊖ neutral); ``velocity``: ``v``;
                                                                       ``effort``: ``tau``, the torque the
                                                                       actuators apply (after saturation and
                                                                       the actuator fault, before friction and
                                                                       the external force)
``/joint_states_desired``   ``sensor_msgs/msg/JointState``             ``position``: ``position_ref`` (q_d ⊖
                                                                       neutral); ``velocity``: ``v_ref`` (ẋd);
                                                                       ``effort`` empty
``/effort_commands``        ``std_msgs/msg/Float64MultiArray``         ``data``: ``u``, the controller's
                                                                       command held over [t_k, t_k+1)
                                                                       (sat(u_law) with the known limits;
                                                                       u_law in strict mode), one dimension
                                                                       "joints"
``/diagnostics``            ``diagnostic_msgs/msg/DiagnosticArray``    only at event times: one
                                                                       ``DiagnosticStatus`` per event
                                                                       (:func:`run_events`)
==========================  =========================================  =======================================

Positions are angles: a continuous joint (two entries (cos θ, sin θ) of q, nq ≠ nv) is written
as θ = atan2(sin θ, cos θ) ∈ (−π, π], which is what the result's ``position`` holds (q ⊖ neutral,
:func:`~ftc_pin.sim.simulator.simulate`); a revolute joint's angle is q itself. JointState is
unit-agnostic: a revolute joint is in rad, rad/s and N·m, a prismatic one in m, m/s and N (the
bag's ``custom_data`` ``ftc_pin_joint_units`` says which, when :func:`write_bag` is given the model).
The values are the result's float64 numbers, bit for bit. A diverged run's bag holds the
samples the run has, and its divergence as an ERROR status.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ftc_pin._outputs import atomic_write_tree
from ftc_pin.exceptions import InvalidType, MissingDependency, OutputPathError

#: The topics of a bag, in the order they are added (``docs/design.md`` §13).
JOINT_STATES = "/joint_states"
DESIRED_JOINT_STATES = "/joint_states_desired"
EFFORT_COMMANDS = "/effort_commands"
DIAGNOSTICS = "/diagnostics"

#: DiagnosticStatus levels (``diagnostic_msgs/msg/DiagnosticStatus``: byte OK, WARN, ERROR).
OK, WARN, ERROR = 0, 1, 2

#: ``hardware_id`` of every status: what in ftc_pin raised it.
SOURCE_DIAGNOSER = "ftc_pin/diagnoser"
SOURCE_FUNNEL = "ftc_pin/funnel"
SOURCE_OBSERVER = "ftc_pin/observer"
SOURCE_SIMULATOR = "ftc_pin/simulator"


def bag_name(controller: str) -> str:
    """The bag folder of one controller's run in a run folder: ``<controller>_bag``.

    Not ``<controller>.bag``: a ``.bag`` suffix is a ROS 1 bag to readers that go by the name
    (rosbags' ``AnyReader`` then fails on the folder: "Is a directory").
    """
    return f"{controller}_bag"


@dataclass(frozen=True)
class BagEvent:
    """One event of a run, as one ``DiagnosticStatus`` on ``/diagnostics``.

    Attributes:
        t: the sample time it happened at [s].
        level: :data:`OK`, :data:`WARN` or :data:`ERROR`.
        name: the joint it concerns (or "run" for the whole run).
        message: one line.
        source: ``hardware_id``: ``ftc_pin/diagnoser``, ``/funnel``, ``/observer`` or ``/simulator``.
        values: (key, value) pairs, values as text (numbers with ``repr``: exact float64).
    """

    t: float
    level: int
    name: str
    message: str
    source: str
    values: tuple[tuple[str, str], ...] = ()


def _num(x) -> str:
    return "nan" if x is None else repr(float(x))


def _sample(result, t: float) -> int:
    """The row of the sample at time ``t`` (events are recorded at sample times)."""
    return int(np.clip(np.searchsorted(result.t, t - 1e-12), 0, len(result.t) - 1))


def _diagnosis_events(result) -> list[BagEvent]:
    """The diagnoser's findings: detected (WARN), classified (ERROR), cleared (OK)."""
    names = list(result.joint_names)
    alpha, bias = result.arrays.get("alpha_hat"), result.arrays.get("bias_hat")
    out = []
    for d in result.diagnoses:
        joint, j = str(d["joint"]), names.index(str(d["joint"]))
        final = (("kind", str(d["kind"])), ("alpha_hat_final", _num(d.get("effectiveness"))),
                 ("bias_hat_final", _num(d.get("bias"))))

        def at(t: float, j: int = j) -> tuple[tuple[str, str], ...]:
            if alpha is None or bias is None:
                return ()
            k = _sample(result, t)
            return (("alpha_hat", _num(alpha[k, j])), ("bias_hat", _num(bias[k, j])))

        out.append(BagEvent(float(d["t"]), WARN, joint, f"fault detected on {joint}",
                            SOURCE_DIAGNOSER, (("event", "fault_detected"), *at(d["t"]), *final)))
        if d.get("classified_at") is not None:
            t = float(d["classified_at"])
            out.append(BagEvent(t, ERROR, joint, f"fault diagnosed on {joint}: {d['kind']}",
                                SOURCE_DIAGNOSER, (("event", "fault_diagnosed"), *at(t), *final)))
        if d.get("cleared") is not None:
            t = float(d["cleared"])
            out.append(BagEvent(t, OK, joint, f"fault cleared on {joint}", SOURCE_DIAGNOSER,
                                (("event", "fault_cleared"), *at(t), *final)))
    return out


def _funnel_events(result) -> list[BagEvent]:
    """e1 leaving the funnel (WARN, with μ and e1) and coming back inside (OK)."""
    names = list(result.joint_names)
    reset_mu = {(r["t"], joint): mu for r in result.metadata.get("funnel_resets", [])
                for joint, mu in zip(r["joints"], r["mu0"])}
    t, n = result.t, len(result.t)
    out = []
    for episode in result.funnel_violations():
        j, k = names.index(episode.joint), _sample(result, episode.start)
        values = [("event", "funnel_exit"), ("e1", _num(result.e[k, j])),
                  ("lower", _num(result.lower[k, j])), ("upper", _num(result.upper[k, j]))]
        if (episode.start, episode.joint) in reset_mu:
            values.append(("funnel_reset_mu0", _num(reset_mu[(episode.start, episode.joint)])))
        out.append(BagEvent(episode.start, WARN, episode.joint,
                            f"e1 left the funnel on {episode.joint}", SOURCE_FUNNEL, tuple(values)))
        back = _sample(result, episode.end) + 1
        if back < n:
            out.append(BagEvent(float(t[back]), OK, episode.joint,
                                f"e1 back inside the funnel on {episode.joint}", SOURCE_FUNNEL,
                                (("event", "funnel_return"),)))
    out += [BagEvent(float(tr), OK, "run", "nominal funnel restored", SOURCE_FUNNEL,
                     (("event", "funnel_restored"),))
            for tr in result.metadata.get("funnel_restored", [])]
    return out


def run_events(result) -> list[BagEvent]:
    """The events of a run, in time order: what ``/diagnostics`` carries.

    The fault diagnoser's findings (``result.diagnoses``: detected WARN, classified ERROR with
    its kind, cleared OK; values α̂ and ũ̂ [N·m] at that sample and at the alarm's end), the
    funnel's exits (WARN, e1 and the bounds [rad]; μ0' of a funnel reset) and returns (OK), the
    nominal funnel restored (OK), the ESO re-initialisations (WARN) and a divergence (ERROR, its
    one-line message, at the divergence time: after the last sample). Empty for a run without
    any. The events of one sample time share one DiagnosticArray.
    """
    out = _diagnosis_events(result) + _funnel_events(result)
    out += [BagEvent(float(tr), WARN, "run", "ESO re-initialised", SOURCE_OBSERVER,
                     (("event", "observer_reset"),))
            for tr in result.metadata.get("observer_resets", [])]
    d = result.divergence
    if d is not None:
        out.append(BagEvent(d.t, ERROR, d.joint,
                            d.message.splitlines()[0] if d.message else "the run diverged",
                            SOURCE_SIMULATOR, (("event", d.stopped_by), ("quantity", d.quantity))))
    return sorted(out, key=lambda e: e.t)


def stamps_ns(t) -> np.ndarray:
    """Simulated times [s] as integer nanoseconds from 0, ``round(t·1e9)``, shape as ``t``."""
    return np.rint(np.asarray(t, dtype=float) * 1e9).astype(np.int64)


def require_bag_writer():
    """(Writer, StoragePlugin, the ROS 2 Humble typestore) of rosbags; a command calls it before any run.

    Imported here, not at module level: ``import ftc_pin`` does not load rosbags.

    Raises:
        MissingDependency: rosbags is missing or older than 0.10.10 (no ``StoragePlugin`` before
            0.10.9; 0.10.9's reader skips an MCAP chunk that starts at t = 0, as every bag's does).
    """
    try:
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore
    except ImportError as exc:
        raise MissingDependency(f"writing a ROS 2 bag needs rosbags >= 0.10.10 ({exc}); install "
                                "it with `pip install 'rosbags>=0.10.10,<0.12'`.") from None
    return Writer, StoragePlugin, get_typestore(Stores.ROS2_HUMBLE)


def _custom_data(result, model) -> dict[str, str]:
    """The bag's ``custom_data`` (metadata.yaml): what run it is, as text."""
    data = {"ftc_pin_robot": str(result.robot), "ftc_pin_controller": str(result.controller),
            "ftc_pin_dt": repr(float(result.dt)), "ftc_pin_integrator": str(result.integrator),
            "ftc_pin_status": ("diverged" if result.divergence is not None
                               else "degenerate" if result.degenerate else "ok")}
    if model is not None:
        from ftc_pin.model.units import units_of

        data["ftc_pin_joint_units"] = json.dumps([u.as_dict() for u in units_of(model)],
                                                 ensure_ascii=False)
    return data


#: The sentinel stamp of a template message (sec, nanosec): found once in its bytes.
_PROBE_SEC, _PROBE_NSEC = 0x12345678, 0x0ABCDEF0


def _serialized_rows(serialize, make, columns: list, ns: np.ndarray, stamped: bool) -> list:
    """The CDR bytes of one topic's n messages, the same as ``serialize(make(ns_k, rows_k))`` each.

    A topic's messages differ only in their stamp and their float64 arrays (same lengths, same
    names), so one template message with sentinel values is serialized by rosbags and the varying
    bytes are written into n copies of it at once (a 30 s run: 30 001 messages). The rows at the
    start, middle and end are checked against rosbags' own serializer, and every message is
    serialized one by one when they differ (another byte order, a layout the sentinels do not
    locate).

    Args:
        serialize: ``make``'s message → bytes (rosbags' CDR serializer for the type).
        make: (stamp [ns], one row per column) → message.
        columns: float64 arrays (n, m_i), in the message's field order; m_i may be 0.
        ns: the stamps, (n,) int64 [ns].
        stamped: the message has a ``header.stamp``.
    """
    import sys

    n = len(ns)
    probe = [np.arange(c.shape[1], dtype=np.float64) + 1000.0 * (i + 1) + 0.25
             for i, c in enumerate(columns)]
    raw = bytes(serialize(make(_PROBE_SEC * 1_000_000_000 + _PROBE_NSEC, probe)))
    slots = []
    for p, c in zip(probe, columns):
        if c.shape[1]:
            slots.append((raw.find(p.tobytes()), c, raw.count(p.tobytes())))
    stamp_bytes = np.array([_PROBE_SEC, _PROBE_NSEC], dtype="<u4").tobytes()
    at = raw.find(stamp_bytes) if stamped else 0
    if sys.byteorder != "little" or raw[1:2] != b"\x01" or any(k != 1 for *_, k in slots) \
            or (stamped and raw.count(stamp_bytes) != 1):
        return [serialize(make(int(ns[k]), [c[k] for c in columns])) for k in range(n)]
    rows = np.tile(np.frombuffer(raw, dtype=np.uint8), (n, 1))
    for off, c, _ in slots:
        rows[:, off:off + 8 * c.shape[1]] = np.ascontiguousarray(c, dtype="<f8").view(np.uint8)
    if stamped:
        pair = np.stack([ns // 1_000_000_000, ns % 1_000_000_000], axis=1).astype("<u4")
        rows[:, at:at + 8] = pair.view(np.uint8)
    out = [r.tobytes() for r in rows]
    for k in {0, n // 2, n - 1} if n else ():
        if out[k] != bytes(serialize(make(int(ns[k]), [c[k] for c in columns]))):
            return [serialize(make(int(ns[j]), [c[j] for c in columns])) for j in range(n)]
    return out


def _write_messages(writer, ts, result) -> None:
    """Every sample's three messages, then the events' DiagnosticArrays."""
    ty = ts.types
    js_t, fa_t, da_t = ("sensor_msgs/msg/JointState", "std_msgs/msg/Float64MultiArray",
                        "diagnostic_msgs/msg/DiagnosticArray")
    js, fa = ty[js_t], ty[fa_t]
    header, time_ = ty["std_msgs/msg/Header"], ty["builtin_interfaces/msg/Time"]
    layout = ty["std_msgs/msg/MultiArrayLayout"](
        dim=[ty["std_msgs/msg/MultiArrayDimension"](label="joints", size=result.nv,
                                                    stride=result.nv)], data_offset=0)
    names = [str(n) for n in result.joint_names]
    a = {k: np.ascontiguousarray(result.arrays[k], dtype=np.float64)
         for k in ("position", "v", "tau", "position_ref", "v_ref", "u")}
    ns = stamps_ns(result.t)

    def stamp(t_ns: int):
        return header(stamp=time_(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000),
                      frame_id="")

    def joint_state(t_ns, rows):
        return js(header=stamp(t_ns), name=names, position=rows[0], velocity=rows[1],
                  effort=rows[2])

    def js_bytes(msg):
        return ts.serialize_cdr(msg, js_t)

    topics = [
        (JOINT_STATES, js_t, _serialized_rows(js_bytes, joint_state,
                                              [a["position"], a["v"], a["tau"]], ns, True)),
        (DESIRED_JOINT_STATES, js_t, _serialized_rows(
            js_bytes, joint_state, [a["position_ref"], a["v_ref"], np.empty((len(ns), 0))], ns,
            True)),
        (EFFORT_COMMANDS, fa_t, _serialized_rows(
            lambda msg: ts.serialize_cdr(msg, fa_t),
            lambda t_ns, rows: fa(layout=layout, data=rows[0]), [a["u"]], ns, False)),
    ]
    connections = [writer.add_connection(topic, kind, typestore=ts) for topic, kind, _ in topics]
    for k, t_ns in enumerate(ns.tolist()):
        for c, (_, _, data) in zip(connections, topics):
            writer.write(c, t_ns, data[k])
    events = run_events(result)
    if not events:
        return
    status, key_value = ty["diagnostic_msgs/msg/DiagnosticStatus"], ty["diagnostic_msgs/msg/KeyValue"]
    c_diag = writer.add_connection(DIAGNOSTICS, da_t, typestore=ts)
    by_stamp: dict[int, list[BagEvent]] = {}
    for e in events:
        by_stamp.setdefault(int(stamps_ns(e.t)), []).append(e)
    for t_ns, group in sorted(by_stamp.items()):
        msg = ty[da_t](header=stamp(t_ns), status=[
            status(level=e.level, name=e.name, message=e.message, hardware_id=e.source,
                   values=[key_value(key=k, value=v) for k, v in e.values]) for e in group])
        writer.write(c_diag, t_ns, ts.serialize_cdr(msg, da_t))


def write_bag(result, path, *, model=None) -> Path:
    """Write ``result`` as a rosbag2 bag folder (MCAP storage, ROS 2 Humble types) at ``path``.

    The topics, types and units are those of the module's table: one JointState (measured),
    one JointState (desired) and one Float64MultiArray (command u) per sample, at
    ``round(t·1e9)`` ns, and a DiagnosticArray at each event time (:func:`run_events`). The
    folder is written whole into a temporary folder and renamed into place
    (:func:`~ftc_pin._outputs.atomic_write_tree`); in a command's output folder the command's
    rule applies (its own earlier bag is replaced only with ``--force``). Called directly, an
    existing ``path`` is replaced only when a manifest says ftc_pin wrote it there.

    Args:
        result: a :class:`~ftc_pin.sim.result.SimResult` (a diverged one too: its samples).
        path: the bag folder to write (e.g. ``out/ftbceso_bag``); it holds ``metadata.yaml``
            and ``<name>.mcap``. Avoid a ``.bag`` suffix (:func:`bag_name`).
        model: the controlled arm (optional): its joints' units go into the bag's
            ``custom_data`` (``ftc_pin_joint_units``: rad or m per joint).

    Returns:
        The bag folder's path.

    Raises:
        InvalidType: ``path`` is not a path; OutputPathError: it holds something ftc_pin may
        not replace; MissingDependency: rosbags is not installed; WriteFailed: the bag could
        not be written (nothing is left behind).
    """
    import os

    from ftc_pin._outputs import writing_into

    if not isinstance(path, (str, os.PathLike)) or not str(path).strip():
        raise InvalidType(f"the bag path must be a folder name (str or Path), got {path!r}.")
    path = Path(path)
    if path.name in ("", ".", ".."):
        raise OutputPathError(path, "is not a folder name; give e.g. out/run_bag.")
    Writer, StoragePlugin, ts = require_bag_writer()
    custom = _custom_data(result, model)

    def write(tmp: Path) -> None:
        with Writer(tmp, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
            for key, value in custom.items():
                writer.set_custom_data(key, value)
            _write_messages(writer, ts, result)

    with writing_into(path.parent, "simulate", folders=(path.name,)):
        return atomic_write_tree(path, write)


__all__ = ["BagEvent", "DESIRED_JOINT_STATES", "DIAGNOSTICS", "EFFORT_COMMANDS", "ERROR",
           "JOINT_STATES", "OK", "WARN", "bag_name", "require_bag_writer", "run_events", "stamps_ns",
           "write_bag"]
