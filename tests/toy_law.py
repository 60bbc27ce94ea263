"""A toy controller added the way a user adds one: this module and one registration.

PD + gravity compensation, τ = G(q) − Kp e1 − Kd (v − ẋd), with Kp, Kd per joint. The tests of
tests/test_controller_port.py run it in both engines and in a campaign: the proof that a law is
one module (ftc_pin/control/port.py).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from ftc_pin.control.observer import ObserverGains
from ftc_pin.control.port import Controller, register_kernel
from ftc_pin.control.registry import register_controller


class ToyPDParams(NamedTuple):
    kp: np.ndarray      # [N·m/rad], (nv,)
    kd: np.ndarray      # [N·m·s/rad], (nv,)


@njit(cache=True)
def toy_pd_law(x, p, memory, out):
    for i in range(x.e.shape[0]):
        out[0, i] = x.G[i] - p.kp[i] * x.e[i] - p.kd[i] * (x.v[i] - x.v_ref[i])
    memory[0] += x.dt          # the law's memory advances in place (tested: it is the elapsed time)


register_kernel(ToyPDParams, toy_pd_law)


def build_toy_pd(model, gains, recovery):
    nv = model.nv
    return Controller(model, name="toy_pd", params=ToyPDParams(np.full(nv, 400.0), np.full(nv, 40.0)),
                      funnel=gains.funnel, observer_gains=ObserverGains(gains.eso_bandwidth),
                      recovery=recovery)


register_controller("toy_pd", build_toy_pd, summary="PD + gravity (a test's toy)",
                    reference="tests/toy_law.py", family="test")
