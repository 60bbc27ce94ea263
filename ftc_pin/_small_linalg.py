"""Dense solves of the step's small systems (nv × nv, nv ≲ 20) in plain loops, compiled.

At these sizes a LAPACK call through numba costs more than the nv³/3 flops themselves (the
same reason the law's M x products are plain loops). Two solvers, each used where its matrix
is what it is: :func:`cholesky_solve_in_place` for the mass matrix (symmetric positive
definite), :func:`lu_solve_in_place` for the implicit step's Jacobian (not symmetric).

A floor module: NumPy and numba only.
"""

from __future__ import annotations

import numpy as np

from ftc_pin._numba import njit


@njit(cache=True)
def cholesky_solve_in_place(M, b):
    """Overwrite b with M⁻¹ b for a symmetric positive-definite M (M = L Lᵀ; M unchanged)."""
    n = M.shape[0]
    L = np.zeros((n, n))
    for j in range(n):
        s = M[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        L[j, j] = np.sqrt(s)
        for i in range(j + 1, n):
            s = M[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    for i in range(n):             # forward: L w = b
        s = b[i]
        for k in range(i):
            s -= L[i, k] * b[k]
        b[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):  # backward: Lᵀ x = w
        s = b[i]
        for k in range(i + 1, n):
            s -= L[k, i] * b[k]
        b[i] = s / L[i, i]


@njit(cache=True)
def lu_solve_in_place(A, b):
    """Overwrite b with A⁻¹ b by Gaussian elimination, partial pivoting; A is overwritten.

    Returns the largest |entry| of the solution.
    """
    n = A.shape[0]
    for c in range(n):
        p = c
        for r in range(c + 1, n):
            if abs(A[r, c]) > abs(A[p, c]):
                p = r
        if p != c:
            for j in range(n):
                A[c, j], A[p, j] = A[p, j], A[c, j]
            b[c], b[p] = b[p], b[c]
        for r in range(c + 1, n):
            f = A[r, c] / A[c, c]
            for j in range(c, n):
                A[r, j] -= f * A[c, j]
            b[r] -= f * b[c]
    largest = 0.0
    for c in range(n - 1, -1, -1):
        acc = b[c]
        for j in range(c + 1, n):
            acc -= A[c, j] * b[j]
        b[c] = acc / A[c, c]
        largest = max(largest, abs(b[c]))
    return largest
