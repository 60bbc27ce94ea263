"""The baseline controllers (issue 24): each one's defining property against an independent
expectation, both engines bit for bit, saturation, and divergence recorded as a result."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ftc_pin import PAPER_GAINS, paper_scenario, simulate
from ftc_pin.control.baselines import ladrc, nftsm, sliding_mode, super_twisting
from ftc_pin.control.baselines._common import baseline_controller
from ftc_pin.control.baselines.computed_torque import ComputedTorqueGains
from ftc_pin.control.baselines.tuning_rule import TuningRule, tune
from ftc_pin.control.port import control_input
from ftc_pin.control.recovery import Recovery
from ftc_pin.control.reference import SinusoidReference
from ftc_pin.control.registry import controller_entry, controller_names
from ftc_pin.exceptions import InvalidGain, InvalidParameter
from ftc_pin.model.payload import with_payload
from ftc_pin.plant.actuators import BiasFault, Saturation

BASELINES = ("pdg", "ctc", "ladrc", "smc", "stsmc", "nftsm", "ppc", "ctc_pid", "pdg_pid", "smc_thin")


def clean(duration, **overrides):
    """The paper's reference and initial state without faults, friction, force or saturation."""
    base = dict(duration=duration, faults=(), friction=None, external_force=None,
                saturation=Saturation(1e4), metrics_window=(0.0, duration))
    base.update(overrides)
    return paper_scenario(**base)


def test_registry_has_every_baseline_with_a_source():
    names = controller_names()
    assert names[:3] == ("bc", "bceso", "ftbceso")
    for name in BASELINES:
        entry = controller_entry(name)
        assert entry.family == "baseline" and entry.reference and entry.summary
        assert entry.module.startswith("ftc_pin.control.baselines."), entry.module


def test_tuning_rule_on_the_paper_arm(two_link_urdf_model):
    """ωn = min_i √(u_m / (M_ii Δθ)) by hand: M(home) = [[1.185, .36], [.36, .16]], u_m = 100."""
    rule = tune(two_link_urdf_model)
    expected = math.sqrt(100.0 / (1.185 * math.radians(10.0)))      # joint 1 is the slow one
    assert rule.omega_n == pytest.approx(expected, rel=1e-9)
    np.testing.assert_allclose(rule.kp * math.radians(10.0), [100.0, 0.16 / 1.185 * 100.0])
    np.testing.assert_allclose(rule.kd, 2 * np.array([1.185, 0.16]) * expected)
    with pytest.raises(InvalidGain, match="delta_theta"):
        TuningRule(delta_theta=0.0)
    class NoLimit:                    # an arm whose URDF gives no effort limit on joint 2
        nv, home, effort_limit = 2, np.zeros(2), np.array([100.0, np.inf])
        mass_matrix = two_link_urdf_model.mass_matrix
    with pytest.raises(InvalidParameter, match="effort limit on every joint"):
        tune(NoLimit())


def test_bad_gains_fail_where_written():
    with pytest.raises(InvalidGain, match="gamma2"):
        nftsm.NFTSMGains(1.0, 1.0, 1.0, 1.0, gamma1=3.0, gamma2=2.0)
    with pytest.raises(InvalidGain, match="gamma1"):
        nftsm.NFTSMGains(1.0, 1.0, 1.0, 1.0, gamma1=1.2, gamma2=1.5)
    with pytest.raises(InvalidGain, match="phi"):
        sliding_mode.SlidingModeGains(10.0, 5.0, -1.0).pack(2)
    with pytest.raises(InvalidGain, match="k2"):
        super_twisting.SuperTwistingGains(10.0, [1.0, 2.0], [1.0, 2.0, 3.0]).pack(2)


def test_ctc_closed_loop_is_the_linear_ode_to_integration_accuracy(two_link_urdf_model):
    """Model = plant, no disturbance: ë + 2ωn ė + ωn² e = 0, whose solution is
    e(t) = (e0 + (ė0 + ωn e0) t) e^(−ωn t). The zero-order hold makes the loop O(dt) away."""
    m = two_link_urdf_model
    w = tune(m).omega_n
    gaps = []
    for dt in (1e-3, 5e-4):
        r = simulate(PAPER_GAINS.controller("ctc", m), clean(1.0, dt=dt), engine="compiled")
        t = r.t[:, None]
        e0, ed0 = r.e[0], r.v[0] - r.v_ref[0]
        exact = (e0 + (ed0 + w * e0) * t) * np.exp(-w * t)
        gaps.append(np.abs(r.e - exact).max())
        assert np.abs(e0).max() > 0.4                       # a real transient
    assert gaps[0] < 5e-3 * 0.45                            # < 0.5 % of the initial error
    assert 0.45 < gaps[1] / gaps[0] < 0.55, gaps            # first order in dt: the hold


def test_ladrc_eso_error_is_the_triple_pole_at_its_bandwidth():
    """A double integrator q̈ = (ū + d)/m with a constant d, saturated input, driven by the
    kernel: the ESO's error in f = d/m is (c0 + c1 k + c2 k²) β^k with β = e^(−ωo h) — the
    triple pole — exactly, while the command saturates (the ESO clips u_prev itself)."""
    m, d, u_m, h, wo = 0.5, 3.0, 4.0, 1e-3, 60.0
    p = ladrc.LADRCGains(omega_c=10.0, omega_o=wo, b0=1.0 / m, limits=u_m).pack(1)
    state, out, u_prev = np.zeros((5, 1)), np.empty((2, 1)), np.zeros(1)
    M, C, mu = np.array([[m]]), np.zeros((1, 1)), np.ones((3, 1))
    q, v, f = 0.3, 0.0, d / m
    errors, saturated = [], 0
    for k in range(450):
        ladrc.ladrc_law(control_input(1, t=k * h, dt=h, e=np.array([q]), v=np.array([v]),
                                      M=M, C=C, mu=mu, u_prev=u_prev), p, state, out)
        errors.append(state[2, 0] - f)
        u_prev[0] = out[0, 0]                       # unclipped: the strict command stage
        u = min(max(out[0, 0], -u_m), u_m)          # what the joint gives
        saturated += out[0, 0] != u
        a = f + u / m                               # exact zero-order-hold step
        q, v = q + h * v + 0.5 * h * h * a, v + h * a
    errors = np.array(errors)
    assert saturated > 100
    beta, k = math.exp(-wo * h), np.arange(450)
    c = np.linalg.solve(np.vander(k[:3], 3, increasing=True) * beta ** k[:3, None], errors[:3])
    predicted = (c[0] + c[1] * k + c[2] * k * k) * beta ** k
    np.testing.assert_allclose(errors, predicted, rtol=0, atol=1e-9 * abs(f))
    assert abs(errors[-1]) < 1e-6 * abs(f)


def test_smc_reaches_and_keeps_its_layer_within_the_reaching_bound(two_link_urdf_model):
    """ṡ = −k sat(s/Φ) + δ with k ≥ |δ| + η: |s_i| ≤ Φ by |s_i(0)|/η (Slotine & Li (7.6)), then
    for good — under a 5 N·m bias on both joints (|M⁻¹ b| checked below the rule's D)."""
    m = two_link_urdf_model
    rule = tune(m)
    g = sliding_mode.default_gains(m)
    phi = 1.0                                        # thinner than the default: s starts out
    c = baseline_controller(m, PAPER_GAINS, None, name="smc",
                            params=sliding_mode.SlidingModeGains(g.lam, g.k, phi).pack(2))
    sc = clean(0.5, initial_velocity=np.array([2.0, -3.0]),
               faults=(BiasFault(onset=0.0, bias=5.0),))
    r = simulate(c, sc, engine="compiled", check_initial_funnel=False)
    delta = np.array([np.abs(np.linalg.solve(m.mass_matrix(q), [5.0, 5.0])) for q in r.q])
    assert np.all(delta.max(axis=0) + rule.eta <= g.k)          # the premise of the bound
    s = r.z
    np.testing.assert_allclose(s, r.v - r.v_ref + g.lam * r.e, atol=1e-12)
    for i in range(2):
        assert abs(s[0, i]) > 5 * phi
        k_in = int(np.argmax(np.abs(s[:, i]) <= phi))
        assert r.t[k_in] <= abs(s[0, i]) / rule.eta + sc.dt, (i, r.t[k_in])
        assert np.abs(s[k_in:, i]).max() <= phi * (1 + 1e-9), i


def _super_twisting_run(h, T=2.0, substeps=10):
    """q̈ = (τ + A sin ωt)/m under the kernel (RK4 sub-steps, τ held): |δ̇| ≤ L = Aω/m."""
    m, A, w = 0.5, 2.0, 5.0
    p = super_twisting.SuperTwistingGains.levant(10.0, A * w / m).pack(1)
    state, out = np.zeros((1, 1)), np.empty((2, 1))
    M, C, mu = np.array([[m]]), np.zeros((1, 1)), np.ones((3, 1))
    q, v = 0.2, 0.0
    n = int(round(T / h))
    s = np.empty(n)
    hs = h / substeps
    for k in range(n):
        super_twisting.super_twisting_law(
            control_input(1, t=k * h, dt=h, e=np.array([q]), v=np.array([v]), M=M, C=C, mu=mu),
            p, state, out)
        s[k], tau = out[1, 0], out[0, 0]
        for j in range(substeps):
            t = k * h + j * hs

            def acc(t, tau=tau):
                return (tau + A * math.sin(w * t)) / m

            a1, a2, a4 = acc(t), acc(t + hs / 2), acc(t + hs)
            q, v = q + hs * v + hs * hs / 6 * (a1 + 2 * a2), v + hs / 6 * (a1 + 4 * a2 + a4)
    return s, float(p.k2[0])


def test_super_twisting_reaches_s_zero_in_finite_time():
    """Second-order sliding: |s| falls to the sampling floor O(k2 h²) in finite time and stays,
    despite the disturbance; halving h shrinks the floor by > 2.5 (the h² accuracy of Levant
    1993 — an asymptotic linear loop's residual under the same disturbance would not shrink)."""
    floors = []
    for h in (1e-3, 5e-4):
        s, k2 = _super_twisting_run(h)
        band = 10 * k2 * h * h
        assert abs(s[0]) > 1.0
        k_in = int(np.argmax(np.abs(s) <= band))
        assert 0 < k_in * h < 1.0, k_in * h
        assert np.abs(s[k_in:]).max() <= band
        floors.append(np.abs(s[len(s) // 2:]).max())
    assert floors[0] / floors[1] > 2.5, floors


def test_nftsm_reaches_its_surface_and_e_follows(two_link_urdf_model):
    """s of Yang & Yang (7) recomputed from the record; it reaches |s| ≤ Φ fast and stays, and
    without a disturbance the error then goes to zero (slowly: inside the boundary layer the
    finite-time property is traded for no chattering)."""
    m = two_link_urdf_model
    g = nftsm.default_gains(m)
    phi = np.broadcast_to(g.phi, (2,))
    for faults, tol in (((BiasFault(onset=0.0, bias=5.0),), None), ((), 1e-3)):
        r = simulate(PAPER_GAINS.controller("nftsm", m), clean(2.0, faults=faults),
                     engine="compiled")
        e, ed = r.e, r.v - r.v_ref
        s = e + g.k1 * np.abs(e) ** g.gamma1 * np.sign(e) + g.k2 * np.abs(ed) ** g.gamma2 * np.sign(ed)
        np.testing.assert_allclose(r.z, s, atol=1e-12)
        for i in range(2):
            assert abs(s[0, i]) > phi[i]
            k_in = int(np.argmax(np.abs(s[:, i]) <= phi[i]))
            assert r.t[k_in] < 0.1
            assert np.abs(s[k_in:, i]).max() <= phi[i] * (1 + 1e-9)
        if tol is not None:       # inside the layer e creeps to 0 (the layer's price)
            assert np.abs(r.e[-100:]).max() < tol
            assert np.all(np.abs(r.e[-1]) < 0.9 * np.abs(r.e[-500]))


def test_pd_gravity_holds_a_rest_posture_with_zero_error(two_link_urdf_model):
    """Takegaki–Arimoto: a constant q_d, no friction → e → 0 exactly (not G/kp)."""
    m = two_link_urdf_model
    sc = clean(4.0, reference=SinusoidReference(amplitude=0.0, bias=[0.3, -0.2]),
               initial_offset=np.array([0.4, -0.1]))
    r = simulate(PAPER_GAINS.controller("pdg", m), sc, engine="compiled",
                 check_initial_funnel=False)
    rule = tune(m)
    assert np.abs(m.gravity(r.q[-1]) / rule.kp).max() > 0.01   # what PD alone would leave
    assert np.abs(r.e[-1]).max() < 1e-8 and np.abs(r.v[-1]).max() < 1e-8


@pytest.mark.parity
@pytest.mark.parametrize("name", BASELINES)
def test_baseline_bit_identical_in_both_engines_and_saturated(name, two_link_urdf_model):
    m = two_link_urdf_model
    limit = 5.0 if name == "ppc" else 20.0       # PPC's first 0.2 s stay below 20 N·m
    sc = paper_scenario(duration=0.2, saturation=Saturation(limit), metrics_window=(0.0, 0.2))
    fast = simulate(PAPER_GAINS.controller(name, m), sc, engine="compiled")
    slow = simulate(PAPER_GAINS.controller(name, m), sc, engine="python")
    for key in ("q", "v", "u", "tau", "x_hat", "z", "e"):
        assert np.array_equal(getattr(fast, key), getattr(slow, key)), key
    assert np.abs(fast.u).max() <= limit and np.abs(fast.tau).max() <= limit
    assert fast.saturated.any()                         # the limit was reached, and held


@pytest.mark.parametrize("name", BASELINES)
def test_divergence_is_a_result(name, two_link_urdf_model):
    """A controller model with 400 kg at the end-effector on the bare arm, strict mode: every
    baseline's model-scaled torques make the light plant's loop unstable at 1 kHz; the run
    stops and says so instead of raising. PPC uses no model: a velocity gain k2 10⁴× its rule's
    does the same to it."""
    plant = two_link_urdf_model
    heavy = with_payload(plant, 400.0)
    c = PAPER_GAINS.controller(name, heavy, recovery=Recovery.strict())
    if name == "ppc":
        import dataclasses

        from ftc_pin.control.baselines import ppc

        rule = ppc.default_gains(plant, PAPER_GAINS.funnel)
        wild = dataclasses.replace(rule, k2=np.asarray(rule.k2) * 1e4).pack(plant.nv)
        c = baseline_controller(plant, PAPER_GAINS, Recovery.strict(), name="ppc", params=wild,
                                state_rows=2)
    r = simulate(c, clean(0.5, max_velocity=100.0), plant=plant, engine="compiled",
                 on_divergence="record", check_initial_funnel=False)
    assert r.divergence is not None and "speed" in r.divergence.quantity
    assert r.t[-1] < 0.5 and len(r.u) == len(r.t)


def test_ctc_gains_are_validated():
    with pytest.raises(InvalidGain, match="kd"):
        ComputedTorqueGains(1.0, [1.0, 0.0]).pack(2)


def test_simulate_paper_runs_the_chosen_controllers(tmp_path, capsys):
    """`ftc-pin simulate --paper --controller ctc,ladrc`: metrics, npz and figures for both."""
    from ftc_pin.cli.app import main

    out = tmp_path / "out"
    assert main(["-q", "simulate", "--paper", "--controller", "ctc,ladrc", "--duration", "0.5",
                 "--out", str(out)]) == 0
    summary = json.loads((out / "metrics.json").read_text())
    assert list(summary["controllers"]) == ["ctc", "ladrc"]
    assert all(c["status"] == "ok" for c in summary["controllers"].values())
    assert {p.name for p in out.iterdir()} >= {"ctc.npz", "ladrc.npz", "fig4.png", "fig8.png"}
    assert main(["-q", "simulate", "--paper", "--effort-limit", "50",
                 "--out", str(tmp_path / "other")]) == 2
    assert "--paper fixes the arm" in capsys.readouterr().err


def test_ppc_keeps_the_funnel_by_the_transformation_alone(two_link_urdf_model):
    """The paper's scenario under the paper's strict law (no funnel re-initialisation): PPC,
    which uses no model and no observer, never leaves the funnel, where computed torque, with
    the exact model, leaves it (docs/results/baselines.md: 4 exits) — and pays for it in ISE against
    FTBCESO (it rides the funnel instead of the reference)."""
    from ftc_pin.control.baselines.ppc import XI_MAX, transformed

    assert transformed(0.5) == pytest.approx(math.log(3.0))
    assert transformed(2.0) == transformed(XI_MAX) == pytest.approx(math.log((2 - 1e-9) / 1e-9))
    m, strict = two_link_urdf_model, Recovery.strict()
    sc = paper_scenario()
    runs = {k: simulate(PAPER_GAINS.controller(k, m, recovery=strict), sc, on_divergence="record")
            for k in ("ppc", "ctc", "ftbceso")}
    exits = {k: len(r.funnel_violations()) for k, r in runs.items()}
    assert runs["ppc"].divergence is None and exits["ppc"] == 0 and exits["ctc"] > 0, exits
    e = runs["ppc"].e
    lower, upper = runs["ppc"].lower, runs["ppc"].upper
    assert np.all((lower < e) & (e < upper))
    ise = {k: float(np.sum(r.e[r.t >= 2.0] ** 2)) for k, r in runs.items()}
    assert ise["ppc"] > ise["ftbceso"]
