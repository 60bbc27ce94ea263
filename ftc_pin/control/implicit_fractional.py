r"""The implicit (backward-Euler) discretisation of FTBCESO's fractional term K21 e2^β of (45).

Evaluated explicitly at the control rate, ξ^β = |ξ|^β sign ξ (β < 1) has a gain |ξ|^(β−1)
that exceeds the sampled loop's deadbeat gain near ξ = 0, and the command alternates at
every step (a period-2 limit cycle; ``Recovery.implicit_fractional``, docs/recovery.md §8).
The implicit step evaluates the term at the error it leaves after the step
(Acary & Brogliato, "Implicit Euler numerical scheme and chattering-free implementation of
sliding mode systems", Systems & Control Letters 59 (2010) 284–293; Polyakov, Efimov &
Brogliato, "Consistent discretization of finite-time and fixed-time stable systems", SIAM J.
Control Optim. 57 (2019) 78–103): :func:`implicit_power` for one joint,
:func:`implicit_fractional_terms` for the joints coupled through M.
"""

from __future__ import annotations

import numpy as np

from ftc_pin._numba import njit
from ftc_pin._small_linalg import lu_solve_in_place


@njit(cache=True)
def implicit_power(e, c, beta, guess=-1.0):
    r"""The implicit (backward-Euler) discretisation of ξ^β = |ξ|^β sign ξ over one step.

    Returns ȳ^β (signed) where ȳ solves ȳ + c |ȳ|^β sign ȳ = e, i.e. the fractional term
    evaluated at the error it leaves after one control period h when c = h (M⁻¹)_ii K21
    (Acary & Brogliato, Systems & Control Letters 59 (2010); Polyakov, Efimov & Brogliato,
    SIAM J. Control Optim. 57 (2019): the explicit discretisation of a finite-time term
    chatters; the implicit one never changes the sign of e and, on ė = −(K21/m) e^β,
    converges monotonically, ȳ ≈ (|e|/c)^(1/β) near 0). With s = |ȳ|^β the
    equation is s^(1/β) + c s = |e|, increasing and convex in s ≥ 0: Newton from the upper
    bound min(|e|/c, |e|^β) descends monotonically onto the root (β = ½: the quadratic's
    root, in the cancellation-free form 2|e| / (c + √(c² + 4|e|))). c = 0 gives |e|^β sign e.

    Args:
        e: e2 of one joint [rad/s].
        c: h K21 / m ≥ 0 [(rad/s)^(1−β)], m the inertia the joint's torque meets.
        beta: β in (0, 1).
        guess: a starting |ȳ|^β ≥ 0 (the previous sweep's); negative: the upper bound. Newton
            from below the root steps above it, from where it descends monotonically.
    """
    a = abs(e)
    if a == 0.0:
        return 0.0
    if c <= 0.0:
        return a ** beta * np.sign(e)
    if beta == 0.5:             # s² + c s = |e|
        return 2.0 * a / (c + np.sqrt(c * c + 4.0 * a)) * np.sign(e)
    s = min(a / c, a ** beta)
    if 0.0 < guess < s:
        s = guess
    inv_b = 1.0 / beta
    for _ in range(50):
        t = s ** (inv_b - 1.0)              # one power a step: s^(1/β) = s · t
        step = (s * t + c * s - a) / (inv_b * t + c)
        s -= step
        if abs(step) <= 1e-14 * s:
            break
    return s * np.sign(e)


#: Newton iterations at most for the coupled implicit step (5–9 on the UR5's runs), then
#: Gauss–Seidel sweeps at most if Newton has not converged (a safeguard; never needed there).
IMPLICIT_NEWTON, IMPLICIT_SWEEPS = 30, 500


@njit(cache=True)
def _power_and_slope(s, inv_b):
    """φ(s) = |s|^(1/β) sign s and φ'(s) = (1/β)|s|^(1/β−1) (β = ½: s|s| and 2|s|, no pow)."""
    a = abs(s)
    if inv_b == 2.0:
        return s * a, 2.0 * a
    t = a ** (inv_b - 1.0)                  # one power: |s|^(1/β) = |s| · t
    return s * t, inv_b * t


@njit(cache=True)
def implicit_fractional_terms(e2, M, k21, beta, dt):
    r"""ē2^β of the implicit (backward-Euler) step of the coupled fractional term, shape (nv,).

    The command's fractional part −K21 ē2^β, held over the control period h, moves the
    velocities by −h M⁻¹ K21 ē2^β: the implicit step asks for the ē2 it leaves,

    .. math::  M (\bar e_2 - e_2) + h K_{21}\, \bar e_2^{\beta} = 0,

    the stationarity condition of the strictly convex
    F(ē) = (ē − e2)ᵀ M (ē − e2) / (2h) + Σ_i K21,i |ē_i|^(1+β) / (1+β): one solution. Solved
    for s = ē2^β (smooth in s: ē = |s|^(1/β) sign s) by Newton from the joints' decoupled
    solutions (:func:`implicit_power` with m = M_ii; for β ≠ ½ their upper bound
    min(|e2|/c, |e2|^β), one power each instead of a scalar Newton solve: the paper arm's
    β = 0.752 step costs 0.5 µs instead of 1.8), to a step of 1e-12 of max |s|; should
    Newton not converge, by Gauss–Seidel (coordinate descent on F, each coordinate the scalar
    solve with the other joints' pending change on the right-hand side). The coupling
    matters: per joint alone (the other joints' commands held) the UR5's shoulder lift still
    chatters at a fifth of the explicit amplitude; coupled, not at all.

    Args:
        e2: x2 − α1, shape (nv,) [rad/s].
        M: the law's mass matrix, shape (nv, nv).
        k21: K21, shape (nv,).
        beta: β in (0, 1).
        dt: the control period h [s].
    """
    n = e2.shape[0]
    inv_b = 1.0 / beta
    s = np.empty(n)
    for i in range(n):
        if not np.isfinite(e2[i]):   # a diverged step: nothing to solve, the command is not
            s[:] = np.nan            # finite either and the run ends there as a divergence
            return s
    for i in range(n):
        if inv_b == 2.0:        # the decoupled solution, in closed form
            s[i] = implicit_power(e2[i], dt * k21[i] / M[i, i], beta)
        else:                   # its upper bound: one power, Newton does the rest
            a = abs(e2[i])
            c = dt * k21[i] / M[i, i]
            s[i] = min(a / c, a ** beta) * np.sign(e2[i]) if c > 0.0 else a ** beta * np.sign(e2[i])
    A = np.empty((n, n))
    g = np.empty(n)
    phi = np.empty(n)
    slope = np.empty(n)
    for _ in range(IMPLICIT_NEWTON):
        scale = 0.0
        for i in range(n):
            phi[i], slope[i] = _power_and_slope(s[i], inv_b)
            scale = max(scale, abs(s[i]))
        for i in range(n):          # residual M (φ(s) − e2) + h K21 s and its Jacobian
            acc = dt * k21[i] * s[i]
            for j in range(n):
                acc += M[i, j] * (phi[j] - e2[j])
                A[i, j] = M[i, j] * slope[j]
            A[i, i] += dt * k21[i]
            g[i] = acc
        moved = lu_solve_in_place(A, g)  # the Newton step
        for i in range(n):
            s[i] -= g[i]
        if moved <= 1e-12 * scale:
            return s
    return implicit_fractional_sweeps(e2, M, k21, beta, dt)


@njit(cache=True)
def implicit_fractional_sweeps(e2, M, k21, beta, dt):
    """The solution of :func:`implicit_fractional_terms` by Gauss–Seidel alone (its fallback)."""
    n = e2.shape[0]
    inv_b = 1.0 / beta
    s = np.zeros(n)
    eb = e2.copy()
    scale = 0.0
    for i in range(n):
        scale = max(scale, abs(e2[i]))
    for _ in range(IMPLICIT_SWEEPS):
        moved = 0.0
        for i in range(n):
            rhs = e2[i]
            for j in range(n):
                if j != i:
                    rhs -= M[i, j] * (eb[j] - e2[j]) / M[i, i]
            s[i] = implicit_power(rhs, dt * k21[i] / M[i, i], beta, abs(s[i]))
            new = _power_and_slope(s[i], inv_b)[0]
            moved = max(moved, abs(new - eb[i]))
            eb[i] = new
        if moved <= 1e-12 * scale:
            break
    return s
