r"""Actuator fault diagnosis beside any controller, in the loop: detect, isolate, classify, estimate.

Issue 26. The diagnoser needs only what the controller has — q, v, the command it sent, its
nominal model, the actuators' known limits u_m — plus the disturbance model the scenario states
(friction (51), the end-effector force (50) and its window: a friction law identified beforehand
and a wrist force sensor, i.e. *known inputs* of the residual generator). One step of it,
:func:`diagnosis_step`, runs in :func:`~ftc_pin.sim.steps.run_steps` at every control step,
compiled or as Python (the same compiled function: the engines agree bit for bit).

**Residual: generalised momentum** (De Luca & Mattone, "Actuator failure detection and isolation
using generalized momenta", ICRA 2003). With p = M(q) q̇ and Ṁ = C + Cᵀ, (11) gives
ṗ = τ_net + Cᵀ q̇ − G. The residual

.. math:: r = K_O\Big(p - p(0) - \int_0^t (\mathrm{sat}(u) + \beta + r)\,ds\Big),\qquad
          \beta = C^T\dot q - G - \tau_F(\dot q) - J^T F_{ext}

obeys ṙ = K_O (τ − sat(u) + δ − r): a first-order filter (bandwidth K_O) of the actuator's
deviation from its command, **one per joint** — joint i's residual answers to joint i's
actuator alone, whatever the arm's coupling, so isolation is structural. Discretised exactly as
the loop runs: sat(u) is held over a step (a rectangle), β is a trapezoid of its two ends.
The first measurement (docs/recovery.md, "What is still open") kept friction and the force in
δ: thresholds of 5.4 N·m on the paper arm, a 0.5 loss of effectiveness of the elbow missed, a
float called a loss of effectiveness. Here they are taken out (β), and δ is what nobody
models: the payload mismatch, the discretisation, the plant's friction at the Runge–Kutta
stages against the sampled sign(q̇).

**The payload, estimated.** A payload m on the end effector that the model lacks adds
m J_linᵀ g to the plant's generalised force (plus m J_linᵀ a_ee, small at the paper's 0.1 Hz):
on every joint at once, in a known direction φ = J_linᵀ g. A scalar recursive least squares
with forgetting (Ljung & Söderström 1983; the forgetting factor λ = 1 − dt/τ_m) estimates m̂ ≥ 0
from the residuals of the joints without an alarm, and the detection works on the innovation
ρ = r − m̂ φ̄ (φ̄: φ through the residual's own filter). One parameter against nv residuals: an
actuator fault (one joint) does not fit it, a payload (every joint, along φ) does — the
structural separation that recovery.md asked for.

**Detection and isolation: an adaptive threshold** (Zhang, Parisini & Polycarpou, "Adaptive
fault-tolerant control of nonlinear uncertain systems: an information-based diagnostic
approach", IEEE TAC 49(8), 2004: the threshold bounds the residual that the modelling
uncertainty alone can produce, along the trajectory). Joint i alarms when
|ρ_i| > θ_i = floor·u_mi + c_v |q̇_i| + c_a |q̈-scale| ... in the simplest form used here:
θ_i = ``floor`` · u_mi + ``velocity`` · |q̇_i| + ``payload_share`` · |m̂ φ̄_i|, for
``confirm`` consecutive steps after ``settle`` seconds (the initial funnel transient). The
constants were set from fault-free runs of a calibration seed (docs/recovery.md §7), not from
the runs they are measured on.

**Classification and estimation.** From the first threshold crossing on, joint i's deviation
of each step, deconvolved from the residual (δ_k: the observer's own equation solved for it), is
fitted by a two-parameter recursive least squares with forgetting on

.. math:: \delta_i \approx (\alpha_i - 1)\,\mathrm{sat}(u_i) + \tilde u_i

θ̂ = (α̂ − 1, ũ̂). **Scale-free**: the fit's noise is σ_i = ``fit_noise`` u_mi, its prior
standard deviations 0.1 for α − 1 and 5 % u_mi for ũ, so a 28 N·m wrist is fitted as a 150 N·m
shoulder is (the first version assumed 1 N·m of noise on every joint: on the paper arm's
100 N·m joints that is 1 %, on the UR5's wrists 3.6 %, where a lock's deviation of 0.4 N·m never
moved α̂). ``fit_noise`` = 0.2 % is set from fault-free runs of the calibration seed
(:mod:`ftc_pin.studies.diagnosis_calibration`): the deviation's standard deviation is
1.3e-4 – 5.5e-4 u_m on the paper arm, the UR5 and the Panda, with rare spikes (the friction's sign).
The kind (:func:`decide_kind`) is decided once the fit's variance of α̂ has fallen to
``confidence`` of its prior after ``window`` seconds, at ``window_max`` at the latest, or as
soon as the deviation has gone (a short fault: judged by the fit and the command as they stood
while it acted). The joint delivers d = α̂ sat(u) + ũ̂:

- α̂ < ``dead``: d does not follow the command: **float** if d is within the tolerance of 0,
  **hard-over** if within it of ±u_m (the tolerance: twice the threshold's constant part plus
  three standard deviations of the fit's d), else the nearest of 0, ±u_m and the torque the
  joint delivered before the alarm (**lock-in-place**: the actuator holds it). A lock holding
  less than 2 % u_m delivers what a float delivers: no residual tells them apart, and the
  campaign scores either name right (:func:`accepted_kinds`);
- |α̂ − 1| < ``unit``: **bias** ũ̂;
- otherwise a **loss of effectiveness** α̂.

At ``window_max`` with the fit still unsure of α (the command has not moved), or when a short
fault has gone before the fit was sure, only the torque delivered at the command is known
(:func:`at_the_command`): nothing, for a command that is not nothing, is a float; anything else
the simpler explanation, a bias of the deviation at the present command. α̂ > 1 + ``unit`` is no
loss of effectiveness (no fault delivers more than commanded): it is read as a bias of the
deviation at the present command. The α̂ reported and the one the accommodation uses are the
fit's within [0, 1] (:func:`effectiveness`). The estimates keep
updating while the alarm stands, and **a bias or a loss of effectiveness is renamed** when the
fit, confident and with the deviation showing, names another kind for ``reclassify`` consecutive
steps, within ``window_max`` of the decision (a lock first read as a loss of effectiveness
because the command had barely moved; a loss of effectiveness first read as a bias; later, a
command held at saturation would let the fit drift along α̂ x + ũ̂ = d). A lock, float or
hard-over is not renamed: they are named on a deviation of their own size, and the fit passes
through every α on its way back to 1 when such a fault ends. **Clearing**: the alarm ends when
the innovation is below the threshold and the fit says the actuator is healthy again (|α̂ − 1| <
``unit``, |ũ̂| below the threshold) for ``clear_time`` seconds. When the fault *as classified*
predicts a deviation at the present command, |â_c ū + ũ̂_c| > 2 θ_i, that the residual does not
show, the fault has ended or changed: that diagnosis ends (:func:`diagnosis_events` starts the
next one), the fit restarts from "healthy" and the kind is decided anew while the alarm stands
(a float that ended clears within ``clear_time`` of the restart; a bias added to a loss of
effectiveness is re-fitted as both).

**Accommodation** (switched by :class:`~ftc_pin.control.recovery.Recovery`; the skeleton applies
it, docs/recovery.md §7): a joint classified loss of effectiveness or bias gets
u = clip((u_law − ũ̂)/α̂, ±u_m) and the ESO is driven by the torque expected to arrive,
α̂ sat(u) + ũ̂; a joint classified lock-in-place or float is *dead*: its coupling rows and
columns of M and C are taken out of the model the law uses
(:func:`~ftc_pin.sim.accommodation.decouple`), and its funnel exits no longer re-initialise
the ESO.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ftc_pin._numba import njit
from ftc_pin._validation import boolean, number
from ftc_pin.plant.disturbances import in_window

#: kind codes in the record ``diagnosis_kind`` (0: no alarm)
HEALTHY, PENDING, LOE, BIAS, LOCK, FLOAT, HARD_OVER = 0, 1, 2, 3, 4, 5, 6
#: the names of the codes, as events and the campaign name them (the fault kinds of plant.actuators)
KIND_NAMES = {PENDING: "pending", LOE: "loss_of_effectiveness", BIAS: "bias",
              LOCK: "lock_in_place", FLOAT: "float", HARD_OVER: "hard_over"}

# rows of the per-joint state (ROWS, nv)
_R, _I, _P0, _BETA, _UPREV, _UBAR, _PHIBAR, _TA, _TB, _PAA, _PAB, _PBB, _KIND, _TDET, \
    _CLEAR, _COUNT, _SWITCH, _VBAR, _PHI, _RPREV, _TAC, _TBC, _JPX, _JPY, _JPZ, _SA, _SB, _SX, \
    _UPRE, _TDEC = range(30)
ROWS = 30
#: the rows the accommodation reads (:mod:`ftc_pin.sim.accommodation`): the kind code, α̂ − 1, ũ̂
ROW_KIND, ROW_ALPHA, ROW_BIAS = _KIND, _TA, _TB
#: the fault fit's prior standard deviation of α − 1 (dimensionless) and of ũ as a fraction of
#: u_m; the deviation's noise is σ = ``fit_noise`` u_m. Every scale is the joint's own u_m, so
#: a wrist of 28 N·m is fitted as a shoulder of 150 N·m is (scale-free)
PRIOR_A = 0.1
PRIOR_B = 0.05
# entries of the scalar state (4,): m̂, its RLS P, started
_M, _PM, _STARTED = range(3)


@dataclass(frozen=True)
class DiagnosisSettings:
    """The diagnoser's constants (one set for every arm; module docstring).

    Attributes:
        enabled: run the diagnoser (False: nothing is computed, nothing recorded but zeros).
        observer_gain: K_O, the residual's bandwidth [1/s].
        settle: no alarm before this time (the initial funnel transient) [s].
        floor: the threshold's constant part as a fraction of each joint's u_m.
        velocity: the threshold's part per rad/s of the joint's speed [N·m·s/rad].
        payload_share: the threshold's part relative to the payload estimate's torque m̂ |φ̄_i|.
        centripetal: the threshold's part for the payload's unmodelled J̇ q̇ term, per
            m̂ ‖J_i‖ ‖J‖_F ‖q̇‖² [1].
        confirm: consecutive steps above the threshold that make an alarm.
        window: the shortest classification window after a detection [s].
        window_max: the longest: the kind is decided then whatever the fit's confidence [s].
        confidence: the kind is decided (after ``window``) once the fit's variance of α̂ is
            below this fraction of its prior: the command has moved enough to tell α from ũ.
        forgetting: the fault fit's memory τ [s] (forgetting factor 1 − dt/τ).
        payload_memory: the payload estimate's memory τ_m [s].
        dead: α̂ below this: the joint does not follow its command (lock, float, hard-over).
        unit: |α̂ − 1| below this: the effectiveness is intact (a bias, or healthy).
        clear_time: the healthy fit must hold this long to end an alarm [s].
        min_effectiveness: the accommodation divides by max(α̂, this).
        fit_noise: the fault fit's assumed noise on the deviation, as a fraction of each
            joint's u_m (the RLS's measurement variance is (fit_noise u_m)²).
        reclassify: consecutive steps in which the fit, confident and with the deviation
            showing, names another kind than the one decided, before the kind follows it
            (within ``window_max`` of the decision).
    """

    enabled: bool = True
    observer_gain: float = 50.0
    settle: float = 1.0
    floor: float = 0.01
    velocity: float = 0.1
    payload_share: float = 0.1
    centripetal: float = 0.5
    confirm: int = 5
    window: float = 0.05
    window_max: float = 1.0
    confidence: float = 0.1
    forgetting: float = 0.5
    payload_memory: float = 5.0
    dead: float = 0.05
    unit: float = 0.08
    clear_time: float = 0.15
    min_effectiveness: float = 0.15
    fit_noise: float = 0.002
    reclassify: int = 20

    def __post_init__(self):
        object.__setattr__(self, "enabled",
                           boolean("DiagnosisSettings.enabled", self.enabled))
        for name in ("observer_gain", "window", "window_max", "confidence", "forgetting",
                     "payload_memory", "clear_time",
                     "min_effectiveness", "fit_noise"):
            object.__setattr__(self, name, number(f"DiagnosisSettings.{name}",
                                                  getattr(self, name), low=0.0, low_open=True))
        for name in ("settle", "floor", "velocity", "payload_share", "centripetal", "dead",
                     "unit"):
            object.__setattr__(self, name, number(f"DiagnosisSettings.{name}",
                                                  getattr(self, name), low=0.0))
        for name in ("confirm", "reclassify"):
            object.__setattr__(self, name, int(number(f"DiagnosisSettings.{name}",
                                                      getattr(self, name), low=1)))

    def params(self, dt: float, accommodate_effectiveness: bool, accommodate_lost: bool
               ) -> "DiagnosisParams":
        """The compiled step's constants for step ``dt``."""
        return DiagnosisParams(
            bool(self.enabled), float(self.observer_gain), float(self.settle), float(self.floor),
            float(self.velocity), float(self.payload_share), float(self.centripetal),
            int(self.confirm),
            float(self.window), float(self.window_max), float(self.confidence),
            1.0 - dt / float(self.forgetting),
            1.0 - dt / float(self.payload_memory), float(self.dead), float(self.unit),
            float(self.clear_time), float(self.min_effectiveness), float(self.fit_noise),
            int(self.reclassify),
            bool(accommodate_effectiveness and self.enabled),
            bool(accommodate_lost and self.enabled))

    def as_dict(self) -> dict:
        """JSON-friendly view."""
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


DEFAULT_DIAGNOSIS = DiagnosisSettings()


class DiagnosisParams(NamedTuple):
    """The constants :func:`diagnosis_step` reads (from :meth:`DiagnosisSettings.params`)."""

    enabled: bool
    k_o: float
    settle: float
    floor: float
    velocity: float
    payload_share: float
    centripetal: float
    confirm: int
    window: float
    window_max: float
    confidence: float
    lam: float
    lam_payload: float
    dead: float
    unit: float
    clear_time: float
    min_alpha: float
    fit_noise: float
    reclassify: int
    accommodate_effectiveness: bool
    accommodate_lost: bool


class DiagnosisPack(NamedTuple):
    """The skeleton's diagnosis pack.

    Attributes:
        params: :class:`DiagnosisParams`.
        state: per-joint state (ROWS, nv), updated in place.
        scalars: [m̂ (kg), its RLS P, started], updated in place.
        gravity: the world gravity vector (3,) [m/s²] (the payload regressor J_linᵀ g).
        jac: scratch (3, nv) for the end-effector Jacobian.
        work: scratch (3, max(nv, 3)): rows 0 and 1 per joint, row 2 also a 3-vector (J̇ q̇,
            J ā) — a one- or two-joint arm's row of nv would be written past its end.
        dead: per joint, True while the joint is taken out of the law's model (written here).
    """

    params: DiagnosisParams
    state: np.ndarray
    scalars: np.ndarray
    gravity: np.ndarray
    jac: np.ndarray
    work: np.ndarray
    dead: np.ndarray


def diagnosis_pack(settings: DiagnosisSettings, nv: int, dt: float, gravity,
                   accommodate_effectiveness: bool = False,
                   accommodate_lost: bool = False) -> DiagnosisPack:
    """A fresh :class:`DiagnosisPack` for one run."""
    state = np.zeros((ROWS, nv))
    state[_TDET] = np.nan
    state[_CLEAR] = -1.0
    return DiagnosisPack(settings.params(dt, accommodate_effectiveness, accommodate_lost),
                         state, np.zeros(3), np.ascontiguousarray(gravity, dtype=float),
                         np.zeros((3, nv)), np.zeros((3, max(nv, 3))),
                         np.zeros(nv, dtype=np.bool_))


@njit(cache=True)
def known_part(v, M, C, G, jac, force_on, force, fv, fc, out):
    """β = Cᵀ q̇ − G − τ_F(q̇) (51) − J_linᵀ F (50, in its window), shape (nv,) [N·m]."""
    nv = v.shape[0]
    for i in range(nv):
        s = 0.0
        for j in range(nv):
            s += C[j, i] * v[j]
        sg = 1.0 if v[i] > 0 else (-1.0 if v[i] < 0 else 0.0)
        out[i] = s - G[i] - fv[i] * v[i] - fc[i] * sg
        if force_on:
            out[i] -= jac[0, i] * force[0] + jac[1, i] * force[1] + jac[2, i] * force[2]


@njit(cache=True)
def deconvolve(previous, now, gain):
    """The deviation that drove the residual from ``previous`` to ``now`` over one step.

    The discrete observer r_k = r_{k−1} + g (δ_{k−1} − r_{k−1}), g = K_O dt, solved for δ:
    δ_{k−1} = r_{k−1} + (r_k − r_{k−1}) / g. Scalars (the diagnoser) or arrays (the
    calibration, :mod:`ftc_pin.studies.diagnosis_calibration`) alike.
    """
    return previous + (now - previous) / gain


@njit(cache=True)
def _fit_prior(st, i, limit):
    """Joint i's fault fit back to "healthy" with its prior covariance (module constants)."""
    st[_TA, i] = 0.0
    st[_TB, i] = 0.0
    st[_PAA, i] = PRIOR_A * PRIOR_A
    st[_PAB, i] = 0.0
    st[_PBB, i] = (PRIOR_B * limit) ** 2


@njit(cache=True)
def _delivered_tolerance(st, i, x, floor):
    """How far the delivered torque α̂ x + ũ̂ may be from 0 or ±u_m and still be named so [N·m].

    Twice the threshold's constant part (``floor`` u_m: what no residual resolves) plus three
    standard deviations of the fit's delivered torque at command x, √([x 1] P [x 1]ᵀ) — a short
    fault's fit is looser than a long one's.
    """
    var = x * x * st[_PAA, i] + 2.0 * x * st[_PAB, i] + st[_PBB, i]
    return 2.0 * floor + 3.0 * np.sqrt(var if var > 0.0 else 0.0)


@njit(cache=True)
def effectiveness(a):
    """α̂ = 1 + ``a`` (``a``: the fit's α − 1) within [0, 1], the range of an effectiveness.

    What is reported and what the accommodation divides by: the fit passes outside it while a
    fault starts or ends (the deviation changes within its memory), and no actuator fault
    delivers more than commanded or the opposite of it.
    """
    alpha = 1.0 + a
    return 0.0 if alpha < 0.0 else (1.0 if alpha > 1.0 else alpha)


@njit(cache=True)
def at_the_command(alpha, b, x, tol):
    """(α, ũ) of a fit that cannot tell α from ũ (the command has not moved enough).

    Only the torque it delivers at the command ``x`` is known, d = α̂ x + ũ̂ [N·m]: nothing,
    for a command that is more than ``tol`` [N·m] from nothing, is a float, (0, d); anything
    else the simpler explanation, a bias of the deviation at the present command, (1, d − x).
    """
    d = alpha * x + b
    if abs(d) <= tol and abs(x) > tol:
        return 0.0, d
    return 1.0, d - x


@njit(cache=True)
def decide_kind(alpha, b, x, pre, thr, limit, dead, unit, tol):
    """The kind a fit (α̂, ũ̂) names at command ``x`` and threshold ``thr`` [N·m] (module docstring).

    α̂ > 1 + ``unit`` (no fault delivers more than commanded) is read as the deviation at ``x``,
    α̂ = 1 and ũ̂ + (α̂ − 1) x. HEALTHY when nothing is left to explain; α̂ < ``dead``: the
    joint delivers d = α̂ x + ũ̂ ≈ ũ̂ whatever its command — FLOAT if d is within ``tol`` [N·m]
    of 0, HARD_OVER if within it of ±u_m, else the nearest of 0 (FLOAT), ±u_m (HARD_OVER) and
    ``pre``, about the torque the joint delivered before the alarm (LOCK: the actuator holds
    it); |α̂ − 1| < ``unit``: BIAS; else LOE.
    """
    if alpha > 1.0 + unit:
        # no actuator fault delivers more than it is commanded: not a loss of effectiveness
        # but the deviation at the present command, a bias
        b = b + (alpha - 1.0) * x
        alpha = 1.0
    if abs(alpha - 1.0) < unit and abs(b) <= thr:
        return HEALTHY
    if alpha < dead:
        delivered = alpha * x + b
        to_zero = abs(delivered)
        to_limit = abs(limit - abs(delivered))
        if to_zero <= tol and to_zero <= to_limit:
            return FLOAT
        if to_limit <= tol:
            return HARD_OVER
        to_pre = abs(delivered - pre)
        if to_zero < to_pre and to_zero <= to_limit:
            return FLOAT
        if to_limit < to_pre:
            return HARD_OVER
        return LOCK
    if abs(alpha - 1.0) < unit:
        return BIAS
    return LOE


@njit(cache=True)
def diagnosis_step(diag, tick, v, io, env):
    """One step of the diagnoser at t_k (module docstring), before the command of step k.

    Args:
        diag: the :class:`DiagnosisPack`; ``diag.jac`` holds the controller model's end-effector
            linear Jacobian at q_k, ``UPREV`` of its state the command sat(u_{k−1}) held over
            the last step (:func:`remember_sent`). Its state and ``dead`` are written.
        tick: the step's k, t_k and dt (:class:`~ftc_pin.sim.steps.Tick`).
        v: the measured velocity v_k, shape (nv,).
        io: the tick's arrays (:class:`~ftc_pin.sim.steps.TickIO`): the model's M, C, G read,
            the record row (residual innovation ρ, kind code, α̂, ũ̂) written.
        env: the known inputs (:class:`~ftc_pin.sim.steps.Environment`): friction, the
            end-effector force and its window, the limits u_m.
    """
    p, st, sc, gravity, jac, work, dead = (diag.params, diag.state, diag.scalars, diag.gravity,
                                           diag.jac, diag.work, diag.dead)
    t, dt = tick.t, tick.dt
    M, C, G = io.M, io.C, io.G
    force_on = in_window(env.force_window, t)
    force, fv, fc, limits = env.force, env.fv, env.fc, env.limits
    r_out, kind_out, alpha_out, bias_out = io.residual, io.kind, io.alpha_hat, io.bias_hat
    nv = v.shape[0]
    beta = work[0]
    phi = work[1]
    known_part(v, M, C, G, jac, force_on, force, fv, fc, beta)
    # φ = J_linᵀ (g − J̇ q̇), J̇ q̇ from the Jacobian's change over the last step
    drift = work[2]
    for c in range(3):
        s = 0.0
        if sc[_STARTED] != 0.0:
            for j in range(nv):
                s += (jac[c, j] - st[_JPX + c, j]) * v[j]
            s /= dt
        drift[c] = s
    for i in range(nv):
        phi[i] = (jac[0, i] * (gravity[0] - drift[0]) + jac[1, i] * (gravity[1] - drift[1])
                  + jac[2, i] * (gravity[2] - drift[2]))
    for c in range(3):
        for j in range(nv):
            st[_JPX + c, j] = jac[c, j]
    gain = p.k_o * dt
    if sc[_STARTED] == 0.0:
        for i in range(nv):
            s = 0.0
            for j in range(nv):
                s += M[i, j] * v[j]
            st[_P0, i] = s
            st[_I, i] = 0.0
            st[_R, i] = 0.0
            st[_BETA, i] = beta[i]
            st[_PHIBAR, i] = 0.0
            st[_VBAR, i] = v[i]
            st[_UBAR, i] = 0.0
            st[_PAA, i] = 1.0
            st[_PBB, i] = 1.0
        sc[_M] = 0.0
        sc[_PM] = 1.0
        sc[_STARTED] = 1.0
    else:
        for i in range(nv):
            s = 0.0
            for j in range(nv):
                s += M[i, j] * v[j]
            st[_I, i] += (st[_UPREV, i] + 0.5 * (st[_BETA, i] + beta[i]) + st[_R, i]) * dt
            st[_R, i] = p.k_o * (s - st[_P0, i] - st[_I, i])
            st[_BETA, i] = beta[i]
            st[_UBAR, i] += gain * (st[_UPREV, i] - st[_UBAR, i])
            st[_PHIBAR, i] += gain * (phi[i] - st[_PHIBAR, i])
    # the payload's regressor through the residual's filter: J_linᵀ (g − J ā), ā = K_O (q̇ − q̇̄)
    # (a first-order filter's view of q̈; J̇ q̇ left out)
    acc = work[2]
    for c in range(3):
        s = 0.0
        for j in range(nv):
            s += jac[c, j] * p.k_o * (v[j] - st[_VBAR, j])
        acc[c] = s
    for i in range(nv):
        st[_PHI, i] = st[_PHIBAR, i] - (jac[0, i] * acc[0] + jac[1, i] * acc[1]
                                        + jac[2, i] * acc[2])
        st[_VBAR, i] += gain * (v[i] - st[_VBAR, i])
    # the payload's centripetal part (J̇ q̇, not modelled) bounded: m̂ ‖J‖_F ‖q̇‖² per unit lever
    jf = 0.0
    for c in range(3):
        for j in range(nv):
            jf += jac[c, j] * jac[c, j]
    vv = 0.0
    for j in range(nv):
        vv += v[j] * v[j]
    centripetal = p.centripetal * np.sqrt(jf) * vv
    # the payload: scalar RLS on the joints without an alarm, r_h ≈ m φ̄_h
    if t >= p.settle:
        num = 0.0
        den = 0.0
        for i in range(nv):
            if st[_KIND, i] == HEALTHY:
                num += st[_PHI, i] * (st[_R, i] - sc[_M] * st[_PHI, i])
                den += st[_PHI, i] * st[_PHI, i]
        pm = sc[_PM] / p.lam_payload
        d1 = 1.0 + pm * den
        pm = pm / d1 if (d1 > 1e-9 and d1 < 1e300) else 1.0
        sc[_PM] = pm
        m = sc[_M] + pm * num
        sc[_M] = m if m > 0.0 else 0.0
    for i in range(nv):
        rho = st[_R, i] - sc[_M] * st[_PHI, i]
        # the deviation of the last step, unfiltered: the observer's own equation solved for it,
        # δ_{k-1} = ρ_{k-1} + (ρ_k − ρ_{k-1}) / (K_O dt), paired with the command then held
        delta = deconvolve(st[_RPREV, i], rho, gain)
        st[_RPREV, i] = rho
        g1 = 0.0
        g2 = 0.0
        err = 0.0
        x = st[_UPREV, i]
        noise2 = (p.fit_noise * limits[i]) ** 2
        lever = np.sqrt(jac[0, i] * jac[0, i] + jac[1, i] * jac[1, i] + jac[2, i] * jac[2, i])
        thr = (p.floor * limits[i] + p.velocity * abs(v[i])
               + sc[_M] * (p.payload_share * abs(st[_PHI, i]) + centripetal * lever))
        kind = st[_KIND, i]
        if kind == HEALTHY:
            if t >= p.settle and abs(rho) > thr:
                if st[_COUNT, i] == 0.0:     # first crossing: the fit starts here
                    _fit_prior(st, i, limits[i])
                    st[_UPRE, i] = st[_UBAR, i]      # about what it delivered before
                st[_COUNT, i] += 1.0
            else:
                st[_COUNT, i] = 0.0
            if st[_COUNT, i] >= p.confirm:
                kind = PENDING
                st[_TDET, i] = t
                st[_CLEAR, i] = -1.0
        if kind != HEALTHY or st[_COUNT, i] > 0.0:
            # RLS with forgetting on δ ≈ a sat(u) + b, a = α − 1
            paa = st[_PAA, i] / p.lam
            pab = st[_PAB, i] / p.lam
            pbb = st[_PBB, i] / p.lam
            g1 = paa * x + pab
            g2 = pab * x + pbb
            den = noise2 + x * g1 + g2
            if not (den > 1e-9 * noise2 and den < 1e300):  # P lost its definiteness (covariance
                paa = PRIOR_A * PRIOR_A                            # windup over a long,
                pab = 0.0                                          # unexcited alarm): back
                pbb = (PRIOR_B * limits[i]) ** 2                   # to the prior
                g1 = paa * x
                g2 = pbb
                den = noise2 + x * g1 + g2
            g1 /= den
            g2 /= den
            err = delta - (st[_TA, i] * x + st[_TB, i])
            st[_TA, i] += g1 * err
            st[_TB, i] += g2 * err
            # P ← P − g φᵀ P  (φ = [sat(u), 1])
            st[_PAA, i] = paa - g1 * (x * paa + pab)
            st[_PAB, i] = pab - g1 * (x * pab + pbb)
            st[_PBB, i] = pbb - g2 * (x * pab + pbb)
        if kind != HEALTHY:
            alpha = 1.0 + st[_TA, i]
            b = st[_TB, i]
            waited = t - st[_TDET, i]
            scaled = st[_PAA, i] / (PRIOR_A * PRIOR_A)
            if kind == PENDING:                  # has the deviation gone (a short fault)?
                if abs(delta) <= 0.5 * thr:
                    if st[_CLEAR, i] < 0.0:          # the fit as it stood while the fault acted
                        st[_CLEAR, i] = t
                        st[_SA, i] = st[_TA, i] - g1 * err
                        st[_SB, i] = st[_TB, i] - g2 * err
                        st[_SX, i] = st[_UPREV, i]
                else:
                    st[_CLEAR, i] = -1.0
            gone = kind == PENDING and st[_CLEAR, i] >= 0.0 and t - st[_CLEAR, i] >= 4.5 * dt
            if gone:                                 # a short fault: judge it by that fit
                alpha = 1.0 + st[_SA, i]
                b = st[_SB, i]
                x = st[_SX, i]                       # and the command it met
            if kind == PENDING and ((waited >= p.window and scaled <= p.confidence)
                                    or waited >= p.window_max or gone):
                st[_CLEAR, i] = -1.0
                st[_SWITCH, i] = 0.0
                tol = _delivered_tolerance(st, i, x, p.floor * limits[i])
                if scaled > p.confidence:
                    # the command has not moved enough to tell α from ũ (the longest window,
                    # or a short fault already gone): only the torque delivered at the command
                    # is known (renamed below once the command moves, if it is a loss of
                    # effectiveness)
                    alpha, b = at_the_command(alpha, b, x, tol)
                kind = decide_kind(alpha, b, x, st[_UPRE, i], thr, limits[i], p.dead, p.unit,
                                   tol)
                st[_TDEC, i] = t
                if kind == HEALTHY:         # nothing left to explain: the fault has gone
                    st[_COUNT, i] = 0.0
                st[_TAC, i] = alpha - 1.0   # the fault as decided: (α, ũ) of that decision
                st[_TBC, i] = b
            elif kind == LOE or kind == BIAS:
                # the kind follows the fit while the fault shows and the fit is confident,
                # within window_max of the decision: a lock first read as a loss of
                # effectiveness (the command had barely moved) is renamed once the command has
                # moved enough to tell. Only from these two: a lock, float or hard-over is
                # named on a deviation of its own size, and the fit passes through every α on
                # its way back to 1 when such a fault ends. Only early: a command held
                # constant later (saturated) leaves the fit free to drift along α x + ũ = d.
                named = decide_kind(alpha, b, x, st[_UPRE, i], thr, limits[i], p.dead, p.unit,
                                    _delivered_tolerance(st, i, x, p.floor * limits[i]))
                if (abs(rho) > thr and scaled <= p.confidence and named != kind
                        and named != HEALTHY and t - st[_TDEC, i] <= p.window_max):
                    st[_SWITCH, i] += 1.0
                    if st[_SWITCH, i] >= p.reclassify:
                        kind = named
                        st[_SWITCH, i] = 0.0
                        st[_TAC, i] = st[_TA, i]
                        st[_TBC, i] = b
                else:
                    st[_SWITCH, i] = 0.0
            # clearing: the fit healthy again and the innovation small, for clear_time
            if kind != PENDING and kind != HEALTHY:
                # the fit is healthy again, or the fault as classified predicts a deviation at
                # the present command that the residual does not show
                predicted = st[_TAC, i] * st[_UBAR, i] + st[_TBC, i]
                if abs(rho) <= thr and abs(predicted) > 2.0 * thr and st[_CLEAR, i] < 0.0:
                    # the fault as classified predicts a deviation the residual does not show:
                    # it has ended or changed — the fit starts again from "healthy" and the
                    # kind is decided anew (the alarm stands meanwhile)
                    _fit_prior(st, i, limits[i])
                    st[_TAC, i] = 0.0
                    st[_TBC, i] = 0.0
                    st[_TDET, i] = t
                    kind = PENDING
                healthy = abs(rho) <= thr and abs(alpha - 1.0) < p.unit and abs(b) <= thr
                if kind == PENDING:
                    healthy = False
                if healthy:
                    if st[_CLEAR, i] < 0.0:
                        st[_CLEAR, i] = t
                    elif t - st[_CLEAR, i] >= p.clear_time:
                        kind = HEALTHY
                        st[_COUNT, i] = 0.0
                        st[_CLEAR, i] = -1.0
                else:
                    st[_CLEAR, i] = -1.0
        st[_KIND, i] = kind
        dead[i] = p.accommodate_lost and (kind == LOCK or kind == FLOAT)
        r_out[i] = rho
        kind_out[i] = kind
        alpha_out[i] = effectiveness(st[_TA, i]) if kind != HEALTHY else 1.0
        bias_out[i] = st[_TB, i] if kind != HEALTHY else 0.0


@njit(cache=True)
def remember_sent(st, u, limits):
    """Keep sat(u_k), the command held over the coming step, for the next residual update."""
    for i in range(u.shape[0]):
        st[_UPREV, i] = min(max(u[i], -limits[i]), limits[i])


__all__ = ["DEFAULT_DIAGNOSIS", "DiagnosisPack", "DiagnosisParams", "DiagnosisSettings",
           "KIND_NAMES", "ROW_ALPHA", "ROW_BIAS", "ROW_KIND", "at_the_command", "decide_kind",
           "deconvolve", "diagnosis_pack", "diagnosis_step", "effectiveness", "known_part",
           "remember_sent"]
