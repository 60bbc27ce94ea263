"""The paper's figures for runs of any length: no matplotlib warning, the zoom inside the run."""

from __future__ import annotations

import warnings

import matplotlib
import pytest

from ftc_pin import PAPER_GAINS, paper_scenario, simulate
from ftc_pin.sim.plots import figure_errors

matplotlib.use("Agg")


@pytest.mark.parametrize("duration", [1.0, 2.0, 3.0])
def test_the_error_figure_zooms_inside_a_short_run(two_link_urdf_model, duration):
    """The inset zooms from 2 s; a run of 2 s or less used to give it an empty range (a
    matplotlib UserWarning, an inset of nothing): it now zooms on the run's second half."""
    import matplotlib.pyplot as plt

    result = simulate(PAPER_GAINS.controller("bc", two_link_urdf_model),
                      paper_scenario(duration=duration))
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        fig = figure_errors({"bc": result})
    inset = fig.axes[0].child_axes[0]
    t0, t1 = inset.get_xlim()
    assert 0.0 <= t0 < t1 <= result.t[-1] + 1e-12
    assert t0 == (2.0 if duration > 2.0 else result.t[-1] / 2)
    plt.close(fig)
