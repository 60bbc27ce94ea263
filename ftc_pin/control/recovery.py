"""Fault recovery: what the controller does outside the paper's conditions (switchable).

The paper's analysis (Theorems 1–2) assumes that the tracking error never leaves
the funnel (20) and that every actuator keeps responding. A transient actuator
fault (a hard-over, a floating joint) breaks both, and the literal law then
loses the arm: outside the funnel the transform (24) is undefined, and an ESO
(19) driven by a command the actuator does not deliver books the missing
torque as disturbance and winds up. Each mechanism below answers one of those
failures; each is on by default and can be switched off alone
(``docs/recovery.md`` gives the Lyapunov sketch of each).

* **consistent_exit** — outside the funnel the law is evaluated at the error
  clipped to the funnel's interior (:mod:`ftc_pin.control.funnel`). The clipped
  error moves with the bound, ė_c = (μ̇/μ) e_c, so z is constant while clipped
  and α̇1 must be the derivative of the α1 actually used. Off: α̇1 takes
  ė = x2 − ẋd of the unclipped error (what ftc_pin did before), so M α̇1 is
  not the derivative of anything in use and, with H⁻¹ small at the bound, is
  huge — the first cause of lost arms.
* **saturate_command** — the controller knows its actuators' limits u_m (13):
  it sends u = sat(u_law) and drives the ESO with that command (the usual
  anti-windup of disturbance observers). Off: the ESO is driven by the raw
  u_law as (19) prints it, and winds up whenever u_law exceeds u_m.
* **funnel_reset** — Remark 2 applied online: when the error leaves the
  funnel, μ is re-initialised so that it contains the current error with
  ``reset_margin`` (μ0' = margin · max_i e_i/σ_i, never below μ(t)) and decays
  to μ∞ again from there (21); each reset is an event recorded with its time
  and joints. The margin matters: with σ1 = σ2 the virtual control's restoring part
  −μ K10 (1 − x²) atanh(x), x = e/μ, is largest at x* ≈ 0.65 (2x atanh x = 1) and
  *weakens* towards the bound, where ∂α1/∂e > 0 and M α̇1 pushes the joint away. A
  reset at x = 1/margin = 1/3 leaves the error room to double (its momentum) before it
  reaches that region; with margin 1.5 (x = 0.67, at the peak) a 50 ms hard-over rode
  the bound, resetting every 10 ms, to a 25 rad excursion (0.4 rad with margin 3).
  The prescribed-performance literature treats constraints that
  become infeasible for a while the same way — by modifying the constraint
  online and letting it shrink back (Mehdifar, Lindemann, Bechlioulis &
  Dimarogonas, arXiv:2401.03997, "least violating solution"; online funnel
  planning, arXiv:2208.02006; for Euler–Lagrange systems under input limits,
  Das & Jagtap, arXiv:2507.01426, drive the error back toward the funnel when
  the feasibility conditions fail). The joint is *recovering* from the exit until
  margin × |e| is within the nominal funnel, when its funnel is the nominal one (21)
  again (the reset funnel alone stays wider for good, and with it the law's stiffness
  H e_z ∝ 1/μ² stays low). Off: the error stays clipped until it comes back.
* **damping** — damping injection, always on: u gets −λd M e2 (λd = 10 rad/s): the velocity
  loop closes at λd rad/s, scaled by the nominal inertia (−λd e2ᵀ M e2 ≤ 0 in V̇2: a larger,
  configuration-dependent K20). Why, twice. After a funnel reset μ is wide, the barrier term
  H e_z ∝ 1/μ² is gone and only K20 is left: the e2 loop's time constant M_ii/K20 is 1–2.5 s
  on the paper arm, and the last radian of a recovery crawled for seconds (issue 15's 0.2 s
  hard-over: back in the nominal funnel 2.4 s after the fault, 1.1 s with λd). And near the
  funnel's end H e_z is a stiffness of ≈ 900 N·m/rad on the paper arm against
  K20 = 1.98 N·m·s/rad of damping, so the e–e2 loop is lightly damped (ζ ≈ 0.13); with an
  ESO of comparable bandwidth (ω = 23.3 rad/s) a loss of effectiveness α ≈ 0.2–0.6 (input
  gain 1/α below the model's) made BCESO and FTBCESO oscillate and leave the funnel again
  and again where BC held the joint to 0.02 rad. With λd the same runs end 10–100× below
  BC. This is the one mechanism that acts in the paper's own scenario: Table 3 changes
  (REPORT.md states both modes).
* **reset_observer_on_exit** — while the error is outside the funnel the loop is outside
  the conditions of Lemma 3 and Theorem 2 (bounded estimation error): after a float or a
  hard-over the ESO has learnt "disturbance ≈ command" and, once the actuator responds
  again, keeps compensating a disturbance that has gone (with the paper's ω = 4 rad/s for
  seconds, at full torque: the arm is thrown tens of radians). At every funnel exit the
  ESO is re-initialised at the measured state (x̂1 = q, x̂2 = v, x̂3 = 0, an event):
  compensation restarts from zero — the law is BC's for a moment — and the ESO learns the
  disturbance anew from a state it can track.
* **reset_diverged_observer** — an observer watchdog. The ESO integrates the
  nominal model at the plant's state; when an arm is lost (every actuator locked
  for good, or all at hard-over for most of a second) the plant spins at tens of
  rad/s and the ESO's explicit integration of that stiff model can stop being
  finite while the plant's state is finite. The ESO is then re-initialised at the
  measured state (an event) instead of ending the run — for BC, whose ESO only
  records estimates, and for BCESO/FTBCESO alike (the law then has x̂3 = 0 for a
  moment, as after an exit). A plant that stops being finite still ends the run.

* **implicit_fractional** — a discretisation, not a recovery: FTBCESO's K21 e2^β of (45),
  evaluated explicitly at 1 kHz, has a gain K21 |e2|^(β−1) that exceeds the deadbeat gain
  1/(h (M⁻¹)_ii) near e2 = 0, so the sampled loop overshoots at every step: a period-2 limit
  cycle of |e2| ≈ (h (M⁻¹)_ii K21)^(1/(1−β)) (UR5 shoulder lift: ±1.5 N·m at the control rate
  in the default scenario). Implicitly (backward Euler, Acary & Brogliato 2010; Polyakov,
  Efimov & Brogliato 2019) the term is K21 ē2^β at the ē2 it leaves after the step, the
  joints coupled through M (per joint alone a fifth of the chattering is left) — the
  paper's term wherever |e2| is well above that band, no chattering inside it. Off by default
  (the default law's published numbers are those of the explicit term); on in
  :meth:`Recovery.accommodating`, because a lock-in-place freezes whatever the command was at
  its onset.

:meth:`Recovery.strict` switches everything off: the paper's law (19), (32),
(45) exactly as ftc_pin ran it before (its trajectories are bit for bit those
of earlier releases; ``ftc-pin reproduce --strict``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ftc_pin._validation import number
from ftc_pin.exceptions import InvalidParameter, InvalidType


@dataclass(frozen=True)
class Recovery:
    """Which recovery mechanisms are on (module docstring).

    Attributes:
        consistent_exit: α̇1 is the derivative of the α1 used outside the funnel.
        saturate_command: command and ESO input are sat(u_law) with the known limits.
        funnel_reset: re-initialise μ to contain the error when it leaves the funnel.
        reset_margin: μ0' = reset_margin · (the μ that puts the error on the bound), > 1.
        damping: λd [rad/s] >= 0: u always gets − λd M e2, damping injection (0: off).
        reset_observer_on_exit: re-initialise the ESO at the measured state at a funnel exit.
        reset_diverged_observer: re-initialise an ESO whose state stops being finite while the
            plant's is finite (every controller), instead of ending the run.
        accommodate_effectiveness: a joint the diagnoser (:mod:`ftc_pin.sim.diagnosis`) finds
            with a loss of effectiveness or a bias gets (u − ũ̂)/α̂ within u_m, and the ESO the
            torque expected to arrive (off by default: docs/recovery.md §7).
        accommodate_lost_joint: a joint found locked or floating is taken out of the model the
            healthy joints are controlled with (the reduced model) and out of the ESO's reset
            trigger, and a funnel exit re-initialises only the exiting joints' ESO states; back
            in when the diagnoser sees the fault clear (off by default).
        implicit_fractional: FTBCESO's K21 e2^β of (45) discretised implicitly over the control
            period (:mod:`ftc_pin.control.implicit_fractional`): the explicit term
            chatters at the control rate, and a lock freezes the command at a random peak of
            it (off by default; on in :meth:`accommodating`; docs/recovery.md §8).
    """

    consistent_exit: bool = True
    saturate_command: bool = True
    funnel_reset: bool = True
    reset_margin: float = 3.0
    damping: float = 10.0
    reset_observer_on_exit: bool = True
    reset_diverged_observer: bool = True
    accommodate_effectiveness: bool = False
    accommodate_lost_joint: bool = False
    implicit_fractional: bool = False

    def __post_init__(self):
        for name in ("consistent_exit", "saturate_command", "funnel_reset",
                     "reset_observer_on_exit", "reset_diverged_observer",
                     "accommodate_effectiveness", "accommodate_lost_joint",
                     "implicit_fractional"):
            if not isinstance(getattr(self, name), bool):
                raise InvalidType(f"Recovery.{name} must be True or False, got "
                                  f"{getattr(self, name)!r}.")
        margin = self.reset_margin
        if isinstance(margin, bool) or not isinstance(margin, (int, float)):
            raise InvalidType(f"Recovery.reset_margin must be a number > 1, got {margin!r}.")
        if not math.isfinite(margin) or margin <= 1.0:
            raise InvalidParameter(f"Recovery.reset_margin must be a number > 1, got {margin!r}.")
        object.__setattr__(self, "reset_margin", float(margin))
        object.__setattr__(self, "damping",
                           number("Recovery.damping", self.damping, low=0.0, unit="rad/s"))

    @classmethod
    def strict(cls) -> "Recovery":
        """The paper's literal law: every mechanism off."""
        return cls(consistent_exit=False, saturate_command=False, funnel_reset=False,
                   damping=0.0, reset_observer_on_exit=False, reset_diverged_observer=False,
                   accommodate_effectiveness=False, accommodate_lost_joint=False,
                   implicit_fractional=False)

    @classmethod
    def accommodating(cls, **changes) -> "Recovery":
        """ftc_pin's active fault-tolerant law (docs/recovery.md §7, §8).

        The default mechanisms, both accommodation mechanisms and the implicit fractional term.
        """
        return cls(**{"accommodate_effectiveness": True, "accommodate_lost_joint": True,
                      "implicit_fractional": True, **changes})

    @classmethod
    def chosen(cls, *, strict: bool = False, accommodate: bool = False,
               implicit_fractional: bool | None = None) -> "Recovery":
        """The mechanisms named by a command's switches: --strict, --accommodate, --fractional.

        The paper's law, the accommodating law or the default law, with the fractional term's
        discretisation as given (None: that law's own).

        Raises:
            InvalidParameter: ``strict`` with accommodation or the implicit term.
        """
        if strict:
            if accommodate or implicit_fractional:
                raise InvalidParameter("the paper's law (strict) has no mechanism: not with "
                                       "accommodation or the implicit fractional term.")
            return cls.strict()
        changes = {} if implicit_fractional is None else {"implicit_fractional":
                                                          implicit_fractional}
        return cls.accommodating(**changes) if accommodate else cls(**changes)

    @property
    def accommodates(self) -> bool:
        """True when a mechanism acts on the fault diagnoser's findings (it needs the diagnoser)."""
        return self.accommodate_effectiveness or self.accommodate_lost_joint

    @property
    def is_strict(self) -> bool:
        """True when every mechanism is off."""
        return not (self.consistent_exit or self.saturate_command or self.funnel_reset
                    or self.damping > 0 or self.reset_observer_on_exit
                    or self.reset_diverged_observer or self.implicit_fractional)

    def as_dict(self) -> dict:
        """JSON-friendly view."""
        return {"consistent_exit": self.consistent_exit,
                "saturate_command": self.saturate_command,
                "funnel_reset": self.funnel_reset, "reset_margin": self.reset_margin,
                "damping": self.damping,
                "reset_observer_on_exit": self.reset_observer_on_exit,
                "reset_diverged_observer": self.reset_diverged_observer,
                "accommodate_effectiveness": self.accommodate_effectiveness,
                "accommodate_lost_joint": self.accommodate_lost_joint,
                "implicit_fractional": self.implicit_fractional}


DEFAULT_RECOVERY = Recovery()


def check_accommodation(accommodates: bool, diagnoses: bool, switches: tuple[str, str],
                        error: type[InvalidParameter] = InvalidParameter) -> None:
    """The one rule: accommodation acts on the fault diagnoser's findings, so needs the diagnoser.

    Checked by the command line (``--accommodate``, ``--no-diagnosis``), a campaign and the API
    (``simulate``, the step API), each naming its own switches.

    Args:
        accommodates: accommodation is asked for (:attr:`Recovery.accommodates`).
        diagnoses: the diagnoser runs.
        switches: how the caller names (accommodation on, the diagnoser off).
        error: the class raised (the command line's :class:`~ftc_pin.exceptions.UsageError`).

    Raises:
        InvalidParameter: accommodation with the diagnoser off.
    """
    if accommodates and not diagnoses:
        on, off = switches
        raise error(f"accommodation acts on the fault diagnoser's findings: give {on} or "
                    f"{off}, not both.")
