"""The simulator's loop compiled whole: numba around Pinocchio's C++ (the fast engine).

:func:`ftc_pin.simulator.simulate` has one readable loop in Python. This
module runs the *same* step — the same compiled law
(:func:`~ftc_pin.controllers.backstepping_law`), the same actuator kernel
(:func:`~ftc_pin.actuators.actuate`), friction (:func:`~ftc_pin.disturbances.net_torque`),
ESO injection (:func:`~ftc_pin.observer._stack`) and Runge–Kutta arithmetic in
the same order — inside one numba function, with M, C, G, ABA and the
end-effector Jacobian taken from Pinocchio's C++ through
:mod:`ftc_pin.native_kernel` (or, for the closed-form arm, from Appendix A's
compiled formulas in :mod:`ftc_pin.two_link`). Per control step
that is one ``ftc_terms`` call (CRBA, Coriolis matrix, gravity) and, per
Runge–Kutta stage, one plant ABA and one ESO ABA (H(x̂) + B(x̂)u is exactly
ABA at (x̂1, x̂2, u)), with no Python in between and no per-step array of the
loop's own beyond the law's small outputs.

The tests check that both engines give the same trajectory, bit for bit (the
paper's runs, every fault kind, continuous joints, the divergence reports).
Select with ``simulate(..., engine="compiled" | "python" | "auto")``.
"""

from __future__ import annotations

import numpy as np
from numba import types

from ftc_pin._numba import njit
from ftc_pin.control.controllers import backstepping_law, command
from ftc_pin.control.funnel import funnel_check
from ftc_pin.control.observer import _stack
from ftc_pin.model.two_link import (
    _appendix_a_coriolis,
    _appendix_a_forward,
    _appendix_a_gravity,
    _appendix_a_linear_jacobian,
    _appendix_a_mass,
)
from ftc_pin.plant.actuators import actuate
from ftc_pin.plant.disturbances import in_window, lumped_disturbance, net_torque
from ftc_pin.sim.integrators import combine_stages
from ftc_pin.sim.layout import BAD_OBSERVER, BAD_TORQUE, OK, reset_observer, step_status

_P = types.intp   # pointers and the model handle travel as integers (x86-64 / aarch64 ABI)
_aba = types.ExternalFunction("ftc_aba", types.void(_P, _P, _P, _P, _P))
_terms = types.ExternalFunction("ftc_terms", types.void(_P, _P, _P, _P, _P, _P))
_linear_jacobian = types.ExternalFunction("ftc_frame_jacobian_linear", types.void(_P, _P, _P))
_integrate = types.ExternalFunction("ftc_integrate", types.void(_P, _P, _P, _P))
_difference = types.ExternalFunction("ftc_difference", types.void(_P, _P, _P, _P))


# Each model is (handle, p): a shim handle, or p = Appendix A's [l1, l2, m1, m2, g] for the
# closed-form arm (then the handle is unused): the same loop runs both.

@njit(cache=True)
def _forward(handle, p, q, v, tau, out):
    """Write out = M⁻¹(τ − C v − G): Pinocchio's ABA, or Appendix A in closed form."""
    if p.shape[0] > 0:
        out[:] = _appendix_a_forward(q, v, tau, p)
    else:
        _aba(handle, q.ctypes.data, v.ctypes.data, tau.ctypes.data, out.ctypes.data)


@njit(cache=True)
def _model_terms(handle, p, q, v, M, C, G):
    """M, C, G into the given arrays: Pinocchio (CRBA, Coriolis, gravity) or Appendix A."""
    if p.shape[0] > 0:
        M[:] = _appendix_a_mass(q, p)
        C[:] = _appendix_a_coriolis(q, v, p)
        G[:] = _appendix_a_gravity(q, p)
    else:
        _terms(handle, q.ctypes.data, v.ctypes.data, M.ctypes.data, C.ctypes.data, G.ctypes.data)


@njit(cache=True)
def _jacobian(handle, p, q, out):
    """The end-effector's world-aligned linear Jacobian into out (3, nv)."""
    if p.shape[0] > 0:
        out[:] = _appendix_a_linear_jacobian(q, p)
    else:
        _linear_jacobian(handle, q.ctypes.data, out.ctypes.data)


@njit(cache=True)
def _derivative(models, plant_pack, observer, ts, ys, u, tau, work, jac, out):
    """Write out = f(t, y) of the flat state: plant (11)/(50)–(51) and ESO (19), shape (5 nv,).

    Args:
        models: (plant handle, plant params, controller handle, controller params, nq, nv,
            euclidean).
        plant_pack: (F_v, F_c, F_ext, force window, limits, max speed).
        observer: (σ1, σ2, σ3).
        ts: stage time [s].
        ys: stage state, shape (2 nq + 3 nv,) flat.
        u: the command (drives the ESO), shape (nv,).
        tau: applied torque, shape (nv,) [N·m].
        work: scratch, shape (4, nv).
        jac: scratch, shape (3, nv).
        out: output derivative, shape (5 nv,).
    """
    plant, plant_p, ctrl, ctrl_p, nq, nv, euclidean = models
    fv, fc, force, force_window = plant_pack[0], plant_pack[1], plant_pack[2], plant_pack[3]
    s1, s2, s3 = observer
    iv, ix2, ix3 = 2 * nq, 2 * nq + nv, 2 * nq + 2 * nv
    qs, x1s = ys[0:nq], ys[nq:iv]
    vs, x2s, x3s = ys[iv:ix2], ys[ix2:ix3], ys[ix3:]
    net, a, err, nominal = work[0], work[1], work[2], work[3]
    net_torque(tau, vs, fv, fc, net)
    if in_window(force_window, ts):                      # − J_linᵀ F (50), as the Python loop
        _jacobian(plant, plant_p, qs, jac)
        for i in range(nv):
            net[i] = net[i] - (jac[0, i] * force[0] + jac[1, i] * force[1]
                               + jac[2, i] * force[2])
    _forward(plant, plant_p, qs, vs, net, a)
    if euclidean:
        for i in range(nv):
            err[i] = qs[i] - x1s[i]
    else:
        _difference(ctrl, x1s.ctypes.data, qs.ctypes.data, err.ctypes.data)
    _forward(ctrl, ctrl_p, x1s, x2s, u, nominal)
    _stack(vs, a, x2s, x3s, err, nominal, s1, s2, s3, out)


@njit(cache=True)
def _add(plant, nq, nv, euclidean, y, incr, h, out):
    """Write out = y ⊕ h·incr (configurations with Pinocchio's integrate when not Euclidean)."""
    if euclidean:
        for j in range(y.shape[0]):
            out[j] = y[j] + h * incr[j]
        return
    step = h * incr
    _integrate(plant, y[0:nq].ctypes.data, step[0:nv].ctypes.data, out[0:nq].ctypes.data)
    _integrate(plant, y[nq:2 * nq].ctypes.data, step[nv:2 * nv].ctypes.data,
               out[nq:2 * nq].ctypes.data)
    for j in range(2 * nq, y.shape[0]):
        out[j] = y[j] + step[j - 2 * nq + 2 * nv]


@njit(cache=True)
def run_steps(k_range, models, law, observer, plant_pack, faults, funnel, reference, rk, rec,
              y_pair):
    """Steps k_range[0]..k_range[1]−1 of :func:`ftc_pin.sim.simulator.simulate`'s loop.

    Args (packed once by :func:`run_loop`):
        k_range: (k_begin, k_end, n): steps to run and the last step index.
        models: see :func:`_derivative`.
        law: (joint_params, constants, saturate command, reset a diverged ESO,
            reset ESO at a funnel exit).
        observer: (σ1, σ2, σ3).
        plant_pack: (F_v, F_c, F_ext, force window, limits u_m, max speed).
        faults: the actuator table and memory (α, ũ, mode, hard, previous, locked, active).
        funnel: (params, state (3, nv), σ1, σ2) of :func:`~ftc_pin.control.funnel.funnel_check`.
        reference: (times, dt, q_d, ẋd, ẍd).
        rk: (A, b, c) of the tableau.
        rec: the record arrays (states, inside, e, z, u, τ, Δd, Δd̂, μ, funnel events, ESO reset,
            saturated), filled row by row.
        y_pair: (y, y_next); y is advanced in place.

    Returns:
        (status, k): OK, or BAD_TORQUE (u at step k not finite), BAD_STATE, BAD_OBSERVER
        or TOO_FAST (after step k); rows 0..k of the records are filled.
    """
    k_begin, k_end, n = k_range
    nq, nv, euclidean = models[4], models[5], models[6]
    joint_params, constants, saturate, reset_diverged, reset_on_exit = law
    limits, max_velocity = plant_pack[4], plant_pack[5]
    alpha, bias, mode, hard, previous, locked, lock_active = faults
    fparams, fstate, fs1, fs2 = funnel
    times, dt, q_ref, v_ref, a_ref = reference
    A, b, c = rk
    (states, inside, e_rec, z_rec, u_rec, tau_rec, dist_rec, estimate_rec, mu_rec, funnel_rec,
     observer_reset_rec, saturated_rec) = rec
    y, y_next = y_pair
    iv, ix2, ix3 = 2 * nq, 2 * nq + nv, 2 * nq + 2 * nv
    S = b.shape[0]
    ny = y.shape[0]
    work = np.empty((4, nv))
    jac = np.empty((3, nv))
    M, C, G = np.empty((nv, nv)), np.empty((nv, nv)), np.empty(nv)   # the nominal terms
    e1 = np.empty(nv)
    mu = np.empty((3, nv))     # μ, μ̇, μ̈ per joint
    ks = np.empty((S, ny))     # stage derivatives (tangent space, 5 nv)
    incr = np.empty(ks.shape[1])
    yi = np.empty(ny)
    for k in range(k_begin, k_end):
        t = times[k]
        q = y[0:nq]
        v = y[iv:ix2]
        _model_terms(models[2], models[3], q, v, M, C, G)
        if euclidean:
            for i in range(nv):
                e1[i] = q[i] - q_ref[k, i]
        else:
            _difference(models[2], q_ref[k].ctypes.data, q.ctypes.data, e1.ctypes.data)
        funnel_rec[k] = funnel_check(fparams, fstate, t, e1, fs1, fs2, inside[k], mu)
        if reset_on_exit and not inside[k].all():
            reset_observer(y, nq, nv)
            observer_reset_rec[k] = True
        mu_rec[k] = mu[0]
        u_law, z, _, _, _, _, _ = backstepping_law(
            e1, v, v_ref[k], a_ref[k], y[ix3:], M, C, G, mu, joint_params, constants)
        states[k] = y
        e_rec[k] = e1
        z_rec[k] = z
        if not np.isfinite(u_law.sum()):
            u_rec[k] = u_law
            return BAD_TORQUE, k
        u = u_rec[k]
        command(u_law, limits, saturate, u, saturated_rec[k])
        tau = actuate(u, limits, alpha[k], bias[k], mode[k], hard[k], previous, locked,
                      lock_active)
        tau_rec[k] = tau
        last = k == n
        for i in range(1 if last else S):
            if i > 0 and combine_stages(A[i], ks, i, incr):
                _add(models[0], nq, nv, euclidean, y, incr, dt, yi)
                stage = yi
            else:
                stage = y
            _derivative(models, plant_pack, observer, t + c[i] * dt, stage, u, tau, work, jac,
                        ks[i])
        lumped_disturbance(u, M, ks[0, 2 * nv:3 * nv], C, v, G, y[ix3:], dist_rec[k],
                           estimate_rec[k])                 # q̈_k = the first stage's v̇
        if last:
            break
        combine_stages(b, ks, S, incr)
        _add(models[0], nq, nv, euclidean, y, incr, dt, y_next)
        status = step_status(y_next, nq, nv, max_velocity)
        if status == BAD_OBSERVER and reset_diverged:
            reset_observer(y_next, nq, nv)
            observer_reset_rec[k + 1] = True
            status = step_status(y_next, nq, nv, max_velocity)
        if status != OK:
            return status, k
        y[:] = y_next
    return OK, k_end - 1


def run_loop(native, run, rec, *, progress, on_failure):
    """Fill the simulator's records with :func:`run_steps`, about 100 chunks for ``progress``.

    Args:
        native: (plant, controller): :class:`~ftc_pin.model.native_kernel.NativeModel` or
            :class:`ClosedForm`.
        run: the simulator's prepared :class:`~ftc_pin.sim.simulator.RunInputs`.
        rec: the simulator's :class:`~ftc_pin.sim.simulator.Records` (filled in place).
        progress: called with the fraction done, or None.
        on_failure: called with (k, status, y_next) when a step fails; it raises.
    """
    from ftc_pin.model.native_kernel import load_library

    load_library()   # makes ftc_* resolvable before numba links run_steps
    plant, ctrl = native
    n = len(run.times) - 1
    models = (plant.handle, plant.params, ctrl.handle, ctrl.params, plant.nq, plant.nv,
              plant.nq == plant.nv)
    joint_params, constants = run.controller.law_params
    law = (joint_params, constants, run.saturate_command, run.reset_diverged,
           run.reset_observer_on_exit)
    observer = run.observer_sigmas
    plant_pack = (run.fv, run.fc, run.force, run.force_window, run.limits,
                  float(run.max_velocity))
    funnel = (run.funnel_params, run.funnel_state, run.funnel_sigmas[0], run.funnel_sigmas[1])
    reference = (run.times, float(run.dt), run.q_ref, run.v_ref, run.a_ref)
    records = (rec.states, rec.inside, rec.e, rec.z, rec.u, rec.tau, rec.disturbance,
               rec.disturbance_estimate, rec.mu, rec.funnel_events, rec.observer_reset,
               rec.saturated)
    y = run.y0.copy()
    y_pair = (y, np.empty_like(y))
    chunk = max(1, (n + 1) // 100) if progress is not None else n + 1
    for k0 in range(0, n + 1, chunk):
        k1 = min(n + 1, k0 + chunk)
        status, k = run_steps((k0, k1, n), models, law, observer, plant_pack, run.faults,
                              funnel, reference, run.rk, records, y_pair)
        if status != OK:
            on_failure(k, status, y_pair[1])
        if progress is not None:
            progress((k1 - 1) / n if n else 1.0)


class ClosedForm:
    """The closed-form 2-link arm (Appendix A) as a model of :func:`run_steps`.

    Args:
        model: a :class:`~ftc_pin.two_link.TwoLinkPointMass`.
    """

    handle = 0
    nq = nv = 2

    def __init__(self, model):
        self.params = np.array(model._p, dtype=float)
