"""The fixed-step simulator: plant + actuators + disturbances + ESO, controller held per step.

One step, two engines: the readable loop below (the reference) and its compiled twin
(:mod:`ftc_pin.sim.compiled_loop`), which call the same rules — the run-time funnel
(:func:`~ftc_pin.control.funnel.funnel_check`, :func:`~ftc_pin.control.funnel.funnel_mu`),
the law (:func:`~ftc_pin.control.controllers.backstepping_law`), the command stage
(:func:`~ftc_pin.control.controllers.command`), the actuators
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

from ftc_pin.control.controllers import BacksteppingController, command
from ftc_pin.control.funnel import FUNNEL_EXIT, FUNNEL_RESTORED, funnel_check
from ftc_pin.control.reference import ReferenceSample
from ftc_pin.exceptions import InvalidParameter, NativeKernelUnavailable, SimulationDiverged
from ftc_pin.model.protocol import ArmModel
from ftc_pin.plant.actuators import Actuators
from ftc_pin.plant.disturbances import (
    force_window,
    generalized_force,
    in_window,
    lumped_disturbance,
    net_torque,
)
from ftc_pin.sim.integrators import ButcherTableau, rk_step, stage_matrix, tableau
from ftc_pin.sim.layout import BAD_OBSERVER, BAD_TORQUE, OK, StateLayout, reset_observer, step_status
from ftc_pin.sim.result import SimResult
from ftc_pin.sim.scenario import Scenario

logger = logging.getLogger(__name__)

ENGINES = ("auto", "python", "compiled")


@dataclass(frozen=True)
class RunInputs:
    """Everything one run needs, prepared once for either engine (shapes per step k).

    Attributes:
        controller, plant, names, layout, scheme: the run's parts.
        times (n+1,) [s], dt [s]; q_ref (n+1, nq), v_ref, a_ref (n+1, nv): the reference.
        limits (nv,) [N·m]: the actuators' known limits; faults: the actuator table and
            memory of :func:`~ftc_pin.plant.actuators.actuate`; actuators: its owner.
        fv, fc (nv,): friction (51); force (3,) [N] and force_window: (50).
        observer_sigmas: (σ1, σ2, σ3) of the ESO (19).
        funnel_params, funnel_state: of :func:`~ftc_pin.control.funnel.funnel_check`
            (the state (3, nv) is updated in place during the run); funnel_sigmas: (σ1, σ2) (20).
        rk: (A, b, c) of the tableau; y0: the initial flat state.
        saturate_command, reset_diverged, reset_observer_on_exit: the step's switches.
        max_velocity: divergence threshold [rad/s].
    """

    controller: BacksteppingController
    plant: ArmModel
    names: list
    layout: StateLayout
    scheme: ButcherTableau
    times: np.ndarray
    dt: float
    q_ref: np.ndarray
    v_ref: np.ndarray
    a_ref: np.ndarray
    limits: np.ndarray
    actuators: Actuators
    faults: tuple
    fv: np.ndarray
    fc: np.ndarray
    force: np.ndarray
    force_window: np.ndarray
    observer_sigmas: tuple
    funnel_params: np.ndarray
    funnel_state: np.ndarray
    funnel_sigmas: tuple
    rk: tuple
    y0: np.ndarray
    saturate_command: bool
    reset_diverged: bool
    reset_observer_on_exit: bool
    max_velocity: float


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
        self.done = -1          # the last step whose row is complete

    def truncate(self, keep: int) -> None:
        """Keep rows 0..keep−1 (a diverged run)."""
        for name, value in vars(self).items():
            if isinstance(value, np.ndarray):
                setattr(self, name, value[:keep])


def simulate(controller: BacksteppingController, scenario: Scenario, plant=None, *,
             progress: Callable[[float], None] | None = None,
             check_initial_funnel: bool = True, engine: str = "auto",
             on_divergence: str = "raise") -> SimResult:
    """Run one closed-loop simulation.

    Args:
        controller: BC, BCESO or FTBCESO (see :class:`~ftc_pin.control.controllers.GainSet`);
            its :class:`~ftc_pin.control.recovery.Recovery` sets the step's switches.
        scenario: the :class:`~ftc_pin.sim.scenario.Scenario`.
        plant: the simulated robot; default: the controller's own model.
            Must have the same joints as the controller's model.
        progress: called with the fraction done (0..1) about 100 times.
        check_initial_funnel: enforce Remark 2 before running.
        engine: "python" runs the loop below, step by step in Python; "compiled"
            runs the same step compiled whole (:mod:`ftc_pin.sim.compiled_loop`:
            numba and Pinocchio's C++, the same trajectory bit for bit, 4-15x
            faster); "auto" (default) takes "compiled" when the model allows
            it and the kernel builds, else "python" (logged).
        on_divergence: "raise" (default) raises SimulationDiverged; "record"
            returns the result up to the last finite step, with
            :attr:`SimResult.divergence` saying when, where and why (a diverged
            controller is a result: campaigns and the CLI keep it).

    Returns:
        The :class:`~ftc_pin.sim.result.SimResult`.

    Raises:
        InitialErrorOutsideFunnel: e1(0) outside the funnel (Remark 2).
        SimulationDiverged: a non-finite value appeared (time, joint, last state), with
            ``on_divergence="raise"``.
        MissingEffortLimits, InvalidParameter, UnknownJoint: bad scenario for this arm.
        NativeKernelUnavailable: engine="compiled" and the kernel cannot run this model.
    """
    if on_divergence not in ("raise", "record"):
        raise InvalidParameter(f"on_divergence must be 'raise' or 'record', got {on_divergence!r}.")
    run = _prepare(controller, scenario, plant, check_initial_funnel)
    rec = Records(len(run.times) - 1, run.layout)
    native = _native_models(engine, run.plant, controller.model)
    divergence = None
    try:
        if native is not None:
            from ftc_pin.sim.compiled_loop import run_loop

            run_loop(native, run, rec, progress=progress,
                     on_failure=lambda k, status, y_next: _fail(run, rec, k, status, y_next))
        else:
            _python_loop(run, rec, progress)
    except SimulationDiverged as exc:
        if on_divergence == "raise" or rec.done < 0:
            raise
        divergence = exc
        rec.truncate(rec.done + 1)      # rows 0..done are complete: the result stops there
        logger.info("%s diverged at t = %.4g s: %s", controller.name, exc.time, exc)
    return _assemble(run, rec, scenario, divergence)


def _prepare(controller, scenario: Scenario, plant, check_initial_funnel: bool) -> RunInputs:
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
    scheme = tableau(scenario.integrator)
    times = scenario.times()
    reference = scenario.reference
    centre = reference.centre_for(ctrl_model)
    actuators = Actuators(scenario.saturation.resolve(plant), scenario.faults, names)
    friction = scenario.friction
    fv, fc = friction.coefficients(nv) if friction is not None else (np.zeros(nv), np.zeros(nv))
    force = scenario.external_force
    observer = controller.observer
    funnel = controller.funnel
    q, v = scenario.initial_state(plant)
    x1h, x2h, x3h = observer.initial_state(q, v)
    if check_initial_funnel:
        ref0 = reference.sample(0.0, nv)
        qd0 = ctrl_model.integrate(centre, ref0.offset)
        funnel.check_initial_error(ctrl_model.difference(qd0, q), names)
    # The reference is known in advance: sample it once, vectorised.
    ref_all = reference.sample_many(times, nv)
    if ctrl_model.is_euclidean:
        q_ref = centre + ref_all.offset
    else:
        q_ref = np.array([ctrl_model.integrate(centre, d) for d in ref_all.offset])
    actuators.prepare(times)
    recovery = controller.recovery
    return RunInputs(
        controller=controller, plant=plant, names=names, layout=layout, scheme=scheme,
        times=times, dt=scenario.dt, q_ref=np.ascontiguousarray(q_ref),
        v_ref=ref_all.velocity, a_ref=ref_all.acceleration, limits=actuators.limits,
        actuators=actuators, faults=actuators.kernel_table(), fv=fv, fc=fc,
        force=np.zeros(3) if force is None else np.asarray(force.force, dtype=float),
        force_window=force_window(force),
        observer_sigmas=(observer.sigma1, observer.sigma2, observer.sigma3),
        funnel_params=controller.funnel_params, funnel_state=funnel.initial_state(nv),
        funnel_sigmas=funnel.sigmas(nv),
        rk=(stage_matrix(scheme), np.array(scheme.b, dtype=float),
            np.array(scheme.c, dtype=float)),
        y0=layout.pack(q, x1h, v, x2h, x3h), saturate_command=recovery.saturate_command,
        reset_diverged=recovery.reset_diverged_observer,
        reset_observer_on_exit=recovery.reset_observer_on_exit,
        max_velocity=float(scenario.max_velocity))


def _python_loop(run: RunInputs, rec: Records, progress) -> None:
    """The readable loop: the reference the compiled engine is tested against."""
    controller, plant, layout = run.controller, run.plant, run.layout
    ctrl_model = controller.model
    nq, nv = layout.nq, layout.nv
    observer = controller.observer
    fparams, fstate = run.funnel_params, run.funnel_state
    s1, s2 = run.funnel_sigmas
    n = len(run.times) - 1
    report_every = max(1, n // 100)

    def f(ts, ys, u, tau):
        """The flat state's derivative: plant (11), (50)–(51) and ESO (19) driven by u."""
        qs, x1s, vs, x2s, x3s = layout.split(ys)
        net = np.empty(nv)
        net_torque(tau, vs, run.fv, run.fc, net)                         # τ − τ_F (51)
        if in_window(run.force_window, ts):
            net = net - generalized_force(plant._ee_jacobian(qs), run.force)  # − Jᵀ F_ext (50)
        a = plant._forward_dynamics(qs, vs, net)                         # plant (11)
        return observer.stacked_derivative(vs, a, qs, x1s, x2s, x3s, u)  # ESO (19)

    if plant.is_euclidean:
        def add(ys, k, h):
            return ys + h * k
    else:
        def add(ys, k, h):
            out = np.empty_like(ys)
            out[layout.q] = plant.integrate(ys[layout.q], h * k[:nv])
            out[layout.x1] = plant.integrate(ys[layout.x1], h * k[nv:2 * nv])
            out[2 * nq:] = ys[2 * nq:] + h * k[2 * nv:]
            return out

    y = run.y0.copy()
    mu_terms = np.empty((3, nv))        # μ, μ̇, μ̈ per joint of the run-time funnel
    for k in range(n + 1):
        t = run.times[k]
        q, _, v, _, x3h = layout.split(y)
        terms = ctrl_model._dynamics_terms(q, v)
        e1 = controller.tracking_error(q, run.q_ref[k])
        rec.funnel_events[k] = funnel_check(fparams, fstate, t, e1, s1, s2, rec.inside[k],
                                            mu_terms)
        if run.reset_observer_on_exit and not rec.inside[k].all():
            reset_observer(y, nq, nv)               # the views q … x3h see the new values
            rec.observer_reset[k] = True
        rec.mu[k] = mu_terms[0]
        # no offset: control() takes the configuration reference q_ref[k] itself
        ref = ReferenceSample(None, run.v_ref[k], run.a_ref[k])  # type: ignore[arg-type]
        out = controller.control(t, q, v, run.q_ref[k], ref, x3h, terms, mu_terms)
        rec.states[k], rec.e[k], rec.z[k] = y, out.e1, out.z
        if not math.isfinite(out.u.sum()):
            rec.u[k] = out.u
            _fail(run, rec, k, BAD_TORQUE, None)
        u = rec.u[k]
        command(out.u, run.limits, run.saturate_command, u, rec.saturated[k])
        tau = run.actuators.applied_torque_at(k, u)
        rec.tau[k] = tau
        if k < n:
            # u, tau bound now (B023); rk_step calls the stage function only within this step
            y_next, k1 = rk_step(lambda ts, ys, u=u, tau=tau: f(ts, ys, u, tau),
                                 t, y, run.dt, run.scheme, add)
        else:
            k1 = f(t, y, u, tau)
        lumped_disturbance(u, terms.mass_matrix, k1[2 * nv:3 * nv], terms.coriolis_matrix, v,
                           terms.gravity, x3h, rec.disturbance[k],
                           rec.disturbance_estimate[k])                  # q̈_k = k1's v̇
        rec.done = k
        if k < n:
            status = step_status(y_next, nq, nv, run.max_velocity)
            if status == BAD_OBSERVER and run.reset_diverged:
                reset_observer(y_next, nq, nv)
                rec.observer_reset[k + 1] = True
                status = step_status(y_next, nq, nv, run.max_velocity)
            if status != OK:
                _fail(run, rec, k, status, y_next)
            y = y_next
        if progress is not None and (k % report_every == 0 or k == n):
            progress(k / n)


def _assemble(run: RunInputs, rec: Records, scenario: Scenario, divergence) -> SimResult:
    """The SimResult of a finished (or diverged, truncated) run."""
    plant, layout, controller = run.plant, run.layout, run.controller
    ctrl_model = controller.model
    neutral = plant.neutral()
    m = len(rec.states)
    q, x1_hat, v, x2_hat, x3_hat = (np.ascontiguousarray(a) for a in layout.split(rec.states))
    q_ref = run.q_ref[:m]
    x_hat = np.empty((m, 3, layout.nv))
    x_hat[:, 0] = x1_hat if plant.is_euclidean else [plant.difference(neutral, x) for x in x1_hat]
    x_hat[:, 1], x_hat[:, 2] = x2_hat, x3_hat
    if plant.is_euclidean:
        position, position_ref = q - neutral, q_ref - neutral
    else:
        position = np.array([plant.difference(neutral, qk) for qk in q])
        position_ref = np.array([plant.difference(neutral, qk) for qk in q_ref])
    s1, s2 = run.funnel_sigmas
    arrays = {
        "t": run.times[:m], "q": q, "v": v, "position": position, "position_ref": position_ref,
        "q_ref": q_ref.copy(), "v_ref": run.v_ref[:m].copy(), "e": rec.e, "z": rec.z,
        "u": rec.u, "tau": rec.tau, "x_hat": x_hat, "disturbance": rec.disturbance,
        "disturbance_estimate": rec.disturbance_estimate, "mu": rec.mu,
        "lower": -s1 * rec.mu, "upper": s2 * rec.mu,
        "outside": ~rec.inside, "saturated": rec.saturated,
    }
    t = arrays["t"]
    funnel = controller.funnel
    metadata = {
        "plant_mass": plant.total_mass, "controller_model_mass": ctrl_model.total_mass,
        "controller_model": ctrl_model.name, "duration": scenario.duration,
        "recovery": controller.recovery.as_dict(),
        "funnel": {"mu0": funnel.mu0, "mu_inf": funnel.mu_inf, "decay": funnel.decay,
                   "sigma_lower": s1.tolist(), "sigma_upper": s2.tolist()},
        "funnel_resets": [{"t": float(t[k]),
                           "joints": [run.names[j] for j in np.flatnonzero(~rec.inside[k])],
                           "mu0": [float(rec.mu[k, j]) for j in np.flatnonzero(~rec.inside[k])]}
                          for k in np.flatnonzero(rec.funnel_events & FUNNEL_EXIT)],
        "funnel_restored": [float(t[k]) for k in np.flatnonzero(rec.funnel_events
                                                                  & FUNNEL_RESTORED)],
        "observer_resets": [float(t[k]) for k in np.flatnonzero(rec.observer_reset)],
    }
    if divergence is not None:
        metadata["divergence"] = {"t": divergence.time, "joint": divergence.joint,
                                  "quantity": divergence.quantity, "message": str(divergence)}
    exits = cast(np.ndarray, rec.inside.all(axis=0))   # per joint (nv,)
    if not exits.all():
        logger.info("%s left the funnel on joints %s", controller.name,
                    [nm for nm, ok in zip(run.names, exits) if not ok])
    return SimResult(arrays=arrays, robot=plant.name, controller=controller.name,
                     joint_names=run.names, dt=run.dt, integrator=run.scheme.name,
                     metadata=metadata)


def _native_models(engine: str, plant, ctrl_model):
    """(plant, controller) NativeModels for the compiled loop, or None for the Python loop."""
    if engine not in ENGINES:
        raise InvalidParameter(f"unknown engine '{engine}'; choose one of {', '.join(ENGINES)}.")
    if engine == "python":
        return None
    try:
        from ftc_pin.model.native_kernel import NativeModel, load_library
        from ftc_pin.model.two_link import TwoLinkPointMass
        from ftc_pin.sim.compiled_loop import ClosedForm

        load_library()   # the loop links against the shim whatever the model

        def build(model):
            return ClosedForm(model) if isinstance(model, TwoLinkPointMass) else NativeModel(model)

        native_plant = build(plant)
        return native_plant, (native_plant if ctrl_model is plant else build(ctrl_model))
    except (NativeKernelUnavailable, ImportError) as exc:
        if engine == "compiled":
            if isinstance(exc, ImportError):
                raise NativeKernelUnavailable(f"the compiled loop needs numba: {exc}") from exc
            raise
        logger.warning("running the Python loop (about 10x slower): %s", exc)
        return None


def _fail(run: RunInputs, rec: Records, k: int, status: int, y_next) -> None:
    """Raise the error of a failed step k (both engines; the message is the same in each)."""
    layout = run.layout
    rec.done = k - 1 if status == BAD_TORQUE else k
    q, _, v, _, _ = layout.split(rec.states[k])
    if status == BAD_TORQUE:
        _diverged(run.times[k], run.names, rec.u[k], "commanded torque u", q, v)
    t_next = run.times[k + 1]
    if not math.isfinite(y_next.sum()):
        label, values = next((lab, y_next[sl]) for lab, sl in layout.parts()
                             if not np.all(np.isfinite(y_next[sl])))
        _diverged(t_next, run.names, values[:layout.nv], label, q, v)
    v_next = y_next[layout.v]
    j = int(np.argmax(np.abs(v_next)))
    raise SimulationDiverged(float(t_next), run.names[j],
                             f"speed (max_velocity={run.max_velocity} rad/s)", _state(q, v),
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
