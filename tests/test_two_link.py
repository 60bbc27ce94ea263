"""The paper's arm: Pinocchio on urdf/two_link_point_mass.urdf equals Appendix A."""

from __future__ import annotations

import numpy as np
import pytest

import ftc_pin

pytestmark = pytest.mark.compat  # run at the newest and lowest allowed versions in CI (.ci/run)

N_STATES = 1000


@pytest.fixture(scope="module")
def states():
    rng = np.random.default_rng(12345)
    q = rng.uniform(-np.pi, np.pi, size=(N_STATES, 2))
    v = rng.uniform(-5.0, 5.0, size=(N_STATES, 2))
    return q, v


def test_mass_matrix_matches_appendix_a(two_link_urdf_model, two_link_closed_form, states):
    """CRBA's M(q) equals Appendix A's M(q) to 1e-12 at 1000 random states."""
    q, _ = states
    err = max(np.abs(two_link_urdf_model.mass_matrix(qi) - two_link_closed_form.mass_matrix(qi)).max()
              for qi in q)
    assert err < 1e-12


def test_coriolis_matrix_matches_appendix_a(two_link_urdf_model, two_link_closed_form, states):
    """computeCoriolisMatrix equals Appendix A's 2x2 C(q, v) (the matrix, not only C v)."""
    q, v = states
    err = max(np.abs(two_link_urdf_model.coriolis_matrix(qi, vi)
                     - two_link_closed_form.coriolis_matrix(qi, vi)).max()
              for qi, vi in zip(q, v))
    assert err < 1e-12


def test_gravity_matches_appendix_a_signs_included(two_link_urdf_model, two_link_closed_form, states):
    """Pinocchio's default gravity gives Appendix A's G(q) exactly (q1 from the horizontal)."""
    q, _ = states
    err = max(np.abs(two_link_urdf_model.gravity(qi) - two_link_closed_form.gravity(qi)).max()
              for qi in q)
    assert err < 1e-12
    # Arm horizontal (q = 0): both torques hold the weight, G = [(m1+m2) L1 g + m2 g L2, m2 g L2].
    g = 9.81
    np.testing.assert_allclose(two_link_urdf_model.gravity([0.0, 0.0]),
                               [(1.5 + 1.0) * 0.5 * g + 1.0 * g * 0.4, 1.0 * g * 0.4], atol=1e-12)


def test_planar_jacobian_matches_appendix_a(two_link_urdf_model, two_link_closed_form, states):
    """The (x, z) rows of the world-aligned frame Jacobian equal Appendix A's J(q)."""
    q, _ = states
    err = 0.0
    for qi in q:
        J = two_link_urdf_model.ee_jacobian(qi)
        err = max(err, np.abs(J[[0, 2]] - two_link_closed_form.planar_jacobian(qi)).max())
    assert err < 1e-12


def test_closed_form_full_jacobian_matches_pinocchio(two_link_urdf_model, two_link_closed_form, states):
    """The closed form's 6 x 2 Jacobian (angular rows included) equals Pinocchio's."""
    q, _ = states
    for qi in q[:100]:
        np.testing.assert_allclose(two_link_closed_form.ee_jacobian(qi),
                                   two_link_urdf_model.ee_jacobian(qi), atol=1e-12)


def test_closed_form_is_self_consistent(two_link_closed_form, states):
    """Closed form: forward dynamics inverts inverse dynamics; G is the gradient of the potential."""
    arm = two_link_closed_form
    q, v = states
    rng = np.random.default_rng(3)
    p = arm.params
    for qi, vi in zip(q[:50], v[:50]):
        a = rng.normal(size=2)
        tau = arm.inverse_dynamics(qi, vi, a)
        np.testing.assert_allclose(arm.forward_dynamics(qi, vi, tau), a, atol=1e-10)

        def potential(qq):
            return p.g * (p.m1 * p.l1 * np.sin(qq[0])
                          + p.m2 * (p.l1 * np.sin(qq[0]) + p.l2 * np.sin(qq[0] + qq[1])))
        h = 1e-6
        grad = [(potential(qi + h * e) - potential(qi - h * e)) / (2 * h) for e in np.eye(2)]
        np.testing.assert_allclose(arm.gravity(qi), grad, atol=1e-7)


def test_urdf_masses_and_limits_follow_table_1(two_link_urdf_model):
    """The URDF carries Table 1: masses 1.5 + 1.0 kg, effort limit 100 N·m, EE 0.9 m out."""
    assert two_link_urdf_model.total_mass == pytest.approx(2.5)
    np.testing.assert_allclose(two_link_urdf_model.effort_limit, [100.0, 100.0])
    np.testing.assert_allclose(two_link_urdf_model.ee_position([0.0, 0.0]), [0.9, 0.0, 0.0],
                               atol=1e-15)
    assert two_link_urdf_model.joint_names == ["joint1", "joint2"]


def test_two_link_parameters_are_validated():
    """A non-positive length or mass is refused with an ftc_pin error."""
    with pytest.raises(ftc_pin.InvalidParameter, match="l1"):
        ftc_pin.TwoLinkPointMass(l1=-0.5)
    with pytest.raises(ftc_pin.InvalidParameter, match="m2"):
        ftc_pin.TwoLinkPointMass(m2=0.0)
