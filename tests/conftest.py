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
