"""Shared fixtures: models are loaded once per session (loading meshes is slow)."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import ftc_pin

PANDA_FINGERS = ("panda_finger_joint1", "panda_finger_joint2")

# Four example-robot-data arms: one with continuous joints (kinova: nq != nv).
ARMS = {
    "ur5": {},
    "panda": {"locked_joints": PANDA_FINGERS},
    "z1": {},
    "kinova": {},
}


@pytest.fixture(scope="session")
def two_link_urdf_model():
    return ftc_pin.RobotModel.from_urdf(ftc_pin.two_link_urdf())


@pytest.fixture(scope="session")
def two_link_closed_form():
    return ftc_pin.TwoLinkPointMass()


@pytest.fixture(scope="session")
def arm_models():
    return {name: ftc_pin.RobotModel.from_example(name, load_visuals=False, **kw)
            for name, kw in ARMS.items()}


def random_configuration(model, rng):
    """A reproducible random configuration: home ⊕ a uniform tangent step in [-1, 1] rad."""
    return model.integrate(np.asarray(model.home), rng.uniform(-1.0, 1.0, size=model.nv))


def spin_arm(velocity_limit: float):
    """A two-joint arm built in Pinocchio: "spin", a revolute-unbounded joint (nq = 2, no range),
    then "elbow", limited to ±1 rad; 50 N·m limits, ``velocity_limit`` [rad/s] on both."""
    import pinocchio as pin

    model = pin.Model()
    j1 = model.addJoint(0, pin.JointModelRUBZ(), pin.SE3.Identity(), "spin")
    model.appendBodyToJoint(j1, pin.Inertia.FromBox(1.0, 0.3, 0.1, 0.1),
                            pin.SE3(np.eye(3), np.array([0.15, 0.0, 0.0])))
    j2 = model.addJoint(j1, pin.JointModelRY(), pin.SE3(np.eye(3), np.array([0.3, 0.0, 0.0])),
                        "elbow")
    model.appendBodyToJoint(j2, pin.Inertia.FromBox(0.5, 0.2, 0.05, 0.05),
                            pin.SE3(np.eye(3), np.array([0.1, 0.0, 0.0])))
    model.addFrame(pin.Frame("tip", j2, 0, pin.SE3(np.eye(3), np.array([0.2, 0.0, 0.0])),
                             pin.OP_FRAME))
    model.effortLimit[:] = 50.0
    model.lowerPositionLimit[2], model.upperPositionLimit[2] = -1.0, 1.0
    model.velocityLimit[:] = velocity_limit
    return ftc_pin.RobotModel(model, name="spin", end_effector="tip")


def _bad_input_rows():
    """test_bad_input's (case, verdict, seen) of this process, as plain tuples."""
    module = sys.modules.get("test_bad_input")
    if module is None or not module.RESULTS:
        return []
    return [(c.group, c.id, verdict, seen) for c, verdict, seen in module.RESULTS]


def pytest_sessionfinish(session):
    """An xdist worker hands its bad-input rows to the controller (pytest_testnodedown)."""
    workeroutput = getattr(session.config, "workeroutput", None)
    if workeroutput is not None:
        workeroutput["bad_input_rows"] = _bad_input_rows()


def pytest_testnodedown(node, error):
    """The controller collects each worker's bad-input rows."""
    rows = getattr(node, "workeroutput", {}).get("bad_input_rows", [])
    node.config.stash.setdefault(_ROWS, []).extend(rows)


_ROWS = pytest.StashKey[list]()


def pytest_terminal_summary(terminalreporter):
    """After a run that included tests/test_bad_input.py: its tried / clear / traceback / silent tally."""
    from types import SimpleNamespace

    rows = _bad_input_rows() + terminalreporter.config.stash.get(_ROWS, [])
    if rows:
        import bad_inputs

        results = [(SimpleNamespace(group=g, id=i), v, seen) for g, i, v, seen in rows]
        terminalreporter.write_line(bad_inputs.tally(results))
