"""The model port of the step skeleton: M, C, G, forward dynamics, Jacobian and the Lie-group ops.

:func:`~ftc_pin.sim.steps.run_steps` calls a model (the plant's or the controller's) only through
the five functions below. Each takes the model as its first argument and has two paths:

- compiled: the model is a :class:`NativeKernel` — Pinocchio's C++ through the shim of
  :mod:`ftc_pin.model.native_kernel`, or Appendix A's compiled formulas for the closed-form arm —
  and numba resolves the call at compile time (an ``@overload`` on the kernel's type);
- Python: the model is any object with the :class:`~ftc_pin.model.protocol.ArmModel` methods
  (``fast_dynamics_terms``, ``fast_forward_dynamics``, ``fast_ee_jacobian``, ``integrate``,
  ``difference``) — a :class:`~ftc_pin.model.robot_model.RobotModel`, the closed form, or a
  second physics engine's plant — called from the skeleton run as plain Python.

A plant of another engine is therefore one class with those methods; the skeleton, the laws,
the actuators and the disturbances stay as they are.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import types
from numba.extending import overload

from ftc_pin._numba import njit
from ftc_pin.exceptions import NativeKernelUnavailable
from ftc_pin.model.two_link import (
    appendix_a_coriolis,
    appendix_a_forward,
    appendix_a_gravity,
    appendix_a_linear_jacobian,
    appendix_a_mass,
)

_P = types.intp   # pointers and the model handle travel as integers (x86-64 / aarch64 ABI)
_aba = types.ExternalFunction("ftc_aba", types.void(_P, _P, _P, _P, _P))
_terms = types.ExternalFunction("ftc_terms", types.void(_P, _P, _P, _P, _P, _P))
_linear_jacobian = types.ExternalFunction("ftc_frame_jacobian_linear", types.void(_P, _P, _P))
_integrate = types.ExternalFunction("ftc_integrate", types.void(_P, _P, _P, _P))
_difference = types.ExternalFunction("ftc_difference", types.void(_P, _P, _P, _P))


class NativeKernel(NamedTuple):
    """A model as the compiled skeleton calls it.

    Attributes:
        handle: the shim's model pointer (:class:`~ftc_pin.model.native_kernel.NativeModel`), or 0.
        closed_form: Appendix A's [l1, l2, m1, m2, g] for the closed-form arm, or empty (shim).
    """

    handle: int
    closed_form: np.ndarray


def native_kernel(model) -> tuple[NativeKernel, object]:
    """The :class:`NativeKernel` of a RobotModel (through the shim) or of the closed-form arm.

    Returns:
        (kernel, owner): keep ``owner`` (the shim's copy of the model) alive while the kernel is
        in use; the shim frees the copy when the owner is collected.

    Raises:
        NativeKernelUnavailable: the shim cannot be built or cannot load this model.
    """
    from ftc_pin.model.native_kernel import NativeModel, load_library
    from ftc_pin.model.two_link import TwoLinkPointMass

    load_library()   # makes ftc_* resolvable before numba links the skeleton
    if isinstance(model, TwoLinkPointMass):
        return NativeKernel(0, model.appendix_a_params), model
    native = NativeModel(model)
    return NativeKernel(native.handle, np.empty(0)), native


class MujocoKernel(NamedTuple):
    """A MuJoCo plant as the compiled skeleton drives it (:meth:`MujocoPlant.compiled_view`).

    Attributes:
        model, data: the C addresses of mjModel and mjData.
        qpos, qvel, qfrc_applied, qacc: views of MjData's arrays.
        xpos: MjData's body positions, shape (nbody, 3).
        jacp, jacr: scratch, shape (3, nv).
        q_index, qpos_index, continuous, dof_index: the coordinate map (Pinocchio ↔ MuJoCo).
        ee_body: the end-effector body.
        lie: the same arm's :class:`NativeKernel` (its q ⊕ v and q1 ⊖ q0: Pinocchio's).
    """

    model: int
    data: int
    qpos: np.ndarray
    qvel: np.ndarray
    qfrc_applied: np.ndarray
    qacc: np.ndarray
    xpos: np.ndarray
    jacp: np.ndarray
    jacr: np.ndarray
    q_index: np.ndarray
    qpos_index: np.ndarray
    continuous: np.ndarray
    dof_index: np.ndarray
    ee_body: int
    lie: NativeKernel


_mj_forward = types.ExternalFunction("mj_forward", types.void(_P, _P))
_mj_step = types.ExternalFunction("mj_step", types.void(_P, _P))
_mj_kinematics = types.ExternalFunction("mj_kinematics", types.void(_P, _P))
_mj_com_pos = types.ExternalFunction("mj_comPos", types.void(_P, _P))
_mj_jac = types.ExternalFunction("mj_jac", types.void(_P, _P, _P, _P, _P, types.int32))
_MUJOCO_LOADED: set[str] = set()


def mujoco_kernel(plant, dt: float) -> tuple[MujocoKernel, object]:
    """The :class:`MujocoKernel` of a :class:`~ftc_pin.plant.mujoco_plant.MujocoPlant` at step dt.

    Returns:
        (kernel, owner): keep ``owner`` alive while the kernel is used (it owns MjData and the
        shim's copy of the arm).

    Raises:
        NativeKernelUnavailable: libmujoco or the shim cannot be loaded.
    """
    from llvmlite import binding

    view = plant.compiled_view(dt)
    if not view["library"]:
        raise NativeKernelUnavailable("libmujoco was not found beside the mujoco package; "
                                      "run with engine='python'.")
    if view["library"] not in _MUJOCO_LOADED:
        binding.load_library_permanently(view["library"])   # numba resolves mj_* by name
        _MUJOCO_LOADED.add(view["library"])
    lie, lie_owner = native_kernel(plant.robot)
    kernel = MujocoKernel(view["model"], view["data"], view["qpos"], view["qvel"],
                          view["qfrc_applied"], view["qacc"], view["xpos"], view["jacp"],
                          view["jacr"], view["q_index"], view["qpos_index"], view["continuous"],
                          view["dof_index"], view["ee_body"], lie)
    return kernel, (plant, lie_owner)


# ------------------------------------------------------------------ compiled implementations
@njit(cache=True)
def _native_forward(m, q, v, tau, out):
    if m.closed_form.shape[0] > 0:
        out[:] = appendix_a_forward(q, v, tau, m.closed_form)
    else:
        _aba(m.handle, q.ctypes.data, v.ctypes.data, tau.ctypes.data, out.ctypes.data)


@njit(cache=True)
def _native_terms(m, q, v, M, C, G):
    if m.closed_form.shape[0] > 0:
        M[:] = appendix_a_mass(q, m.closed_form)
        C[:] = appendix_a_coriolis(q, v, m.closed_form)
        G[:] = appendix_a_gravity(q, m.closed_form)
    else:
        _terms(m.handle, q.ctypes.data, v.ctypes.data, M.ctypes.data, C.ctypes.data,
               G.ctypes.data)


@njit(cache=True)
def _native_jacobian(m, q, out):
    if m.closed_form.shape[0] > 0:
        out[:] = appendix_a_linear_jacobian(q, m.closed_form)
    else:
        _linear_jacobian(m.handle, q.ctypes.data, out.ctypes.data)


@njit(cache=True)
def _native_integrate(m, q, dq, out):
    if m.closed_form.shape[0] > 0:
        for i in range(q.shape[0]):
            out[i] = q[i] + dq[i]
    else:
        _integrate(m.handle, q.ctypes.data, dq.ctypes.data, out.ctypes.data)


@njit(cache=True)
def _native_difference(m, q0, q1, out):
    if m.closed_form.shape[0] > 0:
        for i in range(q0.shape[0]):
            out[i] = q1[i] - q0[i]
    else:
        _difference(m.handle, q0.ctypes.data, q1.ctypes.data, out.ctypes.data)


# ------------------------------------------------------------------ the port
def model_terms(m, q, v, M, C, G) -> None:
    """M(q), C(q, v), G(q) of model m into M (nv, nv), C (nv, nv), G (nv,) (11)."""
    if isinstance(m, NativeKernel):
        _native_terms(m, q, v, M, C, G)
        return
    terms = m.fast_dynamics_terms(q, v)
    M[:], C[:], G[:] = terms.mass_matrix, terms.coriolis_matrix, terms.gravity


def model_forward(m, q, v, tau, out) -> None:
    """Out = M⁻¹(τ − C v − G) (ABA), shape (nv,) [rad/s²]."""
    if isinstance(m, NativeKernel):
        _native_forward(m, q, v, tau, out)
    else:
        out[:] = m.fast_forward_dynamics(q, v, tau)


def model_jacobian(m, q, out) -> None:
    """Out = the end-effector's world-aligned linear Jacobian, shape (3, nv)."""
    if isinstance(m, NativeKernel):
        _native_jacobian(m, q, out)
    else:
        # (6, nv); a one-joint model's Pinocchio Jacobian may come back as (6,)
        out[:] = np.asarray(m.fast_ee_jacobian(q)).reshape(6, -1)[:3]


def model_integrate(m, q, dq, out) -> None:
    """Out = q ⊕ dq, shape (nq,)."""
    if isinstance(m, NativeKernel):
        _native_integrate(m, q, dq, out)
    else:
        out[:] = m.integrate(q, dq)


def model_difference(m, q0, q1, out) -> None:
    """Out = q1 ⊖ q0, shape (nv,)."""
    if isinstance(m, NativeKernel):
        _native_difference(m, q0, q1, out)
    else:
        out[:] = m.difference(q0, q1)


@njit(cache=True)
def _mj_load(m, q, v):
    """Pinocchio's (q, v) into MuJoCo's qpos, qvel (continuous joints: (cos, sin) → angle)."""
    for j in range(m.q_index.shape[0]):
        s = m.q_index[j]
        if m.continuous[j]:
            m.qpos[m.qpos_index[j]] = math.atan2(q[s + 1], q[s])
        else:
            m.qpos[m.qpos_index[j]] = q[s]
    m.qvel[:] = 0.0
    for i in range(m.dof_index.shape[0]):
        m.qvel[m.dof_index[i]] = v[i]


@njit(cache=True)
def _mj_torque(m, tau):
    m.qfrc_applied[:] = 0.0
    for i in range(m.dof_index.shape[0]):
        m.qfrc_applied[m.dof_index[i]] = tau[i]


@njit(cache=True)
def _mujoco_forward(m, q, v, tau, out):
    _mj_load(m, q, v)
    _mj_torque(m, tau)
    _mj_forward(m.model, m.data)
    for i in range(m.dof_index.shape[0]):
        out[i] = m.qacc[m.dof_index[i]]


@njit(cache=True)
def _mujoco_jacobian(m, q, out):
    _mj_load(m, q, np.zeros(m.dof_index.shape[0]))
    _mj_kinematics(m.model, m.data)
    _mj_com_pos(m.model, m.data)
    point = m.xpos[m.ee_body].copy()
    _mj_jac(m.model, m.data, m.jacp.ctypes.data, m.jacr.ctypes.data, point.ctypes.data,
            np.int32(m.ee_body))
    for r in range(3):
        for i in range(m.dof_index.shape[0]):
            out[r, i] = m.jacp[r, m.dof_index[i]]


@njit(cache=True)
def _mujoco_advance(m, q, v, tau, dt, q_out, v_out):
    _mj_load(m, q, v)
    _mj_torque(m, tau)
    _mj_step(m.model, m.data)
    for j in range(m.q_index.shape[0]):
        s = m.q_index[j]
        angle = m.qpos[m.qpos_index[j]]
        if m.continuous[j]:
            q_out[s] = math.cos(angle)
            q_out[s + 1] = math.sin(angle)
        else:
            q_out[s] = angle
    for i in range(m.dof_index.shape[0]):
        v_out[i] = m.qvel[m.dof_index[i]]


def model_advance(m, q, v, tau, dt, q_out, v_out) -> None:
    """A plant that integrates itself: its step of ``dt`` from (q, v) under ``tau`` into the outs.

    Only Python plants do (MuJoCo's ``mj_step``: ``integrates_itself``); the compiled engine's
    kernels never do, and the skeleton calls this only when :attr:`Dims.plant_steps` is set.
    """
    q1, v1 = m.fast_advance(q, v, tau, dt)
    q_out[:] = q1
    v_out[:] = v1


def integrates_itself(m) -> bool:
    """True for a plant that steps itself (``integrates_itself``), False for every kernel."""
    return not isinstance(m, NativeKernel) and bool(getattr(m, "integrates_itself", False))


def _is_kernel(m) -> bool:
    return getattr(m, "instance_class", None) is NativeKernel


def _is_mujoco(m) -> bool:
    return getattr(m, "instance_class", None) is MujocoKernel


@overload(model_terms)
def _model_terms_compiled(m, q, v, M, C, G):
    if _is_kernel(m):
        return lambda m, q, v, M, C, G: _native_terms(m, q, v, M, C, G)
    return None


@overload(model_forward)
def _model_forward_compiled(m, q, v, tau, out):
    if _is_kernel(m):
        return lambda m, q, v, tau, out: _native_forward(m, q, v, tau, out)
    if _is_mujoco(m):
        return lambda m, q, v, tau, out: _mujoco_forward(m, q, v, tau, out)
    return None


@overload(model_jacobian)
def _model_jacobian_compiled(m, q, out):
    if _is_kernel(m):
        return lambda m, q, out: _native_jacobian(m, q, out)
    if _is_mujoco(m):
        return lambda m, q, out: _mujoco_jacobian(m, q, out)
    return None


@overload(model_integrate)
def _model_integrate_compiled(m, q, dq, out):
    if _is_kernel(m):
        return lambda m, q, dq, out: _native_integrate(m, q, dq, out)
    if _is_mujoco(m):
        return lambda m, q, dq, out: _native_integrate(m.lie, q, dq, out)
    return None


@overload(model_advance)
def _model_advance_compiled(m, q, v, tau, dt, q_out, v_out):
    if _is_kernel(m):
        return lambda m, q, v, tau, dt, q_out, v_out: None   # kernels are stepped by the scheme
    if _is_mujoco(m):
        return lambda m, q, v, tau, dt, q_out, v_out: _mujoco_advance(m, q, v, tau, dt, q_out,
                                                                      v_out)
    return None


@overload(model_difference)
def _model_difference_compiled(m, q0, q1, out):
    if _is_kernel(m):
        return lambda m, q0, q1, out: _native_difference(m, q0, q1, out)
    if _is_mujoco(m):
        return lambda m, q0, q1, out: _native_difference(m.lie, q0, q1, out)
    return None
