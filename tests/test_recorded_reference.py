"""A recorded trajectory as the reference (issue 34, items 1-2): CSV, NPZ and ROS 2 bags.

Every fixture is written here from closed forms whose derivatives are exact: joint1 a quintic
rest-to-rest move (minimum jerk, 0 → 0.6 rad in 2 s), joint2 0.4 sin(πt) over one period (zero
acceleration at both ends, as the natural spline assumes there). The files give the joints in
the order (joint2, joint1), so a column order taken for the arm's would be caught. The bags are
written with rosbags' own Writer (MCAP storage, and one sqlite3).
"""

from __future__ import annotations

import math
import os
import pickle
import subprocess
import sys

import numpy as np
import pytest
from conftest import spin_arm

import ftc_pin
from ftc_pin.control.recorded import RecordedReference
from ftc_pin.control.reference import Reference, bound
from ftc_pin.exceptions import (
    FtcPinError,
    InvalidReference,
    ReferenceBeyondLimits,
    ReferenceFileError,
    ScenarioError,
)
from ftc_pin.plant.actuators import Saturation
from ftc_pin.presets.paper import PAPER_GAINS
from ftc_pin.sim.scenario import Scenario
from ftc_pin.sim.scenario_file import apply_overrides, load_scenario_file, reference_table
from ftc_pin.sim.simulator import simulate
from ftc_pin.sim.stepper import ControllerStepper

pytestmark = pytest.mark.compat  # run at the newest and lowest allowed versions in CI (.ci/run)

T_END, RATE = 2.0, 200          # [s], [Hz]
FILE_ORDER = ("joint2", "joint1")
#: Cubic-spline errors at h = 5 ms on these closed forms: v = O(h³ q⁗), a = O(h² q⁗)
#: (q⁗ ≤ 40 rad/s⁴ here); the bounds leave a margin of about ten.
V_TOL, A_TOL = 1e-4, 2e-3


def closed_form(t):
    """(q, v, a), each (len(t), 2) in the arm's order (joint1, joint2), exact."""
    tau = np.clip(t / T_END, 0.0, 1.0)
    s = tau ** 3 * (10 - 15 * tau + 6 * tau ** 2)
    ds = 30 * tau ** 2 * (1 - tau) ** 2 / T_END
    dds = 60 * tau * (1 - tau) * (1 - 2 * tau) / T_END ** 2
    w = math.pi
    q = np.stack([0.6 * s, 0.4 * np.sin(w * t)], axis=1)
    v = np.stack([0.6 * ds, 0.4 * w * np.cos(w * t)], axis=1)
    a = np.stack([0.6 * dds, -0.4 * w * w * np.sin(w * t)], axis=1)
    return q, v, a


def sample_times():
    return np.linspace(0.0, T_END, int(T_END * RATE) + 1)


def _file_columns(arr):
    return arr[:, ::-1]          # (joint1, joint2) → the files' (joint2, joint1)


def write_csv(path, *, derivatives=False, t=None, q=None):
    t = sample_times() if t is None else t
    qa, va, aa = closed_form(t)
    q = qa if q is None else q
    header = ["t", *FILE_ORDER]
    cols = [t[:, None], _file_columns(q)]
    if derivatives:
        header += [f"{n}.v" for n in FILE_ORDER] + [f"{n}.a" for n in FILE_ORDER]
        cols += [_file_columns(va), _file_columns(aa)]
    table = np.hstack(cols)
    lines = [",".join(header)] + [",".join(repr(float(x)) for x in row) for row in table]
    path.write_text("# recorded on the bench\n" + "\n".join(lines) + "\n")
    return path


def write_npz(path, *, derivatives=False):
    t = sample_times()
    q, v, a = closed_form(t)
    extra = {"v": _file_columns(v), "a": _file_columns(a)} if derivatives else {}
    np.savez(path, t=t, q=_file_columns(q), names=np.array(FILE_ORDER), **extra)
    return path


def _typestore():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def write_bag(path, *, kind="joint_state", topics=("/joint_states",), stamp0=1_700_000_000,
              storage="MCAP"):
    """A rosbag2 bag (MCAP or SQLITE3) of JointState messages (one per sample) or one
    JointTrajectory."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    ts = _typestore()
    t = sample_times()
    q, v, _ = closed_form(t)
    Time, Duration = ts.types["builtin_interfaces/msg/Time"], ts.types["builtin_interfaces/msg/Duration"]
    Header = ts.types["std_msgs/msg/Header"]
    empty = np.array([], dtype=float)
    with Writer(path, version=9, storage_plugin=getattr(StoragePlugin, storage)) as writer:
        for topic in topics:
            if kind == "joint_state":
                JS = ts.types["sensor_msgs/msg/JointState"]
                conn = writer.add_connection(topic, JS.__msgtype__, typestore=ts)
                for k, tk in enumerate(t):
                    ns = stamp0 * 10 ** 9 + round(tk * 1e9)
                    msg = JS(header=Header(stamp=Time(sec=ns // 10 ** 9, nanosec=ns % 10 ** 9),
                                           frame_id=""),
                             name=list(FILE_ORDER), position=_file_columns(q)[k].copy(),
                             velocity=empty, effort=empty)
                    writer.write(conn, ns, ts.serialize_cdr(msg, JS.__msgtype__))
            elif kind == "trajectory":
                JT = ts.types["trajectory_msgs/msg/JointTrajectory"]
                JTP = ts.types["trajectory_msgs/msg/JointTrajectoryPoint"]
                points = []
                for k, tk in enumerate(t):
                    ns = round(tk * 1e9)
                    points.append(JTP(positions=_file_columns(q)[k].copy(),
                                      velocities=_file_columns(v)[k].copy(),
                                      accelerations=empty, effort=empty,
                                      time_from_start=Duration(sec=ns // 10 ** 9,
                                                               nanosec=ns % 10 ** 9)))
                msg = JT(header=Header(stamp=Time(sec=0, nanosec=0), frame_id=""),
                         joint_names=list(FILE_ORDER), points=points)
                conn = writer.add_connection(topic, JT.__msgtype__, typestore=ts)
                writer.write(conn, 1, ts.serialize_cdr(msg, JT.__msgtype__))
            else:   # a topic of another type
                S = ts.types["std_msgs/msg/String"]
                conn = writer.add_connection(topic, S.__msgtype__, typestore=ts)
                writer.write(conn, 1, ts.serialize_cdr(S(data="hello"), S.__msgtype__))
    return path


WRITERS = {
    "csv": lambda d: write_csv(d / "rec.csv"),
    "npz": lambda d: write_npz(d / "rec.npz"),
    "bag_joint_state": lambda d: write_bag(d / "bag"),
    "bag_trajectory": lambda d: write_bag(d / "bag", kind="trajectory"),
    "bag_sqlite3": lambda d: write_bag(d / "bag", storage="SQLITE3"),
}


@pytest.fixture(scope="module")
def arm(two_link_urdf_model):
    assert list(two_link_urdf_model.joint_names) == ["joint1", "joint2"]
    return two_link_urdf_model


def _one_line(exc_info, *words):
    text = str(exc_info.value)
    assert "\n" not in text, text
    for w in words:
        assert w in text, (w, text)


@pytest.mark.parametrize("kind", list(WRITERS))
def test_each_format_lands_on_the_right_joints_by_name(kind, tmp_path, arm):
    """Positions equal the closed form at every sample; between samples, and v and a from the
    spline, within the stated tolerances; the (joint2, joint1) columns land on joint2, joint1."""
    ref = RecordedReference.from_file(WRITERS[kind](tmp_path)).bound_to(arm)
    assert isinstance(ref, Reference) and ref.joints == ("joint1", "joint2")
    assert ref.topic == ("/joint_states" if kind.startswith("bag") else None)   # the one chosen
    t = sample_times()
    q, v, a = closed_form(t)
    centre = ref.centre_for(arm)
    np.testing.assert_allclose(centre, q[0], atol=1e-15)
    got = ref.sample_many(t, 2)
    np.testing.assert_allclose(centre + got.offset, q, atol=1e-12)
    mid = 0.5 * (t[:-1] + t[1:])
    qm, vm, am = closed_form(mid)
    got = ref.sample_many(mid, 2)
    np.testing.assert_allclose(centre + got.offset, qm, atol=1e-7)
    np.testing.assert_allclose(got.velocity, vm, atol=V_TOL)
    np.testing.assert_allclose(got.acceleration, am, atol=A_TOL)
    ref.check(arm)


def test_given_velocities_and_accelerations_are_met_exactly(tmp_path, arm):
    """v and a in the file: the quintic Hermite interpolant takes them at every sample."""
    t = sample_times()
    q, v, a = closed_form(t)
    for path in (write_csv(tmp_path / "d.csv", derivatives=True),
                 write_npz(tmp_path / "d.npz", derivatives=True)):
        ref = RecordedReference.from_file(path, joints=arm)
        got = ref.sample_many(t[:-1], 2)          # the last sample: held at rest
        np.testing.assert_allclose(got.velocity, v[:-1], atol=1e-12)
        np.testing.assert_allclose(got.acceleration, a[:-1], atol=1e-9)
        np.testing.assert_allclose(ref.centre_for(arm) + got.offset, q[:-1], atol=1e-12)


def test_derivatives_are_those_of_the_position():
    """Central differences of δ give ẋd, of ẋd give ẍd (consistent: one piecewise polynomial)."""
    t = sample_times()
    q, _, _ = closed_form(t)
    ref = RecordedReference(times=t, names=("joint1", "joint2"), positions=q,
                            joints=("joint1", "joint2"))
    s = np.array([0.31, 0.77, 1.23, 1.61])
    h = 1e-5
    up, mid, down = (ref.sample_many(s + d, 2) for d in (h, 0.0, -h))
    np.testing.assert_allclose((up.offset - down.offset) / (2 * h), mid.velocity, atol=1e-8)
    np.testing.assert_allclose((up.velocity - down.velocity) / (2 * h), mid.acceleration,
                               atol=1e-6)


def test_beyond_the_last_sample_it_holds_the_last_position_at_rest(tmp_path, arm):
    ref = RecordedReference.from_file(write_csv(tmp_path / "r.csv"), joints=arm)
    q_end = closed_form(np.array([T_END]))[0][0]
    after = ref.sample_many(np.array([T_END, T_END + 0.5, 10.0]), 2)
    np.testing.assert_allclose(ref.centre_for(arm) + after.offset, np.tile(q_end, (3, 1)),
                               atol=1e-12)
    assert not after.velocity.any() and not after.acceleration.any()
    assert ref.final_time == T_END


def test_time_starts_at_the_first_sample(arm):
    """A recording timed from t_0 = 100 s (bag stamps) is the run's t = 0 at its first sample."""
    t = sample_times()
    q, _, _ = closed_form(t)
    a = RecordedReference(times=t, names=("joint1", "joint2"), positions=q).bound_to(arm)
    b = RecordedReference(times=t + 100.0, names=("joint1", "joint2"), positions=q).bound_to(arm)
    grid = np.linspace(0, 3, 31)
    np.testing.assert_allclose(a.sample_many(grid, 2).offset, b.sample_many(grid, 2).offset,
                               atol=1e-9)


def test_it_pickles_and_binding_is_explicit(arm):
    t = sample_times()
    q, _, _ = closed_form(t)
    ref = RecordedReference(times=t, names=FILE_ORDER, positions=_file_columns(q))
    with pytest.raises(InvalidReference) as info:
        ref.sample(0.5, 2)
    _one_line(info, "not bound to an arm's joints", "joint2, joint1", "bound_to(model)")
    back = pickle.loads(pickle.dumps(bound(ref, arm)))
    grid = np.linspace(0, 2.5, 26)
    for x, y in zip(back.sample_many(grid, 2), ref.bound_to(arm).sample_many(grid, 2)):
        assert np.array_equal(x, y)
    assert ref.bound_to(["joint1", "joint2"]).bound_to(arm) is not None


def test_a_smoothing_spline_for_noisy_recordings(arm):
    """smoothing = λ > 0: the smoothing spline, closer to the true acceleration than the
    interpolating spline when the positions carry noise."""
    t = sample_times()
    q, v, a = closed_form(t)
    noisy = q + np.random.default_rng(0).normal(0.0, 1e-4, q.shape)
    raw = RecordedReference(times=t, names=("joint1", "joint2"), positions=noisy, joints=arm.joint_names)
    smooth = RecordedReference(times=t, names=("joint1", "joint2"), positions=noisy,
                               joints=arm.joint_names, smoothing=1e-7)
    inner = t[20:-20]
    err = [np.abs(r.sample_many(inner, 2).acceleration - a[20:-20]).max() for r in (raw, smooth)]
    assert err[1] < 0.2 * err[0], err


# ----------------------------------------------------------------- refusals


def _bad_csv(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


BAD_FILES = [
    ("missing", lambda d: d / "nope.csv", ReferenceFileError, ["not found", "nope.csv"]),
    ("unknown kind", lambda d: _bad_csv(d, "r.txt", "t,joint1\n0,0\n"), ReferenceFileError,
     ["unknown kind", ".csv", ".npz", "rosbag2"]),
    ("empty", lambda d: _bad_csv(d, "r.csv", ""), ReferenceFileError, ["is empty"]),
    ("no t column", lambda d: _bad_csv(d, "r.csv", "time,joint1,joint2\n0,0,0\n1,0,0\n"),
     ReferenceFileError, ["first column must be 't'", "'time'"]),
    ("not a number", lambda d: _bad_csv(d, "r.csv", "t,joint1,joint2\n0,0,0\n1,abc,0\n"),
     ReferenceFileError, ["line 3", "column 'joint1'", "'abc'", "not a number"]),
    ("ragged", lambda d: _bad_csv(d, "r.csv", "t,joint1,joint2\n0,0,0\n1,0\n"),
     ReferenceFileError, ["line 3 has 2 values", "header has 3"]),
    ("one sample", lambda d: _bad_csv(d, "r.csv", "t,joint1,joint2\n0,0,0\n"),
     InvalidReference, ["1 sample(s)", "at least 2"]),
    ("time back", lambda d: _bad_csv(d, "r.csv", "t,joint1,joint2\n0,0,0\n0.5,0,0\n0.4,0,0\n"),
     InvalidReference, ["not strictly increasing", "sample 2 (t = 0.4 s)",
                        "sample 1 (t = 0.5 s)"]),
    ("repeated time", lambda d: _bad_csv(d, "r.csv", "t,joint1,joint2\n0,0,0\n0,0,0\n"),
     InvalidReference, ["sample 1 (t = 0.0 s) is not after sample 0 (t = 0.0 s)"]),
    ("nan", lambda d: _bad_csv(d, "r.csv", "t,joint1,joint2\n0,0,0\n1,0,nan\n"),
     InvalidReference, ["positions of joint 'joint2' at sample 1", "nan", "finite"]),
    ("inf velocity", lambda d: _bad_csv(d, "r.csv", "t,joint1,joint2,joint1.v,joint2.v\n"
                                                    "0,0,0,0,0\n1,0,0,inf,0\n"),
     InvalidReference, ["velocities of joint 'joint1' at sample 1", "inf"]),
    ("some velocities", lambda d: _bad_csv(d, "r.csv", "t,joint1,joint2,joint1.v\n0,0,0,0\n"),
     ReferenceFileError, ["'.v' columns for some joints but not joint2"]),
    ("npz without q", lambda d: (np.savez(d / "r.npz", t=[0, 1], names=["joint1"]),
                                 d / "r.npz")[1],
     ReferenceFileError, ["no array q", "t (m,), q (m, n), names (n,)"]),
    ("truncated npz", lambda d: _bad_csv(d, "r.npz", "PK\x03\x04 not really"),
     ReferenceFileError, ["cannot read reference file", "r.npz"]),
    ("bag without the topic", lambda d: write_bag(d / "bag"), ReferenceFileError,
     ["no topic /arm/joint_states", "its topics: /joint_states (sensor_msgs/msg/JointState)"]),
    ("bag of another type", lambda d: write_bag(d / "bag", kind="string", topics=("/chatter",)),
     ReferenceFileError, ["no sensor_msgs/msg/JointState or trajectory_msgs/msg/JointTrajectory",
                          "/chatter (std_msgs/msg/String)"]),
    ("bag of two topics", lambda d: write_bag(d / "bag", topics=("/a", "/b")),
     ReferenceFileError, ["2 trajectory topics (/a, /b)", "give the one"]),
    ("folder not a bag", lambda d: d, ReferenceFileError, ["is a folder but not a ROS 2 bag",
                                                           "no metadata.yaml"]),
    ("damaged bag", lambda d: _damage(write_bag(d / "bag")), ReferenceFileError,
     ["cannot read ROS 2 bag", "rosbag2 folder"]),
]


def _damage(bag):
    mcap = next(bag.glob("*.mcap"))
    mcap.write_bytes(mcap.read_bytes()[:200])
    return bag


@pytest.mark.parametrize("case, make, error, words", BAD_FILES, ids=[c[0] for c in BAD_FILES])
def test_bad_files_are_refused_in_one_line(case, make, error, words, tmp_path):
    path = make(tmp_path)
    topic = "/arm/joint_states" if case == "bag without the topic" else None
    with pytest.raises(error) as info:
        RecordedReference.from_file(path, topic=topic)
    _one_line(info, *words)


def _ref(names, q, t=None):
    q = np.asarray(q, dtype=float)
    t = np.linspace(0.0, 2.0, len(q)) if t is None else t
    return RecordedReference(times=t, names=names, positions=q, path="rec.csv")


def test_joints_missing_or_extra_are_refused_by_name(arm):
    q = np.zeros((3, 3))
    with pytest.raises(InvalidReference) as info:
        _ref(("joint2",), q[:, :1]).bound_to(arm)
    _one_line(info, "'rec.csv' has no column for joint(s) joint1", "records joint2", "--lock")
    extra = _ref(("joint2", "gripper", "joint1"), q)
    with pytest.raises(InvalidReference) as info:
        extra.check(arm)
    _one_line(info, "records joint(s) gripper that the arm does not control",
              "ignore_extra = true", "--reference-ignore-extra")
    with pytest.raises(InvalidReference, match="gripper"):     # and no run starts
        simulate(PAPER_GAINS.controller("bc", arm), Scenario(duration=0.1, reference=extra))
    ok = RecordedReference(times=[0, 1, 2], names=("joint2", "gripper", "joint1"),
                           positions=[[0.1, 5.0, 0.2], [0.1, 5.0, 0.3], [0.1, 5.0, 0.4]],
                           ignore_extra=True).bound_to(arm)
    np.testing.assert_allclose(ok.centre_for(arm), [0.2, 0.1])
    with pytest.raises(InvalidReference) as info:
        _ref(("joint1", "joint1"), q[:, :2])
    _one_line(info, "joint 'joint1' appears twice")


def test_degrees_for_radians_are_refused(arm):
    t = np.linspace(0, 2, 5)
    deg = np.stack([np.zeros(5), [0, 30, 60, 90, 60]], axis=1)
    with pytest.raises(InvalidReference) as info:
        _ref(("joint1", "joint2"), deg, t).check(arm)
    _one_line(info, "joint 'joint2' is 90 at sample 3 (t = 1.5 s)", "looks like degrees",
              "give radians")


def test_samples_beyond_the_arms_limits_are_refused(arm):
    """The two-link URDF: ±π rad and 10 rad/s. A position past π is refused at its sample; a
    recorded speed of 12 rad/s too (velocity limit), both before any run."""
    t = np.linspace(0, 2, 21)
    far = np.stack([np.zeros(21), np.linspace(0, 3.3, 21)], axis=1)
    with pytest.raises(ReferenceBeyondLimits) as info:
        _ref(("joint1", "joint2"), far, t).check(arm)
    _one_line(info, "joint 'joint2'", "sample 20 of 'rec.csv'", "upper position limit 3.14159")
    t = np.linspace(0, 0.2, 21)
    fast = np.stack([12.0 * t, np.zeros(21)], axis=1)
    with pytest.raises(ReferenceBeyondLimits) as info:
        _ref(("joint1", "joint2"), fast, t).check(arm)
    _one_line(info, "joint 'joint1'", "velocity 12", "velocity limit 10")


def test_other_constructor_refusals():
    with pytest.raises(InvalidReference, match="accelerations without velocities"):
        RecordedReference(times=[0, 1], names=("a",), positions=[0, 1], accelerations=[0, 0])
    with pytest.raises(InvalidReference, match="one row per sample"):
        RecordedReference(times=[0, 1, 2], names=("a", "b"), positions=[[0, 1], [1, 2]])
    with pytest.raises(InvalidReference, match="smoothing must be a finite number >= 0"):
        RecordedReference(times=[0, 1], names=("a",), positions=[0, 1], smoothing=-1.0)


# ----------------------------------------------------------------- where a reference is taken


def test_a_run_tracks_the_recording_in_both_engines(tmp_path, arm):
    """FTBCESO on the two-link URDF arm follows the CSV recording: small error, both engines
    bit for bit, q_ref on the closed form and held at the last sample after it."""
    ref = RecordedReference.from_file(write_csv(tmp_path / "r.csv"))
    sc = Scenario(duration=3.0, reference=ref, initial_offset=[0.02, -0.02],
                  saturation=Saturation(100.0), metrics_window=(0.0, 3.0))
    fast = simulate(PAPER_GAINS.controller("ftbceso", arm), sc)
    slow = simulate(PAPER_GAINS.controller("ftbceso", arm), sc, engine="python")
    for key in ("q", "v", "u", "tau", "x_hat", "e", "q_ref"):
        assert np.array_equal(fast.arrays[key], slow.arrays[key]), key
    q, _, _ = closed_form(fast.t[fast.t <= T_END])
    np.testing.assert_allclose(fast.arrays["q_ref"][fast.t <= T_END], q, atol=1e-7)
    np.testing.assert_allclose(fast.arrays["q_ref"][-1], closed_form(np.array([T_END]))[0][0],
                               atol=1e-12)
    recording = (fast.t >= 1.0) & (fast.t <= T_END)
    assert np.abs(fast.e[recording]).max() < 1e-3
    assert np.abs(fast.e[-1]).max() < 1e-4      # settled after the velocity step at the end


@pytest.mark.slow
def test_the_step_api_takes_it(tmp_path, arm):
    ref = RecordedReference.from_file(write_npz(tmp_path / "r.npz"))
    sc = Scenario(duration=0.5, reference=ref, saturation=Saturation(100.0),
                  metrics_window=(0.0, 0.5))
    stepper = ControllerStepper(PAPER_GAINS.controller("ftbceso", arm), sc)
    q0, v0 = sc.initial_state(arm)
    np.testing.assert_allclose(q0, closed_form(np.zeros(1))[0][0], atol=1e-15)
    u = stepper.step(0.0, q0, v0)
    assert np.all(np.isfinite(u))


def _toml_file(tmp_path, body):
    path = tmp_path / "s.toml"
    path.write_text(body)
    return path


def test_toml_file_kind_round_trip(tmp_path, arm):
    """kind = "file" reads the path relative to the TOML file; reference_table writes it back
    (absolute); both give the same samples bit for bit; the initial tracking error is kept."""
    sub = tmp_path / "recordings"
    sub.mkdir()
    write_bag(sub / "bag")
    path = _toml_file(tmp_path, '[reference]\nkind = "file"\npath = "recordings/bag"\n'
                                'topic = "/joint_states"\n')
    base = Scenario(initial_offset=[0.1, 0.1])          # the paper's sinusoid: δ(0) = (0, 0.45)
    scenario, _ = load_scenario_file(path, base)
    ref = scenario.reference
    assert isinstance(ref, RecordedReference) and ref.topic == "/joint_states"
    e0 = base.initial_offset - base.reference.sample(0.0, 2).offset
    np.testing.assert_allclose(scenario.initial_offset, e0)
    table = reference_table(ref)
    assert table["kind"] == "file" and os.path.isabs(table["path"])
    back, _ = apply_overrides({"reference": table}, Scenario())
    grid = np.linspace(0, 3, 301)
    for x, y in zip(bound(ref, arm).sample_many(grid, 2),
                    bound(back.reference, arm).sample_many(grid, 2)):
        assert np.array_equal(x, y)
    with pytest.raises(ScenarioError, match="no .reference. table"):
        reference_table(RecordedReference(times=[0, 1], names=("joint1", "joint2"),
                                          positions=np.zeros((2, 2))))


BAD_TOML = [
    ({"kind": "file"}, ["needs path", "relative to the scenario file's folder"]),
    ({"kind": "file", "path": "r.csv", "points": [0, 1]},
     ["unknown key 'points'", "ignore_extra, path, smoothing, topic"]),
    ({"kind": "file", "path": "missing.csv"}, ["reference file not found", "missing.csv"]),
    ({"kind": "file", "path": "r.csv", "topic": "/js"}, ["topic '/js' is for a ROS 2 bag"]),
    ({"kind": "file", "path": "r.csv", "ignore_extra": "yes"}, ["ignore_extra"]),
    ({"kind": "spline"}, ["kind must be one of sinusoid, hold, waypoints, file"]),
]


@pytest.mark.parametrize("table, words", BAD_TOML)
def test_bad_file_tables_are_refused_in_one_line(table, words, tmp_path):
    write_csv(tmp_path / "r.csv")
    with pytest.raises(ScenarioError) as info:
        apply_overrides({"reference": table}, Scenario(), folder=tmp_path)
    _one_line(info, *words)


def test_a_continuous_joint_winds_on_its_circle():
    """A continuous joint (nq = 2) records its angle past 2π without being taken for degrees;
    the centre is (cos θ0, sin θ0) and q_d lands on the circle."""
    robot = spin_arm(velocity_limit=5.0)
    t = np.linspace(0.0, 4.0, 81)
    ref = RecordedReference(times=t, names=("elbow", "spin"),
                            positions=np.stack([0.3 * np.sin(t), 0.5 + 1.7 * t], axis=1))
    ref.check(robot)
    np.testing.assert_allclose(ref.centre_for(robot), [math.cos(0.5), math.sin(0.5), 0.0],
                               atol=1e-15)
    sc = Scenario(duration=4.5, reference=ref, saturation=Saturation(50.0),
                  metrics_window=(0.0, 4.5))
    r = simulate(PAPER_GAINS.controller("ftbceso", robot), sc, engine="python")
    theta = 0.5 + 1.7 * 4.0
    np.testing.assert_allclose(r.arrays["q_ref"][-1], [math.cos(theta), math.sin(theta),
                                                       0.3 * math.sin(4.0)], atol=1e-9)


# ----------------------------------------------------------------- the command line


def _cli(*args, cwd):
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-m", "ftc_pin.cli", *args], capture_output=True,
                          text=True, env=env, timeout=300, cwd=cwd)


@pytest.mark.slow
def test_cli_reference_file(tmp_path):
    """--reference FILE: a good file runs (exit 0); a bad one is one stderr line, exit 2, no
    traceback, before any run (no output folder written)."""
    write_csv(tmp_path / "good.csv")
    urdf = str(ftc_pin.two_link_urdf())
    proc = _cli("simulate", "--urdf", urdf, "--reference", "good.csv", "--duration", "2.5",
                "--controller", "ftbceso", "--out", "o1", "-q", cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "reference: 'good.csv', 401 samples over 2 s" in proc.stdout
    t = sample_times()
    q, _, _ = closed_form(t)
    q[100, 1] = math.nan
    write_csv(tmp_path / "bad.csv", q=q)
    for args, needle in ((("simulate", "--urdf", urdf, "--out", "o2"),
                          "positions of joint 'joint2' at sample 100"),
                         (("campaign", "--urdf", urdf, "--runs", "1", "--out", "o3"),
                          "positions of joint 'joint2' at sample 100")):
        proc = _cli(*args, "--reference", "bad.csv", cwd=tmp_path)
        assert proc.returncode == 2, proc.stdout + proc.stderr
        lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
        assert len(lines) == 1 and needle in lines[0], proc.stderr
        assert "Traceback" not in proc.stderr
    assert not (tmp_path / "o2").exists()
    proc = _cli("simulate", "--urdf", urdf, "--reference-topic", "/js", "--out", "o4",
                cwd=tmp_path)
    assert proc.returncode == 2 and "--reference-topic needs --reference FILE" in proc.stderr


def test_every_error_is_an_ftc_pin_error():
    assert issubclass(ReferenceFileError, InvalidReference)
    assert issubclass(ReferenceFileError, FtcPinError)


def test_a_joint_whose_range_passes_2pi_may_be_recorded_there(arm):
    """A URDF range of ±4π: 7 rad is a position, not degrees; 13 rad (past the range) is."""
    model = arm.model.copy()
    model.lowerPositionLimit[:] = -4 * math.pi
    model.upperPositionLimit[:] = 4 * math.pi
    wide = ftc_pin.RobotModel(model, name="wide")
    t = np.linspace(0.0, 20.0, 11)
    q = np.stack([np.linspace(0.0, 7.0, 11), np.zeros(11)], axis=1)
    _ref(("joint1", "joint2"), q, t).check(wide)
    q[-1, 0] = 13.0
    with pytest.raises(InvalidReference, match="joint 'joint1' is 13 at sample 10.*degrees"):
        _ref(("joint1", "joint2"), q, t).check(wide)
