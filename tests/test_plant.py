"""A payload plant inherits every intake decision (issue 21 item 6, issue 22): build once, never mutate.

The plant of ``--payload`` is the model's Pinocchio model with the payload's inertia added in
memory; the simulator's saturation is read from the plant, so every decision of the controller's
model must travel with it. Expectations: the model's own values (and the URDF's, which the
plant must *not* fall back to), and — a second implementation — the dynamics of the URDF edited
with yourdfpy (a link fixed to the end-effector) and read again by Pinocchio.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import ftc_pin
from ftc_pin.model.intake import load_arm
from ftc_pin.model.payload import with_payload
from ftc_pin.plant.actuators import Saturation

URDF = Path(ftc_pin.two_link_urdf()).read_text()
FIXTURES = Path(__file__).parent / "fixtures" / "urdf"
FIRST_LIMIT = '<limit lower="-3.14159265" upper="3.14159265" effort="100" velocity="10"/>'

VARIANTS = {   # joint1's effort limit in the URDF: what the intake must replace by its estimate
    "weak": URDF.replace('effort="100"', 'effort="1"', 1),
    "zero": URDF.replace('effort="100"', 'effort="0"', 1),
    "missing": URDF.replace(' effort="100"', "", 1),
    "no-limit": URDF.replace(FIRST_LIMIT, "", 1).replace('type="revolute"', 'type="continuous"', 1),
}


def assert_same_decisions(plant, model, mass: float):
    """Every decision of ``model`` is the plant's; only the mass differs (by ``mass``)."""
    np.testing.assert_array_equal(plant.effort_limit, model.effort_limit)
    np.testing.assert_array_equal(Saturation().resolve(plant), Saturation().resolve(model))
    assert plant.locked_joints == model.locked_joints
    assert plant.joint_names == model.joint_names
    np.testing.assert_array_equal(plant.home, model.home)
    assert plant.end_effector == model.end_effector
    assert plant.intake == model.intake
    assert plant.urdf_path is None
    assert plant.total_mass == pytest.approx(model.total_mass + mass)


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_payload_plant_keeps_the_estimated_effort_limits(variant, tmp_path):
    """Weak, zero, absent effort, no <limit>: the plant saturates at the intake's estimate, not the URDF's."""
    urdf = tmp_path / f"{variant}.urdf"
    urdf.write_text(VARIANTS[variant])
    model = load_arm(urdf)
    assert model.intake.effort_estimated == ("joint1",)
    assert model.effort_limit[0] > 1.5 * abs(model.gravity(model.home)[0])   # not the URDF's 1 or 0
    assert model.effort_limit[1] == 100.0                                     # the URDF's, kept
    assert tuple(model.effort_limit) == model.intake.effort_limits
    assert_same_decisions(with_payload(model, 1.0), model, 1.0)


def test_payload_plant_keeps_the_locked_joints():
    """A gripper the intake locked stays locked in the plant (same controlled joints, same order)."""
    model = load_arm(FIXTURES / "arm_gripper.urdf")
    assert model.locked_joints                                 # the fixture's fingers
    assert_same_decisions(with_payload(model, 0.5), model, 0.5)


def test_payload_plant_keeps_an_explicit_effort_limit(tmp_path):
    """--effort-limit 7 is the plant's limit too."""
    urdf = tmp_path / "zero.urdf"
    urdf.write_text(VARIANTS["zero"])
    model = load_arm(urdf, effort_limit=7.0)
    plant = with_payload(model, 2.0)
    np.testing.assert_array_equal(plant.effort_limit, [7.0, 7.0])
    assert_same_decisions(plant, model, 2.0)


def test_bravo7_payload_plant_has_the_model_limits():
    """`--robot bravo7_no_ee --payload 1.0`: infinite/weak URDF limits estimated in model and plant."""
    import example_robot_data

    assert "bravo7_no_ee" in example_robot_data.ROBOTS   # the installed package ships it
    model = load_arm(robot="bravo7_no_ee")
    assert model.intake.effort_estimated and np.all(np.isfinite(model.effort_limit))
    assert_same_decisions(with_payload(model, 1.0), model, 1.0)


def test_robot_models_are_built_once_never_mutated():
    """No module assigns a RobotModel's decisions after construction (home, locks, limits, intake)."""
    root = Path(ftc_pin.__file__).parent
    pattern = re.compile(r"\b(?!self\b)\w+\.(home|locked_joints|intake|urdf_path|effortLimit)\s*=[^=]")
    hits = [f"{path.relative_to(root)}:{n}: {line.strip()}"
            for path in root.rglob("*.py")
            for n, line in enumerate(path.read_text().splitlines(), 1)
            if pattern.search(line) and "two_link.py" not in str(path)]
    assert hits == []


def test_intake_arrays_are_read_only():
    """The arm's home and effort limits cannot be changed in place after the intake."""
    model = load_arm(ftc_pin.two_link_urdf())
    with pytest.raises(ValueError):
        model.home[0] = 1.0
    limits = model.effort_limit
    limits[0] = -1.0                       # a copy: the arm's own is unchanged
    assert model.effort_limit[0] == 100.0


def _edited_urdf_model(model, mass: float, path: Path):
    """The second implementation: the URDF with a payload link fixed to the end-effector, re-read."""
    import pinocchio as pin
    import yourdfpy

    from ftc_pin.model.building import lock_joints

    urdf = yourdfpy.URDF.load(model.urdf_path, load_meshes=False, build_scene_graph=False,
                              build_collision_scene_graph=False, load_collision_meshes=False)
    frame = model.model.frames[model.ee_frame_id].name
    links = {link.name for link in urdf.robot.links}
    parent = frame if frame in links else next(j.child for j in urdf.robot.joints if j.name == frame)
    urdf.robot.links.append(yourdfpy.Link(name="payload", inertial=yourdfpy.Inertial(
        origin=np.eye(4), mass=mass, inertia=np.eye(3) * 1e-6 * mass)))
    urdf.robot.joints.append(yourdfpy.Joint(name="payload_joint", type="fixed", parent=parent,
                                            child="payload", origin=np.eye(4)))
    yourdfpy.URDF(robot=urdf.robot, load_meshes=False, build_scene_graph=False,
                  build_collision_scene_graph=False, load_collision_meshes=False
                  ).write_xml_file(str(path))
    full = pin.buildModelFromUrdf(str(path))
    reduced, _, _, _ = lock_joints(full, None, list(model.locked_joints), None, "edited")
    return reduced


@pytest.mark.parametrize("robot", ["two_link", "ur5", "panda"])
def test_payload_plant_equals_the_edited_urdf(robot, tmp_path):
    """M(q) and the bias C(q, v)v + G(q) of the in-memory payload equal the re-read URDF edit's."""
    import pinocchio as pin

    model = load_arm(ftc_pin.two_link_urdf()) if robot == "two_link" else load_arm(robot=robot)
    plant = with_payload(model, 1.5)
    edited = _edited_urdf_model(model, 1.5, tmp_path / "edited.urdf")
    ours, theirs = plant.model.createData(), edited.createData()
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = pin.randomConfiguration(edited, -np.pi * np.ones(edited.nq), np.pi * np.ones(edited.nq))
        v = rng.normal(size=edited.nv)
        np.testing.assert_allclose(pin.crba(plant.model, ours, q), pin.crba(edited, theirs, q),
                                   rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(pin.rnea(plant.model, ours, q, v, 0 * v),
                                   pin.rnea(edited, theirs, q, v, 0 * v), rtol=1e-12, atol=1e-12)
    assert pin.computeTotalMass(edited) - pin.computeTotalMass(model.model) == pytest.approx(1.5)
