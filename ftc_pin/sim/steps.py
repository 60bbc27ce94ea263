"""The step skeleton: one control step, written once, run compiled or as plain Python.

:func:`run_steps` is the only place that reads the step order (docs/design.md §4). The compiled
engine runs it as numba compiled it, with the models as
:class:`~ftc_pin.sim.model_kernels.NativeKernel` (Pinocchio's C++ through the shim, or Appendix
A's formulas); the Python engine runs the *same function's* source (``run_steps.py_func``) with
the models as Python objects (a RobotModel, the closed form, another engine's plant). Every rule
it calls — the run-time funnel, the law (:func:`~ftc_pin.control.port.apply_law`, chosen by the
type of its parameters), the command stage, the actuators, friction and the force window, the
ESO injection, the Runge–Kutta combination, the post-step checks — is one compiled function that
both engines call, so the two agree bit for bit (tests/test_compiled_loop.py).

At step k (t_k = k·dt): e1 and the funnel check; the ESO reset at an exit; the law with the
controller model's M, C, G; the command stage and the actuators; the Runge–Kutta stages of plant
(11), (50)–(51) and ESO (19) driven by the command; the lumped-disturbance record; the step's
status (and the watchdog's ESO reset).
"""

from __future__ import annotations

import hashlib
import inspect
import re
import sys
import types
from typing import NamedTuple

import numpy as np
from numba.extending import overload

from ftc_pin._numba import njit
from ftc_pin.control.funnel import MU, funnel_check
from ftc_pin.control.observer import stack_derivative as observer_stack
from ftc_pin.control.port import LAW_U, LAW_Z, apply_law, command, compiled_kernel
from ftc_pin.plant.actuators import actuate
from ftc_pin.plant.disturbances import in_window, lumped_disturbance, net_torque
from ftc_pin.sim.accommodation import accommodate, decouple
from ftc_pin.sim.diagnosis import diagnosis_step, remember_sent
from ftc_pin.sim.integrators import combine_stages
from ftc_pin.sim.layout import (
    BAD_OBSERVER,
    BAD_TORQUE,
    OK,
    reset_observer,
    reset_observer_joints,
    step_status,
)
from ftc_pin.sim.model_kernels import (
    model_advance,
    model_difference,
    model_forward,
    model_integrate,
    model_jacobian,
    model_terms,
)


class Dims(NamedTuple):
    """State sizes and the plant's stepping.

    nq, nv; whether q ⊕ v = q + v (no continuous joints); whether the plant steps itself (a
    second engine's own integrator: its (q, v) after a step replace the scheme's).
    """

    nq: int
    nv: int
    euclidean: bool
    plant_steps: bool


class Switches(NamedTuple):
    """The step's switches (:class:`~ftc_pin.control.recovery.Recovery`, and the ESO's sampling).

    ``sampled_observer``: the ESO sees the configuration measured at the step's start, held over
    the step (what a digital controller, and the step API, can do); otherwise it sees the plant's
    configuration at every Runge–Kutta stage (the continuous ESO of (19), as in Simulink).
    ``reset_exited_joints_only``: while a joint is out of the law's model (the lost-joint
    accommodation), a funnel exit takes only the exiting joints out of the ESO's estimate, in
    torque space (:func:`reset_observer_joints`); otherwise the whole ESO is re-initialised.
    """

    saturate_command: bool
    reset_diverged_observer: bool
    reset_observer_on_exit: bool
    sampled_observer: bool
    reset_exited_joints_only: bool


class ObserverPack(NamedTuple):
    """The ESO's gains σ1, σ2, σ3 (19), shape (nv,) each."""

    s1: np.ndarray
    s2: np.ndarray
    s3: np.ndarray


class Environment(NamedTuple):
    """What acts on the plant besides the actuators, and the divergence threshold.

    Attributes:
        fv, fc: viscous and Coulomb friction (51), shape (nv,).
        force: the end-effector force F_ext (50), shape (3,) [N].
        force_window: its time window (:func:`~ftc_pin.plant.disturbances.force_window`).
        limits: the actuators' known limits u_m, shape (nv,) [N·m].
        max_velocity: divergence threshold [rad/s].
    """

    fv: np.ndarray
    fc: np.ndarray
    force: np.ndarray
    force_window: np.ndarray
    limits: np.ndarray
    max_velocity: float


class FunnelPack(NamedTuple):
    """The run-time funnel: constants, state (3, nv) updated in place, σ1 and σ2 (20)."""

    params: tuple
    state: np.ndarray
    s1: np.ndarray
    s2: np.ndarray


class ReferencePack(NamedTuple):
    """The reference sampled on the time grid: times (n+1,), dt, q_d (n+1, nq), ẋd, ẍd (n+1, nv)."""

    times: np.ndarray
    dt: float
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray


class Tableau(NamedTuple):
    """The Runge–Kutta scheme: A (S, S), b (S,), c (S,)."""

    A: np.ndarray
    b: np.ndarray
    c: np.ndarray


class RecordPack(NamedTuple):
    """The record arrays, row k at step k (:class:`~ftc_pin.sim.simulator.Records`).

    ``residual``, ``diagnosis_kind``, ``alpha_hat``, ``bias_hat``: the diagnoser's innovation
    [N·m], kind code, α̂ and ũ̂ [N·m] (:mod:`ftc_pin.sim.diagnosis`), shape (n+1, nv) each.
    """

    states: np.ndarray
    inside: np.ndarray
    e: np.ndarray
    z: np.ndarray
    u: np.ndarray
    tau: np.ndarray
    disturbance: np.ndarray
    disturbance_estimate: np.ndarray
    mu: np.ndarray
    funnel_events: np.ndarray
    observer_reset: np.ndarray
    saturated: np.ndarray
    residual: np.ndarray
    diagnosis_kind: np.ndarray
    alpha_hat: np.ndarray
    bias_hat: np.ndarray


class LawPack(NamedTuple):
    """The law's parameters (a registered NamedTuple), its memory (rows, nv) and the last command."""

    params: tuple
    state: np.ndarray
    u_prev: np.ndarray


def _net_torque(plant, nv, env, ts, qs, vs, tau, jac, net):
    """Write the torque that drives the plant: τ − τ_F(v) (51) − J_linᵀ F_ext (50) in the force window."""
    net_torque(tau, vs, env.fv, env.fc, net)
    if in_window(env.force_window, ts):                       # − J_linᵀ F (50)
        model_jacobian(plant, qs, jac)
        force = env.force
        for i in range(nv):
            net[i] = net[i] - (jac[0, i] * force[0] + jac[1, i] * force[1]
                               + jac[2, i] * force[2])


def _observer_derivative(ctrl, dims, obs, ys, meas_q, vs, a, u, work, out):
    """Write out = [v, x̂1', a, x̂2', x̂3'] with the ESO's part (19) for the measurement meas_q."""
    nq, nv = dims.nq, dims.nv
    iv, ix2, ix3 = 2 * nq, 2 * nq + nv, 2 * nq + 2 * nv
    x1s, x2s, x3s = ys[nq:iv], ys[ix2:ix3], ys[ix3:]
    err, nominal = work[2], work[3]
    if dims.euclidean:
        for i in range(nv):
            err[i] = meas_q[i] - x1s[i]
    else:
        model_difference(ctrl, x1s, meas_q, err)
    model_forward(ctrl, x1s, x2s, u, nominal)                 # H(x̂1, x̂2) + B(x̂1) u
    observer_stack(vs, a, x2s, x3s, err, nominal, obs.s1, obs.s2, obs.s3, out)  # ESO (19)


def _derivative(plant, ctrl, dims, env, obs, ts, ys, meas_q, u, tau, work, jac, out):
    """Write out = f(t, y) of the flat state: plant (11)/(50)–(51) and ESO (19), shape (5 nv,).

    ``meas_q``: what the ESO measures (the stage's configuration, or the step's held one).
    """
    nq, nv = dims.nq, dims.nv
    iv, ix2 = 2 * nq, 2 * nq + nv
    qs, vs = ys[0:nq], ys[iv:ix2]
    net, a = work[0], work[1]
    _net_torque(plant, nv, env, ts, qs, vs, tau, jac, net)
    model_forward(plant, qs, vs, net, a)                      # plant (11)
    _observer_derivative(ctrl, dims, obs, ys, meas_q, vs, a, u, work, out)


def _remember_command(law, u, limits):
    """u_prev for the next step: the command through the known saturation (13).

    What the actuators deliver when healthy, whether or not the command stage saturated u
    (strict mode does not): an observer of the law driven by it sees no wind-up.
    """
    for i in range(u.shape[0]):
        law.u_prev[i] = min(max(u[i], -limits[i]), limits[i])


def _control(ctrl, dims, law, switches, funnel, t, dt, q_ref, v_ref, a_ref, y, M, C, G, e1,
             mu, law_out, inside, dead, Ml, Cl):
    """The controller's part of a step, at (t, y): e1, the funnel, the ESO reset at an exit, the law.

    Shared by :func:`run_steps` and :func:`controller_step` (the step API). Writes M, C, G,
    e1, μ (3, nv), the law's out (2, nv) and ``inside``; returns (funnel events, ESO reset).
    ``dead`` (nv,) bool: joints the diagnoser took out of the law's model (accommodation,
    :func:`~ftc_pin.sim.accommodation.decouple` into the scratch Ml, Cl); their funnel exits do not
    re-initialise the ESO. All False: the law sees M, C themselves.
    """
    nq, nv = dims.nq, dims.nv
    iv, ix2, ix3 = 2 * nq, 2 * nq + nv, 2 * nq + 2 * nv
    q = y[0:nq]
    v = y[iv:ix2]
    model_terms(ctrl, q, v, M, C, G)
    if dims.euclidean:
        for i in range(nv):
            e1[i] = q[i] - q_ref[i]
    else:
        model_difference(ctrl, q_ref, q, e1)
    events = funnel_check(funnel.params, funnel.state, t, e1, funnel.s1, funnel.s2, inside, mu)
    reset = False
    exited = False
    lost = False
    for i in range(nv):
        exited = exited or not (inside[i] or dead[i])
        lost = lost or dead[i]
    if switches.reset_observer_on_exit and exited:
        if switches.reset_exited_joints_only and lost:
            reset_observer_joints(y, nq, nv, inside, dead, M)
        else:
            reset_observer(y, nq, nv)
        reset = True
    if lost:
        decouple(dead, M, C, Ml, Cl)
        apply_law(law.params, law.state, t, dt, e1, v, v_ref, a_ref, y[ix3:], Ml, Cl, G, mu,
                  law.u_prev, law_out)
    else:
        apply_law(law.params, law.state, t, dt, e1, v, v_ref, a_ref, y[ix3:], M, C, G, mu,
                  law.u_prev, law_out)
    return events, reset


def _add(plant, dims, y, incr, h, out):
    """Write out = y ⊕ h·incr (configurations with the model's integrate when not Euclidean)."""
    if dims.euclidean:
        for j in range(y.shape[0]):
            out[j] = y[j] + h * incr[j]
        return
    nq, nv = dims.nq, dims.nv
    step = h * incr
    model_integrate(plant, y[0:nq], step[0:nv], out[0:nq])
    model_integrate(plant, y[nq:2 * nq], step[nv:2 * nv], out[nq:2 * nq])
    for j in range(2 * nq, y.shape[0]):
        out[j] = y[j] + step[j - 2 * nq + 2 * nv]


def run_steps(k_begin, k_end, n, plant, ctrl, dims, law, switches, obs, env, faults, diag,
              funnel, ref, rk, rec, y, y_next):
    """Steps k_begin..k_end−1 of a run (the module docstring gives the order).

    Args:
        k_begin: the first step to run.
        k_end: one past the last step to run.
        n: the run's last step index.
        plant: the plant's model (:mod:`ftc_pin.sim.model_kernels`).
        ctrl: the controller's nominal model.
        dims: :class:`Dims`.
        law: :class:`LawPack`.
        switches: :class:`Switches`.
        obs: :class:`ObserverPack`.
        env: :class:`Environment`.
        faults: :class:`~ftc_pin.plant.actuators.ActuatorTable`.
        diag: :class:`~ftc_pin.sim.diagnosis.DiagnosisPack` (the diagnoser's state, updated in
            place, and whether it accommodates).
        funnel: :class:`FunnelPack`.
        ref: :class:`ReferencePack`.
        rk: :class:`Tableau`.
        rec: :class:`RecordPack`, filled row by row.
        y: the flat state (advanced in place).
        y_next: scratch of the same shape.

    Returns:
        (status, k): OK, or BAD_TORQUE (u at step k not finite), BAD_STATE, BAD_OBSERVER
        or TOO_FAST (after step k); rows 0..k of the records are filled.
    """
    nq, nv = dims.nq, dims.nv
    iv, ix2, ix3 = 2 * nq, 2 * nq + nv, 2 * nq + 2 * nv
    S = rk.b.shape[0]
    ny = y.shape[0]
    work = np.empty((4, nv))
    jac = np.empty((3, nv))
    M, C, G = np.empty((nv, nv)), np.empty((nv, nv)), np.empty(nv)   # the nominal terms
    e1 = np.empty(nv)
    mu = np.empty((3, nv))     # μ, μ̇, μ̈ per joint
    law_out = np.empty((2, nv))
    ks = np.empty((S, ny))     # stage derivatives (tangent space, 5 nv)
    incr = np.empty(ks.shape[1])
    yi = np.empty(ny)
    Ml, Cl = np.empty((nv, nv)), np.empty((nv, nv))   # the law's model with dead joints out
    u_obs = np.empty(nv)       # what drives the ESO: u, or the torque expected to arrive
    for k in range(k_begin, k_end):
        t = ref.times[k]
        q = y[0:nq]
        v = y[iv:ix2]
        events, reset = _control(ctrl, dims, law, switches, funnel, t, ref.dt, ref.q[k],
                                 ref.v[k], ref.a[k], y, M, C, G, e1, mu, law_out,
                                 rec.inside[k], diag.dead, Ml, Cl)
        rec.funnel_events[k] = events
        if reset:
            rec.observer_reset[k] = True
        rec.mu[k] = mu[MU]
        rec.states[k] = y
        rec.e[k] = e1
        rec.z[k] = law_out[LAW_Z]
        u_law = law_out[LAW_U]
        if not np.isfinite(u_law.sum()):
            rec.u[k] = u_law
            return BAD_TORQUE, k
        u = rec.u[k]
        if diag.params.enabled:   # the diagnoser at t_k: q_k, v_k, sat(u_{k-1}), the model
            model_jacobian(ctrl, q, diag.jac)
            diagnosis_step(diag.params, diag.state, diag.scalars, diag.gravity, diag.jac,
                           diag.work, diag.dead, k, t, ref.dt, v, M, C, G,
                           in_window(env.force_window, t), env.force, env.fv, env.fc,
                           env.limits, rec.residual[k], rec.diagnosis_kind[k],
                           rec.alpha_hat[k], rec.bias_hat[k])
        command(u_law, env.limits, switches.saturate_command, u, rec.saturated[k])
        accommodate(diag.params, diag.state, u, env.limits, u_obs)
        remember_sent(diag.state, u, env.limits)
        _remember_command(law, u_obs, env.limits)
        tau = actuate(u, env.limits, faults.alpha[k], faults.bias[k], faults.mode[k],
                      faults.hard[k], faults.previous, faults.locked, faults.lock_active)
        rec.tau[k] = tau
        last = k == n
        for i in range(1 if last else S):
            if i > 0 and combine_stages(rk.A[i], ks, i, incr):
                _add(plant, dims, y, incr, ref.dt, yi)
                stage = yi
            else:
                stage = y
            meas_q = q if switches.sampled_observer else stage[0:nq]
            _derivative(plant, ctrl, dims, env, obs, t + rk.c[i] * ref.dt, stage, meas_q,
                        u_obs, tau, work, jac, ks[i])
        lumped_disturbance(u, M, ks[0, 2 * nv:3 * nv], C, v, G, y[ix3:], rec.disturbance[k],
                           rec.disturbance_estimate[k])       # q̈_k = the first stage's v̇
        if last:
            break
        combine_stages(rk.b, ks, S, incr)
        _add(plant, dims, y, incr, ref.dt, y_next)
        if dims.plant_steps:      # the plant's own integrator, the net torque held over the step
            net = work[0]
            _net_torque(plant, nv, env, t, q, v, tau, jac, net)
            model_advance(plant, q, v, net, ref.dt, y_next[0:nq], y_next[iv:ix2])
        status = step_status(y_next, nq, nv, env.max_velocity)
        if status == BAD_OBSERVER and switches.reset_diverged_observer:
            reset_observer(y_next, nq, nv)
            rec.observer_reset[k + 1] = True
            status = step_status(y_next, nq, nv, env.max_velocity)
        if status != OK:
            return status, k
        y[:] = y_next
    return OK, k_end - 1


def controller_step(ctrl, dims, law, switches, obs, env, funnel, rk, diag, k, t, dt, q_ref,
                    v_ref, a_ref, y, y_next, u, saturated, diag_out):
    """One call of the step API (:class:`~ftc_pin.sim.stepper.ControllerStepper`).

    ``y`` holds the measured (q, v), written by the caller, and the ESO's state. Computes the
    command exactly as :func:`run_steps` does (:func:`_control`, the finiteness check,
    :func:`~ftc_pin.control.port.command`) into ``u`` (and ``saturated``), then advances the
    ESO over [t, t + dt] with the measured configuration held (the sampled ESO of
    :class:`Switches`), by the same Runge–Kutta arithmetic; the plant's entries of y are left as
    measured. With ``reset_diverged_observer`` a non-finite ESO is re-initialised. The fault
    diagnoser (``diag``, a :class:`~ftc_pin.sim.diagnosis.DiagnosisPack`) runs as in
    :func:`run_steps`, before the command, and writes ``diag_out`` (4, nv): the innovation ρ,
    the kind code, α̂ and ũ̂; its accommodation, if switched on, acts on ``u`` and on what
    drives the ESO.

    Returns:
        (status, funnel events, ESO reset): status OK or BAD_TORQUE (u not finite; u holds it).
    """
    nq, nv = dims.nq, dims.nv
    iv, ix2 = 2 * nq, 2 * nq + nv
    S = rk.b.shape[0]
    ny = y.shape[0]
    work = np.empty((4, nv))
    M, C, G = np.empty((nv, nv)), np.empty((nv, nv)), np.empty(nv)
    e1 = np.empty(nv)
    mu = np.empty((3, nv))
    law_out = np.empty((2, nv))
    inside = np.empty(nv, dtype=np.bool_)
    ks = np.zeros((S, ny))
    incr = np.empty(ny)
    yi = np.empty(ny)
    still = np.zeros(nv)         # the plant's entries do not move within the observer's step
    Ml, Cl = np.empty((nv, nv)), np.empty((nv, nv))
    u_obs = np.empty(nv)
    events, reset = _control(ctrl, dims, law, switches, funnel, t, dt, q_ref, v_ref, a_ref, y,
                             M, C, G, e1, mu, law_out, inside, diag.dead, Ml, Cl)
    u_law = law_out[LAW_U]
    if not np.isfinite(u_law.sum()):
        u[:] = u_law
        return BAD_TORQUE, events, reset
    q = y[0:nq]
    if diag.params.enabled:       # as in run_steps: q_k, v_k, sat(u_{k-1}), the model
        model_jacobian(ctrl, q, diag.jac)
        diagnosis_step(diag.params, diag.state, diag.scalars, diag.gravity, diag.jac,
                       diag.work, diag.dead, k, t, dt, y[iv:ix2], M, C, G,
                       in_window(env.force_window, t), env.force, env.fv, env.fc,
                       env.limits, diag_out[0], diag_out[1], diag_out[2], diag_out[3])
    command(u_law, env.limits, switches.saturate_command, u, saturated)
    accommodate(diag.params, diag.state, u, env.limits, u_obs)
    remember_sent(diag.state, u, env.limits)
    _remember_command(law, u_obs, env.limits)
    for i in range(S):
        if i > 0 and combine_stages(rk.A[i], ks, i, incr):
            _add(ctrl, dims, y, incr, dt, yi)
            stage = yi
        else:
            stage = y
        _observer_derivative(ctrl, dims, obs, stage, q, still, still, u_obs, work, ks[i])
    combine_stages(rk.b, ks, S, incr)
    _add(ctrl, dims, y, incr, dt, y_next)
    finite = True
    for j in range(nq, iv):
        finite = finite and np.isfinite(y_next[j])
    for j in range(ix2, ny):
        finite = finite and np.isfinite(y_next[j])
    if not finite and switches.reset_diverged_observer:
        y_next[0:nq] = y[0:nq]
        y_next[iv:ix2] = y[iv:ix2]
        reset_observer(y_next, nq, nv)
        reset = True
    for j in range(nq, iv):
        y[j] = y_next[j]
    for j in range(ix2, ny):
        y[j] = y_next[j]
    return OK, events, reset


# The helpers compile from their own source when the skeleton is compiled (an overload whose
# implementation is the function itself); run as Python they are plain functions.
@overload(_derivative)
def _derivative_compiled(plant, ctrl, dims, env, obs, ts, ys, meas_q, u, tau, work, jac, out):
    return _derivative


@overload(_observer_derivative)
def _observer_derivative_compiled(ctrl, dims, obs, ys, meas_q, vs, a, u, work, out):
    return _observer_derivative


@overload(_remember_command)
def _remember_command_compiled(law, u, limits):
    return _remember_command


@overload(_control)
def _control_compiled(ctrl, dims, law, switches, funnel, t, dt, q_ref, v_ref, a_ref, y, M, C,
                      G, e1, mu, law_out, inside, dead, Ml, Cl):
    return _control


@overload(_net_torque)
def _net_torque_compiled(plant, nv, env, ts, qs, vs, tau, jac, net):
    return _net_torque


@overload(_add)
def _add_compiled(plant, dims, y, incr, h, out):
    return _add


def writable(value):
    """``value`` with every read-only array in it replaced by a writable copy (tuples, NamedTuples).

    numba types a read-only array as a type of its own, so a pack holding one (a frozen
    dataclass's friction coefficients, a funnel's σ) would compile the whole skeleton once more:
    each combination of read-only fields was another full compilation of a minute. Packs pass
    through here before the engines see them, so each law compiles once per model kind. Writable
    arrays are returned as themselves (the skeleton's outputs stay shared); the copies hold the
    same numbers, so no result changes.
    """
    if isinstance(value, np.ndarray):
        return value if value.flags.writeable else value.copy()
    if isinstance(value, tuple):
        items = [writable(item) for item in value]
        if all(new is old for new, old in zip(items, value)):
            return value
        return type(value)(*items) if hasattr(value, "_fields") else tuple(items)
    return value


_ENGINES: dict[tuple, object] = {}


def compiled_engine(params_type: type, function=None):
    """``function`` (default :func:`run_steps`) compiled whole for one law: the fast engine.

    One compiled copy per law, each cached on disk under its own name — the function, the law's
    class and a digest of the module that defines it. One shared cache index would hold every
    law's types: a process that cannot import a user's law module could then not even read the
    index, and an edited law outside ftc_pin would keep running its stale compiled copy.

    Raises:
        InvalidParameter: the law's kernel is not compiled with numba (:func:`compiled_kernel`).
    """
    compiled_kernel(params_type)       # a plain Python kernel: refused here, in one line
    function = run_steps if function is None else function
    key = (function.__name__, params_type)
    engine = _ENGINES.get(key)
    if engine is None:
        module = sys.modules.get(params_type.__module__)
        source = inspect.getsource(module) if module is not None else ""
        digest = hashlib.sha1(source.encode()).hexdigest()[:10]
        tag = re.sub(r"\W", "_", f"{params_type.__module__}.{params_type.__qualname__}")
        fn = types.FunctionType(function.__code__, function.__globals__, function.__name__,
                                function.__defaults__, function.__closure__)
        fn.__qualname__ = f"{function.__name__}__{tag}__{digest}"
        fn.__doc__ = function.__doc__
        engine = _ENGINES[key] = njit(cache=True)(fn)
    return engine
