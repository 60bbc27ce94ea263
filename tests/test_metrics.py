"""Performance indices (56)–(57) and Theorem 1's bound (38)–(39)."""

from __future__ import annotations

import numpy as np
import pytest

from ftc_pin.control.backstepping import BacksteppingGains
from ftc_pin.model.two_link import TwoLinkPointMass
from ftc_pin.sim.metrics import finite_time_bound, iae, ise


def test_ise_iae_are_sums_over_samples():
    """ISE = Σ eᵀe and IAE = Σ Σ |e| on a hand-checked array (sums, not integrals)."""
    e = np.array([[1.0, -2.0], [0.5, 0.0], [-3.0, 1.0]])
    assert ise(e) == pytest.approx(1 + 4 + 0.25 + 9 + 1)
    assert iae(e) == pytest.approx(1 + 2 + 0.5 + 3 + 1)


def test_kappas_are_bounded_as_theorem_1_says():
    """κ1 ≤ λmin(K10), κ1 ≥ (min K20 − ½)/λmax(M) (Rayleigh), κ2 ≤ λmin(K11), φ = ½ bound²."""
    arm = TwoLinkPointMass()
    gains = BacksteppingGains(k10=3.0, k20=[10.0, 4.0], k11=2.0, k21=1.5, beta=0.5)
    qs = np.array([[0.0, 0.0], [0.3, 1.2], [1.0, -2.0]])
    b = finite_time_bound(gains, arm, configurations=qs, disturbance_bound=1.0,
                          initial_lyapunov=2.0)
    lam_max = max(np.linalg.eigvalsh(arm.mass_matrix(q)).max() for q in qs)
    assert 0 < b.kappa1 <= 3.0
    assert b.kappa1 >= (4.0 - 0.5) / lam_max - 1e-12  # Rayleigh bound for diagonal K20 − ½I
    assert 0 < b.kappa2 <= 2.0
    assert b.phi == pytest.approx(0.5)


def test_settling_time_bounds_the_comparison_ode():
    """Lemma 1: V̇ = −κ1 V − κ2 V^b from V0 reaches ~0 before the computed finite time."""
    arm = TwoLinkPointMass()
    gains = BacksteppingGains(k10=2.0, k20=6.0, k11=1.0, k21=1.0, beta=0.6)
    V0 = 3.0
    b = finite_time_bound(gains, arm, configurations=[[0.2, 0.4]], disturbance_bound=0.0,
                          initial_lyapunov=V0, theta0=0.5)
    k1, k2, p = b.kappa1, b.kappa2, (1 + 0.6) / 2
    V, t, dt = V0, 0.0, 1e-5
    while V > 1e-12 and t < 10 * b.settling_time:
        V = max(V + dt * (-k1 * V - k2 * V ** p), 0.0)
        t += dt
    exact = np.log(1 + k1 * V0 ** (1 - p) / k2) / (k1 * (1 - p))
    assert t == pytest.approx(exact, rel=1e-2)
    assert t <= b.settling_time
    assert b.residual == 0.0  # φ = 0: the residual set is the origin


def test_no_fractional_terms_means_no_finite_time():
    """BC/BCESO gains (K11 = K21 = 0) give κ2 = 0 and an infinite bound, never a number."""
    arm = TwoLinkPointMass()
    b = finite_time_bound(BacksteppingGains(k10=2.0, k20=6.0), arm, configurations=[[0, 0]],
                          disturbance_bound=1.0, initial_lyapunov=1.0)
    assert b.kappa2 == 0.0 and np.isinf(b.settling_time) and np.isinf(b.residual)


@pytest.fixture(scope="module")
def short_run():
    """0.05 s of BC on the paper's arm (Python engine): the run spans 0 to 0.05 s."""
    from ftc_pin.presets.paper import PAPER_GAINS, paper_robot
    from ftc_pin.sim.scenario import paper_scenario
    from ftc_pin.sim.simulator import simulate

    scenario = paper_scenario(duration=0.05, metrics_window=(0.0, 0.05))
    return simulate(PAPER_GAINS.controller("bc", paper_robot()), scenario, engine="python")


@pytest.mark.parametrize("window", [(0.0, 100.0), (0.05, 1.0), (0.0499, 1.0), (10.0, 20.0),
                                    (-1.0, 0.02), (0.02, 0.0205), (0.03, 0.03)])
def test_a_window_outside_the_run_or_empty_is_refused_naming_its_span(short_run, window):
    """Beyond the end, before 0, empty or one sample: one FtcPinError line, never a number."""
    from ftc_pin.exceptions import FtcPinError
    from ftc_pin.sim.metrics import run_metrics

    with pytest.raises(FtcPinError, match="the run spans 0 to 0.05 s") as info:
        run_metrics(short_run, window)
    assert "\n" not in str(info.value)


def test_the_scenarios_own_window_is_cut_to_a_shorter_run(short_run, caplog):
    """cut_to_run (the commands' scenario window): cut to the run's end, said, and reported."""
    from ftc_pin.sim.metrics import run_metrics

    whole = run_metrics(short_run, (0.0, 0.05))
    with caplog.at_level("WARNING", logger="ftc_pin"):
        cut = run_metrics(short_run, (0.0, 30.0), cut_to_run=True)
    assert cut.window == (0.0, 0.05) and cut.ise == whole.ise and whole.ise > 0
    assert any("ends after the run" in r.getMessage() for r in caplog.records)
