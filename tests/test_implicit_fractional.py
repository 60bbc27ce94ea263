"""The implicit fractional term of FTBCESO (``Recovery.implicit_fractional``, docs/recovery.md §8).

Expectations are derived independently: the implicit equation itself, the scalar sampled loop in
closed form, diag(M⁻¹) by NumPy, and the UR5's chattering measured on the explicit law.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_configuration

import ftc_pin
from ftc_pin.control.implicit_fractional import (
    implicit_fractional_sweeps,
    implicit_fractional_terms,
    implicit_power,
)
from ftc_pin.control.recovery import Recovery
from ftc_pin.presets.arms import default_gains, default_scenario


@pytest.mark.parametrize("beta", [0.2, 0.5, 0.8])
def test_implicit_power_solves_its_equation(beta):
    """ȳ + c ȳ^β = e for ȳ = sign(y)|y|^(1/β), y = implicit_power(e, c, β); c = 0 is e^β."""
    for e in (-3.0, -1e-3, -1e-9, 2e-7, 0.05, 40.0):
        for c in (1e-6, 0.01, 0.3, 5.0):
            y = implicit_power(e, c, beta)
            y_bar = np.sign(y) * abs(y) ** (1.0 / beta)
            assert y_bar + c * y == pytest.approx(e, rel=1e-10, abs=1e-300)
            assert np.sign(y) == np.sign(e) and abs(y_bar) <= abs(e)
        assert implicit_power(e, 0.0, beta) == pytest.approx(abs(e) ** beta * np.sign(e))
    assert implicit_power(0.0, 0.3, beta) == 0.0
    # consistent: as the step (c ∝ h) shrinks the implicit term is the paper's term
    assert implicit_power(0.2, 1e-9, beta) == pytest.approx(0.2 ** beta, rel=1e-8)


@pytest.mark.slow
def test_the_coupled_implicit_step_solves_its_equation(arm_models):
    """M (ē − e2) + h K21 ē^β = 0 at the returned s = ē^β, on real arms' mass matrices and
    errors over seven decades; Newton's answer is the Gauss–Seidel fallback's."""
    rng = np.random.default_rng(3)
    for model in arm_models.values():
        n = model.nv
        k21 = rng.uniform(0.1, 40.0, n)
        for beta in (0.5, 0.35):
            for _ in range(20):
                M = model.mass_matrix(random_configuration(model, rng))
                e2 = rng.normal(size=n) * 10.0 ** rng.uniform(-6, 1)
                s = implicit_fractional_terms(e2, M, k21, beta, 1e-3)
                e_bar = np.sign(s) * np.abs(s) ** (1.0 / beta)
                residual = M @ (e_bar - e2) + 1e-3 * k21 * s
                assert np.max(np.abs(residual)) <= 1e-9 * np.max(np.abs(M @ e2))
                np.testing.assert_allclose(implicit_fractional_sweeps(e2, M, k21, beta, 1e-3),
                                           s, rtol=1e-6, atol=1e-10 * np.max(np.abs(s)))


def test_the_sampled_scalar_loop_chatters_explicitly_and_not_implicitly():
    """ė = −(k/m) e^β with the command held over h: explicitly a period-2 cycle e ↔ −e with
    2|e| = c |e|^β, c = h k/m (closed form), implicitly a monotone decay that never changes
    sign."""
    h, k, m, beta = 1e-3, 35.0, 1.2, 0.5
    c = h * k / m
    e_exp = e_imp = 0.05
    signs, explicit = [], []
    implicit = []
    for _ in range(400):
        e_exp = e_exp - c * abs(e_exp) ** beta * np.sign(e_exp)
        explicit.append(e_exp)
        signs.append(np.sign(e_exp))
        e_imp = e_imp - c * implicit_power(e_imp, c, beta)
        implicit.append(e_imp)
    # explicit: the cycle e ↔ −e with e = c e^β / 2, i.e. |e| = (c/2)^(1/(1−β))
    cycle = (c / 2.0) ** (1.0 / (1.0 - beta))
    assert np.all(np.diff(signs[-50:]) != 0)
    assert abs(explicit[-1]) == pytest.approx(cycle, rel=1e-6)
    # implicit: every step is the exact backward-Euler step, positive, decreasing, to ~0
    assert np.all(np.array(implicit) >= 0) and np.all(np.diff(implicit) <= 0)
    assert implicit[-1] < 1e-12 * cycle


@pytest.fixture(scope="module")
def ur5_runs(arm_models):
    ur5 = arm_models["ur5"]
    sc = default_scenario(ur5, duration=12.0)   # the force acts from 10 s
    gains = default_gains(ur5, sc)
    return {flag: ftc_pin.simulate(gains.controller("ftbceso", ur5,
                                                    recovery=Recovery(implicit_fractional=flag)),
                                   sc)
            for flag in (False, True)}


def test_implicit_term_removes_the_chattering_and_keeps_the_tracking(ur5_runs):
    """UR5, default scenario, FTBCESO: the explicit command alternates at the control rate
    (period 2) on every joint; the implicit one does not and varies 50× less step to step; the
    tracking error after 2 s is within 5 % in ISE (the chatter was a dither of high gain:
    +3.7 % measured)."""
    late = ur5_runs[False].t >= 2.0
    tv = {f: np.abs(np.diff(r.u[late], axis=0)).sum(axis=0) for f, r in ur5_runs.items()}
    alternating = {f: np.mean(np.diff(r.u[late], axis=0)[1:] * np.diff(r.u[late], axis=0)[:-1]
                              < 0, axis=0) for f, r in ur5_runs.items()}
    assert np.all(alternating[False] > 0.9) and np.all(alternating[True] < 0.2)
    assert tv[True].sum() < tv[False].sum() / 50
    ise = {f: float(np.sum(r.e[late] ** 2)) for f, r in ur5_runs.items()}
    assert ise[True] <= 1.05 * ise[False]


def test_implicit_term_is_off_by_default_and_on_when_accommodating():
    """The default law and the paper's keep the explicit term; the active law has the implicit."""
    assert not Recovery().implicit_fractional and not Recovery.strict().implicit_fractional
    assert Recovery.accommodating().implicit_fractional
    assert not Recovery(implicit_fractional=True).is_strict


def test_the_campaign_names_the_discretisation_it_ran():
    """--fractional reaches the campaign's law and its identity (a resumed folder cannot mix)."""
    from ftc_pin.campaign.campaign import Campaign
    from ftc_pin.campaign.source import RobotSource

    src = RobotSource("paper")
    made = {(acc, imp): Campaign.create(src, runs=1, accommodate=acc, implicit_fractional=imp)
            for acc in (False, True) for imp in (None, False, True)}
    assert [made[False, i].recovery().implicit_fractional for i in (None, False, True)] == \
        [False, False, True]
    assert [made[True, i].recovery().implicit_fractional for i in (None, False, True)] == \
        [True, False, True]
    assert made[True, None].recovery() == Recovery.accommodating()
    assert made[False, False].fingerprint() == made[False, None].fingerprint()
    assert made[False, True].fingerprint() != made[False, None].fingerprint()
    assert made[True, False].fingerprint() != made[True, None].fingerprint()
