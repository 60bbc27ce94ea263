"""The step API: any registered controller, one call per control period, from any loop.

Build once, then call at every control period dt::

    stepper = ControllerStepper(ftc_pin.PAPER_GAINS.controller("ftbceso", arm), scenario)
    for k in range(n):
        tau = stepper.step(k * scenario.dt, q, v)      # send tau; read q, v again
        q, v = my_robot_or_other_simulator(tau)

``step`` runs the *same compiled function* as the simulator's step skeleton
(:func:`~ftc_pin.sim.steps.controller_step`, which shares :func:`~ftc_pin.sim.steps.control_tick`
with :func:`~ftc_pin.sim.steps.run_steps`): the funnel and its run-time state, the ESO, the
law's memory and the recovery switches advance inside. The ESO is *sampled* — between two calls
it sees the configuration of the last call, held, as any digital controller must — so driving
``step`` with the states of ``simulate(..., observer="sampled")`` reproduces that run's commands
bit for bit (``tests/test_stepper.py``).

The reference is the scenario's, tabulated on its grid t_k = k·dt exactly as the simulator
tabulates it (``reference=`` replaces it with any reference object: a recorded trajectory, an
end-effector path, waypoints), or the caller's own at each call: ``step(t, q, v,
desired=DesiredState(q_d, v_d, a_d))`` (a planner's or a teleoperator's set-point, checked for
its shapes, finiteness and each continuous joint's unit circle; the scenario's reference is
then not used at that step). ``step`` must be called at t = k·dt, k = 0, 1, 2, … up to the scenario's
duration, one period after the last call (each call advances the ESO by one period dt: build
the scenario with dt equal to the loop's period). Checked: another time — off the grid, not
finite, repeated, going back or skipping periods — is refused in one line, and nothing advances.
A continuous joint's (cos θ, sin θ) must be within :data:`UNIT_TOLERANCE` of the unit circle.

The **fault diagnoser** (:mod:`ftc_pin.sim.diagnosis`) runs inside ``step`` as it does in the
simulator — the same compiled function, on the measured q, v, the command it sent and the
controller's model, with the scenario's friction law and end-effector force (and its window) as
its known inputs (an identified friction model and a wrist force sensor; give a scenario without
them if the loop has neither). It only observes unless the controller's
:class:`~ftc_pin.control.recovery.Recovery` switches accommodation on. Read its findings from
:attr:`ControllerStepper.diagnosis` (now) and :attr:`ControllerStepper.diagnoses` (the events so
far); ``diagnosis=DiagnosisSettings(enabled=False)`` leaves it out.
"""

from __future__ import annotations

import logging
import math
from typing import Any, Callable, NamedTuple

import numpy as np

from ftc_pin.control.port import Controller, compiled_kernel, is_compiled, kernel_for, law_where
from ftc_pin.control.recovery import check_accommodation
from ftc_pin.exceptions import (
    ControllerFailed,
    FtcPinError,
    InvalidParameter,
    InvalidState,
    InvalidType,
    SimulationDiverged,
    one_line,
)
from ftc_pin.sim.diagnosis import (
    DEFAULT_DIAGNOSIS,
    HEALTHY,
    KIND_NAMES,
    DiagnosisSettings,
    diagnosis_pack,
)
from ftc_pin.sim.diagnosis_events import diagnosis_events
from ftc_pin.sim.layout import BAD_TORQUE, StateLayout
from ftc_pin.sim.model_kernels import native_kernel
from ftc_pin.sim.scenario import Scenario
from ftc_pin.sim.simulator import (
    API_SWITCHES,
    controller_packs,
    model_gravity,
    rk_tableau,
    scenario_environment,
    tabulate_reference,
)
from ftc_pin.sim.steps import (
    ControllerPacks,
    Dims,
    LawPack,
    Tick,
    compiled_engine,
    controller_step,
    writable,
)

logger = logging.getLogger(__name__)


class DesiredState(NamedTuple):
    """The reference at one call of :meth:`ControllerStepper.step`, given by the caller's loop.

    Attributes:
        q: desired configuration q_d, shape (nq,) (a continuous joint as (cos θ, sin θ)).
        v: desired velocity v_d, shape (nv,) [rad/s or m/s].
        a: desired acceleration a_d, shape (nv,) [rad/s² or m/s²].
    """

    q: Any
    v: Any
    a: Any

#: how far the norm of a continuous joint's (cos θ, sin θ) may be from 1 [1] (a float32
#: reading is within 1e-7): farther, the pair is refused; within it, put on the unit circle
UNIT_TOLERANCE = 1e-6


def unit_pairs(model) -> list[tuple[int, str]]:
    """Each continuous joint's (index in q of its (cos θ, sin θ) pair, name).

    Pinocchio's joints of nq = 2, nv = 1; none for a Euclidean model (nq == nv).
    """
    pin_model: Any = getattr(model, "model", None)
    if model.is_euclidean or not hasattr(pin_model, "joints"):
        return []
    return [(int(j.idx_q), str(pin_model.names[j.id])) for j in list(pin_model.joints)[1:]
            if j.nq == 2 and j.nv == 1]


class ControllerStepper:
    """A controller run one period at a time by an external loop (module docstring).

    Args:
        controller: a registered controller built for its arm
            (e.g. ``GainSet.controller("ftbceso", arm)``).
        scenario: gives the control period dt, the reference, the Runge–Kutta scheme the ESO is
            integrated with and the known effort limits u_m (its saturation); its friction and
            force are the diagnoser's known inputs only, its faults are the plant's business.
        engine: "compiled" (default when the kernel builds) or "python" (the same source).
        diagnosis: the fault diagnoser's :class:`~ftc_pin.sim.diagnosis.DiagnosisSettings`
            (``enabled=False``: none).
        reference: any reference object (a :class:`~ftc_pin.control.reference.Reference`:
            recorded, waypoints, an end-effector path, …) to follow instead of the scenario's;
            None: the scenario's.

    Attributes:
        dt: the control period [s].
        controller: the controller.
    """

    def __init__(self, controller: Controller, scenario: Scenario, *, engine: str = "auto",
                 diagnosis: DiagnosisSettings = DEFAULT_DIAGNOSIS, reference=None):
        if not isinstance(controller, Controller):
            raise InvalidType("ControllerStepper needs a controller built for an arm, e.g. "
                              f"PAPER_GAINS.controller('ftbceso', arm); got {type(controller).__name__}.")
        if not isinstance(scenario, Scenario):
            raise InvalidType(f"ControllerStepper needs a Scenario, got {type(scenario).__name__}.")
        if engine not in ("auto", "compiled", "python"):
            raise InvalidParameter(f"engine must be auto, compiled or python, got {engine!r}.")
        if not isinstance(diagnosis, DiagnosisSettings):
            raise InvalidType(f"diagnosis must be a DiagnosisSettings, got "
                              f"{type(diagnosis).__name__}.")
        check_accommodation(controller.recovery.accommodates, diagnosis.enabled, API_SWITCHES)
        if reference is not None:
            scenario = scenario.tracking(reference)
        self._diagnosis_settings = diagnosis
        model = controller.model
        self.controller = controller
        self.dt = float(scenario.dt)
        self._layout = StateLayout(model.nq, model.nv)
        nv = model.nv
        self._reference = writable(tabulate_reference(scenario, model, scenario.times()))
        self._rk = writable(rk_tableau(scenario.integrator)[1])
        self._switches, self._observer, _ = writable(controller_packs(controller, True))
        limits = scenario.saturation.resolve(model)
        self._env = writable(scenario_environment(scenario, nv, limits))
        self._dims = Dims(model.nq, nv, bool(model.is_euclidean), False)
        self._model, self._owner = model, None
        self._run = controller_step
        self._pairs = unit_pairs(model)
        law_type = type(controller.law_params)
        if engine == "compiled" or (engine == "auto" and is_compiled(law_type)):
            compiled_kernel(law_type)      # a plain Python law: refused now, with "compiled"
            try:
                self._model, self._owner = native_kernel(model)
                self._model = writable(self._model)
                self._run = compiled_engine(type(controller.law_params), controller_step)
            except Exception as exc:  # noqa: BLE001 - the kernel's own errors say why
                if engine == "compiled":
                    raise
                logger.warning("the step API runs its Python source: %s", exc)
        self.reset()

    def reset(self) -> None:
        """Forget everything: the next :meth:`step` starts the ESO, the funnel and the law anew."""
        nv = self.controller.model.nv
        self._funnel = writable(controller_packs(self.controller, True)[2])
        self._law: LawPack | None = None
        self._y = np.zeros(self._layout.size)
        self._u = np.zeros(nv)
        self._saturated = np.zeros(nv, dtype=bool)
        self._entry: Callable | None = None
        self.funnel_events = 0
        self.observer_resets = 0
        recovery = self.controller.recovery
        self._diag = writable(diagnosis_pack(self._diagnosis_settings, nv, self.dt,
                                             model_gravity(self.controller.model),
                                             recovery.accommodate_effectiveness,
                                             recovery.accommodate_lost_joint))
        n = len(self._reference.times)
        self._diag_out = np.zeros((4, nv))
        self._diag_out[2] = 1.0
        self._kinds = np.zeros((n, nv), dtype=np.int8)   # per step called: kind code, α̂, ũ̂
        self._alpha = np.ones((n, nv))
        self._bias = np.zeros((n, nv))
        self._called = np.zeros(n, dtype=bool)
        self._last: int | None = None      # the step index of the last call

    def _index(self, t: float) -> int:
        """The step index k of a call at ``t`` = k·dt, checked against the last call's."""
        try:
            tf = None if isinstance(t, (bool, str, bytes)) else float(t)
        except (TypeError, ValueError):
            tf = None
        if tf is None:
            raise InvalidType(f"step(t={t!r}): the time must be a number of seconds, k·dt "
                              f"(dt = {self.dt} s).")
        if not math.isfinite(tf):
            raise InvalidState(f"step(t={t!r}): the time must be finite, k·dt (dt = {self.dt} s); "
                               "check the loop's clock.")
        steps = tf / self.dt
        k = int(round(steps)) if math.isfinite(steps) else -1     # 1e308 / dt overflows
        if math.isfinite(steps) and abs(k * self.dt - tf) > 1e-9 * max(1.0, abs(tf)):
            raise InvalidParameter(f"step(t={t!r}): call at t = k·dt (dt = {self.dt} s).")
        if not 0 <= k < len(self._reference.times):
            raise InvalidParameter(f"step(t={t!r}) is beyond the scenario's reference "
                                   f"(0 … {self._reference.times[-1]} s); build the stepper with "
                                   "a longer scenario.")
        last = self._last
        if last is not None and k <= last:
            raise InvalidParameter(f"step(t={t!r}) is not after the last call's t = "
                                   f"{self._reference.times[last]:.6g} s: each call advances the "
                                   "ESO by one period, so times must increase; reset() to start "
                                   "again.")
        if last is not None and k > last + 1:
            raise InvalidParameter(
                f"step(t={t!r}) comes {k - last} periods after the last call (t = "
                f"{self._reference.times[last]:.6g} s), but each call advances the ESO by one "
                f"period, this stepper's dt = {self.dt} s: call it every dt, or build the "
                "scenario with dt equal to your loop's period (e.g. paper_scenario(dt=...)).")
        return k

    def _configuration(self, t: float, q: np.ndarray) -> np.ndarray:
        """The configuration q, each continuous joint's (cos θ, sin θ) checked, on the unit circle.

        A pair whose norm is more than :data:`UNIT_TOLERANCE` from 1 is refused (no angle reads
        so: (0, 0) is no angle at all); within it, a pair off by more than rounding (1e-12) is
        divided by its norm, one within rounding is kept as measured (a simulator's own pairs,
        bit for bit).
        """
        for s, name in self._pairs:
            norm = math.hypot(q[s], q[s + 1])
            if abs(norm - 1.0) > UNIT_TOLERANCE:
                raise InvalidState(
                    f"step(t={t!r}): continuous joint {name} has (cos, sin) = ({q[s]:.6g}, "
                    f"{q[s + 1]:.6g}), norm {norm:.6g}, not on the unit circle (within "
                    f"{UNIT_TOLERANCE:g}); give (cos θ, sin θ) of the measured angle θ.")
            if abs(norm - 1.0) > 1e-12:
                q[s] /= norm
                q[s + 1] /= norm
        return q

    def step(self, t: float, q, v, desired: DesiredState | None = None) -> np.ndarray:
        """The command u [N·m], shape (nv,), for the measured q (nq,) and v (nv,) at t = k·dt.

        ``desired``: the reference at this call (:class:`DesiredState`); None: the scenario's
        (or the stepper's ``reference``) at t.

        Raises:
            InvalidParameter: t off the grid, beyond the reference, not after the last call's
                or more than one period after it; q or v (or ``desired``'s q, v, a) of the
                wrong size or not finite.
            InvalidState: t not finite; a continuous joint's (cos, sin) off the unit circle.
            SimulationDiverged: the law's command is not finite.
        """
        k = self._index(t)
        model, layout = self.controller.model, self._layout
        q = np.array(q, dtype=float).reshape(-1)
        v = np.asarray(v, dtype=float).reshape(-1)
        if q.shape != (model.nq,) or v.shape != (model.nv,):
            raise InvalidParameter(f"step: q must have {model.nq} and v {model.nv} entries, got "
                                   f"{q.size} and {v.size}.")
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            raise InvalidParameter(f"step(t={t!r}): the measured q and v must be finite, got "
                                   f"q={q.tolist()}, v={v.tolist()}; check the sensor reading.")
        q = self._configuration(t, q)
        ref = self._reference
        q_d, v_d, a_d = ((ref.q[k], ref.v[k], ref.a[k]) if desired is None
                         else self._desired(t, desired))
        y = self._y
        if self._law is None:             # the first call: ESO at (q, v, 0), as the simulator
            x1, x2, x3 = self.controller.observer.initial_state(q, v)
            e0 = self.controller.tracking_error(q, q_d)
            state = np.ascontiguousarray(self.controller.initial_law_state(e0, v), dtype=float)
            self._law = writable(LawPack(self.controller.law_params, state, np.zeros(model.nv)))
            y[:] = layout.pack(q, x1, v, x2, x3)
        y[layout.q] = q
        y[layout.v] = v
        cp = ControllerPacks(self._law, self._switches, self._observer, self._funnel, self._diag)
        args = (self._model, self._dims, cp, self._env, self._rk,
                Tick(k, float(ref.times[k]), self.dt, q_d, v_d, a_d), y, self._u,
                self._saturated, self._diag_out)
        try:
            status, events, reset = self._tick(args)
        except ControllerFailed as exc:
            raise exc.with_controller(self.controller.name) from exc.__cause__
        except FtcPinError:
            raise
        except Exception as exc:  # noqa: BLE001 - a compiled law raised: named, in one line
            law = law_where(kernel_for(self.controller.law_params), exc)
            raise ControllerFailed(law, float(t), "raised " + one_line(exc),
                                   self.controller.name) from exc
        self._last = k                    # the ESO, the funnel and the law have advanced
        self.funnel_events |= int(events)
        self.observer_resets += int(bool(reset))
        out = self._diag_out
        self._kinds[k], self._alpha[k], self._bias[k] = out[1], out[2], out[3]
        self._called[k] = True
        if status == BAD_TORQUE:
            bad = int(np.flatnonzero(~np.isfinite(self._u))[0])
            raise SimulationDiverged(float(t), model.joint_names[bad],
                                     f"the {self.controller.name} law's commanded torque u",
                                     {"q": np.array2string(q, precision=4),
                                      "v": np.array2string(v, precision=4)})
        return self._u.copy()

    def _desired(self, t: float, desired) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The caller's (q_d, v_d, a_d), checked: shapes, finite, continuous joints on the circle."""
        model = self.controller.model
        if not isinstance(desired, DesiredState):
            raise InvalidType(f"step(desired=...) must be a DesiredState(q, v, a), got "
                              f"{type(desired).__name__}.")
        parts = []
        for name, value, size in (("q", desired.q, model.nq), ("v", desired.v, model.nv),
                                  ("a", desired.a, model.nv)):
            try:
                arr = np.array(value, dtype=float).reshape(-1)
            except (TypeError, ValueError):
                raise InvalidType(f"step(t={t!r}): desired.{name} must be {size} numbers, got "
                                  f"{value!r}.") from None
            if arr.shape != (size,):
                raise InvalidParameter(f"step(t={t!r}): desired.{name} must have {size} entries, "
                                       f"got {arr.size}.")
            if not np.all(np.isfinite(arr)):
                raise InvalidParameter(f"step(t={t!r}): desired.{name} must be finite, got "
                                       f"{arr.tolist()}; check the planner's output.")
            parts.append(arr)
        return self._configuration(t, parts[0]), parts[1], parts[2]

    def _tick(self, args):
        """One control tick of the skeleton: (status, funnel events, observer reset)."""
        if self._entry is not None:
            return self._entry(*args)
        result = self._run(*args)
        overloads = getattr(self._run, "overloads", None)
        if overloads:    # numba: call the compiled overload itself, no type dispatch
            self._entry = next(iter(overloads.values())).entry_point
        return result

    @property
    def observer_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The ESO's (x̂1, x̂2, x̂3) after the last step (copies)."""
        _, x1, _, x2, x3 = self._layout.split(self._y)
        return x1.copy(), x2.copy(), x3.copy()

    @property
    def diagnosis(self) -> dict[str, dict]:
        """The diagnoser's view after the last step: the joints with an alarm.

        Per joint its kind name (:data:`~ftc_pin.sim.diagnosis.KIND_NAMES`), α̂ and ũ̂ [N·m];
        {} when no alarm stands.
        """
        names = self.controller.model.joint_names
        out = self._diag_out
        return {names[j]: {"kind": KIND_NAMES[int(out[1, j])], "effectiveness": float(out[2, j]),
                           "bias": float(out[3, j])}
                for j in range(len(names)) if int(out[1, j]) != HEALTHY}

    @property
    def diagnoses(self) -> list[dict]:
        """The diagnoses so far, in time order.

        Dicts of :class:`~ftc_pin.sim.diagnosis_events.DiagnosisEvent`.
        """
        called = self._called
        return [e.as_dict() for e in diagnosis_events(
            self._reference.times[called], self.controller.model.joint_names,
            self._kinds[called], self._alpha[called], self._bias[called])]

    @property
    def saturated(self) -> np.ndarray:
        """Per joint: the last law output exceeded the known limit u_m (copy)."""
        return self._saturated.copy()
