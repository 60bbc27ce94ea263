"""The paper's experiment on any arm: a scaled default scenario and gains that carry across arms.

**Default scenario** (:func:`default_scenario`), the paper's four stages
scaled to the arm through its effort limits u_m (the paper's arm has
u_m = 100 N·m, which sets the scale factors below):

* reference: per-joint sinusoids of 0.3 rad (less near a position limit),
  0.1 Hz, phases spread by π/3, around the home pose (SRDF posture or
  neutral); initial error 0.1 rad on every joint (a prismatic joint: at most
  a third of its amplitude, in m), zero velocity;
* stage 1 (0 s): friction F_v = 0.01 u_m N·m·s/rad, F_c = 0.004 u_m N·m
  (paper: 1 and 0.4 for u_m = 100) and saturation at the URDF effort limits;
* stage 2 (10 s): an end-effector force along world x of
  0.045 · max(u_m) / reach N (paper: 0.045 · 100 / 0.9 m = 5 N), reach being
  the end-effector's distance from the first joint at home;
* stage 3 (> 15 s): loss of effectiveness α = 0.6 on every joint;
* stage 4 (≥ 20 s): bias ũ_i = 0.05 u_m,i (paper: 5 N·m for u_m = 100);
* light joints: each per-joint magnitude (F_v, F_c, ũ) is capped at what it
  does on the paper's lighter joint (M_22 = 0.16 kg·m²), e.g.
  ũ_i ≤ (5 / 0.16) · M_ii(home): a wrist roll with a 30 N·m motor but
  1e-3 kg·m² of inertia is not hit by a 1.5 N·m (1500 rad/s²) bias; the
  force is capped so that no joint's |J_xi| F exceeds (5 N · 0.4 m / 0.16) M_ii;
* funnel initialised per Remark 2 (:meth:`Funnel.containing`, margin 2).

**Gain rule** (:func:`default_gains`): the e2 loop (37) is M ė2 = −K20 e2 − …,
so K20 and K21 are set *per unit inertia*: K20,i = κ20 · M_ii(home),
K21,i = κ21 · M_ii(home), and so is the weight of the cross term −Λ H e_z,
Λ_i = M_ii(home) / (1 kg·m²) (Λ = 1 is the paper's law; see
:class:`~ftc_pin.control.backstepping.BacksteppingGains`); K10, K11 (1/s on the
dimensionless z), β and the ESO bandwidth ω (the ESO works in accelerations) need no scaling. The same
κ's, :data:`ARM_RATES`, serve every arm from the 2-link to a UR10.

**κ20 from the arm's coupling** (time-scale separation). The diagonal
normalisation K20 = κ20 · diag(M) makes the e2 loop ė2 = −M⁻¹ K20 e2 decay
at exactly κ20 only when M is diagonal; with coupling its slowest mode decays
at κ20 · λ_min(D^½ M⁻¹ D^½), D = diag(M) (:func:`e2_rate_factor`), which is
0.39–0.75 at home over the survey's 23 arms (xArm7 0.39: its joints 1 and 3
are coaxial there). Backstepping wants the inner (e2) loop clearly faster
than the outer one (K10 = 5/s), so

    κ20 = max(20, 3 · K10 / λ_min(D^½ M(home)⁻¹ D^½)),  κ21 = κ20 / 4,

i.e. the slowest e2 mode at least 3× the outer loop (κ20 = 38 for the xArm7,
32 for the UR5, 20 for the KR210). With κ20 = 20 on every arm the xArm7's
FTBCESO left the μ∞ = 0.02 rad funnel three times on joint 7 at the bias
onset (20 s). A higher ESO bandwidth (ω = 40) also removed those exits but
made Kinova's lock-in-place run diverge (the ESO winds up on the locked
actuator), so ω stays 20. The survey (``ftc-pin survey``,
:mod:`ftc_pin.experiments.survey`) is the evidence on real arms.

**The control period caps the e2 loop** (:func:`sampled_inertia`). The law is evaluated once
per dt and held, so the e2 loop's fastest mode, rate = κ20 · λ_max(D^½ M⁻¹ D^½) + λd
(:func:`e2_fastest_factor`; λd = 10/s the damping injection), is a discrete pole 1 − rate·dt:
unstable beyond 2, alternating in sign beyond 1. With D = diag(M) the rate is 0.04–1.04/dt on
every arm of the survey (xArm7 1.04, its coaxial joints 1 and 3; the next 0.42), but
telescoping prismatic stages in series along one axis break it: M_ij is the mass beyond the
farther stage, so M_ii is nearly the whole tip's mass while a light stage slides against its
neighbours with its own (``tests/fixtures/urdf/telescope_stages.urdf``: 0.08 kg stages
carrying a 1.5 kg wrist, M_ii ≈ 1.6 kg, rate·dt = 2.76). Its K20 then chattered the stages
between their effort limits: BC and BCESO saturated 50 % of the run, FTBCESO 99.7 % (its
e2^β term's unbounded local gain adds to the linear one: with 0.15 kg stages, at
rate·dt = 1.58, BC was fine and FTBCESO saturated 48 %; on the fixture with the implicit
fractional term, 63 %), and the same gains at dt = 0.1 ms did not saturate. The rule
therefore keeps rate·dt ≤ 1.2 (:attr:`ArmRates.sampling`: above the xArm7's 1.04, which
runs well, and below the 1.58 where FTBCESO failed) by
lowering D_i on the joints that make the mode fast, D_i = min(M_ii, θ / (M⁻¹)_ii) with
1/(M⁻¹)_ii the inertia joint i moves with the others free; K20, K21 and Λ use that D. No
arm of the survey is changed (every one meets the bound with D = diag(M)); on the fixture
the stages' K20 fall from 77, 73, 70 to 48, 24, 46 N·s/m and nothing saturates after the
start. The slowest e2 mode is then below 3 · K10 on such an arm (the separation yields to the
period).

**Prismatic joints** (m and N): the gain rule is unit-free (K20 per unit inertia, kg for a
prismatic joint; K10 on the dimensionless z), and the reference amplitude is already
metre-sized (at most 0.8 of the distance from home to the nearer limit). The initial error
is a rad number, 0.1, which on a prismatic joint is at most a third of its amplitude
(:func:`initial_errors`). The funnel's widths, μ0 = 0.2 and μ∞ = 0.02, read as metres on a
prismatic joint: a 2 cm final tolerance, what 0.02 rad gives a revolute joint at a
0.5–1 m lever, so they are kept.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from ftc_pin.control.funnel import Funnel
from ftc_pin.control.gains import GainSet
from ftc_pin.control.recovery import DEFAULT_RECOVERY
from ftc_pin.control.reference import SinusoidReference, bound
from ftc_pin.exceptions import InvalidParameter
from ftc_pin.model.units import units_of
from ftc_pin.plant.actuators import BiasFault, LossOfEffectiveness, Saturation
from ftc_pin.plant.disturbances import ExternalForce, Friction
from ftc_pin.sim.scenario import PAPER_STAGES, Scenario

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class ArmRates:
    """Inertia-normalised gains shared by every arm (see the module docstring).

    Attributes:
        k10: K10 [1/s]; kappa20: the floor of K20 / M_ii [1/s]; k11: K11; kappa21: K21 / M_ii
        at the floor (scaled with κ20); beta: β; eso_bandwidth: ω [rad/s]; mu_inf: μ∞ [rad];
        decay: κf [1/s]; separation: the e2 loop's slowest rate over K10 (see
        :func:`e2_rate_factor`); sampling: the most the e2 loop's fastest rate times the
        control period may be (see :func:`sampled_inertia`).
    """

    k10: float = 5.0
    kappa20: float = 20.0
    k11: float = 2.0
    kappa21: float = 5.0
    beta: float = 0.5
    eso_bandwidth: float = 20.0
    mu_inf: float = 0.02
    decay: float = 1.0
    separation: float = 3.0
    sampling: float = 1.2


ARM_RATES = ArmRates()

#: What the paper's disturbances do to its lighter joint (M_22 = m2 L2² = 0.16 kg·m²):
#: F_v / M_22 [1/s], F_c / M_22 and ũ / M_22 [rad/s²]. Caps for light joints.
PAPER_ACCELERATION = {"viscous": 1.0 / 0.16, "coulomb": 0.4 / 0.16, "bias": 5.0 / 0.16,
                      "force_torque": 5.0 * 0.4 / 0.16}


def e2_rate_factor(M: np.ndarray) -> float:
    """λ_min(D^½ M⁻¹ D^½), D = diag(M): the e2 loop's slowest rate per unit κ20.

    With K20 = κ20 D, the e2 loop (37) ė2 = −M⁻¹ K20 e2 + … is similar to
    −κ20 D^½ M⁻¹ D^½ (a symmetric matrix), so its slowest mode decays at
    κ20 · λ_min(D^½ M⁻¹ D^½); the value is 1 for a diagonal M and below 1 with
    coupling.
    """
    d = np.sqrt(np.diag(M))
    return float(np.linalg.eigvalsh(d[:, None] * np.linalg.inv(M) * d[None, :]).min())


def e2_fastest_factor(M: np.ndarray, inertia: np.ndarray) -> float:
    """λ_max(D^½ M⁻¹ D^½), D = diag(inertia): the e2 loop's fastest rate per unit κ20.

    With K20 = κ20 D the e2 loop (37) ė2 = −M⁻¹ K20 e2 + … has its fastest mode at κ20 times
    this (the largest generalised eigenvalue of D x = λ M x); it grows with each entry of D.
    """
    d = np.sqrt(inertia)
    return float(np.linalg.eigvalsh(d[:, None] * np.linalg.inv(M) * d[None, :]).max())


def sampled_inertia(M: np.ndarray, kappa20: float, dt: float,
                    rates: ArmRates = ARM_RATES) -> np.ndarray:
    """The inertias D the gains are normalised by: diag(M), capped where the period cannot carry it.

    The e2 loop's fastest mode, κ20 · λ_max(D^½ M⁻¹ D^½) (:func:`e2_fastest_factor`) plus the
    damping injection λd, is a pole 1 − rate·dt of the loop sampled every dt, which needs
    rate·dt < 2 to be stable and alternates sign every step above 1; the rule keeps
    rate·dt ≤ ``rates.sampling``. When D = diag(M) breaks it (stages in series along one
    axis: M_ij is the mass beyond the farther stage, so M_ii is nearly the whole tip's mass
    while a light stage slides against its neighbours with its own), joint i's entry is
    lowered to D_i = min(M_ii, θ / (M⁻¹)_ii), with 1 / (M⁻¹)_ii the inertia the joint moves
    with every other joint free, and θ the largest value that meets the bound (bisection:
    the rate grows with θ). Every joint whose coupling ratio M_ii (M⁻¹)_ii is below θ keeps
    M_ii; an arm that meets the bound keeps diag(M) exactly (every arm of the survey), and so
    does a period so long that the damping alone exceeds it (nothing in D could help).
    """
    inertia = np.diag(M).copy()
    bound = rates.sampling / dt - DEFAULT_RECOVERY.damping
    if bound <= 0.0 or kappa20 * e2_fastest_factor(M, inertia) <= bound:
        return inertia
    free = 1.0 / np.diag(np.linalg.inv(M))          # the joint's inertia, the others free
    ratio = inertia / free                          # M_ii (M⁻¹)_ii >= 1
    lo, hi = 0.0, float(ratio.max())                # θ = hi: D = diag(M), over the bound
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if kappa20 * e2_fastest_factor(M, np.minimum(inertia, mid * free)) <= bound:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-12 * hi:
            break
    return np.minimum(inertia, lo * free)


def default_gains(model, scenario: Scenario, rates: ArmRates = ARM_RATES) -> GainSet:
    """GainSet for ``model`` by the inertia-normalised rule; the funnel contains e1(0)."""
    M = model.mass_matrix(np.asarray(model.home))
    kappa20 = max(rates.kappa20, rates.separation * rates.k10 / e2_rate_factor(M))
    inertia = sampled_inertia(M, kappa20, scenario.dt, rates)
    kappa21 = rates.kappa21 * kappa20 / rates.kappa20
    q0, _ = scenario.initial_state(model)
    reference = bound(scenario.reference, model)
    centre = reference.centre_for(model)
    qd0 = model.integrate(centre, reference.sample(0.0, model.nv).offset)
    e0 = model.difference(qd0, q0)
    funnel = Funnel.containing(e0, margin=2.0, mu_inf=rates.mu_inf, decay=rates.decay,
                               minimum_mu0=0.2)
    return GainSet(k10=rates.k10, k20=kappa20 * inertia, k11=rates.k11,
                   k21=kappa21 * inertia, beta=rates.beta,
                   eso_bandwidth=rates.eso_bandwidth, funnel=funnel,
                   z_weight=inertia / 1.0)


def reach(model) -> float:
    """Distance from the first joint to the end-effector at home [m] (at least 0.1 m)."""
    import pinocchio as pin

    home = np.asarray(model.home)
    ee = model.ee_position(home)
    if hasattr(model, "model"):
        pin.forwardKinematics(model.model, model.data, home)
        base = model.data.oMi[1].translation
    else:
        base = np.zeros(3)
    return max(float(np.linalg.norm(ee - base)), 0.1)


def initial_errors(model, reference: SinusoidReference, initial_error: float) -> np.ndarray:
    """e1(0) per joint [rad; m]: ``initial_error``, on a prismatic joint at most a third of its A.

    0.1 is a rad number (a third of the 0.3 rad swing). The reference's amplitude is already
    metre-sized on a prismatic joint (``SinusoidReference.around`` keeps it within 0.8 of the
    distance from home to the nearer limit: 0.036 m for a 0.3 m stage whose home is at 15 %
    of it), but 0.1 read as metres is a third of a 0.3 m stroke and can start a 0.13 m stage
    (home 0.02 m) beyond its upper limit (0.133 m). The ratio of the revolute case, A / 3,
    keeps the start within the range: A |sin φ| + A / 3 ≤ 0.96 of the distance to the nearer
    limit (A ≤ 0.8 of it, |sin φ| ≤ 0.87 for the phases kπ/3). Revolute and continuous joints
    keep ``initial_error`` unchanged, so no revolute arm's scenario moves.
    """
    amplitude = np.broadcast_to(np.asarray(reference.amplitude, dtype=float), (model.nv,))
    prismatic = np.array([u.kind == "prismatic" for u in units_of(model)], dtype=bool)
    return np.where(prismatic, np.minimum(initial_error, amplitude / 3.0), initial_error)


def default_scenario(model, *, duration: float = 30.0, dt: float = 1e-3,
                     effort_limit: float | None = None, initial_error: float = 0.1,
                     task: str = "sinusoid") -> Scenario:
    """The paper's four stages scaled to ``model`` (see the module docstring).

    Args:
        model: RobotModel (or TwoLinkPointMass).
        duration: simulated time [s].
        dt: step [s].
        effort_limit: u_m for every joint [N·m], overriding the URDF's
            (needed when the URDF has none).
        initial_error: e1(0) on every revolute joint [rad]; a prismatic joint's is at most a
            third of its amplitude [m] (:func:`initial_errors`).
        task: ``"sinusoid"`` (the paper's per-joint sinusoids around home) or
            ``"pick-and-place"`` (:func:`~ftc_pin.presets.tasks.pick_and_place`, with the same
            initial tracking error, stages, faults, friction and force).

    Raises:
        InvalidParameter: an unknown task; the pick-and-place task's own refusals
            (:func:`~ftc_pin.presets.tasks.pick_and_place`).
    """
    from ftc_pin.presets.tasks import TASKS, pick_and_place

    if task not in TASKS:
        raise InvalidParameter(f"unknown task {task!r}; choose from {', '.join(TASKS)}.")
    saturation = Saturation(effort_limit) if effort_limit is not None else Saturation()
    u_m = saturation.resolve(model)
    inertia = np.diag(model.mass_matrix(np.asarray(model.home)))
    viscous = np.minimum(0.01 * u_m, PAPER_ACCELERATION["viscous"] * inertia)
    coulomb = np.minimum(0.004 * u_m, PAPER_ACCELERATION["coulomb"] * inertia)
    bias = np.minimum(0.05 * u_m, PAPER_ACCELERATION["bias"] * inertia)
    reference = SinusoidReference.around(model, amplitude=0.3, frequency=0.1)
    offset0 = reference.sample(0.0, model.nv).offset + initial_errors(model, reference,
                                                                      initial_error)
    force = 0.045 * float(u_m.max()) / reach(model)
    jx = np.abs(model.ee_jacobian(np.asarray(model.home))[0])   # d(ee x)/dq at home [m]
    with np.errstate(divide="ignore"):
        caps = np.where(jx > 1e-9, PAPER_ACCELERATION["force_torque"] * inertia / jx, np.inf)
    force = min(force, float(caps.min()))
    scenario = Scenario(
        duration=duration, dt=dt, integrator="ode3", reference=reference,
        initial_offset=offset0, initial_velocity=np.zeros(model.nv),
        faults=(LossOfEffectiveness(onset=15.0, effectiveness=0.6, inclusive=False),
                BiasFault(onset=20.0, bias=bias)),
        saturation=saturation,
        friction=Friction(viscous=viscous, coulomb=coulomb),
        external_force=ExternalForce(force=(force, 0.0, 0.0), onset=10.0),
        stages=PAPER_STAGES, metrics_window=(min(2.0, 0.5 * duration), duration))
    if task == "pick-and-place":
        return scenario.tracking(pick_and_place(model, duration))
    return scenario



__all__ = ["ARM_RATES", "ArmRates", "default_gains", "default_scenario", "e2_fastest_factor",
           "e2_rate_factor", "initial_errors", "reach", "sampled_inertia"]
