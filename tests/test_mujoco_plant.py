"""The MuJoCo plant (issue 25): MuJoCo's import of the same URDF equals Pinocchio's model.

Each test compares MuJoCo's numbers with Pinocchio's (or with Appendix A's closed form),
computed independently; the options' effects are checked against what they must add.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import ftc_pin
from ftc_pin.exceptions import FtcPinError, InvalidParameter, MujocoImportError
from ftc_pin.model.intake import load_arm
from ftc_pin.model.payload import with_payload
from ftc_pin.plant.mujoco_import import INERTIA_FLOOR, check_inertias
from ftc_pin.plant.mujoco_plant import MujocoOptions, MujocoPlant

pytestmark = pytest.mark.compat  # run at the newest and lowest allowed versions in CI (.ci/run)

pytest.importorskip("mujoco")

PARITY_ARMS = ("paper", "ur5", "panda")


def _robot(name):
    if name == "paper":
        return ftc_pin.RobotModel.from_urdf(ftc_pin.two_link_urdf(), load_visuals=False)
    return load_arm(None, name)       # as `--robot NAME` loads it (the Panda's fingers locked)


@pytest.fixture(scope="module")
def robots():
    return {name: _robot(name) for name in (*PARITY_ARMS, "kinova")}


@pytest.fixture(scope="module")
def plants(robots):
    return {name: MujocoPlant.from_robot(robot) for name, robot in robots.items()}


def _states(robot, count=50, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        q = robot.integrate(np.asarray(robot.home), rng.uniform(-1.0, 1.0, robot.nv))
        yield q, rng.uniform(-2.0, 2.0, robot.nv), rng.uniform(-10.0, 10.0, robot.nv)


@pytest.mark.parametrize("name", PARITY_ARMS)
def test_mass_matrix_bias_and_gravity_equal_pinocchios(name, robots, plants):
    """M, C v + G (qfrc_bias) and G of MuJoCo's import equal Pinocchio's to 1e-9 at 50 states."""
    robot, plant = robots[name], plants[name]
    assert plant.joint_names == robot.joint_names and plant.nq == robot.nq
    worst = np.zeros(3)
    for q, v, _ in _states(robot):
        worst = np.maximum(worst, [
            np.abs(plant.mass_matrix(q) - robot.mass_matrix(q)).max(),
            np.abs(plant.bias(q, v) - robot.nonlinear_effects(q, v)).max(),
            np.abs(plant.gravity(q) - robot.gravity(q)).max()])
    assert worst.max() <= 1e-9, f"{name}: M, bias, G max errors {worst}"


@pytest.mark.parametrize("name", (*PARITY_ARMS, "kinova"))
def test_forward_dynamics_and_jacobian_equal_pinocchios(name, robots, plants):
    """mj_forward's accelerations equal Pinocchio's ABA; mj_jac equals the frame Jacobian.

    Kinova has continuous joints: Pinocchio's (cos θ, sin θ) is converted at the boundary.
    """
    robot, plant = robots[name], plants[name]
    for q, v, tau in _states(robot, count=20, seed=1):
        a = robot.forward_dynamics(q, v, tau)
        np.testing.assert_allclose(plant.forward_dynamics(q, v, tau), a, rtol=1e-9,
                                   atol=1e-9 * (1 + np.abs(a).max()))
        np.testing.assert_allclose(plant.ee_jacobian(q), robot.ee_jacobian(q), atol=1e-12)
        np.testing.assert_allclose(plant.ee_position(q), robot.ee_position(q), atol=1e-12)


def test_the_paper_arms_point_masses_survive_the_import(plants):
    """Table 1's point masses: 1.5 kg at 0.5 m and 1 kg at 0.4 m, no rotational inertia.

    Checked on MuJoCo's bodies and on its M against Appendix A's closed form.
    """
    import mujoco

    plant = plants["paper"]
    m = plant.model
    for link, mass, offset in (("link1", 1.5, 0.5), ("link2", 1.0, 0.4)):
        body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, link)
        assert m.body_mass[body] == mass
        np.testing.assert_allclose(m.body_ipos[body], [offset, 0.0, 0.0], atol=1e-15)
        assert np.all(m.body_inertia[body] <= INERTIA_FLOOR * (1 + 1e-9))   # the floor only
    assert plant.imported.floored == ("link1", "link2")
    assert abs(plant.total_mass - 2.5) < 1e-9
    closed = ftc_pin.TwoLinkPointMass()
    for q, v, _ in _states(plant.robot, count=10, seed=2):
        np.testing.assert_allclose(plant.mass_matrix(q), closed.mass_matrix(q), atol=1e-10)
        M, C, G = closed.dynamics_terms(q, v)
        np.testing.assert_allclose(plant.bias(q, v), C @ v + G, atol=1e-10)


def test_the_import_check_catches_a_wrong_inertia(robots):
    """check_inertias raises when one body's mass or inertia is not Pinocchio's."""
    plant = MujocoPlant.from_robot(robots["ur5"])
    check_inertias(robots["ur5"], plant.imported)          # as imported: agrees
    plant.model.body_inertia[3] *= 1.001
    with pytest.raises(MujocoImportError, match="inertia"):
        check_inertias(robots["ur5"], plant.imported)
    plant.model.body_inertia[3] /= 1.001
    plant.model.body_mass[3] += 0.01
    with pytest.raises(MujocoImportError, match="mass"):
        check_inertias(robots["ur5"], plant.imported)


def test_armature_adds_exactly_to_the_diagonal(robots, plants):
    """armature=0.1 kg·m² adds 0.1 to each diagonal entry of M and leaves the rest."""
    plant = MujocoPlant.from_robot(robots["ur5"], MujocoOptions(armature=0.1))
    for q, _, _ in _states(robots["ur5"], count=5, seed=3):
        diff = plant.mass_matrix(q) - plants["ur5"].mass_matrix(q)
        np.testing.assert_allclose(diff, 0.1 * np.eye(6), atol=1e-12)


def test_damping_subtracts_a_viscous_torque(robots):
    """damping d gives the accelerations of τ − d v: ABA(q, v, τ − d v)."""
    robot = robots["ur5"]
    d = np.array([1.0, 2.0, 3.0, 0.5, 0.25, 0.125])
    plant = MujocoPlant.from_robot(robot, MujocoOptions(damping=tuple(d)))
    for q, v, tau in _states(robot, count=5, seed=4):
        a = robot.forward_dynamics(q, v, tau - d * v)
        np.testing.assert_allclose(plant.forward_dynamics(q, v, tau), a, rtol=1e-9, atol=1e-9)


def _push_into_upper_limit(robot, plant, joint, torque, seconds=1.0, dt=1e-3):
    """Gravity-compensated arm, ``torque`` on ``joint``: (its largest angle, its last 0.3 s)."""
    k = robot.joint_names.index(joint)
    q, v = np.asarray(robot.home, float).copy(), np.zeros(robot.nv)
    steps = int(round(seconds / dt))
    late, top = [], q[k]
    for step in range(steps):
        tau = robot.gravity(q)
        tau[k] += torque
        q, v = plant.advance(q, v, tau, dt)
        top = max(top, q[k])
        if step >= steps - int(round(0.3 / dt)):
            late.append(q[k])
    return top, np.array(late)


def test_enforced_ranges_stop_a_joint_at_its_limit(robots):
    """With enforce_ranges a joint pushed into its URDF limit rests there; without, it passes.

    MuJoCo's limit is a soft constraint: the joint, arriving at ~14 rad/s, overshoots for a
    moment, then rests within 0.01 rad of the limit against the 20 N·m push.
    """
    robot = robots["panda"]
    k = robot.joint_names.index("panda_joint4")
    upper = robot.upper_position_limit[k]
    free = MujocoPlant.from_robot(robot, MujocoOptions(integrator="rk4"))
    limited = MujocoPlant.from_robot(robot, MujocoOptions(enforce_ranges=True))
    assert _push_into_upper_limit(robot, free, "panda_joint4", 20.0)[0] > upper + 0.5
    top, rest = _push_into_upper_limit(robot, limited, "panda_joint4", 20.0)
    assert top < upper + 0.3
    assert np.all(np.abs(rest - upper) < 0.01), (rest.min(), rest.max(), upper)


def _rk4_pinocchio(robot, q, v, dt, steps):
    """Classic RK4 of ABA with zero torque, q advanced by Pinocchio's integrate."""
    tau = np.zeros(robot.nv)

    def f(q, v):
        return v, robot.forward_dynamics(q, v, tau)

    for _ in range(steps):
        v1, a1 = f(q, v)
        v2, a2 = f(robot.integrate(q, 0.5 * dt * v1), v + 0.5 * dt * a1)
        v3, a3 = f(robot.integrate(q, 0.5 * dt * v2), v + 0.5 * dt * a2)
        v4, a4 = f(robot.integrate(q, dt * v3), v + dt * a3)
        q = robot.integrate(q, dt / 6 * (v1 + 2 * v2 + 2 * v3 + v4))
        v = v + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
    return q, v


@pytest.mark.parametrize("name", ("ur5", "kinova"))
def test_rk4_free_fall_matches_pinocchios_rk4(name, robots):
    """1 s of zero-torque free fall at 1 ms: MuJoCo's RK4 step equals RK4 on Pinocchio's ABA."""
    robot = robots[name]
    plant = MujocoPlant.from_robot(robot, MujocoOptions(integrator="rk4"))
    q0, v0 = np.asarray(robot.home, float), np.zeros(robot.nv)
    q, v = q0, v0
    for _ in range(1000):
        q, v = plant.advance(q, v, np.zeros(robot.nv), 1e-3)
    q_ref, v_ref = _rk4_pinocchio(robot, q0, v0, 1e-3, 1000)
    assert np.abs(robot.difference(q_ref, robot.integrate(q0, np.zeros(robot.nv)))).max() > 0.1
    assert np.abs(robot.difference(q_ref, q)).max() < 1e-9
    assert np.abs(v - v_ref).max() < 1e-8


def test_payload_matches_pinocchios_payload_plant(robots):
    """payload=1 kg gives with_payload's M and G; a payload plant itself (no URDF) is refused."""
    robot = robots["ur5"]
    plant = MujocoPlant.from_robot(robot, payload=1.0)
    reference = with_payload(robot, 1.0)
    assert abs(plant.total_mass - reference.total_mass) < 1e-9
    for q, _, _ in _states(robot, count=5, seed=5):
        np.testing.assert_allclose(plant.mass_matrix(q), reference.mass_matrix(q), atol=1e-9)
        np.testing.assert_allclose(plant.gravity(q), reference.gravity(q), atol=1e-9)
    with pytest.raises(MujocoImportError, match="payload=MASS"):
        MujocoPlant.from_robot(reference)


@pytest.mark.parametrize("kwargs", [
    {"integrator": "rk5"}, {"integrator": 4}, {"enforce_ranges": 1}, {"armature": -0.1},
    {"armature": "big"}, {"damping": "viscous"}, {"damping": [0.1, float("nan")]},
    {"contacts": True},
])
def test_bad_options_raise(kwargs):
    """Each bad option value is an FtcPinError naming the option."""
    with pytest.raises(FtcPinError, match="MujocoOptions"):
        MujocoOptions(**kwargs)


def test_bad_inputs_at_the_plant_raise(robots, plants):
    """Per-joint option of the wrong length, a bad step or state: FtcPinError."""
    with pytest.raises(InvalidParameter, match="armature"):
        MujocoPlant.from_robot(robots["ur5"], MujocoOptions(armature=(0.1, 0.2)))
    plant = plants["ur5"]
    q, v = np.asarray(robots["ur5"].home), np.zeros(6)
    with pytest.raises(FtcPinError, match="dt"):
        plant.advance(q, v, np.zeros(6), 0.0)
    with pytest.raises(FtcPinError):
        plant.forward_dynamics(q[:5], v, np.zeros(6))


def test_settings_are_json_ready(plants):
    """settings() names the engine and every option, and serialises to JSON."""
    settings = plants["panda"].settings()
    assert settings["engine"] == "mujoco" and settings["integrator"] == "implicitfast"
    assert set(settings["locked_joints"]) == {"panda_finger_joint1", "panda_finger_joint2"}
    assert json.loads(json.dumps(settings)) == settings


def test_an_inertia_no_rigid_body_has_is_refused_in_one_line(tmp_path):
    """Principal moments that break A + B >= C: Pinocchio loads the arm, MuJoCo's plant names the link."""
    text = ftc_pin.two_link_urdf().read_text().replace(
        '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>\n    </inertial>\n  </link>\n\n'
        '  <joint name="ee_joint"',
        '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.03"/>\n    </inertial>\n'
        '  </link>\n\n  <joint name="ee_joint"')
    assert 'izz="0.03"' in text
    path = tmp_path / "bad_inertia.urdf"
    path.write_text(text)
    robot = ftc_pin.RobotModel.from_urdf(path, load_visuals=False)
    with pytest.raises(MujocoImportError, match="link 'link2' has principal moments .* A \\+ B >= C"):
        MujocoPlant.from_robot(robot)


def test_a_kept_mimic_joint_is_the_same_independent_joint_in_both_engines():
    """`--lock none` keeps a <mimic> finger: MuJoCo drops its equality, as Pinocchio's model has none.

    With the equality kept, MuJoCo's accelerations were hundreds of rad/s² off Pinocchio's
    (another arm); the intake says the mimic is not enforced.
    """
    from pathlib import Path

    robot = load_arm(Path(__file__).parent / "fixtures" / "urdf" / "arm_gripper.urdf", lock=["none"])
    assert "slide_r" in robot.joint_names and "slide_l" in robot.joint_names
    said = [line for line in robot.intake.lines() if "<mimic>" in line]
    assert len(said) == 1 and "slide_r" in said[0] and "independent" in said[0]
    plant = MujocoPlant.from_robot(robot)
    assert plant.imported.unenforced == ("slide_r",)
    for q, v, tau in _states(robot, count=5, seed=7):
        a = robot.forward_dynamics(q, v, tau)
        np.testing.assert_allclose(plant.forward_dynamics(q, v, tau), a, rtol=1e-9,
                                   atol=1e-9 * (1 + np.abs(a).max()))


@pytest.mark.parametrize("rpy, inertia", [
    ("0.3 0.2 0.1", 'ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.03"'),
    ("1 0.5 0.7", 'ixx="1.3" ixy="0" ixz="0" iyy="2.7" iyz="0" izz="4.0"'),
    ("3 -1.2 2", 'ixx="0.025" ixy="0.005" ixz="0" iyy="0.025" iyz="0" izz="0.05"'),
])
def test_a_thin_plate_in_a_rotated_inertia_frame_is_imported(rpy, inertia, tmp_path):
    """A + B = C (a thin plate), its inertia frame rotated: MuJoCo's plant is Pinocchio's arm.

    MuJoCo's own eigen-decomposition of the rotated tensor broke the equality by round-off
    and it refused the link as "no rigid body has them".
    """
    old = ('<origin xyz="0.4 0 0" rpy="0 0 0"/>\n      <mass value="1.0"/>\n'
           '      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>')
    text = ftc_pin.two_link_urdf().read_text()
    assert old in text
    path = tmp_path / "plate.urdf"
    path.write_text(text.replace(old, f'<origin xyz="0.4 0 0" rpy="{rpy}"/>\n      '
                                      f'<mass value="1.0"/>\n      <inertia {inertia}/>'))
    robot = ftc_pin.RobotModel.from_urdf(path, load_visuals=False)
    plant = MujocoPlant.from_robot(robot)
    for q, v, _ in _states(robot, count=5, seed=8):
        np.testing.assert_allclose(plant.mass_matrix(q), robot.mass_matrix(q), atol=1e-9)
        np.testing.assert_allclose(plant.bias(q, v), robot.nonlinear_effects(q, v), atol=1e-9)


def test_the_python_engine_runs_on_the_mujoco_plant(robots, plants):
    """integrator="scenario": MuJoCo's accelerations in the scenario's scheme, Pinocchio's run to 1e-10.

    The paper's FTBCESO for 1 s: friction (51) and the actuators act through the simulator on
    both plants alike; only the plant's accelerations come from MuJoCo.
    """
    import dataclasses

    robot = robots["paper"]
    controller = ftc_pin.PAPER_GAINS.controller("ftbceso", robot)
    scenario = dataclasses.replace(ftc_pin.paper_scenario(), duration=1.0)
    reference = ftc_pin.simulate(controller, scenario, engine="python")
    plant = MujocoPlant.from_robot(robot, MujocoOptions(integrator="scenario"))
    run = ftc_pin.simulate(controller, scenario, plant=plant, engine="python")
    gap = np.abs(run.arrays["q"] - reference.arrays["q"]).max()
    assert 0 < gap < 1e-10, gap      # not the same plant object, yet the same dynamics


def test_simulate_takes_a_plant_by_name(robots):
    """simulate(..., plant="mujoco"): MuJoCo's plant of the controller's arm; a wrong name is one line."""
    robot = robots["paper"]
    controller = ftc_pin.PAPER_GAINS.controller("bc", robot)
    scenario = ftc_pin.paper_scenario(duration=0.05, metrics_window=(0.0, 0.05))
    on_mujoco = ftc_pin.simulate(controller, scenario, plant="mujoco", engine="python")
    on_pinocchio = ftc_pin.simulate(controller, scenario, plant="pinocchio", engine="python")
    assert on_mujoco.metadata["plant"]["engine"] == "mujoco"
    assert on_pinocchio.metadata["plant"] == {"engine": "pinocchio"}
    assert 0 < np.abs(on_mujoco.arrays["q"] - on_pinocchio.arrays["q"]).max() < 1e-3
    for bad in ("bullet", 3.0):
        with pytest.raises(FtcPinError, match="MujocoPlant.from_robot"):
            ftc_pin.simulate(controller, scenario, plant=bad, engine="python")


def test_a_plant_pickles(robots, plants):
    """A pickled plant (a campaign worker's copy) computes the same accelerations."""
    import pickle

    plant = plants["kinova"]
    copy = pickle.loads(pickle.dumps(plant))
    for q, v, tau in _states(robots["kinova"], count=3, seed=6):
        np.testing.assert_array_equal(copy.forward_dynamics(q, v, tau), plant.forward_dynamics(q, v, tau))


def test_every_one_dof_joint_kind_is_imported():
    """Prismatic PX/PY/PZ and unaligned, revolute RX/RY/RZ and unaligned, continuous RUBX/RUBY/RUBZ
    and unaligned, in one chain: MuJoCo makes slides and hinges of them, and its plant is
    Pinocchio's arm (the import check once looked for "Prismatic" in the name and refused PZ)."""
    from pathlib import Path

    path = Path(__file__).parent / "fixtures" / "urdf" / "every_joint_kind.urdf"
    robot = ftc_pin.RobotModel.from_urdf(path, load_visuals=False)
    axes = ("X", "Y", "Z")
    assert [j.shortname() for j in robot.model.joints[1:]] == [
        *(f"JointModelP{a}" for a in axes), "JointModelPrismaticUnaligned",
        *(f"JointModelR{a}" for a in axes), "JointModelRevoluteUnaligned",
        *(f"JointModelRUB{a}" for a in axes), "JointModelRevoluteUnboundedUnaligned"]
    plant = MujocoPlant.from_robot(robot)
    import mujoco

    slide, hinge = mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_HINGE
    kinds = [plant.imported.model.jnt_type[mujoco.mj_name2id(plant.imported.model,
                                                             mujoco.mjtObj.mjOBJ_JOINT, name)]
             for name in robot.joint_names]
    assert kinds == [slide] * 4 + [hinge] * 8
    for q, v, tau in _states(robot, count=10, seed=9):
        np.testing.assert_allclose(plant.mass_matrix(q), robot.mass_matrix(q), atol=1e-9)
        np.testing.assert_allclose(plant.bias(q, v), robot.nonlinear_effects(q, v), atol=1e-9)
        a = robot.forward_dynamics(q, v, tau)
        np.testing.assert_allclose(plant.forward_dynamics(q, v, tau), a, rtol=1e-8,
                                   atol=1e-8 * (1 + np.abs(a).max()))


def test_a_locked_planar_base_is_welded_in_mujoco_too():
    """A mobile base's planar joint, locked (--lock base): MuJoCo's importer makes it three joints
    (base_TX, base_TY, base_RZ), all welded; the import once failed with "its locked joint 'base'
    is not in MuJoCo's model". The arm on it is Pinocchio's."""
    from pathlib import Path

    path = Path(__file__).parent / "fixtures" / "urdf" / "planar_base.urdf"
    robot = load_arm(path, lock=["base"])
    assert list(robot.joint_names) == ["shoulder", "elbow"]
    plant = MujocoPlant.from_robot(robot)
    assert plant.imported.model.njnt == 2
    for q, v, _tau in _states(robot, count=10, seed=4):
        np.testing.assert_allclose(plant.mass_matrix(q), robot.mass_matrix(q), atol=1e-9)
        np.testing.assert_allclose(plant.bias(q, v), robot.nonlinear_effects(q, v), atol=1e-9)
