"""PD + gravity compensation, τ = G(q) − Kp e − Kd (v − ẋd), as plain Python (no numba).

Registered as ``plugin_pd``; ftc_pin finds it through the entry point in ``pyproject.toml``.
Plain Python runs in the Python engine (``engine="auto"`` picks it), in campaigns and the survey.
"""

from typing import NamedTuple

from ftc_pin import register_law


class PluginPD(NamedTuple):
    kp: float = 400.0       # [N·m/rad]
    kd: float = 40.0        # [N·m·s/rad]


def plugin_pd(x, p, memory, out):
    out[0] = x.G - p.kp * x.e - p.kd * (x.v - x.v_ref)


register_law("plugin_pd", plugin_pd, PluginPD(), summary="PD + gravity, a plain-Python plugin",
             reference="examples/plugin_package", family="plugin")
