"""The fixed-step simulator: plant + actuators + disturbances + ESO, controller held per step.

One step, two engines: the readable loop below (the reference) and its compiled twin
(:mod:`ftc_pin.sim.steps`), which call the same rules — the run-time funnel
(:func:`~ftc_pin.control.funnel.funnel_check`, :func:`~ftc_pin.control.funnel.funnel_mu`),
the law (:func:`~ftc_pin.control.backstepping.backstepping_law`), the command stage
(:func:`~ftc_pin.control.port.command`), the actuators
(:func:`~ftc_pin.plant.actuators.actuate`), friction and the force window
(:mod:`ftc_pin.plant.disturbances`), the ESO injection, the Runge–Kutta combination
(:func:`~ftc_pin.sim.integrators.combine_stages`) and the post-step rules
(:mod:`ftc_pin.sim.layout`) — in the same order, and are tested to give the same
trajectory bit for bit. At each step k (t_k = k·dt):

1. the tracking error e1 is checked against the run-time funnel (an exit re-initialises
   it when :attr:`Recovery.funnel_reset` is on), and the controller evaluates its law once
   at (t_k, q_k, v_k, x̂3_k) with its own nominal model's M, C, G;
2. the command u_k (sat(u_law) with the known limits, or u_law in strict mode) is held over
   the step and turned into the applied τ_k = α ⊙ sat(u_k) + ũ (12)–(13) (then
   lock-in-place / float / hard-over);
3. the plant (possibly another model than the controller's: model mismatch) and the ESO
   (19), driven by u_k, are integrated together over [t_k, t_k + dt] by the chosen
   Runge–Kutta scheme. At every stage the plant sees M q̈ + C q̇ + G + d = τ with
   d = F_v q̇ + F_c sign(q̇) + Jᵀ F_ext (50)–(51).

Recorded with each sample: the lumped disturbance of (16) relative to the command,
Δd_k = u_k − (M q̈ + C q̇ + G)_nominal at (q_k, v_k) with the plant's actual q̈_k (this
includes any model mismatch), the ESO's estimate −M x̂3, μ of the run-time funnel, funnel
resets and ESO re-initialisations (events).

A non-finite value (or a speed above ``Scenario.max_velocity``) ends the run:
:class:`~ftc_pin.exceptions.SimulationDiverged`, or with ``on_divergence="record"`` a
result up to the last finite step that says when, where and why.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Callable, cast

import numpy as np

from ftc_pin.control.funnel import FUNNEL_EXIT, FUNNEL_RESTORED
from ftc_pin.control.port import Controller, is_compiled, kernel_for, law_where
from ftc_pin.control.recovery import check_accommodation
from ftc_pin.control.reference import bound, check_samples
from ftc_pin.exceptions import (
    ControllerFailed,
    FtcPinError,
    InvalidParameter,
    InvalidType,
    NativeKernelUnavailable,
    SimulationDiverged,
    one_line,
)
from ftc_pin.model.protocol import ArmModel
from ftc_pin.plant.actuators import Actuators, ActuatorTable
from ftc_pin.plant.disturbances import force_window
from ftc_pin.sim.degenerate import degenerate_cause, joint_ranges
from ftc_pin.sim.diagnosis import (
    DEFAULT_DIAGNOSIS,
    DiagnosisPack,
    DiagnosisSettings,
    diagnosis_pack,
)
from ftc_pin.sim.diagnosis_events import diagnosis_events
from ftc_pin.sim.integrators import ButcherTableau, stage_matrix, tableau
from ftc_pin.sim.layout import BAD_TORQUE, OK, StateLayout
from ftc_pin.sim.model_kernels import integrates_itself
from ftc_pin.sim.result import SimResult
from ftc_pin.sim.scenario import Scenario
from ftc_pin.sim.steps import (
    ControllerPacks,
    Dims,
    Environment,
    FunnelPack,
    Grid,
    LawPack,
    ObserverPack,
    RecordPack,
    ReferencePack,
    Span,
    Switches,
    Tableau,
    run_steps,
    writable,
)

logger = logging.getLogger(__name__)

ENGINES = ("auto", "python", "compiled")
#: how the ESO measures the configuration (:func:`simulate`'s ``observer``)
OBSERVER_SAMPLING = ("continuous", "sampled")
#: how the API names accommodation on and the diagnoser off (:func:`check_accommodation`)
API_SWITCHES = ("a controller whose Recovery accommodates",
                "diagnosis=DiagnosisSettings(enabled=False)")


@dataclass(frozen=True)
class RunInputs:
    """Everything one run needs, prepared once for either engine (the packs of :mod:`ftc_pin.sim.steps`).

    Attributes:
        controller, plant, names, layout, scheme, actuators: the run's parts.
        dims, law, switches, observer, environment, faults, diagnosis, funnel, reference,
            tableau: the
            skeleton's named packs (:func:`~ftc_pin.sim.steps.run_steps`); the law's memory, the
            funnel's state and the fault memory are updated in place during the run.
        y0: the initial flat state.
    """

    controller: Controller
    plant: ArmModel
    names: list
    layout: StateLayout
    scheme: ButcherTableau
    actuators: Actuators
    dims: Dims
    law: LawPack
    switches: Switches
    observer: ObserverPack
    environment: Environment
    faults: ActuatorTable
    diagnosis: DiagnosisPack
    funnel: FunnelPack
    reference: ReferencePack
    tableau: Tableau
    y0: np.ndarray

    @property
    def times(self) -> np.ndarray:
        """The time grid t_k = k·dt, shape (n+1,) [s]."""
        return self.reference.times

    @property
    def dt(self) -> float:
        """The step [s]."""
        return self.reference.dt


class Records:
    """The per-step record arrays both engines fill, row k at step k."""

    def __init__(self, n: int, layout: StateLayout):
        nv = layout.nv
        self.states = np.empty((n + 1, layout.size))
        self.inside = np.empty((n + 1, nv), dtype=bool)
        self.e, self.z = np.empty((n + 1, nv)), np.empty((n + 1, nv))
        self.u, self.tau = np.empty((n + 1, nv)), np.empty((n + 1, nv))
        self.disturbance = np.empty((n + 1, nv))
        self.disturbance_estimate = np.empty((n + 1, nv))
        self.mu = np.empty((n + 1, nv))
        self.funnel_events = np.zeros(n + 1, dtype=np.int64)   # funnel_check's event bits
        self.observer_reset = np.zeros(n + 1, dtype=bool)
        self.saturated = np.zeros((n + 1, nv), dtype=bool)
        self.residual = np.zeros((n + 1, nv))
        self.diagnosis_kind = np.zeros((n + 1, nv), dtype=np.int8)
        self.alpha_hat = np.ones((n + 1, nv))
        self.bias_hat = np.zeros((n + 1, nv))
        self.done = -1          # the last step whose row is complete

    def pack(self) -> RecordPack:
        """The arrays as the skeleton fills them (the same arrays, not copies)."""
        return RecordPack(self.states, self.inside, self.e, self.z, self.u, self.tau,
                          self.disturbance, self.disturbance_estimate, self.mu,
                          self.funnel_events, self.observer_reset, self.saturated,
                          self.residual, self.diagnosis_kind, self.alpha_hat, self.bias_hat)

    def truncate(self, keep: int) -> None:
        """Keep rows 0..keep−1 (a diverged run)."""
        for name, value in vars(self).items():
            if isinstance(value, np.ndarray):
                setattr(self, name, value[:keep])


def simulate(controller: Controller, scenario: Scenario, plant=None, *,
             progress: Callable[[float], None] | None = None,
             check_initial_funnel: bool = True, engine: str = "auto",
             on_divergence: str = "raise", observer: str = "continuous",
             diagnosis: DiagnosisSettings = DEFAULT_DIAGNOSIS) -> SimResult:
    """Run one closed-loop simulation.

    Args:
        controller: BC, BCESO or FTBCESO (see :class:`~ftc_pin.control.gains.GainSet`);
            its :class:`~ftc_pin.control.recovery.Recovery` sets the step's switches.
        scenario: the :class:`~ftc_pin.sim.scenario.Scenario`.
        plant: the simulated robot; default (None or "pinocchio"): the controller's own model.
            "mujoco": :class:`~ftc_pin.plant.mujoco_plant.MujocoPlant` compiled from the
            controller's URDF arm with the default options (for others pass
            ``ftc_pin.MujocoPlant.from_robot(arm, ftc_pin.MujocoOptions(...))``).
            Must have the same joints as the controller's model.
        progress: called with the fraction done (0..1) about 100 times.
        check_initial_funnel: enforce Remark 2 before running.
        engine: "python" runs the loop below, step by step in Python; "compiled"
            runs the same step compiled whole (:mod:`ftc_pin.sim.steps`:
            numba and Pinocchio's C++, the same trajectory bit for bit, 4-15x
            faster); "auto" (default) takes "compiled" when the model allows
            it, the law's kernel is compiled (njit) and the shim builds, else
            "python" (logged): a plain-Python law runs, in the Python engine.
        on_divergence: "raise" (default) raises SimulationDiverged; "record"
            returns the result up to the last finite step, with
            :attr:`SimResult.divergence` saying when, where and why (a diverged
            controller is a result: campaigns and the CLI keep it).
        observer: "continuous" (default; the ESO (19) sees the plant's configuration at every
            Runge–Kutta stage, as the paper's Simulink model) or "sampled" (it sees the
            configuration measured at the step's start, held over the step: what a digital
            controller, and :class:`~ftc_pin.sim.stepper.ControllerStepper`, can do).
        diagnosis: the fault diagnoser's settings (:mod:`ftc_pin.sim.diagnosis`); it observes
            every run (events in ``metadata["diagnosis"]``) and acts only when the
            controller's Recovery switches accommodation on.

    Returns:
        The :class:`~ftc_pin.sim.result.SimResult`.

    Raises:
        InvalidParameter: the controller's Recovery accommodates and the diagnoser is off
            (accommodation acts on its findings).
        InitialErrorOutsideFunnel: e1(0) outside the funnel (Remark 2).
        SimulationDiverged: a non-finite value appeared (time, joint, last state), with
            ``on_divergence="raise"``.
        MissingEffortLimits, InvalidParameter, UnknownJoint: bad scenario for this arm.
        NativeKernelUnavailable: engine="compiled" and the kernel cannot run this model.
    """
    if not isinstance(controller, Controller):
        raise InvalidType("simulate() needs a controller built for an arm, e.g. "
                          "PAPER_GAINS.controller('ftbceso', arm); got "
                          f"{type(controller).__name__}.")
    if not isinstance(scenario, Scenario):
        raise InvalidType(f"simulate() needs a Scenario (e.g. paper_scenario()), got "
                          f"{type(scenario).__name__}.")
    if on_divergence not in ("raise", "record"):
        raise InvalidParameter(f"on_divergence must be 'raise' or 'record', got {on_divergence!r}.")
    if observer not in OBSERVER_SAMPLING:
        raise InvalidParameter(f"observer must be one of {', '.join(OBSERVER_SAMPLING)}, got "
                               f"{observer!r}.")
    if not isinstance(diagnosis, DiagnosisSettings):
        raise InvalidType(f"diagnosis must be a DiagnosisSettings, got {type(diagnosis).__name__}.")
    check_accommodation(controller.recovery.accommodates, diagnosis.enabled, API_SWITCHES)
    plant = plant_by_name(plant, controller.model)
    run = _prepare(controller, scenario, plant, check_initial_funnel, observer == "sampled",
                   diagnosis)
    rec = Records(len(run.times) - 1, run.layout)
    models = _engine_models(engine, run.plant, controller.model, type(controller.law_params),
                            run.dt)
    divergence = None
    try:
        _run_loop(models, run, rec, progress)
    except (ControllerFailed, SimulationDiverged) as exc:
        divergence = (exc.with_controller(controller.name) if isinstance(exc, ControllerFailed)
                      else exc)
        if on_divergence == "raise" or rec.done < 0:
            if divergence is exc:
                raise
            raise divergence from exc.__cause__
        rec.truncate(rec.done + 1)      # rows 0..done are complete: the result stops there
        logger.info("%s stopped at t = %.4g s: %s", controller.name, divergence.time, divergence)
    return _assemble(run, rec, scenario, divergence)


#: the plants :func:`simulate` builds by name
PLANT_NAMES = ("pinocchio", "mujoco")
_PLANT_HINT = ("None or 'pinocchio' (the controller's own model), 'mujoco', or a plant with the "
               "controller's joints, e.g. ftc_pin.MujocoPlant.from_robot(arm, "
               "ftc_pin.MujocoOptions(...))")


def plant_by_name(plant, ctrl_model):
    """The plant :func:`simulate` runs for its ``plant`` argument (a name, a model or None).

    Raises:
        InvalidParameter: an unknown name, or "pinocchio" for a model that is not Pinocchio's.
        InvalidType: neither a name, None nor a model (no ``nq``/``nv``).
        MujocoImportError: "mujoco" and MuJoCo cannot import the controller's arm.
    """
    if plant is None:
        return None
    if isinstance(plant, str):
        name = plant.strip().lower()
        if name not in PLANT_NAMES:
            raise InvalidParameter(f"plant must be {_PLANT_HINT}; got {plant!r}.")
        if name == "mujoco":
            from ftc_pin.plant.mujoco_plant import MujocoPlant

            return MujocoPlant.from_robot(ctrl_model)
        from ftc_pin.model.robot_model import RobotModel

        if not isinstance(ctrl_model, RobotModel):
            raise InvalidParameter(f"plant='pinocchio': the controller's model is a "
                                   f"{type(ctrl_model).__name__}, not a Pinocchio model; pass "
                                   "plant=None to simulate that model itself.")
        return None
    if not all(hasattr(plant, attr) for attr in ("nq", "nv")):
        raise InvalidType(f"plant must be {_PLANT_HINT}; got {type(plant).__name__}.")
    return plant


def _prepare(controller, scenario: Scenario, plant, check_initial_funnel: bool,
             sampled_observer: bool = False,
             diagnosis: DiagnosisSettings = DEFAULT_DIAGNOSIS) -> RunInputs:
    """Check the inputs and pack everything the loops need (:class:`RunInputs`)."""
    ctrl_model = controller.model
    plant = ctrl_model if plant is None else plant
    if plant.nv != ctrl_model.nv or plant.nq != ctrl_model.nq:
        raise InvalidParameter(
            f"plant (nq={plant.nq}, nv={plant.nv}) and controller model "
            f"(nq={ctrl_model.nq}, nv={ctrl_model.nv}) must have the same joints.")
    layout = StateLayout(plant.nq, plant.nv)
    nv = layout.nv
    names = list(ctrl_model.joint_names)
    scheme, rk = rk_tableau(scenario.integrator)
    # the reference, tabulated once; the initial state and Remark 2
    times = scenario.times()
    ref_pack = tabulate_reference(scenario, ctrl_model, times)
    q, v = scenario.initial_state(plant)
    if check_initial_funnel:
        controller.funnel.check_initial_error(ctrl_model.difference(ref_pack.q[0], q), names)
    # the actuators (faults, saturation) and what else acts on the plant
    actuators = Actuators(scenario.saturation.resolve(plant), scenario.faults, names)
    actuators.prepare(times)
    environment = scenario_environment(scenario, nv, actuators.limits)
    # the controller: its law's memory, the ESO's start, the funnel's state, the switches
    e0 = controller.tracking_error(q, ref_pack.q[0])
    law_state = np.ascontiguousarray(controller.initial_law_state(e0, v), dtype=float)
    if law_state.shape != (controller.state_rows, nv):
        raise InvalidParameter(f"{controller.name}: initial_law_state returned shape "
                               f"{law_state.shape}, expected ({controller.state_rows}, {nv}).")
    switches, observer, funnel = controller_packs(controller, sampled_observer)
    x1h, x2h, x3h = controller.observer.initial_state(q, v)
    recovery = controller.recovery
    diag = diagnosis_pack(diagnosis, nv, float(scenario.dt), model_gravity(ctrl_model),
                          recovery.accommodate_effectiveness, recovery.accommodate_lost_joint)
    return RunInputs(
        controller=controller, plant=plant, names=names, layout=layout, scheme=scheme,
        actuators=actuators,
        dims=Dims(layout.nq, nv, bool(plant.is_euclidean), integrates_itself(plant)),
        law=LawPack(controller.law_params, law_state, np.zeros(nv)), switches=switches,
        observer=observer, environment=environment, faults=actuators.kernel_table(),
        diagnosis=diag, funnel=funnel, reference=ref_pack, tableau=rk, y0=layout.pack(q, x1h, v, x2h, x3h))


def scenario_environment(scenario: Scenario, nv: int, limits) -> Environment:
    """The skeleton's :class:`~ftc_pin.sim.steps.Environment` for a scenario.

    The scenario's friction (51), its end-effector force (50) and window, the known limits u_m,
    the velocity guard. One definition for the simulator (where they act on the plant and, as
    known inputs, enter the diagnoser's residual) and the step API (the diagnoser's known
    inputs only).
    """
    friction = scenario.friction
    fv, fc = friction.coefficients(nv) if friction is not None else (np.zeros(nv), np.zeros(nv))
    force = scenario.external_force
    return Environment(
        fv, fc, np.zeros(3) if force is None else np.asarray(force.force, dtype=float),
        force_window(force), np.ascontiguousarray(limits, dtype=float),
        float(scenario.max_velocity))


def model_gravity(model) -> np.ndarray:
    """The world gravity vector of a model [m/s²], shape (3,) (Pinocchio's, else −9.81 ẑ)."""
    pin_model = getattr(model, "model", None)
    gravity = getattr(pin_model, "gravity", None)
    if gravity is not None:
        return np.array(gravity.linear, dtype=float)
    params = getattr(model, "appendix_a_params", None)
    g = float(params[4]) if params is not None and len(params) > 4 else 9.81
    return np.array([0.0, 0.0, -g])


def rk_tableau(name: str) -> tuple[ButcherTableau, Tableau]:
    """The scheme ``name`` and its :class:`~ftc_pin.sim.steps.Tableau` (A, b, c) for the skeleton."""
    scheme = tableau(name)
    return scheme, Tableau(stage_matrix(scheme), np.array(scheme.b, dtype=float),
                           np.array(scheme.c, dtype=float))


def controller_packs(controller: Controller, sampled_observer: bool
                     ) -> tuple[Switches, ObserverPack, FunnelPack]:
    """A controller's switches, ESO gains and fresh run-time funnel, as the skeleton takes them.

    One definition for the simulator and the step API.
    """
    recovery, observer, funnel = controller.recovery, controller.observer, controller.funnel
    nv = controller.model.nv
    s1, s2 = funnel.sigmas(nv)
    return (Switches(bool(recovery.saturate_command), bool(recovery.reset_diverged_observer),
                     bool(recovery.reset_observer_on_exit), bool(sampled_observer),
                     bool(recovery.accommodate_lost_joint)),
            ObserverPack(observer.sigma1, observer.sigma2, observer.sigma3),
            FunnelPack(controller.funnel_kernel, funnel.initial_state(nv), s1, s2))


def tabulate_reference(scenario: Scenario, model, times: np.ndarray) -> ReferencePack:
    """The reference q_d, ẋd, ẍd on a time grid, sampled once, vectorised (:class:`ReferencePack`).

    One definition for the simulator and the step API, so that both see the same numbers.
    The reference is checked first (its own ``check``: the arm's limits) and its samples after
    (finite, within the limits on this grid: :func:`~ftc_pin.control.reference.check_samples`).

    Raises:
        ReferenceBeyondLimits: the reference is not finite or leaves the arm's limits.
        InvalidReference: a recorded reference whose joints are not the arm's (named).
    """
    reference = bound(scenario.reference, model)   # a recording's joints matched by name
    centre = reference.centre_for(model)
    reference.check(model)
    ref_all = reference.sample_many(times, model.nv)
    check_samples(model, centre, ref_all, lambda k: f"t = {float(times[k]):.6g} s (step {k})")
    if model.is_euclidean:
        q_ref = centre + ref_all.offset
    else:
        q_ref = np.array([model.integrate(centre, d) for d in ref_all.offset])
    return ReferencePack(times, float(scenario.dt), np.ascontiguousarray(q_ref),
                         ref_all.velocity, ref_all.acceleration)


def _run_loop(models, run: RunInputs, rec: Records, progress) -> None:
    """Fill the records with the skeleton, in about 100 chunks when ``progress`` is given."""
    runner, plant_m, ctrl_m = models
    n = len(run.times) - 1
    y = run.y0.copy()
    packs = writable((plant_m, ctrl_m, run.dims,
                      ControllerPacks(run.law, run.switches, run.observer, run.funnel,
                                      run.diagnosis),
                      run.environment, run.faults, Grid(run.reference, run.tableau), rec.pack(),
                      y))
    chunk = max(1, (n + 1) // 100) if progress is not None else n + 1
    for k0 in range(0, n + 1, chunk):
        k1 = min(n + 1, k0 + chunk)
        try:
            status, k = runner(Span(k0, k1, n), *packs)
        except ControllerFailed as exc:     # the law raised at a step of this chunk
            rec.done = _rows_before(run.times, exc.time)
            raise
        except FtcPinError:
            raise
        except Exception as exc:  # noqa: BLE001 - a compiled law raised; numba names no step
            raise _compiled_law_failed(run, exc, run.times[k0], run.times[k1 - 1]) from exc
        rec.done = k if status == OK else rec.done
        if status != OK:
            _fail(run, rec, k, status, y)
        if progress is not None:
            progress((k1 - 1) / n if n else 1.0)


def _compiled_law_failed(run: RunInputs, exc: Exception, t0: float, t1: float):
    """The failure of a compiled law that raised at a step between t0 and t1 [s].

    A numba kernel's exception carries no step, so the line gives the chunk's times and the
    Python engine (the same arithmetic, bit for bit) as the way to the exact step.
    """
    law = law_where(kernel_for(run.controller.law_params), exc)
    return ControllerFailed(law, t0, "raised " + one_line(exc), run.controller.name,
                            when=f"in the compiled engine, at a step from t = {t0:.6g} to "
                                 f"{t1:.6g} s (engine='python' names the step)")


def _rows_before(times, t: float) -> int:
    """The last complete row when the law failed at time t (a step's or a stage's time).

    The step k with t_k <= t < t_{k+1} did not finish: its row is dropped, as a step whose
    torque is not finite is (:func:`_fail`), so rows 0..k-1 stand.
    """
    k = int(np.searchsorted(times, t, side="right")) - 1
    return k - 1


def _assemble(run: RunInputs, rec: Records, scenario: Scenario, divergence) -> SimResult:
    """The SimResult of a finished (or diverged, truncated) run."""
    plant, layout, controller = run.plant, run.layout, run.controller
    ctrl_model = controller.model
    neutral = plant.neutral()
    m = len(rec.states)
    q, x1_hat, v, x2_hat, x3_hat = (np.ascontiguousarray(a) for a in layout.split(rec.states))
    q_ref = run.reference.q[:m]
    x_hat = np.empty((m, 3, layout.nv))
    x_hat[:, 0] = x1_hat if plant.is_euclidean else [plant.difference(neutral, x) for x in x1_hat]
    x_hat[:, 1], x_hat[:, 2] = x2_hat, x3_hat
    if plant.is_euclidean:
        position, position_ref = q - neutral, q_ref - neutral
    else:
        position = np.array([plant.difference(neutral, qk) for qk in q])
        position_ref = np.array([plant.difference(neutral, qk) for qk in q_ref])
    s1, s2 = run.funnel.s1, run.funnel.s2
    arrays = {
        "t": run.times[:m], "q": q, "v": v, "position": position, "position_ref": position_ref,
        "q_ref": q_ref.copy(), "v_ref": run.reference.v[:m].copy(), "e": rec.e, "z": rec.z,
        "u": rec.u, "tau": rec.tau, "x_hat": x_hat, "disturbance": rec.disturbance,
        "disturbance_estimate": rec.disturbance_estimate, "mu": rec.mu,
        "lower": -s1 * rec.mu, "upper": s2 * rec.mu,
        "outside": ~rec.inside, "saturated": rec.saturated,
        "residual": rec.residual, "diagnosis_kind": rec.diagnosis_kind,
        "alpha_hat": rec.alpha_hat, "bias_hat": rec.bias_hat,
    }
    t = arrays["t"]
    funnel = controller.funnel
    metadata = {
        "plant_mass": plant.total_mass, "controller_model_mass": ctrl_model.total_mass,
        "controller_model": ctrl_model.name, "duration": scenario.duration,
        "plant": _plant_settings(plant),
        "recovery": controller.recovery.as_dict(),
        "observer": "sampled" if run.switches.sampled_observer else "continuous",
        "funnel": {"mu0": funnel.mu0, "mu_inf": funnel.mu_inf, "decay": funnel.decay,
                   "sigma_lower": s1.tolist(), "sigma_upper": s2.tolist()},
        "funnel_resets": [{"t": float(t[k]),
                           "joints": [run.names[j] for j in np.flatnonzero(~rec.inside[k])],
                           "mu0": [float(rec.mu[k, j]) for j in np.flatnonzero(~rec.inside[k])]}
                          for k in np.flatnonzero(rec.funnel_events & FUNNEL_EXIT)],
        "funnel_restored": [float(t[k]) for k in np.flatnonzero(rec.funnel_events
                                                                  & FUNNEL_RESTORED)],
        "observer_resets": [float(t[k]) for k in np.flatnonzero(rec.observer_reset)],
        "diagnosis": [e.as_dict() for e in diagnosis_events(t, run.names, rec.diagnosis_kind,
                                                            rec.alpha_hat, rec.bias_hat)],
    }
    if divergence is not None:
        metadata["divergence"] = {"t": divergence.time, "joint": divergence.joint,
                                  "quantity": divergence.quantity, "message": str(divergence),
                                  "stopped_by": ("law" if isinstance(divergence, ControllerFailed)
                                                 else "divergence")}
    exits = cast(np.ndarray, rec.inside.all(axis=0))   # per joint (nv,)
    if not exits.all():
        logger.info("%s left the funnel on joints %s", controller.name,
                    [nm for nm, ok in zip(run.names, exits) if not ok])
    result = SimResult(arrays=arrays, robot=plant.name, controller=controller.name,
                       joint_names=run.names, dt=run.dt, integrator=run.scheme.name,
                       metadata=metadata)
    cause = degenerate_cause(result, scenario.faults, joint_ranges(ctrl_model))
    if cause:        # finished, but no evidence about the controller (sim/degenerate.py)
        metadata["degenerate"] = cause
    return result


def _engine_models(engine: str, plant, ctrl_model, law_type: type, dt: float):
    """(skeleton, plant model, controller model) for the chosen engine.

    "compiled": the compiled skeleton with the models as NativeKernels; "python": the
    skeleton's source with the models as themselves; "auto": compiled when the models allow it
    and the kernel builds, else Python (logged).
    """
    if engine not in ENGINES:
        raise InvalidParameter(f"unknown engine '{engine}'; choose one of {', '.join(ENGINES)}.")
    if engine == "python":
        return run_steps, plant, ctrl_model
    if engine == "auto" and not is_compiled(law_type):
        logger.info("the %s law is plain Python: it runs in the Python engine", law_type.__name__)
        return run_steps, plant, ctrl_model
    if not _compilable(plant) or not _compilable(ctrl_model):
        if engine == "compiled":
            raise NativeKernelUnavailable(
                f"the compiled engine runs Pinocchio, closed-form and MuJoCo models only; "
                f"{type(plant).__name__} runs with engine='python' (or 'auto').")
        logger.info("%s runs in the Python engine (the skeleton's source, same rules)",
                    type(plant).__name__)
        return run_steps, plant, ctrl_model
    try:
        from ftc_pin.sim.model_kernels import native_kernel
        from ftc_pin.sim.steps import compiled_engine

        plant_k: tuple
        if _is_mujoco(plant):
            from ftc_pin.sim.model_kernels import mujoco_kernel

            plant_k, plant_owner = mujoco_kernel(plant, dt)
        else:
            plant_k, plant_owner = native_kernel(plant)
        ctrl_k, ctrl_owner = ((plant_k, plant_owner) if ctrl_model is plant
                              else native_kernel(ctrl_model))
    except (NativeKernelUnavailable, ImportError) as exc:
        if engine == "compiled":
            if isinstance(exc, ImportError):
                raise NativeKernelUnavailable(f"the compiled loop needs numba: {exc}") from exc
            raise
        logger.warning("running the Python loop (about 10x slower): %s", exc)
        return run_steps, plant, ctrl_model

    compiled = compiled_engine(law_type)

    def runner(*args, _owners=(plant_owner, ctrl_owner)):
        return compiled(*args)      # the owners keep the shim's models alive
    return runner, plant_k, ctrl_k


def _plant_settings(plant) -> dict:
    """Which plant ran, for the result's metadata (a second engine says its own settings)."""
    settings = getattr(plant, "settings", None)
    if callable(settings):
        return settings()
    return {"engine": "pinocchio" if hasattr(plant, "model") else "closed form"}


def _compilable(model) -> bool:
    """A model the compiled engine's kernels run: Pinocchio (the shim), Appendix A, MuJoCo."""
    from ftc_pin.model.robot_model import RobotModel
    from ftc_pin.model.two_link import TwoLinkPointMass

    return isinstance(model, (RobotModel, TwoLinkPointMass)) or _is_mujoco(model)


def _is_mujoco(model) -> bool:
    from ftc_pin.plant.mujoco_plant import MujocoPlant

    return isinstance(model, MujocoPlant)


def _fail(run: RunInputs, rec: Records, k: int, status: int, y_next) -> None:
    """Raise the error of a failed step k (both engines; the message is the same in each).

    ``y_next``: the state the step produced (the skeleton leaves it in its flat state).
    """
    layout = run.layout
    rec.done = k - 1 if status == BAD_TORQUE else k
    q, _, v, _, _ = layout.split(rec.states[k])
    if status == BAD_TORQUE:
        _diverged(run.times[k], run.names, rec.u[k],
                  f"the {run.controller.name} law's commanded torque u", q, v)
    t_next = run.times[k + 1]
    if not math.isfinite(y_next.sum()):
        label, values = next((lab, y_next[sl]) for lab, sl in layout.parts()
                             if not np.all(np.isfinite(y_next[sl])))
        _diverged(t_next, run.names, values[:layout.nv], label, q, v)
    v_next = y_next[layout.v]
    j = int(np.argmax(np.abs(v_next)))
    raise SimulationDiverged(float(t_next), run.names[j],
                             f"speed (max_velocity={run.environment.max_velocity} rad/s)", _state(q, v),
                             problem=f"reached {float(v_next[j]):.4g} rad/s")


def _state(q, v) -> dict:
    return {"q": np.array2string(np.asarray(q), precision=4),
            "v": np.array2string(np.asarray(v), precision=4)}


def _diverged(t, names, values, quantity, q, v):
    values = np.asarray(values)
    bad = np.flatnonzero(~np.isfinite(values))
    j = int(bad[0]) if bad.size else 0
    raise SimulationDiverged(float(t), names[j] if j < len(names) else "?", quantity,
                             _state(q, v))
