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
from ftc_pin.control.port import LAW_U, LAW_Z, ControlInput, apply_law, command, compiled_kernel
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


class ControllerPacks(NamedTuple):
    """The controller's side of the skeleton, what travels together through a control tick.

    Attributes:
        law: :class:`LawPack`.
        switches: :class:`Switches`.
        obs: :class:`ObserverPack` (the ESO's gains).
        funnel: :class:`FunnelPack` (the run-time funnel; its state updated in place).
        diag: :class:`~ftc_pin.sim.diagnosis.DiagnosisPack` (the diagnoser; updated in place).
    """

    law: LawPack
    switches: Switches
    obs: ObserverPack
    funnel: FunnelPack
    diag: tuple


class Grid(NamedTuple):
    """The time grid: the reference sampled on it, and the scheme that steps between its points.

    ``ref`` a :class:`ReferencePack`, ``rk`` the Runge–Kutta :class:`Tableau`.
    """

    ref: ReferencePack
    rk: Tableau


class Span(NamedTuple):
    """The steps one call of :func:`run_steps` runs, begin..end−1, and the run's last index."""

    begin: int
    end: int
    last: int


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


class StageDrive(NamedTuple):
    """What drives the Runge–Kutta stages of one step (:func:`_rk_stages`).

    Attributes:
        t, dt: the step's start t_k and the step h [s].
        stages: how many stages to evaluate (all S, or 1: the last step's record needs q̈_k).
        q_held: the configuration measured at t_k, (nq,) (what a sampled ESO sees).
        u: what drives the ESO, (nv,) [N·m].
        tau: the actuators' torque that drives the plant, (nv,) [N·m].
        sampled: the ESO sees ``q_held`` at every stage (:attr:`Switches.sampled_observer`).
        observer_only: only the ESO moves (the step API; the plant's entries stand still).
    """

    t: float
    dt: float
    stages: int
    q_held: np.ndarray
    u: np.ndarray
    tau: np.ndarray
    sampled: bool
    observer_only: bool


class StageWork(NamedTuple):
    """Scratch of the Runge–Kutta stages (:func:`stage_work`).

    ks (S, ny) the stage derivatives, incr and yi (ny,), work (4, nv), jac (3, nv), still (nv,)
    zeros (the plant's rates when only the ESO moves).
    """

    ks: np.ndarray
    incr: np.ndarray
    yi: np.ndarray
    work: np.ndarray
    jac: np.ndarray
    still: np.ndarray


def stage_work(S, ny, nv):
    """A :class:`StageWork` for S stages, a flat state of ny entries and nv joints."""
    return StageWork(np.zeros((S, ny)), np.empty(ny), np.empty(ny), np.empty((4, nv)),
                     np.empty((3, nv)), np.zeros(nv))


def _derivative(plant, ctrl, dims, env, obs, drive, ts, ys, w, out):
    """Write out = f(t, y) of the flat state: plant (11)/(50)–(51) and ESO (19), shape (5 nv,).

    The ESO measures the stage's configuration, or the step's held one (``drive.sampled``);
    with ``drive.observer_only`` the plant's rates are zero (only the ESO moves).
    """
    nq, nv = dims.nq, dims.nv
    meas_q = drive.q_held if drive.sampled else ys[0:nq]
    if drive.observer_only:
        _observer_derivative(ctrl, dims, obs, ys, meas_q, w.still, w.still, drive.u, w.work, out)
        return
    iv, ix2 = 2 * nq, 2 * nq + nv
    qs, vs = ys[0:nq], ys[iv:ix2]
    net, a = w.work[0], w.work[1]
    _net_torque(plant, nv, env, ts, qs, vs, drive.tau, w.jac, net)
    model_forward(plant, qs, vs, net, a)                      # plant (11)
    _observer_derivative(ctrl, dims, obs, ys, meas_q, vs, a, drive.u, w.work, out)


def _rk_stages(plant, ctrl, dims, env, obs, rk, drive, y, w):
    """The Runge–Kutta stages of one step from y: write ``w.ks[i]`` for the first drive.stages."""
    ks, incr, yi = w.ks, w.incr, w.yi
    for i in range(drive.stages):
        if i > 0 and combine_stages(rk.A[i], ks, i, incr):
            _add(plant, dims, y, incr, drive.dt, yi)
            stage = yi
        else:
            stage = y
        _derivative(plant, ctrl, dims, env, obs, drive, drive.t + rk.c[i] * drive.dt, stage, w,
                    ks[i])


def _remember_command(law, u, limits):
    """u_prev for the next step: the command through the known saturation (13).

    What the actuators deliver when healthy, whether or not the command stage saturated u
    (strict mode does not): an observer of the law driven by it sees no wind-up.
    """
    for i in range(u.shape[0]):
        law.u_prev[i] = min(max(u[i], -limits[i]), limits[i])


class Tick(NamedTuple):
    """One control step's index, time and reference: k, t_k [s], dt [s], q_d, ẋd, ẍd at t_k."""

    k: int
    t: float
    dt: float
    q_ref: np.ndarray
    v_ref: np.ndarray
    a_ref: np.ndarray


class TickIO(NamedTuple):
    """The arrays of one control tick (:func:`control_tick`), shapes (nv,) unless said.

    Scratch it overwrites: M, C (nv, nv), G, e1, μ (3, nv), the law's out (2, nv), the law's
    model with dead joints out Ml, Cl (nv, nv), and u_obs (what drives the ESO: u, or the torque
    expected to arrive). The step's record row it fills: the command u, saturated (|u_law| >
    u_m), inside (the funnel), and the diagnoser's innovation, kind code, α̂ and ũ̂.
    """

    M: np.ndarray
    C: np.ndarray
    G: np.ndarray
    e1: np.ndarray
    mu: np.ndarray
    law_out: np.ndarray
    Ml: np.ndarray
    Cl: np.ndarray
    u_obs: np.ndarray
    u: np.ndarray
    saturated: np.ndarray
    inside: np.ndarray
    residual: np.ndarray
    kind: np.ndarray
    alpha_hat: np.ndarray
    bias_hat: np.ndarray


def _control(ctrl, dims, cp, tick, y, io):
    """The law's part of a tick, at (t, y): e1, the funnel, the ESO reset at an exit, the law.

    Writes io's M, C, G, e1, μ (3, nv), the law's out (2, nv) and ``inside``; returns (funnel
    events, ESO reset). ``cp.diag.dead`` (nv,) bool: joints the diagnoser took out of the law's model
    (accommodation, :func:`~ftc_pin.sim.accommodation.decouple` into the scratch Ml, Cl); their
    funnel exits do not re-initialise the ESO. All False: the law sees M, C themselves.
    """
    law, switches, funnel, dead = cp.law, cp.switches, cp.funnel, cp.diag.dead
    nq, nv = dims.nq, dims.nv
    iv, ix2, ix3 = 2 * nq, 2 * nq + nv, 2 * nq + 2 * nv
    q = y[0:nq]
    v = y[iv:ix2]
    M, C, e1, inside = io.M, io.C, io.e1, io.inside
    model_terms(ctrl, q, v, M, C, io.G)
    if dims.euclidean:
        for i in range(nv):
            e1[i] = q[i] - tick.q_ref[i]
    else:
        model_difference(ctrl, tick.q_ref, q, e1)
    events = funnel_check(funnel.params, funnel.state, tick.t, e1, funnel.s1, funnel.s2, inside,
                          io.mu)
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
        decouple(dead, M, C, io.Ml, io.Cl)
        M, C = io.Ml, io.Cl
    x = ControlInput(tick.t, tick.dt, tick.k, q, v, e1, tick.q_ref, tick.v_ref, tick.a_ref, M, C,
                     io.G, y[ix3:], io.mu, funnel.s1, funnel.s2, law.u_prev)
    apply_law(law.params, x, law.state, io.law_out)
    return events, reset


def control_tick(ctrl, dims, cp, env, tick, y, io):
    """The control tick of step k, written once for :func:`run_steps` and :func:`controller_step`.

    At (t_k, y): the law (:func:`_control`: e1, the funnel, the ESO reset at an exit, the law on
    the controller model's M, C, G); if its command is finite, the diagnoser (q_k, v_k,
    sat(u_{k−1}), the model), the command stage, the accommodation (into ``io.u_obs``, what
    drives the ESO) and what the diagnoser and the law remember of the command sent.

    Returns:
        (funnel events, ESO reset, finite): finite False when u_law is not (``io.u`` holds it).
    """
    law, switches, diag = cp.law, cp.switches, cp.diag
    events, reset = _control(ctrl, dims, cp, tick, y, io)
    u_law = io.law_out[LAW_U]
    if not np.isfinite(u_law.sum()):
        io.u[:] = u_law
        return events, reset, False
    if diag.params.enabled:
        nq = dims.nq
        model_jacobian(ctrl, y[0:nq], diag.jac)
        diagnosis_step(diag, tick, y[2 * nq:2 * nq + dims.nv], io, env)
    command(u_law, env.limits, switches.saturate_command, io.u, io.saturated)
    accommodate(diag.params, diag.state, io.u, env.limits, io.u_obs)
    remember_sent(diag.state, io.u, env.limits)
    _remember_command(law, io.u_obs, env.limits)
    return events, reset, True


def tick_scratch(nv):
    """The scratch part of a :class:`TickIO` for nv joints (M, C, G, e1, μ, out, Ml, Cl, u_obs)."""
    return (np.empty((nv, nv)), np.empty((nv, nv)), np.empty(nv), np.empty(nv),
            np.empty((3, nv)), np.empty((2, nv)), np.empty((nv, nv)), np.empty((nv, nv)),
            np.empty(nv))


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


def run_steps(span, plant, ctrl, dims, cp, env, faults, grid, rec, y):
    """Steps span.begin..span.end−1 of a run (the module docstring gives the order).

    Args:
        span: :class:`Span` (the steps to run, and the run's last step index).
        plant: the plant's model (:mod:`ftc_pin.sim.model_kernels`).
        ctrl: the controller's nominal model.
        dims: :class:`Dims`.
        cp: :class:`ControllerPacks` (the law, the switches, the ESO, the run-time funnel and the
            diagnoser; their state updated in place).
        env: :class:`Environment`.
        faults: :class:`~ftc_pin.plant.actuators.ActuatorTable`.
        grid: :class:`Grid` (the reference on the time grid and the Runge–Kutta scheme).
        rec: :class:`RecordPack`, filled row by row.
        y: the flat state, advanced in place; after a step that fails its check (BAD_STATE,
            BAD_OBSERVER, TOO_FAST) it holds the state that failed.

    Returns:
        (status, k): OK, or BAD_TORQUE (u at step k not finite), BAD_STATE, BAD_OBSERVER
        or TOO_FAST (after step k); rows 0..k of the records are filled.
    """
    ref, rk = grid.ref, grid.rk
    switches, obs = cp.switches, cp.obs
    n = span.last
    y_next = np.empty_like(y)
    nq, nv = dims.nq, dims.nv
    iv, ix2, ix3 = 2 * nq, 2 * nq + nv, 2 * nq + 2 * nv
    S = rk.b.shape[0]
    w = stage_work(S, y.shape[0], nv)
    M, C, G, e1, mu, law_out, Ml, Cl, u_obs = tick_scratch(nv)
    for k in range(span.begin, span.end):
        t = ref.times[k]
        q = y[0:nq]
        v = y[iv:ix2]
        io = TickIO(M, C, G, e1, mu, law_out, Ml, Cl, u_obs, rec.u[k], rec.saturated[k],
                    rec.inside[k], rec.residual[k], rec.diagnosis_kind[k], rec.alpha_hat[k],
                    rec.bias_hat[k])
        events, reset, finite = control_tick(ctrl, dims, cp, env,
                                             Tick(k, t, ref.dt, ref.q[k], ref.v[k], ref.a[k]),
                                             y, io)
        rec.funnel_events[k] = events
        if reset:
            rec.observer_reset[k] = True
        rec.mu[k] = mu[MU]
        rec.states[k] = y
        rec.e[k] = e1
        rec.z[k] = law_out[LAW_Z]
        if not finite:
            return BAD_TORQUE, k
        u = io.u
        tau = actuate(u, env.limits, faults.alpha[k], faults.bias[k], faults.mode[k],
                      faults.hard[k], faults.previous, faults.locked, faults.lock_active)
        rec.tau[k] = tau
        last = k == n
        drive = StageDrive(t, ref.dt, 1 if last else S, q, u_obs, tau, switches.sampled_observer,
                           False)
        _rk_stages(plant, ctrl, dims, env, obs, rk, drive, y, w)
        lumped_disturbance(u, M, w.ks[0, 2 * nv:3 * nv], C, v, G, y[ix3:], rec.disturbance[k],
                           rec.disturbance_estimate[k])       # q̈_k = the first stage's v̇
        if last:
            break
        combine_stages(rk.b, w.ks, S, w.incr)
        _add(plant, dims, y, w.incr, ref.dt, y_next)
        if dims.plant_steps:      # the plant's own integrator, the net torque held over the step
            net = w.work[0]
            _net_torque(plant, nv, env, t, q, v, tau, w.jac, net)
            model_advance(plant, q, v, net, ref.dt, y_next[0:nq], y_next[iv:ix2])
        status = step_status(y_next, nq, nv, env.max_velocity)
        if status == BAD_OBSERVER and switches.reset_diverged_observer:
            reset_observer(y_next, nq, nv)
            rec.observer_reset[k + 1] = True
            status = step_status(y_next, nq, nv, env.max_velocity)
        y[:] = y_next
        if status != OK:
            return status, k
    return OK, span.end - 1


def controller_step(ctrl, dims, cp, env, rk, tick, y, u, saturated, diag_out):
    """One call of the step API (:class:`~ftc_pin.sim.stepper.ControllerStepper`).

    ``y`` holds the measured (q, v), written by the caller, and the ESO's state. Computes the
    command exactly as :func:`run_steps` does (:func:`control_tick`: the law, the finiteness
    check, the diagnoser, the command stage, the accommodation) into ``u`` (and ``saturated``),
    then advances the ESO over [t, t + dt] with the measured configuration held (the sampled
    ESO of :class:`Switches`), by the same Runge–Kutta stages (:func:`_rk_stages`, only the
    ESO moving); the plant's entries of y are left as measured. With
    ``reset_diverged_observer`` a non-finite ESO is re-initialised. ``diag_out`` (4, nv): the
    diagnoser's innovation ρ, the kind code, α̂ and ũ̂ (``cp.diag``, a
    :class:`~ftc_pin.sim.diagnosis.DiagnosisPack`).

    Returns:
        (status, funnel events, ESO reset): status OK or BAD_TORQUE (u not finite; u holds it).
    """
    nq, nv = dims.nq, dims.nv
    iv, ix2 = 2 * nq, 2 * nq + nv
    S = rk.b.shape[0]
    ny = y.shape[0]
    y_next = np.empty(ny)
    w = stage_work(S, ny, nv)
    M, C, G, e1, mu, law_out, Ml, Cl, u_obs = tick_scratch(nv)
    io = TickIO(M, C, G, e1, mu, law_out, Ml, Cl, u_obs, u, saturated,
                np.empty(nv, dtype=np.bool_), diag_out[0], diag_out[1], diag_out[2], diag_out[3])
    events, reset, finite = control_tick(ctrl, dims, cp, env, tick, y, io)
    if not finite:
        return BAD_TORQUE, events, reset
    drive = StageDrive(tick.t, tick.dt, S, y[0:nq], u_obs, u_obs, True, True)
    _rk_stages(ctrl, ctrl, dims, env, cp.obs, rk, drive, y, w)
    combine_stages(rk.b, w.ks, S, w.incr)
    _add(ctrl, dims, y, w.incr, tick.dt, y_next)
    finite = True
    for j in range(nq, iv):
        finite = finite and np.isfinite(y_next[j])
    for j in range(ix2, ny):
        finite = finite and np.isfinite(y_next[j])
    if not finite and cp.switches.reset_diverged_observer:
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
# implementation is the function itself); run as Python they are plain functions. They are
# inlined into the skeleton (numba's inline="always"): the packs they take (the models, the
# controller's, the tick's) pass by value, and a call per helper per stage cost 4–15 % of a
# step (paired A/B against the positional skeleton, UR5 and 2-link); inlined, 0.5–1 %. The
# price is compile time: about 13 s more per law, once per machine (the disk cache).
@overload(_derivative, inline="always")
def _derivative_compiled(plant, ctrl, dims, env, obs, drive, ts, ys, w, out):
    return _derivative


@overload(_rk_stages, inline="always")
def _rk_stages_compiled(plant, ctrl, dims, env, obs, rk, drive, y, w):
    return _rk_stages


@overload(_observer_derivative, inline="always")
def _observer_derivative_compiled(ctrl, dims, obs, ys, meas_q, vs, a, u, work, out):
    return _observer_derivative


@overload(_remember_command, inline="always")
def _remember_command_compiled(law, u, limits):
    return _remember_command


@overload(_control, inline="always")
def _control_compiled(ctrl, dims, cp, tick, y, io):
    return _control


@overload(control_tick, inline="always")
def _control_tick_compiled(ctrl, dims, cp, env, tick, y, io):
    return control_tick


@overload(_net_torque, inline="always")
def _net_torque_compiled(plant, nv, env, ts, qs, vs, tau, jac, net):
    return _net_torque


@overload(_add, inline="always")
def _add_compiled(plant, dims, y, incr, h, out):
    return _add


@overload(stage_work)
def _stage_work_compiled(S, ny, nv):
    return stage_work


@overload(tick_scratch)
def _tick_scratch_compiled(nv):
    return tick_scratch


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
