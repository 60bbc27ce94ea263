"""RobotModel on example-robot-data arms: dynamics identities, FK cross-check, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import ARMS, PANDA_FINGERS, random_configuration

import ftc_pin

pytestmark = pytest.mark.compat  # run at the newest and lowest allowed versions in CI (.ci/run)

N_STATES = 20


@pytest.fixture(params=sorted(ARMS), scope="module")
def arm(request, arm_models):
    return arm_models[request.param]


def _states(model, n=N_STATES, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = random_configuration(model, rng)
        yield q, rng.normal(size=model.nv), rng.normal(size=model.nv)


@pytest.mark.slow
def test_mass_matrix_symmetric_positive_definite(arm):
    """M(q) is symmetric and positive definite at random configurations."""
    for q, _, _ in _states(arm):
        M = arm.mass_matrix(q)
        assert M.shape == (arm.nv, arm.nv)
        np.testing.assert_allclose(M, M.T, atol=1e-12)
        assert np.linalg.eigvalsh(M).min() > 0


def test_manipulator_equation_equals_rnea(arm):
    """M a + C v + G equals RNEA(q, v, a), and C v + G equals the nonlinear effects."""
    for q, v, a in _states(arm):
        lhs = arm.mass_matrix(q) @ a + arm.coriolis_matrix(q, v) @ v + arm.gravity(q)
        np.testing.assert_allclose(lhs, arm.inverse_dynamics(q, v, a), atol=1e-9)
        np.testing.assert_allclose(arm.coriolis_matrix(q, v) @ v + arm.gravity(q),
                                   arm.nonlinear_effects(q, v), atol=1e-9)


def test_aba_inverts_rnea(arm):
    """Forward dynamics (ABA) of RNEA's torque returns the acceleration."""
    for q, v, a in _states(arm):
        tau = arm.inverse_dynamics(q, v, a)
        np.testing.assert_allclose(arm.forward_dynamics(q, v, tau), a, atol=1e-8)


def test_mdot_minus_2c_is_skew_symmetric(arm):
    """Ṁ − 2C is skew-symmetric, with Ṁ from a central finite difference along v."""
    h = 1e-6
    for q, v, _ in _states(arm, n=8):
        M_plus = arm.mass_matrix(arm.integrate(q, h * v))
        M_minus = arm.mass_matrix(arm.integrate(q, -h * v))
        M_dot = (M_plus - M_minus) / (2 * h)
        N = M_dot - 2 * arm.coriolis_matrix(q, v)
        scale = max(1.0, np.abs(M_dot).max())
        assert np.abs(N + N.T).max() < 1e-6 * scale


def test_gravity_is_gradient_of_potential_energy(arm):
    """G(q) equals the gradient of the potential energy (finite differences on the manifold)."""
    import pinocchio as pin

    def potential(q):
        return pin.computePotentialEnergy(arm.model, arm.data, q)

    h = 1e-6
    for q, _, _ in _states(arm, n=8):
        grad = np.array([(potential(arm.integrate(q, h * e)) - potential(arm.integrate(q, -h * e)))
                         / (2 * h) for e in np.eye(arm.nv)])
        np.testing.assert_allclose(arm.gravity(q), grad, atol=1e-5)


def test_jacobian_matches_finite_difference_of_position(arm):
    """The linear rows of ee_jacobian are d(ee_position)/dq by finite differences."""
    h = 1e-6
    for q, _, _ in _states(arm, n=5):
        J = arm.ee_jacobian(q)
        assert J.shape == (6, arm.nv)
        fd = np.column_stack([(arm.ee_position(arm.integrate(q, h * e))
                               - arm.ee_position(arm.integrate(q, -h * e))) / (2 * h)
                              for e in np.eye(arm.nv)])
        np.testing.assert_allclose(J[:3], fd, atol=1e-6)


def test_continuous_joints_use_manifold_arithmetic(arm_models):
    """kinova has continuous joints (nq != nv); integrate/difference round-trip on it."""
    kinova = arm_models["kinova"]
    assert kinova.nq > kinova.nv and not kinova.is_euclidean
    rng = np.random.default_rng(1)
    q = random_configuration(kinova, rng)
    dv = rng.normal(size=kinova.nv) * 0.3
    np.testing.assert_allclose(kinova.difference(q, kinova.integrate(q, dv)), dv, atol=1e-12)


def test_panda_fingers_locked(arm_models):
    """Locking the Panda's two finger joints leaves the 7 arm joints; the default EE is the TCP."""
    panda = arm_models["panda"]
    assert panda.nv == 7
    assert not any("finger" in n for n in panda.joint_names)
    assert panda.end_effector == "panda_hand_tcp"
    full = ftc_pin.RobotModel.from_example("panda", load_visuals=False)
    assert full.nv == 9
    # Locked fingers keep their mass: total mass unchanged.
    assert panda.total_mass == pytest.approx(full.total_mass)


def test_limits_come_from_the_urdf(arm_models):
    """UR5's URDF effort limits (150, 150, 150, 28, 28, 28 N·m) are exposed per joint."""
    ur5 = arm_models["ur5"]
    np.testing.assert_allclose(ur5.effort_limit, [150, 150, 150, 28, 28, 28])
    assert ur5.velocity_limit.shape == (6,)
    assert ur5.lower_position_limit.shape == (6,)


@pytest.mark.parametrize("name,kw", [("ur5", {}), ("panda", {"locked_joints": PANDA_FINGERS}),
                                     ("z1", {})])
def test_yourdfpy_forward_kinematics_agrees(name, kw, arm_models):
    """An independent URDF parser (yourdfpy) gives the same end-effector pose as Pinocchio."""
    import yourdfpy

    model = arm_models[name]
    urdf = yourdfpy.URDF.load(model.urdf_path, load_meshes=False, build_scene_graph=True,
                              build_collision_scene_graph=False, load_collision_meshes=False)
    rng = np.random.default_rng(7)
    actuated = list(urdf.actuated_joint_names)
    for _ in range(5):
        q = random_configuration(model, rng)
        cfg = {n: 0.0 for n in actuated}
        for jn, qi in zip(model.joint_names, q):
            cfg[jn] = qi
        urdf.update_cfg(cfg)
        T = urdf.get_transform(model.end_effector, urdf.base_link)
        np.testing.assert_allclose(T[:3, 3], model.ee_position(q), atol=1e-9)


# ------------------------------------------------------------------- bad input


def test_missing_file(tmp_path):
    """A URDF path that does not exist raises UrdfNotFound naming the path."""
    with pytest.raises(ftc_pin.UrdfNotFound, match="nothere.urdf"):
        ftc_pin.RobotModel.from_urdf(tmp_path / "nothere.urdf")


def test_malformed_xml(tmp_path):
    """A file that is not XML raises MalformedUrdf."""
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot")
    with pytest.raises(ftc_pin.MalformedUrdf, match="well-formed"):
        ftc_pin.RobotModel.from_urdf(bad)
    notrobot = tmp_path / "svg.urdf"
    notrobot.write_text("<svg></svg>")
    with pytest.raises(ftc_pin.MalformedUrdf, match="<robot>"):
        ftc_pin.RobotModel.from_urdf(notrobot)


def test_floating_base(tmp_path):
    """A URDF with a floating joint raises FloatingBase naming the joint."""
    urdf = tmp_path / "floating.urdf"
    urdf.write_text("""<robot name="f"><link name="world"/><link name="body">
      <inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
      <joint name="free" type="floating"><parent link="world"/><child link="body"/></joint></robot>""")
    with pytest.raises(ftc_pin.FloatingBase, match="free"):
        ftc_pin.RobotModel.from_urdf(urdf)
    with pytest.raises(ftc_pin.FloatingBase):
        ftc_pin.RobotModel.from_example("anymal", load_visuals=False)


def test_no_movable_joint(tmp_path):
    """A URDF with only fixed joints raises NoMovableJoint; so does locking every joint."""
    urdf = tmp_path / "fixed.urdf"
    urdf.write_text("""<robot name="f"><link name="a"/><link name="b">
      <inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
      <joint name="j" type="fixed"><parent link="a"/><child link="b"/></joint></robot>""")
    with pytest.raises(ftc_pin.NoMovableJoint):
        ftc_pin.RobotModel.from_urdf(urdf)
    with pytest.raises(ftc_pin.NoMovableJoint):
        ftc_pin.RobotModel.from_urdf(ftc_pin.two_link_urdf(), locked_joints=["joint1", "joint2"])


def test_unknown_example_lists_valid_names():
    """An unknown example name raises UnknownRobot listing valid arms."""
    with pytest.raises(ftc_pin.UnknownRobot, match="ur5") as info:
        ftc_pin.RobotModel.from_example("ur55")
    assert "panda" in info.value.valid


def test_unknown_locked_joint_and_frame():
    """Unknown locked joints and end-effector frames raise, listing the valid names."""
    with pytest.raises(ftc_pin.UnknownJoint, match="joint1"):
        ftc_pin.RobotModel.from_urdf(ftc_pin.two_link_urdf(), locked_joints=["elbow"])
    with pytest.raises(ftc_pin.FrameNotFound, match="end_effector"):
        ftc_pin.RobotModel.from_urdf(ftc_pin.two_link_urdf(), end_effector="tool0")


@pytest.mark.parametrize("method,args", [
    ("mass_matrix", ([0.0],)),
    ("gravity", ([0.0, 0.0, 0.0],)),
    ("coriolis_matrix", ([0.0, 0.0], [0.0])),
    ("forward_dynamics", ([0.0, 0.0], [0.0, 0.0], [1.0, np.nan])),
    ("inverse_dynamics", ([0.0, np.inf], [0.0, 0.0], [0.0, 0.0])),
])
def test_bad_state_vectors(two_link_urdf_model, two_link_closed_form, method, args):
    """q, v, tau of the wrong shape or non-finite raise InvalidState (both models)."""
    for model in (two_link_urdf_model, two_link_closed_form):
        with pytest.raises(ftc_pin.InvalidState):
            getattr(model, method)(*args)
