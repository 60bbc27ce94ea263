"""Shared probes of the control law for the tests: a smooth reference and α̇1 by differences."""

from __future__ import annotations

import numpy as np

from ftc_pin.control.reference import ReferenceSample


def xd(t: float) -> np.ndarray:
    """A smooth 2-joint reference q_d(t) [rad]."""
    return np.array([0.5 * np.sin(t), 0.4 * np.cos(t)])


def ref(t: float) -> ReferenceSample:
    """q_d, q̇_d, q̈_d of :func:`xd` at t."""
    return ReferenceSample(xd(t), np.array([0.5 * np.cos(t), -0.4 * np.sin(t)]),
                           np.array([-0.5 * np.sin(t), -0.4 * np.cos(t)]))


def alpha1_dot_by_differences(controller, q, t: float, h: float = 1e-6):
    """(the law's output at t, d/dt α1 by central differences) along q(t), on :func:`ref`.

    The velocity is q's own central difference, so α1(q(t), t) is differentiated along the
    trajectory the law is evaluated on.
    """
    v = (q(t + h) - q(t - h)) / (2 * h)
    out = controller.control(t, q(t), v, xd(t), ref(t), np.zeros(2))
    ap = controller.control(t + h, q(t + h), v, xd(t + h), ref(t + h), np.zeros(2)).alpha1
    am = controller.control(t - h, q(t - h), v, xd(t - h), ref(t - h), np.zeros(2)).alpha1
    return out, (ap - am) / (2 * h)
