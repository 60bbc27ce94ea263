"""The baselines as practitioners run them (issue 35): CTC and PD + G with integral action and
anti-windup (``ctc_pid``, ``pdg_pid``) and the sliding mode with a thin boundary layer
(``smc_thin``), each against an expectation derived independently of the law's code."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from ftc_pin import PAPER_GAINS, paper_scenario, simulate
from ftc_pin.control.baselines import pid, sliding_mode
from ftc_pin.control.baselines._common import baseline_controller
from ftc_pin.control.baselines.tuning_rule import tune
from ftc_pin.control.port import control_input
from ftc_pin.control.reference import SinusoidReference
from ftc_pin.control.registry import controller_entry, tuning_space
from ftc_pin.plant.actuators import BiasFault, Saturation

NEW = ("ctc_pid", "pdg_pid", "smc_thin")
#: what the kernels read from the record in every parity check
RECORDED = ("q", "v", "u", "tau", "x_hat", "z", "e")


def clean(duration, **overrides):
    """The paper's reference and initial state without faults, friction, force or saturation."""
    base = dict(duration=duration, faults=(), friction=None, external_force=None,
                saturation=Saturation(1e4), metrics_window=(0.0, duration))
    base.update(overrides)
    return paper_scenario(**base)


def rest(duration, **overrides):
    """Hold the posture (0.3, −0.2) rad from rest at it: the only input is what the test adds."""
    return clean(duration, reference=SinusoidReference(amplitude=0.0, bias=[0.3, -0.2]),
                 initial_offset=np.array([0.3, -0.2]), **overrides)


def ctc_pid_unlimited(model, anti_windup=True, limits=1e4):
    """ctc_pid at its default gains with other anti-windup limits."""
    g = pid.ctc_pid_gains(model, PAPER_GAINS.rule_for("ctc_pid"))
    g = dataclasses.replace(g, limits=limits, anti_windup=anti_windup)
    return baseline_controller(model, PAPER_GAINS, None, name="ctc_pid", params=g.pack(model.nv))


def test_registered_listed_and_tunable(capsys):
    from ftc_pin.cli.app import main

    for name in NEW:
        entry = controller_entry(name)
        assert entry.family == "baseline" and entry.reference and entry.summary, name
        assert tuning_space(name) is not None, name
    assert main(["controllers", "--json"]) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    for name in NEW:
        assert rows[name]["compiled"] is True and rows[name]["tunable"], rows[name]


def test_pid_rule_is_the_triple_pole_at_omega_n(two_link_urdf_model):
    """(s + ωn)³ = s³ + 3ωn s² + 3ωn² s + ωn³: the roots of s³ + Kd s² + Kp s + Ki, by numpy."""
    m = two_link_urdf_model
    w = tune(m).omega_n
    p = PAPER_GAINS.controller("ctc_pid", m).law_params
    np.testing.assert_allclose(np.roots([1.0, p.kd[0], p.kp[0], p.ki[0]]), [-w] * 3, rtol=1e-4)
    np.testing.assert_allclose([p.kp[0], p.kd[0], p.ki[0]], [3 * w * w, 3 * w, w ** 3])
    np.testing.assert_array_equal(p.limits, [100.0, 100.0])
    inertia = np.diag(m.mass_matrix(np.asarray(m.home)))
    q = PAPER_GAINS.controller("pdg_pid", m).law_params
    np.testing.assert_allclose(q.kp, 3 * inertia * w * w)
    np.testing.assert_allclose(q.kd, 3 * inertia * w)
    np.testing.assert_allclose(q.ki, inertia * w ** 3)


def test_ctc_pid_closed_loop_is_the_third_order_ode(two_link_urdf_model):
    """Model = plant, no disturbance, no saturation: every joint obeys e⃛ + 3ωn ë + 3ωn² ė
    + ωn³ e = 0 with z = ∫e, z(0) = 0. Its solution z = (b t + c t²) e^(−ωn t), b = e0,
    c = (ė0 + 2ωn e0)/2, gives e = ż; the zero-order hold makes the loop O(dt) away."""
    m = two_link_urdf_model
    w = tune(m).omega_n
    gaps = []
    for dt in (1e-3, 5e-4):
        r = simulate(ctc_pid_unlimited(m), clean(0.6, dt=dt), engine="compiled")
        t = r.t[:, None]
        e0, ed0 = r.e[0], r.v[0] - r.v_ref[0]
        b, c = e0, (ed0 + 2 * w * e0) / 2
        exact = (b + (2 * c - w * b) * t - w * c * t * t) * np.exp(-w * t)
        gaps.append(np.abs(r.e - exact).max())
        assert np.abs(e0).max() > 0.25 and np.abs(r.e[-1]).max() < 1e-3 * np.abs(e0).max()
        assert np.abs(r.u).max() > 100.0                   # it would have saturated at u_m
    assert gaps[0] < 0.01 * np.abs(e0).max(), gaps
    assert 0.45 < gaps[1] / gaps[0] < 0.55, gaps            # first order in dt: the hold


@pytest.mark.parametrize("name", ("ctc", "ctc_pid", "pdg", "pdg_pid"))
def test_integral_action_removes_a_constant_bias(name, two_link_urdf_model):
    """A 5 N·m bias on both joints from t = 0 at a held posture: at rest the PD laws settle
    where the bias meets the stiffness (ctc: M Kp e = d, so e = M(q)⁻¹d/Kp; pdg: kp e = d),
    the PID laws at e = 0."""
    m = two_link_urdf_model
    d = np.array([5.0, 5.0])
    r = simulate(PAPER_GAINS.controller(name, m), rest(3.0, faults=(BiasFault(bias=5.0),)),
                 engine="compiled", check_initial_funnel=False)
    p = PAPER_GAINS.controller(name, m).law_params
    assert np.abs(r.v[-1]).max() < 1e-6
    if name == "ctc":
        expected = np.linalg.solve(m.mass_matrix(r.q[-1]), d) / p.kp
    elif name == "pdg":
        expected = d / p.kp
    else:
        assert np.abs(r.e).max() > 1e-3                         # the bias moved the arm
        expected = np.zeros(2)
    np.testing.assert_allclose(r.e[-1], expected, rtol=1e-4, atol=1e-8)
    if name in ("ctc", "pdg"):
        assert np.abs(expected).min() > 1e-3


def test_conditional_integration_freezes_the_integral_only_while_it_winds_up():
    """The kernel on a 1-DoF unit inertia with a constant error: while u is beyond ±u_m the
    integral stops exactly when integrating would push u further out (u·e < 0) and runs when
    it pulls u back (u·e > 0); without anti-windup it always runs (z = k h e)."""
    h, n, u_m = 1e-3, 200, 10.0
    M, C, mu = np.array([[1.0]]), np.zeros((1, 1)), np.ones((3, 1))
    gains = pid.PIDGains(kp=100.0, kd=20.0, ki=1000.0, limits=u_m)

    def run(anti_windup, e, v, a_ref):
        p = dataclasses.replace(gains, anti_windup=anti_windup).pack(1)
        state, out = np.zeros((1, 1)), np.empty((2, 1))
        us = []
        for k in range(n):
            x = control_input(1, t=k * h, dt=h, e=np.array([e]), v=np.array([v]),
                              a_ref=np.array([a_ref]), M=M, C=C, mu=mu)
            pid.ctc_pid_law(x, p, state, out)
            us.append(out[0, 0])
        return state[0, 0], np.array(us)

    z, u = run(True, 0.5, 0.0, 0.0)                  # u = −50 − 1000 z < −u_m, e > 0: frozen
    assert z == 0.0 and np.all(u == -50.0)
    z, u = run(False, 0.5, 0.0, 0.0)                 # windup: z = n h e, u ever deeper
    assert z == pytest.approx(n * h * 0.5) and u[-1] < u[0] - 90.0
    z, u = run(True, 0.05, 0.0, 30.0)                # u = 30 − 5 − … > u_m, e > 0: runs
    assert z == pytest.approx(n * h * 0.05) and u[0] > u_m
    assert pid.PDGPIDParams._fields == pid.CTCPIDParams._fields


def test_anti_windup_bounds_the_overshoot_after_a_saturating_fault(two_link_urdf_model):
    """A −150 N·m bias on joint 1 for 0.1 s (u_m = 100: the joint cannot hold its posture and
    falls): without anti-windup the integral winds up meanwhile and the joint overshoots by
    radians once the fault ends (and never settles in 1.5 s); conditional integration keeps the
    overshoot a fraction of that and settles."""
    m = two_link_urdf_model
    sc = rest(1.5, saturation=Saturation(100.0),
              faults=(BiasFault(onset=0.2, end=0.3, joints=("joint1",), bias=-150.0),))
    runs = {aw: simulate(ctc_pid_unlimited(m, aw, limits=100.0), sc, engine="compiled",
                         check_initial_funnel=False) for aw in (True, False)}
    for r in runs.values():
        during = (r.t > 0.21) & (r.t < 0.3)
        assert np.all(r.u[during, 0] >= 100.0 - 1e-9)     # the command saturated all along
        assert r.e[r.t < 0.3, 0].min() < -0.3              # pushed off the posture
    after = runs[True].t > 0.3
    over = {aw: r.e[after, 0].max() for aw, r in runs.items()}     # e > 0: beyond the posture
    assert over[False] > 1.0 and over[True] < 0.1 * over[False], over
    assert np.abs(runs[True].e[-1]).max() < 1e-4
    assert np.abs(runs[False].e[-1]).max() > 0.1


@pytest.mark.parity
@pytest.mark.parametrize("name", NEW)
def test_bit_identical_in_both_engines_with_the_anti_windup_acting(name, two_link_urdf_model):
    """The paper's first 0.3 s at u_m = 20 N·m, the laws' known limits 20 N·m too."""
    m = two_link_urdf_model
    sc = paper_scenario(duration=0.3, saturation=Saturation(20.0), metrics_window=(0.0, 0.3))

    def controller():
        c = PAPER_GAINS.controller(name, m)
        if name == "smc_thin":
            return c
        p = c.law_params._replace(limits=np.full(2, 20.0))
        return baseline_controller(m, PAPER_GAINS, None, name=name, params=p)

    fast = simulate(controller(), sc, engine="compiled")
    slow = simulate(controller(), sc, engine="python")
    for key in RECORDED:
        assert np.array_equal(getattr(fast, key), getattr(slow, key)), key
    assert fast.saturated.any()


def test_thin_layer_rule(two_link_urdf_model):
    """Φ = min(k/λ, 5 k h): the layer's bandwidth k/Φ is a fifth of the sampling rate, 200 rad/s
    at 1 kHz, where smc's is λ = ωn = 22 rad/s; the rest is smc's."""
    m = two_link_urdf_model
    g = sliding_mode.default_gains(m).pack(2)
    p = PAPER_GAINS.controller("smc_thin", m).law_params
    np.testing.assert_array_equal(p.lam, g.lam)
    np.testing.assert_array_equal(p.k, g.k)
    np.testing.assert_array_equal(p.phi_cap, g.phi)
    for h, bandwidth in ((1e-3, 200.0), (1e-4, 2000.0)):
        phi = np.array([sliding_mode.thin_layer(p, i, h) for i in range(2)])
        np.testing.assert_allclose(p.k / phi, bandwidth)
        assert np.all(phi < 0.2 * g.phi)
    phi = np.array([sliding_mode.thin_layer(p, i, 1.0) for i in range(2)])   # a slow loop:
    np.testing.assert_array_equal(phi, g.phi)                              # the balance cap


def test_smc_thin_leaves_its_layer_and_differs_from_ctc_where_smc_does_not(two_link_urdf_model):
    """The paper's scenario, first 3 s (friction from t = 0): smc's layer (Φ = k/λ) is never
    left, so smc is ctc to rounding; smc_thin's layer is left (|s| > Φ: the switching term
    acts) and its error is several times smaller."""
    m = two_link_urdf_model
    sc = paper_scenario(duration=3.0, metrics_window=(1.0, 3.0))
    runs = {k: simulate(PAPER_GAINS.controller(k, m), sc, engine="compiled")
            for k in ("ctc", "smc", "smc_thin")}
    ise = {k: float(np.sum(r.e[r.t >= 1.0] ** 2)) for k, r in runs.items()}
    assert ise["smc"] == pytest.approx(ise["ctc"], rel=1e-6)
    assert np.abs(runs["smc"].e - runs["ctc"].e).max() < 1e-9
    assert ise["smc_thin"] < 0.2 * ise["ctc"], ise
    p = PAPER_GAINS.controller("smc_thin", m).law_params
    phi = np.array([sliding_mode.thin_layer(p, i, sc.dt) for i in range(2)])
    g = sliding_mode.default_gains(m).pack(2)
    assert np.all(np.abs(runs["smc"].z).max(axis=0) < g.phi)    # smc: inside, always
    assert np.any(np.abs(runs["smc_thin"].z) > phi)                  # smc_thin: leaves it
    assert not math.isclose(ise["smc_thin"], ise["ctc"], rel_tol=1e-2)
