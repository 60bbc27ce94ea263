"""The compiled per-run pieces of a lockstep step (see :mod:`ftc_pin.batch`).

Each kernel loops over the runs of a batch (rows of (B, ...) arrays) and skips
the runs that are no longer alive. They call the package's own compiled
functions — :func:`~ftc_pin.controllers.backstepping_law`, the observer's
``_stack`` and the friction kernel ``disturbances.net_torque`` — so the batch evaluates the
very same arithmetic as :func:`~ftc_pin.simulator.simulate`.

Codes: faults 1 loss of effectiveness, 2 bias, 3 lock-in-place, 4 float,
5 hard-over (0: none); divergence ``div[b] = (code, step, state part, joint)``
with code 1 commanded torque, 2 non-finite state, 3 speed above max_velocity;
accumulators ``acc[b]``: 0 ISE, 1 IAE, 2 ISE°, 3 IAE°, 4 max |e1|, 5 exit
episodes, 6 samples outside, 7 saturated samples, 8 Σ u², 9 max |τ|,
10 Σ (ESO error)², 11 samples in the window.
"""

from __future__ import annotations

import math

import numpy as np

from ._numba import njit
from .controllers import backstepping_law
from .observer import _stack
from .disturbances import net_torque



@njit(cache=True)
def law_kernel(k, t, y, alive, nq, nv, euclid, exact, e1, refidx, qref, refv, refa, jp, cs,
               fun, mm, cc, gg, fb, zt, alpha1, inside, cq, cv, ca):
    """Per run: e1, μ(t), the backstepping law.

    Exact mode: the law gets the run's M, C, G and ``fb`` is u. Fast mode: the
    law gets M = C = 0, G = 0, so ``fb`` is its feedback part, and the kernel
    fills the columns of one RNEA call (B each) for the model terms:
    (q, 0, a*), (q, v + α1, 0), (q, v − α1, 0), with a* = α̇1 − x̂3 (ESO
    compensation) or α̇1, as in (45)/(55) and (54).
    """
    B = y.shape[0]
    iv = 2 * nq
    ix3 = 2 * nq + 2 * nv
    for b in range(B):
        if not alive[b]:
            continue
        r = refidx[b]
        if euclid:
            for j in range(nv):
                e1[b, j] = y[b, j] - qref[r, k, j]
        mu0, mu_inf, decay = fun[b, 0], fun[b, 1], fun[b, 2]
        a = (mu0 - mu_inf) * math.exp(-decay * t)
        mu, mu_dot, mu_ddot = a + mu_inf, -decay * a, decay ** 2 * a
        v = y[b, iv:iv + nv]
        x3 = y[b, ix3:ix3 + nv]
        u0, z, _, al, ald, _, ins = backstepping_law(
            e1[b], v, refv[r, k], refa[r, k], x3, mm[b], cc[b], gg[b], mu, mu_dot, mu_ddot,
            jp[b], cs[b])
        for j in range(nv):
            fb[b, j] = u0[j]
            zt[b, j] = z[j]
            alpha1[b, j] = al[j]
            inside[b, j] = ins[j]
        if exact:
            continue
        eso = cs[b, 4] > 0.5
        for j in range(nq):
            cq[b, j] = y[b, j]
            cq[B + b, j] = y[b, j]
            cq[2 * B + b, j] = y[b, j]
        for j in range(nv):
            cv[b, j] = 0.0
            ca[b, j] = ald[j] - x3[j] if eso else ald[j]
            cv[B + b, j] = v[j] + al[j]
            ca[B + b, j] = 0.0
            cv[2 * B + b, j] = v[j] - al[j]
            ca[2 * B + b, j] = 0.0


@njit(cache=True)
def fault_active(t, onset, end, inclusive):
    """_Fault.active of actuators.py: onset ≤ t (or < t when not inclusive) and t < end."""
    started = t >= onset - 1e-9 if inclusive else t > onset + 1e-9
    return started and t < end - 1e-9


@njit(cache=True)
def actuate_kernel(k, t, alive, nv, exact, fb, cout, u, tau, e1, inside, lim, fk, fon, fend,
                   finc, fmask, fval, locked, lockflag, prev_tau, kwin, acc, prev_out, div):
    """Per run: u (+ model terms, fast mode), τ = α ⊙ sat(u) + ũ, overrides (12)–(13), metrics."""
    B = fb.shape[0]
    F = fk.shape[1]
    alpha = np.empty(nv)
    bias = np.empty(nv)
    for b in range(B):
        if not alive[b]:
            continue
        total = 0.0
        for j in range(nv):
            if exact:
                u[b, j] = fb[b, j]
            else:
                u[b, j] = fb[b, j] + cout[b, j] + 0.25 * (cout[B + b, j] - cout[2 * B + b, j])
            total += u[b, j]
        if not math.isfinite(total):
            alive[b] = False
            bad = 0
            for j in range(nv):
                if not math.isfinite(u[b, j]):
                    bad = j
                    break
            div[b, 0], div[b, 1], div[b, 2], div[b, 3] = 1, k, -1, bad
            continue
        # schedule (Actuators._schedule)
        for j in range(nv):
            alpha[j] = 1.0
            bias[j] = 0.0
        overrides = False
        for f in range(F):
            code = fk[b, f]
            if code == 0 or not fault_active(t, fon[b, f], fend[b, f], finc[b, f]):
                continue
            if code == 1:
                for j in range(nv):
                    if fmask[b, f, j]:
                        alpha[j] *= fval[b, f, j]
            elif code == 2:
                for j in range(nv):
                    if fmask[b, f, j]:
                        bias[j] += fval[b, f, j]
            else:
                overrides = True
        for j in range(nv):
            uj = min(max(u[b, j], -lim[b, j]), lim[b, j])
            tau[b, j] = alpha[j] * uj + bias[j]
        if overrides:   # Actuators._apply, in fault order
            for f in range(F):
                code = fk[b, f]
                if code < 3 or not fault_active(t, fon[b, f], fend[b, f], finc[b, f]):
                    continue
                if code == 3 and not lockflag[b, f]:
                    lockflag[b, f] = True
                    for j in range(nv):
                        locked[b, f, j] = prev_tau[b, j]
                for j in range(nv):
                    if fmask[b, f, j]:
                        if code == 3:
                            tau[b, j] = locked[b, f, j]
                        elif code == 4:
                            tau[b, j] = 0.0
                        else:
                            tau[b, j] = fval[b, f, j] * lim[b, j]
        for j in range(nv):
            prev_tau[b, j] = tau[b, j]
        # metrics (run_metrics): funnel exits and saturation over the whole run
        sat = False
        for j in range(nv):
            out = not inside[b, j]
            if out:
                acc[b, 6] += 1.0
                if not prev_out[b, j]:
                    acc[b, 5] += 1.0
            prev_out[b, j] = out
            if abs(u[b, j]) > lim[b, j]:
                sat = True
        if sat:
            acc[b, 7] += 1.0
        if kwin[b, 0] <= k <= kwin[b, 1]:
            for j in range(nv):
                e = e1[b, j]
                ed = e * (180.0 / math.pi)
                acc[b, 0] += e * e
                acc[b, 1] += abs(e)
                acc[b, 2] += ed * ed
                acc[b, 3] += abs(ed)
                if abs(e) > acc[b, 4]:
                    acc[b, 4] = abs(e)
                acc[b, 8] += u[b, j] * u[b, j]
                if abs(tau[b, j]) > acc[b, 9]:
                    acc[b, 9] = abs(tau[b, j])
            acc[b, 11] += 1.0


@njit(cache=True)
def stage_kernel(i, ts, h, y, ks, A, alive, euclid, nq, nv, tau, fric, ys, incr, pq, pv, net,
                 eq, ev, err, has_force, fwin, fact):
    """Per run: stage state y ⊕ h Σ a_ij k_j (rk_step's order), friction (51), force window.

    Returns the number of runs whose end-effector force acts at this stage.
    """
    B = y.shape[0]
    S = y.shape[1]
    iv = 2 * nq
    forced = 0
    for b in range(B):
        if not alive[b]:
            fact[b] = False
            continue
        if i == 0:
            for j in range(S):
                ys[b, j] = y[b, j]
        else:
            for j in range(5 * nv):
                s = A[i, 0] * ks[0, b, j]
                for m in range(1, i):
                    if A[i, m] != 0.0:
                        s = s + A[i, m] * ks[m, b, j]
                incr[b, j] = s
            if euclid:
                for j in range(nv):
                    ys[b, j] = y[b, j] + h * incr[b, j]
                    ys[b, nq + j] = y[b, nq + j] + h * incr[b, nv + j]
            for j in range(3 * nv):
                ys[b, iv + j] = y[b, iv + j] + h * incr[b, 2 * nv + j]
        for j in range(nq):
            pq[b, j] = ys[b, j]
            eq[b, j] = ys[b, nq + j]
        for j in range(nv):
            pv[b, j] = ys[b, iv + j]
            ev[b, j] = ys[b, iv + nv + j]
            if euclid:
                err[b, j] = ys[b, j] - ys[b, nq + j]
        n_ = np.empty(nv)
        net_torque(tau[b], ys[b, iv:iv + nv], fric[b, 0], fric[b, 1], n_)
        for j in range(nv):
            net[b, j] = n_[j]
        fact[b] = has_force[b] and (fwin[b, 0] - 1e-9 <= ts < fwin[b, 1] - 1e-9)
        if fact[b]:
            forced += 1
    return forced


@njit(cache=True)
def force_kernel(alive, fact, fvec, probe, net):
    """net −= Jᵀ F_ext (50) for the runs whose force acts at this stage."""
    B, nv = net.shape
    for b in range(B):
        if not (alive[b] and fact[b]):
            continue
        for j in range(nv):
            s = 0.0
            for a in range(3):
                if fvec[b, a] != 0.0:
                    s += fvec[b, a] * probe[a, b, j]
            net[b, j] = net[b, j] - s


@njit(cache=True)
def derivative_kernel(i, alive, nq, nv, ys, pa, en, err, sig, ks):
    """Per run: the stacked plant + ESO derivative (observer's ``_stack``) of stage i."""
    B = ys.shape[0]
    iv = 2 * nq
    for b in range(B):
        if not alive[b]:
            continue
        _stack(ys[b, iv:iv + nv], pa[b], ys[b, iv + nv:iv + 2 * nv], ys[b, iv + 2 * nv:],
               err[b], en[b], sig[b, 0], sig[b, 1], sig[b, 2], ks[i, b])


@njit(cache=True)
def eso_inputs_kernel(alive, nq, nv, y, ks, dq, dv, da):
    """RNEA inputs of the ESO-error metric: (q, v, q̈ − x̂3) per run."""
    B = y.shape[0]
    iv = 2 * nq
    for b in range(B):
        if not alive[b]:
            continue
        for j in range(nq):
            dq[b, j] = y[b, j]
        for j in range(nv):
            dv[b, j] = y[b, iv + j]
            da[b, j] = ks[0, b, 2 * nv + j] - y[b, iv + 2 * nv + j]


@njit(cache=True)
def eso_error_kernel(k, alive, dout, u, kwin, acc):
    """Σ (rnea(q, v, q̈ − x̂3) − u)² = Σ (−M x̂3 − Δd)² over the metrics window."""
    B, nv = u.shape
    for b in range(B):
        if not alive[b] or not (kwin[b, 0] <= k <= kwin[b, 1]):
            continue
        for j in range(nv):
            d = dout[b, j] - u[b, j]
            acc[b, 10] += d * d


@njit(cache=True)
def advance_kernel(k, h, y, ks, bw, alive, euclid, nq, nv, vmax, incr, ynext, div):
    """Per run: y ⊕ h Σ b_i k_i, then simulate()'s divergence checks."""
    B = y.shape[0]
    S = y.shape[1]
    iv = 2 * nq
    for b in range(B):
        if not alive[b]:
            continue
        for j in range(5 * nv):
            s = bw[0] * ks[0, b, j]
            for m in range(1, bw.shape[0]):
                s = s + bw[m] * ks[m, b, j]
            incr[b, j] = s
        if euclid:
            for j in range(nv):
                ynext[b, j] = y[b, j] + h * incr[b, j]
                ynext[b, nq + j] = y[b, nq + j] + h * incr[b, nv + j]
        else:
            for j in range(2 * nq):
                ynext[b, j] = y[b, j]
        for j in range(3 * nv):
            ynext[b, iv + j] = y[b, iv + j] + h * incr[b, 2 * nv + j]
        total = 0.0
        for j in range(S):
            total += ynext[b, j]
        if not euclid:   # q, x̂1 are integrated in Python: check their increments here
            for j in range(2 * nv):
                total += 0.0 * incr[b, j]
        if not math.isfinite(total):
            alive[b] = False
            part = -1
            joint = 0
            for p in range(5):
                lo, hi = (p * nq, (p + 1) * nq) if p < 2 else (iv + (p - 2) * nv,
                                                                iv + (p - 1) * nv)
                for j in range(lo, hi):
                    bad = not math.isfinite(ynext[b, j])
                    if not euclid and p < 2:
                        bad = bad or not math.isfinite(incr[b, p * nv + min(j - lo, nv - 1)])
                    if bad:
                        part = p
                        joint = min(j - lo, nv - 1)
                        break
                if part >= 0:
                    break
            div[b, 0], div[b, 1], div[b, 2], div[b, 3] = 2, k, max(part, 0), joint
            continue
        vm = 0.0
        jm = 0
        for j in range(nv):
            if abs(ynext[b, iv + j]) > vm:
                vm = abs(ynext[b, iv + j])
                jm = j
        if vm > vmax[b]:
            alive[b] = False
            div[b, 0], div[b, 1], div[b, 2], div[b, 3] = 3, k, -1, jm
            continue
        for j in range(S):
            y[b, j] = ynext[b, j]


__all__ = ["actuate_kernel", "advance_kernel", "derivative_kernel", "eso_error_kernel",
           "eso_inputs_kernel", "fault_active", "force_kernel", "law_kernel", "stage_kernel"]
