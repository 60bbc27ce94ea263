"""A trajectory recorded by another tool runs from the file, joints matched by name (issue 34).

The recording is made here with Pinocchio alone (its ABA, a PD + gravity loop written out,
semi-implicit Euler at 1 kHz, sampled at 100 Hz), not with ftc_pin's simulator, and saved with
its columns in another order than the arm's: as a CSV and as a ROS 2 bag written by rosbags'
own Writer (MCAP, ``sensor_msgs/msg/JointState``).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import ftc_pin
from ftc_pin.control.recorded import RecordedReference
from ftc_pin.presets.arms import default_gains, default_scenario


@pytest.fixture(scope="module")
def ur5():
    return ftc_pin.RobotModel.from_example("ur5", load_visuals=False)


def _record(ur5):
    """(t (m,), q (m, 6), names) of a PD + gravity move from home, by Pinocchio's ABA."""
    model = ur5.model
    data = model.createData()
    q = np.array(ur5.home, dtype=float)
    v = np.zeros(model.nv)
    target = q + np.array([0.4, -0.3, 0.5, -0.2, 0.3, 0.1])
    kp, kd, dt = 40.0, 20.0, 1e-3       # a slow move: within the URDF velocity limits
    ts, qs = [], []
    for k in range(2001):
        if k % 10 == 0:
            ts.append(k * dt)
            qs.append(q.copy())
        tau = kp * (target - q) - kd * v + pin.computeGeneralizedGravity(model, data, q)
        a = pin.aba(model, data, q, v, tau)
        v = v + dt * a
        q = pin.integrate(model, q, dt * v)
    names = [str(model.names[j]) for j in range(1, model.njoints)]
    return np.array(ts), np.array(qs), names


def _write_csv(path, t, q, names, order):
    header = ",".join(["t"] + [names[j] for j in order])
    rows = [",".join([repr(float(tk))] + [repr(float(q[k, j])) for j in order])
            for k, tk in enumerate(t)]
    path.write_text(header + "\n" + "\n".join(rows) + "\n")


def _write_bag(path, t, q, names, order):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    JS = ts.types["sensor_msgs/msg/JointState"]
    Time, Header = ts.types["builtin_interfaces/msg/Time"], ts.types["std_msgs/msg/Header"]
    empty = np.array([], dtype=float)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/joint_states", JS.__msgtype__, typestore=ts)
        for k, tk in enumerate(t):
            ns = 1_700_000_000 * 10 ** 9 + round(tk * 1e9)
            msg = JS(header=Header(stamp=Time(sec=ns // 10 ** 9, nanosec=ns % 10 ** 9),
                                   frame_id=""),
                     name=[names[j] for j in order], position=q[k, order].copy(),
                     velocity=empty, effort=empty)
            writer.write(conn, ns, ts.serialize_cdr(msg, JS.__msgtype__))


@pytest.mark.slow
def test_a_pinocchio_recording_runs_from_csv_and_bag_by_joint_name(ur5, tmp_path):
    t, q, names = _record(ur5)
    order = [3, 0, 5, 1, 4, 2]                    # not the arm's order
    _write_csv(tmp_path / "rec.csv", t, q, names, order)
    _write_bag(tmp_path / "rec_bag", t, q, names, order)
    refs = [RecordedReference.from_file(tmp_path / "rec.csv").bound_to(ur5),
            RecordedReference.from_file(tmp_path / "rec_bag").bound_to(ur5)]
    for ref in refs:
        assert tuple(ref.joints) == tuple(ur5.joint_names)
        centre = ref.centre_for(ur5)
        offsets = ref.sample_many(t, ur5.nv).offset
        achieved = np.array([pin.integrate(ur5.model, centre, d) for d in offsets])
        np.testing.assert_allclose(achieved, q, atol=1e-12)    # each column on its joint
    scenario = default_scenario(ur5, duration=2.0).tracking(refs[1])
    controller = default_gains(ur5, scenario).controller("ftbceso", ur5)
    run = ftc_pin.simulate(controller, scenario)
    assert run.divergence is None
    np.testing.assert_allclose(run.arrays["q_ref"][::10][:len(t)], q, atol=1e-9)
    assert np.abs(run.e[-200:]).max() < 5e-3       # FTBCESO follows the recording
