"""PD + gravity compensation, τ = G(q) − Kp e1 − Kd (v − ẋd), as plain Python (no numba).

Registered as ``plugin_pd``; ftc_pin finds it through the entry point in ``pyproject.toml``.
Plain Python runs in the Python engine (``engine="auto"`` picks it), in campaigns and the survey.
"""

from typing import NamedTuple

import numpy as np

from ftc_pin import Controller, ObserverGains, register_controller, register_kernel


class PluginPDParams(NamedTuple):
    kp: np.ndarray      # [N·m/rad], (nv,)
    kd: np.ndarray      # [N·m·s/rad], (nv,)


def plugin_pd_law(p, state, t, dt, e1, v, xd_dot, xd_ddot, x3_hat, M, C, G, mu, u_prev, out):
    out[0] = G - p.kp * e1 - p.kd * (v - xd_dot)
    out[1] = e1


def build(model, gains, recovery):
    params = PluginPDParams(np.full(model.nv, 400.0), np.full(model.nv, 40.0))
    return Controller(model, name="plugin_pd", params=params, funnel=gains.funnel,
                      observer_gains=ObserverGains(gains.eso_bandwidth), recovery=recovery)


register_kernel(PluginPDParams, plugin_pd_law)
register_controller("plugin_pd", build, summary="PD + gravity, a plain-Python plugin",
                    reference="examples/plugin_package", family="plugin")
