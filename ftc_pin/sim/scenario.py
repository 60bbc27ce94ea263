"""A simulation scenario: reference, initial state, timing, faults and disturbances.

:func:`paper_scenario` is Section IV of the paper as one value: 30 s at 1 ms
with ODE3; x1d = [π/6 sin(2π 0.1 t), π/6 sin(2π 0.1 t + π/3)]; x1(0) = [π/12, 0],
x2(0) = 0; four stages:

1. 0–10 s: friction (51) and input saturation (13), u_m = 100 N·m;
2. 10–15 s: + end-effector force F_ext = [5 N, 0] along x (docs/design.md §3.3);
3. 15–20 s: + loss of effectiveness α = 0.6 (52);
4. 20–30 s: + bias fault ũ = 5 N·m (53).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ftc_pin._validation import check_memory, given, number, numeric_array, text, vector
from ftc_pin.control.ee_path import EndEffectorPath
from ftc_pin.control.recorded import RecordedReference
from ftc_pin.control.reference import Reference, SinusoidReference, bound
from ftc_pin.exceptions import InvalidParameter, InvalidType, ResourceLimit, UnknownJoint
from ftc_pin.plant.actuators import FAULT_KINDS, Fault, Saturation, paper_faults
from ftc_pin.plant.disturbances import ExternalForce, Friction
from ftc_pin.sim.integrators import tableau


@dataclass(frozen=True)
class Stage:
    """A labelled interval start, for plots and reports.

    Attributes:
        start: start time [s].
        label: what begins then.
    """

    start: float
    label: str


PAPER_STAGES = (
    Stage(0.0, "stage 1: friction + saturation"),
    Stage(10.0, "stage 2: + end-effector force"),
    Stage(15.0, "stage 3: + loss of effectiveness"),
    Stage(20.0, "stage 4: + bias fault"),
)


#: The most integration steps a scenario may have (a subnormal dt would give inf).
MAX_STEPS = 1e12


@dataclass(frozen=True)
class Scenario:
    """Everything a run needs besides the robot and the controller.

    Attributes:
        duration: simulated time [s].
        dt: fixed step [s]; the controller is evaluated once per step and held.
        integrator: "euler", "ode3" (Simulink's ode3, the paper's) or "rk4".
        reference: the reference trajectory: any :class:`~ftc_pin.control.reference.Reference`
            (a sinusoid, a set-point, waypoints: :mod:`ftc_pin.control.waypoints`; a recorded
            trajectory: :mod:`ftc_pin.control.recorded`).
        initial_offset: x1(0) as a tangent offset from the reference centre,
            shape (nv,) [rad]; None starts on the reference (q0 = q_d(0)).
        initial_velocity: x2(0), shape (nv,) [rad/s]; None means zero.
        faults: actuator faults (12).
        saturation: input saturation (13); limits None = URDF effort limits.
        friction: joint friction (51), or None.
        external_force: end-effector force (50), or None.
        stages: labelled stage starts (plots, reports).
        metrics_window: (t0, t1) of ISE/IAE (56)–(57) [s].
        max_velocity: a joint speed above this [rad/s] counts as divergence.
    """

    duration: float = 30.0
    dt: float = 1e-3
    integrator: str = "ode3"
    reference: Reference = field(default_factory=SinusoidReference.paper)
    initial_offset: np.ndarray | None = None
    initial_velocity: np.ndarray | None = None
    faults: tuple[Fault, ...] = ()
    saturation: Saturation = field(default_factory=Saturation)
    friction: Friction | None = None
    external_force: ExternalForce | None = None
    stages: tuple[Stage, ...] = (Stage(0.0, "start"),)
    metrics_window: tuple[float, float] = (2.0, 30.0)
    max_velocity: float = 1e4

    def __post_init__(self):
        dt = number("dt", self.dt, low=0.0, low_open=True, unit="s")
        duration = number("duration", self.duration, low=0.0, low_open=True, unit="s")
        if dt > duration:
            raise InvalidParameter(f"dt ({dt}) is longer than the duration ({duration}).")
        n = duration / dt
        if not n <= MAX_STEPS:   # inf for a subnormal dt (1e-320 s)
            raise ResourceLimit(f"dt = {dt:g} s gives {n:.3g} steps for {duration:g} s, more than "
                                f"any run can hold (at most {MAX_STEPS:.0e}): use a larger dt or "
                                "a shorter duration.")
        if abs(n - round(n)) > 1e-6 * max(1.0, n):
            raise InvalidParameter(f"duration ({duration}) must be a whole number of "
                                   f"steps dt ({dt}).")
        object.__setattr__(self, "dt", dt)
        object.__setattr__(self, "duration", duration)
        # Even a 1-joint arm's result must fit in memory (the command line checks with its nv).
        check_memory(f"{round(n):.3g} steps ({duration:g} s at dt = {dt:g} s)",
                     self.memory_estimate(1, 1), "Use a larger dt or a shorter duration.")
        if not isinstance(self.reference, Reference):
            raise InvalidType(f"reference must be a reference (SinusoidReference, HoldReference, "
                              f"WaypointReference, RecordedReference...), got "
                              f"{given(self.reference)}.")
        text("integrator", self.integrator)
        tableau(self.integrator)
        try:
            object.__setattr__(self, "faults", tuple(self.faults))
        except TypeError:
            raise InvalidType(f"faults must be a list of faults, got {given(self.faults)}.") from None
        for name in ("initial_offset", "initial_velocity"):
            value = getattr(self, name)
            if value is not None:
                arr = vector(name, np.ravel(numeric_array(name, value)), error=InvalidParameter)
                arr.flags.writeable = False
                object.__setattr__(self, name, arr)
        window = self.metrics_window
        if isinstance(window, (str, bytes)) or np.ndim(window) != 1 or len(window) != 2:
            raise InvalidType(f"metrics_window must be a pair (t0, t1) of times [s], got "
                              f"{given(window)}.")
        t0, t1 = (number(f"metrics_window[{i}]", x, unit="s") for i, x in enumerate(window))
        if not (0 <= t0 < t1):
            raise InvalidParameter(f"metrics_window must be (t0, t1) with 0 <= t0 < t1, "
                                   f"got {self.metrics_window!r}.")
        object.__setattr__(self, "metrics_window", (t0, t1))
        object.__setattr__(self, "stages", tuple(self.stages))
        object.__setattr__(self, "max_velocity",
                           number("max_velocity", self.max_velocity, low=0.0, low_open=True,
                                  allow_inf=True, unit="rad/s"))
        for fault in self.faults:
            self._check_fault_acts(fault)

    def _check_fault_acts(self, fault) -> None:
        """Refuse a fault that starts in the run but is active at no control sample k·dt.

        The controller and the actuators are evaluated once per step and held (zero-order
        hold), so a fault whose window [onset, end) lies between two samples would never act.
        A fault that starts at or after the end of the run is left to :meth:`unreached`.

        Raises:
            InvalidParameter: the window holds no sample (the message gives the window, dt,
                the samples either side, and the fix).
        """
        onset = getattr(fault, "onset", None)
        if onset is None or not hasattr(fault, "active") or onset >= self.duration:
            return
        first = math.ceil(onset / self.dt)
        ks = [k for k in (first - 1, first, first + 1) if 0 <= k <= self.n_steps]
        if any(bool(fault.active(k * self.dt)) for k in ks):
            return
        kind = next((k for k, cls in FAULT_KINDS.items() if type(fault) is cls),
                    type(fault).__name__)
        before = math.floor(onset / self.dt + 1e-9) * self.dt
        raise InvalidParameter(
            f"the {kind} fault's window [{onset:g}, {fault.end:g}] s holds no control sample "
            f"(they are dt = {self.dt:g} s apart, here at {before:g} s and "
            f"{before + self.dt:g} s), so it would never act; lengthen it to at least "
            f"dt = {self.dt:g} s, or lower dt.")

    def memory_estimate(self, nq: int, nv: int) -> int:
        """Bytes of one run's :class:`~ftc_pin.sim.result.SimResult` (its array table).

        Per sample: t, mu; q, q_ref (nq); 15 float rows of nv (v, position, position_ref,
        v_ref, e, z, u, tau, x_hat × 3, disturbance, its estimate, lower, upper);
        2 bool rows of nv.
        """
        return (self.n_steps + 1) * (8 * (2 + 2 * nq + 15 * nv) + 2 * nv)

    def check_joints(self, model) -> None:
        """Refuse faults and a recorded reference naming joints ``model`` does not control.

        A fault's joint that the intake locked is named as such; a recorded reference must
        record every controlled joint and no other (unless it ignores extra ones).

        Raises:
            UnknownJoint: the joint is not controlled; when the intake locked it, the
                message says so and why (instead of "unknown joint").
            InvalidReference: a recorded reference lacks a controlled joint, or records one
                the arm does not control (each named).
        """
        bound(self.reference, model)
        names = list(model.joint_names)
        intake = getattr(model, "intake", None)
        reasons = dict(intake.locked) if intake is not None else {}
        reasons.update({j: "locked when the model was built" for j in
                        getattr(model, "locked_joints", ()) if j not in reasons})
        for fault in self.faults:
            for joint in getattr(fault, "joints", None) or ():
                if joint not in names:
                    raise UnknownJoint(joint, names, reasons.get(joint))

    def tracking(self, reference: Reference) -> "Scenario":
        """This scenario following ``reference`` instead, with the same initial tracking error.

        ``initial_offset`` is a tangent offset from the reference's *centre*, and a recorded
        reference's centre is its own first sample (not the arm's home), so the offset is
        carried over as the error it gave, e(0) = initial_offset − δ(0) of the old reference:
        the new initial_offset is e(0) + δ(0) of the new one (None stays None: start on it).
        """
        offset = self.initial_offset
        if offset is not None:
            nv = offset.size
            offset = offset - _start(self.reference, nv) + _start(reference, nv)
        return dataclasses.replace(self, reference=reference, initial_offset=offset)

    def unreached(self) -> list[tuple[float, str]]:
        """(time, what) of the stages, faults and force onsets at or after the end of the run."""
        events = [(s.start, s.label) for s in self.stages]
        events += [(float(f.onset), f"{type(f).__name__} fault") for f in self.faults]
        if self.external_force is not None:
            events.append((float(self.external_force.onset), "end-effector force"))
        return sorted({(t, what) for t, what in events if t >= self.duration})

    @property
    def n_steps(self) -> int:
        """Number of integration steps."""
        return int(round(self.duration / self.dt))

    def times(self) -> np.ndarray:
        """Sample times k·dt, k = 0..n_steps, shape (n_steps + 1,) [s]."""
        return np.arange(self.n_steps + 1) * self.dt

    def initial_state(self, model) -> tuple[np.ndarray, np.ndarray]:
        """(q0, v0) for ``model``: reference centre ⊕ initial_offset, and x2(0)."""
        reference = bound(self.reference, model)
        centre = reference.centre_for(model)
        if self.initial_offset is None:
            offset = reference.sample(0.0, model.nv).offset
        else:
            offset = self.initial_offset
            if offset.size != model.nv:
                raise InvalidParameter(f"initial_offset has {offset.size} entries; the arm "
                                       f"has {model.nv} joints.")
        q0 = model.integrate(centre, offset)
        if self.initial_velocity is None:
            v0 = np.zeros(model.nv)
        else:
            v0 = np.array(self.initial_velocity)
            if v0.size != model.nv:
                raise InvalidParameter(f"initial_velocity has {v0.size} entries; the arm "
                                       f"has {model.nv} joints.")
        return q0, v0


def paper_scenario(**overrides) -> Scenario:
    """Section IV of the paper (see module docstring); keyword overrides replace fields."""
    base: dict[str, Any] = dict(
        duration=30.0, dt=1e-3, integrator="ode3",
        reference=SinusoidReference.paper(),
        initial_offset=np.array([np.pi / 12, 0.0]),
        initial_velocity=np.zeros(2),
        faults=paper_faults(),
        saturation=Saturation(100.0),
        friction=Friction(viscous=1.0, coulomb=0.4),
        external_force=ExternalForce(force=(5.0, 0.0, 0.0), onset=10.0),
        stages=PAPER_STAGES,
        metrics_window=(2.0, 30.0),
    )
    base.update(overrides)
    return Scenario(**base)


def _start(reference, nv: int) -> np.ndarray:
    """δ(0) of ``reference``, shape (nv,): zero for a recording or an end-effector path.

    (Bound to an arm, either one's centre is its first sample.)
    """
    if isinstance(reference, (RecordedReference, EndEffectorPath)):
        return np.zeros(nv)
    return np.asarray(reference.sample(0.0, nv).offset, dtype=float)
