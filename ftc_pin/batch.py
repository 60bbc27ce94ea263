"""Lockstep batches: B closed-loop runs of the same arm advanced together, step by step.

:func:`simulate_batch` runs many (controller, scenario, plant) triples that share
the controller's arm, the step, the duration and the integrator as *one* loop:
at every step each Pinocchio algorithm is called once for the whole batch
(``pinocchio.rneaInParallel`` / ``pinocchio.abaInParallel`` on a
``pinocchio.ModelPool``, column-major (nq, B) arrays), and every per-joint
computation is one compiled loop over the runs. It integrates exactly what
:func:`~ftc_pin.simulator.simulate` integrates (see that module's docstring),
run by run:

* **control law**: the compiled :func:`~ftc_pin.controllers.backstepping_law`
  of each run's controller, called per run with its own packed gains, funnel
  and ESO switch. Its model-dependent part G + C(q, v) α1 + M a* (a* = α̇1 − x̂3
  with the ESO, α̇1 without, (33)/(45)) is evaluated by RNEA instead of forming
  M and C: with the Christoffel-consistent C of Pinocchio, C(q, v) w is a
  symmetric bilinear form B(v, w), so
  ``G + C α1 + M a* = rnea(q, 0, a*) + ¼ [rnea(q, v + α1, 0) − rnea(q, v − α1, 0)]``
  (three RNEA columns per run instead of crba + computeCoriolisMatrix; exact up
  to rounding, checked by the tests against ``simulate``);
* **actuators**: saturation, loss of effectiveness and bias (12)–(13) and the
  lock-in-place / float / hard-over overrides with lock-in-place memory, per
  run, in the fault order of :class:`~ftc_pin.actuators.Actuators`;
* **plant and ESO**: friction (51) by the compiled ``disturbances.net_torque``;
  the end-effector force's Jᵀ F (50) by RNEA on a *force probe* (the plant's
  tree with one unit point mass at the end-effector frame and gravity −e_axis:
  its generalised gravity is J_eeᵀ e_axis); the plant's ABA per distinct plant
  model (payload mismatch); the ESO (19) by ABA on the controller's model and
  the observer's compiled ``_stack``; the same explicit Runge–Kutta tableau
  with the same operation order as :func:`~ftc_pin.integrators.rk_step`.

Runs are independent columns: a run that diverges (non-finite value, or a
speed above ``Scenario.max_velocity``) is frozen at its last finite state and
reported with the same :class:`~ftc_pin.exceptions.SimulationDiverged` that
``simulate`` would raise; a run whose set-up fails (e.g. Remark 2) is reported
with its error. Neither affects the other columns.

**Fast and exact modes.** The default (fast) mode above agrees with
``simulate`` up to rounding: Pinocchio's parallel ABA uses the WORLD convention
(``simulate`` calls ``aba`` with LOCAL), and RNEA replaces crba /
computeCoriolisMatrix / computeFrameJacobian, so the model terms differ in the
last bits. BC and BCESO then match ``simulate`` to ~1e-13 over seconds; FTBCESO's
|e2|^β term is not Lipschitz at e2 = 0, and the discrete loop amplifies such
differences (a one-ulp change of ``simulate``'s own initial state moves its
trajectory just as much), so its metrics agree to ~1e-8 relative, not bit for
bit. ``exact=True`` evaluates the model terms run by run with the very calls of
``simulate`` (crba, computeCoriolisMatrix, computeGeneralizedGravity,
computeFrameJacobian, aba) — still one lockstep loop with the compiled law,
actuators, ESO and Runge–Kutta kernels — and reproduces ``simulate`` bit for
bit (states, u, τ, x̂), at roughly 1/4 of the fast mode's speed.

Either way a run's numbers do not depend on the other runs of its batch
(columns are computed independently), so any batching gives the same rows.

Metrics (:class:`~ftc_pin.metrics.RunMetrics`) are accumulated while running,
with the definitions of :func:`~ftc_pin.metrics.run_metrics`; ``record=True``
also returns each run's full :class:`~ftc_pin.result.SimResult` (same keys as
``simulate``) and computes the metrics from it.

Arms with continuous joints (nq ≠ nv) are supported; their configuration
updates (``integrate`` / ``difference``) run per run in Python, which is
slower than the compiled path of Euclidean arms.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Callable, NamedTuple, Sequence

import numpy as np
import pinocchio as pin

from .actuators import (Actuators, BiasFault, FloatFault, HardOver, LockInPlace,
                        LossOfEffectiveness)
from .batch_kernels import (actuate_kernel, advance_kernel, derivative_kernel,
                            eso_error_kernel, eso_inputs_kernel, force_kernel, law_kernel,
                            stage_kernel)
from .controllers import BacksteppingController
from .disturbances import generalized_force, lumped_disturbance
from .exceptions import FtcPinError, InvalidParameter, SimulationDiverged
from .integrators import tableau
from .metrics import RunMetrics, run_metrics
from .result import SimResult
from .scenario import Scenario

logger = logging.getLogger(__name__)

_TIME_TOL = 1e-9        # [s] as in actuators / disturbances
_WINDOW_TOL = 1e-9      # [s] as in SimResult.window_mask
_RAD2DEG = 180.0 / math.pi

# Fault codes of the compiled actuator model.
_NONE, _LOE, _BIAS, _LOCK, _FLOAT, _HARD = 0, 1, 2, 3, 4, 5
_FAULT_CODE = {LossOfEffectiveness: _LOE, BiasFault: _BIAS, LockInPlace: _LOCK,
               FloatFault: _FLOAT, HardOver: _HARD}

# Divergence codes recorded by the kernels.
_DIV_U, _DIV_STATE, _DIV_SPEED = 1, 2, 3
_STATE_LABELS = ("joint position q", "ESO estimate x̂1", "joint velocity v",
                 "ESO estimate x̂2", "ESO estimate x̂3")

# Accumulator columns.
_ISE, _IAE, _ISE_DEG, _IAE_DEG, _MAXE, _EPIS, _OUTS, _SATS, _EFFORT, _MAXTAU, _ESO2, _NWIN = \
    range(12)


class BatchRun(NamedTuple):
    """One run of a batch.

    Attributes:
        controller: BC, BCESO or FTBCESO (its model is the controller's arm).
        scenario: the run's scenario.
        plant: the simulated model (payload mismatch); None = the controller's model.
    """

    controller: BacksteppingController
    scenario: Scenario
    plant: object = None


@dataclass
class BatchOutcome:
    """What one run of a batch gave.

    Attributes:
        status: "ok", "diverged" or "error" (set-up failed, e.g. Remark 2).
        metrics: the run's :class:`~ftc_pin.metrics.RunMetrics`; for a diverged
            run the error indices (ise, iae, max_abs_error, control effort,
            torque, ESO error) are inf and the counts cover [0, diverged_at);
            None when status is "error".
        error: the SimulationDiverged (or set-up error) raised for this run, or None.
        diverged_at: time of divergence [s], or None.
        result: the full time series when run with ``record=True`` and "ok".
    """

    status: str
    metrics: RunMetrics | None = None
    error: FtcPinError | None = None
    diverged_at: float | None = None
    result: SimResult | None = None

    @property
    def diverged(self) -> bool:
        return self.status == "diverged"


def simulate_batch(runs: Sequence[BatchRun], *, exact: bool = False, record: bool = False,
                   check_initial_funnel: bool = True, threads: int = 1,
                   progress: Callable[[float], None] | None = None) -> list[BatchOutcome]:
    """Run ``runs`` in lockstep batches; one :class:`BatchOutcome` per run, in order.

    Runs that share the controller's model object, dt, duration and integrator
    advance together; other runs form further batches (run one after the other).

    Args:
        runs: :class:`BatchRun` items (or (controller, scenario[, plant]) tuples).
        exact: evaluate the model terms run by run with the very Pinocchio calls of
            ``simulate`` (crba, computeCoriolisMatrix, computeGeneralizedGravity,
            computeFrameJacobian, aba) instead of the parallel algorithms: the
            trajectories are then those of ``simulate``, bit for bit; slower
            (module docstring, "Fast and exact modes").
        record: also keep every run's full time series (memory: B × T × ~20 nv floats).
        check_initial_funnel: enforce Remark 2 per run (a failing run is an "error").
        threads: threads of each Pinocchio parallel call (1 = one core per process).
        progress: called with the fraction done (0..1) about 100 times per batch.

    Returns:
        list of :class:`BatchOutcome`, aligned with ``runs``.
    """
    runs = [r if isinstance(r, BatchRun) else BatchRun(*r) for r in runs]
    if threads < 1:
        raise InvalidParameter(f"threads must be >= 1, got {threads}.")
    groups: dict = {}
    for i, r in enumerate(runs):
        s = r.scenario
        key = (id(r.controller.model), s.n_steps, s.dt, tableau(s.integrator).name)
        groups.setdefault(key, []).append(i)
    out: list = [None] * len(runs)
    for idx in groups.values():
        group = _Lockstep([runs[i] for i in idx], exact=exact, record=record,
                          check_initial_funnel=check_initial_funnel, threads=threads)
        for i, outcome in zip(idx, group.run(progress)):
            out[i] = outcome
    return out


# --------------------------------------------------------------------- set-up


def force_probe(model, axis: int) -> pin.Model:
    """The plant's tree with one unit point mass at the end-effector frame and gravity −e_axis.

    Its generalised gravity rnea(q, 0, 0) is J_eeᵀ e_axis (J_ee: world-aligned
    linear Jacobian of the end-effector frame's origin), so Σ_a F_a · probe_a(q)
    is the Jᵀ F_ext of (50).
    """
    frame = model.model.frames[model._ee_id]
    probe = pin.Model(model.model)
    for i in range(probe.njoints):
        probe.inertias[i] = pin.Inertia.Zero()
    probe.inertias[frame.parentJoint] = pin.Inertia(1.0, np.array(frame.placement.translation),
                                                    np.zeros((3, 3)))
    g = np.zeros(3)
    g[axis] = -1.0
    probe.gravity = pin.Motion(g, np.zeros(3))
    return probe


class _Plant:
    """A distinct plant model of the batch: its pool, force probes and columns."""

    def __init__(self, model, threads: int):
        self.model = model
        self.pool = pin.ModelPool(model.model, threads)
        self.columns: list[int] = []
        self.probe_pools: dict[int, pin.ModelPool] = {}
        self.threads = threads

    def probe_pool(self, axis: int) -> pin.ModelPool:
        if axis not in self.probe_pools:
            self.probe_pools[axis] = pin.ModelPool(force_probe(self.model, axis), self.threads)
        return self.probe_pools[axis]


class _Lockstep:
    """One lockstep batch (same controller model, dt, steps and integrator)."""

    def __init__(self, runs: list[BatchRun], *, exact: bool, record: bool,
                 check_initial_funnel: bool, threads: int):
        self.exact = bool(exact)
        self.record = record
        self.threads = threads
        first = runs[0]
        self.ctrl_model = first.controller.model
        if not hasattr(self.ctrl_model, "model"):
            raise InvalidParameter(
                "simulate_batch needs Pinocchio models (RobotModel); got "
                f"{type(self.ctrl_model).__name__}. Use simulate() for the closed-form arm.")
        s0 = first.scenario
        self.dt = s0.dt
        self.n = s0.n_steps
        self.times = s0.times()
        self.scheme = tableau(s0.integrator)
        m = self.ctrl_model
        self.nq, self.nv = m.nq, m.nv
        self.euclid = bool(m.is_euclidean)
        self.names = list(m.joint_names)
        self.outcomes: list = [None] * len(runs)
        self.cols: list[int] = []           # run index of each batch column
        self.specs: list[dict] = []
        for i, run in enumerate(runs):
            try:
                self.specs.append(self._setup(run, check_initial_funnel))
                self.cols.append(i)
            except FtcPinError as exc:
                logger.info("batch run %d not started: %s", i, exc)
                self.outcomes[i] = BatchOutcome("error", error=exc)

    # ------------------------------------------------------------------ per run
    def _setup(self, run: BatchRun, check_initial_funnel: bool) -> dict:
        ctrl, scenario = run.controller, run.scenario
        plant = self.ctrl_model if run.plant is None else run.plant
        m = self.ctrl_model
        if not hasattr(plant, "model"):
            raise InvalidParameter(
                f"simulate_batch needs Pinocchio plants (RobotModel); got {type(plant).__name__}.")
        if plant.nv != m.nv or plant.nq != m.nq:
            raise InvalidParameter(
                f"plant (nq={plant.nq}, nv={plant.nv}) and controller model "
                f"(nq={m.nq}, nv={m.nv}) must have the same joints.")
        nv = self.nv
        actuators = Actuators(scenario.saturation.resolve(plant), scenario.faults, self.names)
        friction = scenario.friction
        fv, fc = friction.coefficients(nv) if friction is not None else (np.zeros(nv),
                                                                        np.zeros(nv))
        q0, v0 = scenario.initial_state(plant)
        x1h, x2h, x3h = ctrl.observer.initial_state(q0, v0)
        reference = scenario.reference
        centre = reference.centre_for(m)
        if check_initial_funnel:
            ref0 = reference.sample(0.0, nv)
            qd0 = m.integrate(centre, ref0.offset)
            ctrl.funnel.check_initial_error(m.difference(qd0, q0), self.names)
        t0, t1 = scenario.metrics_window
        t = self.times
        if t0 >= t1 or t0 > t[-1] + 1e-9:
            raise InvalidParameter(f"metrics window ({t0}, {t1}) does not overlap the run "
                                   f"(0, {t[-1]}).")
        inside = np.flatnonzero((t >= t0 - _WINDOW_TOL) & (t <= t1 + _WINDOW_TOL))
        faults = []
        for f, idx in actuators._index:
            code = _FAULT_CODE[type(f)]
            mask = np.zeros(nv, dtype=bool)
            value = np.zeros(nv)
            mask[idx] = True
            if code == _LOE:
                value[idx] = f.effectiveness
            elif code == _BIAS:
                value[idx] = np.broadcast_to(f.bias, (idx.size,))
            elif code == _HARD:
                value[idx] = f.direction
            faults.append((code, f.onset, f.end, f.inclusive, mask, value))
        force = scenario.external_force
        return dict(
            controller=ctrl, scenario=scenario, plant=plant, limits=actuators.limits,
            fv=fv, fc=fc, y0=np.concatenate([q0, x1h, v0, x2h, x3h]), reference=reference,
            centre=centre, window=(t0, t1), k_window=(int(inside[0]), int(inside[-1])),
            faults=faults,
            force=None if force is None else (np.array(force.force), force.onset, force.end))

    # ------------------------------------------------------------------ arrays
    def _pack(self):
        # columns grouped by plant model (first appearance order), so that every
        # plant's columns are one contiguous slice: no copies around its ABA calls
        first: dict = {}
        for s in self.specs:
            first.setdefault(id(s["plant"]), len(first))
        order = sorted(range(len(self.specs)), key=lambda b: first[id(self.specs[b]["plant"])])
        self.specs = [self.specs[b] for b in order]
        self.cols = [self.cols[b] for b in order]
        specs = self.specs
        B = len(specs)
        nq, nv = self.nq, self.nv
        self.B = B
        self.y = np.ascontiguousarray(np.array([s["y0"] for s in specs]))
        self.S = self.y.shape[1]
        self.jp = np.ascontiguousarray(np.array([s["controller"]._joint_params for s in specs]))
        self.cs = np.ascontiguousarray(np.array([s["controller"]._constants for s in specs]))
        self.fun = np.array([[s["controller"].funnel.mu0, s["controller"].funnel.mu_inf,
                              s["controller"].funnel.decay] for s in specs])
        obs = [s["controller"].observer for s in specs]
        self.sig = np.ascontiguousarray(np.array([[o.sigma1, o.sigma2, o.sigma3] for o in obs]))
        self.lim = np.array([s["limits"] for s in specs])
        self.fric = np.ascontiguousarray(np.array([[s["fv"], s["fc"]] for s in specs]))
        self.kwin = np.array([s["k_window"] for s in specs], dtype=np.int64)
        self.vmax = np.array([float(s["scenario"].max_velocity) for s in specs])
        # references: one table per distinct reference object
        refs: dict = {}
        self.refidx = np.empty(B, dtype=np.int64)
        tables = []
        m = self.ctrl_model
        for b, s in enumerate(specs):
            key = (id(s["reference"]), s["centre"].tobytes())
            if key not in refs:
                refs[key] = len(tables)
                ref_all = s["reference"].sample_many(self.times, nv)
                if m.is_euclidean:
                    q_ref_all = s["centre"] + ref_all.offset
                else:
                    q_ref_all = np.array([m.integrate(s["centre"], d) for d in ref_all.offset])
                tables.append((q_ref_all, ref_all))
            self.refidx[b] = refs[key]
        self.ref_tables = tables
        self.qref = np.ascontiguousarray(np.array([t[0] for t in tables]))
        self.refv = np.ascontiguousarray(np.array([t[1].velocity for t in tables]))
        self.refa = np.ascontiguousarray(np.array([t[1].acceleration for t in tables]))
        # faults
        F = max([len(s["faults"]) for s in specs] + [1])
        self.fk = np.zeros((B, F), dtype=np.int64)
        self.fon = np.zeros((B, F))
        self.fend = np.zeros((B, F))
        self.finc = np.zeros((B, F), dtype=np.bool_)
        self.fmask = np.zeros((B, F, nv), dtype=np.bool_)
        self.fval = np.zeros((B, F, nv))
        for b, s in enumerate(specs):
            for j, (code, on, end, inc, mask, value) in enumerate(s["faults"]):
                self.fk[b, j], self.fon[b, j], self.fend[b, j], self.finc[b, j] = code, on, end, inc
                self.fmask[b, j], self.fval[b, j] = mask, value
        self.locked = np.zeros((B, F, nv))
        self.lockflag = np.zeros((B, F), dtype=np.bool_)
        self.prev_tau = np.zeros((B, nv))
        # external force
        self.has_force = np.array([s["force"] is not None for s in specs])
        self.fvec = np.zeros((B, 3))
        self.fwin = np.zeros((B, 2))
        for b, s in enumerate(specs):
            if s["force"] is not None:
                self.fvec[b], self.fwin[b] = s["force"][0], (s["force"][1], s["force"][2])
        self.fact = np.zeros(B, dtype=np.bool_)
        # plants
        plants: dict = {}
        for b, s in enumerate(specs):
            p = plants.setdefault(id(s["plant"]), _Plant(s["plant"], self.threads))
            p.columns.append(b)
        self.plants = list(plants.values())
        for p in self.plants:
            p.cols = slice(p.columns[0], p.columns[-1] + 1)
            used = np.flatnonzero(np.any(self.fvec[p.cols] != 0.0, axis=0) &
                                  np.any(self.has_force[p.cols]))
            p.axes = [int(a) for a in used]
            p.zero = np.zeros((len(p.columns), nv))
        self.ctrl_pool = pin.ModelPool(m.model, self.threads)
        # work buffers
        s_ = self.scheme
        self.A = np.zeros((len(s_.c), len(s_.c)))
        for i, ai in enumerate(s_.a):
            for j, aij in enumerate(ai):
                self.A[i, j] = aij
        self.bw = np.array(s_.b)
        self.cn = np.array(s_.c)
        self.ks = np.zeros((len(s_.c), B, 5 * nv))
        self.ys = np.zeros((B, self.S))
        self.incr = np.zeros((B, 5 * nv))
        self.e1 = np.zeros((B, nv))
        self.err = np.zeros((B, nv))
        self.fb = np.zeros((B, nv))
        self.zt = np.zeros((B, nv))
        self.alpha1 = np.zeros((B, nv))
        self.inside = np.ones((B, nv), dtype=np.bool_)
        self.u = np.zeros((B, nv))
        self.tau = np.zeros((B, nv))
        self.cq = np.zeros((3 * B, nq))
        self.cv = np.zeros((3 * B, nv))
        self.ca = np.zeros((3 * B, nv))
        self.cout = np.zeros((3 * B, nv))
        self.pq = np.zeros((B, nq))
        self.pv = np.zeros((B, nv))
        self.net = np.zeros((B, nv))
        self.pa = np.zeros((B, nv))
        self.eq = np.zeros((B, nq))
        self.ev = np.zeros((B, nv))
        self.en = np.zeros((B, nv))
        self.dq = np.zeros((B, nq))
        self.dv = np.zeros((B, nv))
        self.da = np.zeros((B, nv))
        self.dout = np.zeros((B, nv))
        self.probe = np.zeros((3, B, nv))
        self.zero_nv = np.zeros((B, nv))
        # model terms handed to the law: zero in the fast mode (added by RNEA), M, C, G in
        # the exact mode
        self.mm = np.zeros((B, nv, nv))
        self.cc = np.zeros((B, nv, nv))
        self.gg = np.zeros((B, nv))
        self.terms = [None] * B
        self.alive = np.ones(B, dtype=np.bool_)
        self.acc = np.zeros((B, 12))
        self.acc[:, _MAXE] = 0.0
        self.prev_out = np.zeros((B, nv), dtype=np.bool_)
        self.div = np.full((B, 4), -1, dtype=np.int64)   # code, step, state part, joint

    # -------------------------------------------------------------- main loop
    def run(self, progress=None) -> list[BatchOutcome]:
        if not self.specs:
            return self.outcomes
        self._pack()
        if self.record:
            self._rec_init()
        n = self.n
        dt = self.dt
        th = self.threads
        times = self.times
        report_every = max(1, n // 100)
        nstage = len(self.cn)
        for k in range(n + 1):
            t = float(times[k])
            # ---- control: law per run, model terms by one RNEA call for the batch
            if not self.euclid:
                self._manifold_e1(k)
            if self.exact:
                self._exact_terms()
            law_kernel(k, t, self.y, self.alive, self.nq, self.nv, self.euclid, self.exact,
                       self.e1, self.refidx, self.qref, self.refv, self.refa, self.jp, self.cs,
                       self.fun, self.mm, self.cc, self.gg, self.fb, self.zt, self.alpha1,
                       self.inside, self.cq, self.cv, self.ca)
            if not self.exact:
                pin.rneaInParallel(th, self.ctrl_pool, self.cq.T, self.cv.T, self.ca.T,
                                   self.cout.T)
            actuate_kernel(k, t, self.alive, self.nv, self.exact, self.fb, self.cout, self.u,
                           self.tau, self.e1, self.inside, self.lim, self.fk, self.fon,
                           self.fend, self.finc, self.fmask, self.fval, self.locked,
                           self.lockflag, self.prev_tau, self.kwin, self.acc, self.prev_out,
                           self.div)
            if self.record:
                self._rec_control(k)
            # ---- plant + ESO over the step (only the first stage at the last sample)
            last = k == n
            for i in range(1 if last else nstage):
                ts = t + self.cn[i] * dt
                forced = stage_kernel(i, ts, dt, self.y, self.ks, self.A, self.alive,
                                      self.euclid, self.nq, self.nv, self.tau, self.fric,
                                      self.ys, self.incr, self.pq, self.pv, self.net, self.eq,
                                      self.ev, self.err, self.has_force, self.fwin, self.fact)
                if not self.euclid:
                    self._manifold_stage(i, dt)
                if self.exact:
                    self._exact_plant_and_eso(ts)
                else:
                    self._plant_and_eso(th, forced > 0)
                derivative_kernel(i, self.alive, self.nq, self.nv, self.ys, self.pa,
                                  self.en, self.err, self.sig, self.ks)
                if i == 0:
                    if self.exact or self.record:
                        self._exact_disturbance(k)
                    else:
                        self._eso_error(k, th)
            if not last:
                advance_kernel(k, dt, self.y, self.ks, self.bw, self.alive, self.euclid,
                               self.nq, self.nv, self.vmax, self.incr, self.ys, self.div)
                if not self.euclid:
                    self._manifold_advance(k, dt)
            if progress is not None and (k % report_every == 0 or k == n):
                progress(k / n)
        return self._finish()

    def _plant_and_eso(self, th, force_on):
        """Jᵀ F (force probes), each plant's ABA (one call per distinct plant), the ESO's ABA."""
        if force_on:
            for p in self.plants:
                c = p.cols
                for a in p.axes:
                    pin.rneaInParallel(th, p.probe_pool(a), self.pq[c].T, p.zero.T, p.zero.T,
                                       self.probe[a, c].T)
            force_kernel(self.alive, self.fact, self.fvec, self.probe, self.net)
        for p in self.plants:
            c = p.cols
            pin.abaInParallel(th, p.pool, self.pq[c].T, self.pv[c].T, self.net[c].T,
                              self.pa[c].T)
        pin.abaInParallel(th, self.ctrl_pool, self.eq.T, self.ev.T, self.u.T, self.en.T)

    def _eso_error(self, k, th):
        """ESO estimate − true Δd at sample k: rnea(q, v, q̈ − x̂3) − u (one RNEA per run)."""
        nq, nv = self.nq, self.nv
        eso_inputs_kernel(self.alive, nq, nv, self.y, self.ks, self.dq, self.dv, self.da)
        pin.rneaInParallel(th, self.ctrl_pool, self.dq.T, self.dv.T, self.da.T, self.dout.T)
        eso_error_kernel(k, self.alive, self.dout, self.u, self.kwin, self.acc)

    # ------------------------------------------------- continuous joints (Python)
    def _manifold_e1(self, k):
        m, nq = self.ctrl_model, self.nq
        for b in range(self.B):
            if self.alive[b]:
                self.e1[b] = m.difference(self.qref[self.refidx[b], k], self.y[b, :nq])

    def _manifold_stage(self, i, h):
        nq, nv = self.nq, self.nv
        m = self.ctrl_model
        for b in range(self.B):
            if not self.alive[b]:
                continue
            plant = self.specs[b]["plant"]
            if i == 0:
                qs, x1s = self.y[b, :nq].copy(), self.y[b, nq:2 * nq].copy()
            else:
                qs = plant.integrate(self.y[b, :nq], h * self.incr[b, :nv])
                x1s = plant.integrate(self.y[b, nq:2 * nq], h * self.incr[b, nv:2 * nv])
            self.ys[b, :nq], self.ys[b, nq:2 * nq] = qs, x1s
            self.pq[b], self.eq[b] = qs, x1s
            self.err[b] = m.difference(x1s, qs)

    def _manifold_advance(self, k, h):
        nq, nv = self.nq, self.nv
        for b in range(self.B):
            if not self.alive[b]:
                continue
            plant = self.specs[b]["plant"]
            q = plant.integrate(self.y[b, :nq], h * self.incr[b, :nv])
            x1 = plant.integrate(self.y[b, nq:2 * nq], h * self.incr[b, nv:2 * nv])
            # the kernel checked the velocity parts and the increments of q, x̂1
            if not (math.isfinite(q.sum()) and math.isfinite(x1.sum())):
                self.alive[b] = False
                part = 0 if not math.isfinite(q.sum()) else 1
                bad = q if part == 0 else x1
                self.div[b] = (_DIV_STATE, k, part, int(np.flatnonzero(~np.isfinite(bad))[0]))
                continue
            self.y[b, :nq], self.y[b, nq:2 * nq] = q, x1

    # ------------------------------------------------------------------ record
    def _rec_init(self):
        n1, B, nq, nv = self.n + 1, self.B, self.nq, self.nv
        self.rec = {key: np.zeros((n1, B, nq)) for key in ("q",)}
        for key in ("v", "e", "z", "u", "tau", "disturbance", "disturbance_estimate"):
            self.rec[key] = np.zeros((n1, B, nv))
        self.rec["x_hat"] = np.zeros((n1, B, 3, nv))
        self.rec["outside"] = np.zeros((n1, B, nv), dtype=bool)

    def _rec_control(self, k):
        nq, nv = self.nq, self.nv
        r = self.rec
        r["q"][k] = self.y[:, :nq]
        r["v"][k] = self.y[:, 2 * nq:2 * nq + nv]
        r["e"][k] = self.e1
        r["z"][k] = self.zt
        r["u"][k] = self.u
        r["tau"][k] = self.tau
        if self.euclid:
            r["x_hat"][k, :, 0] = self.y[:, nq:2 * nq]
        else:
            for b, s in enumerate(self.specs):
                plant = s["plant"]
                r["x_hat"][k, b, 0] = plant.difference(plant.neutral(), self.y[b, nq:2 * nq])
        r["x_hat"][k, :, 1] = self.y[:, 2 * nq + nv:2 * nq + 2 * nv]
        r["x_hat"][k, :, 2] = self.y[:, 2 * nq + 2 * nv:]
        r["outside"][k] = ~self.inside

    def _exact_disturbance(self, k):
        """Δd and −M x̂3 with the nominal M, C, G at (q_k, v_k), as simulate() records them.

        In exact mode the terms are those of the control step; with ``record`` in
        the fast mode they are computed here (recording is for checks, not speed).
        """
        nq, nv = self.nq, self.nv
        m = self.ctrl_model
        kw = self.kwin
        for b in range(self.B):
            if not self.alive[b]:
                continue
            q, v = self.y[b, :nq], self.y[b, 2 * nq:2 * nq + nv]
            terms = self.terms[b] if self.exact else m._dynamics_terms(q, v)
            a_k = self.ks[0, b, 2 * nv:3 * nv]
            dist, est = np.empty(nv), np.empty(nv)
            lumped_disturbance(self.u[b], terms.mass_matrix, a_k, terms.coriolis_matrix, v,
                               terms.gravity, self.y[b, 2 * nq + 2 * nv:], dist, est)
            if self.record:
                self.rec["disturbance"][k, b] = dist
                self.rec["disturbance_estimate"][k, b] = est
            if kw[b, 0] <= k <= kw[b, 1]:
                self.acc[b, _ESO2] += float(np.sum(np.square(est - dist)))

    # ------------------------------------------------------------ exact mode
    def _exact_terms(self):
        """M, C, G of the controller's model per run, with simulate()'s Pinocchio calls."""
        nq, nv = self.nq, self.nv
        m = self.ctrl_model
        for b in range(self.B):
            if self.alive[b]:
                terms = m._dynamics_terms(self.y[b, :nq], self.y[b, 2 * nq:2 * nq + nv])
                self.terms[b] = terms
                self.mm[b], self.cc[b], self.gg[b] = terms

    def _exact_plant_and_eso(self, ts):
        """The plant's aba (with −Jᵀ F) and the ESO's aba per run, as simulate() calls them."""
        for b in range(self.B):
            if not self.alive[b]:
                continue
            s = self.specs[b]
            plant = s["plant"]
            q = self.pq[b].copy()
            net = self.net[b].copy()
            force = s["force"]
            if force is not None and force[1] - 1e-9 <= ts < force[2] - 1e-9:
                net = net - generalized_force(plant._ee_jacobian(q), force[0])
            self.pa[b] = plant._forward_dynamics(q, self.pv[b].copy(), net)
            self.en[b] = self.ctrl_model._forward_dynamics(self.eq[b].copy(), self.ev[b].copy(),
                                                           self.u[b].copy())

    def _result(self, b: int) -> SimResult:
        s = self.specs[b]
        ctrl, plant, funnel = s["controller"], s["plant"], s["controller"].funnel
        nv = self.nv
        times = self.times
        q_ref_all, ref_all = self.ref_tables[self.refidx[b]]
        rec = {key: np.array(val[:, b]) for key, val in self.rec.items()}
        rec["t"] = times
        rec["mu"] = funnel.mu(times)
        rec["lower"], rec["upper"] = funnel.bounds(times, nv)
        rec["q_ref"] = np.array(q_ref_all)
        neutral = plant.neutral()
        if plant.is_euclidean:
            rec["position"] = rec["q"] - neutral
            rec["position_ref"] = q_ref_all - neutral
        else:
            rec["position"] = np.array([plant.difference(neutral, qk) for qk in rec["q"]])
            rec["position_ref"] = np.array([plant.difference(neutral, qk) for qk in q_ref_all])
        rec["v_ref"] = np.array(ref_all.velocity)
        rec["saturated"] = np.abs(rec["u"]) > s["limits"]
        m = self.ctrl_model
        return SimResult(arrays=rec, robot=plant.name, controller=ctrl.name,
                         joint_names=list(self.names), dt=self.dt, integrator=self.scheme.name,
                         metadata={"plant_mass": plant.total_mass,
                                   "controller_model_mass": m.total_mass,
                                   "controller_model": m.name})

    # ------------------------------------------------------------------ results
    def _finish(self) -> list[BatchOutcome]:
        dt = self.dt
        for b, i in enumerate(self.cols):
            s = self.specs[b]
            a = self.acc[b]
            code, k, _, joint = (int(x) for x in self.div[b])
            if code < 0:
                if self.record:
                    result = self._result(b)
                    metrics = run_metrics(result, s["window"])
                else:
                    result = None
                    metrics = RunMetrics(
                        window=s["window"], ise=float(a[_ISE]), iae=float(a[_IAE]),
                        ise_deg=float(a[_ISE_DEG]), iae_deg=float(a[_IAE_DEG]),
                        max_abs_error=float(a[_MAXE]), funnel_violations=int(a[_EPIS]),
                        funnel_violation_samples=int(a[_OUTS]),
                        saturation_time=float(a[_SATS] * dt),
                        control_effort=float(a[_EFFORT] * dt), max_abs_torque=float(a[_MAXTAU]),
                        eso_rms_error=float(math.sqrt(a[_ESO2] / (a[_NWIN] * self.nv))))
                self.outcomes[i] = BatchOutcome("ok", metrics=metrics, result=result)
                continue
            error = self._divergence(b, code, k, joint)
            inf = math.inf
            metrics = RunMetrics(window=s["window"], ise=inf, iae=inf, ise_deg=inf, iae_deg=inf,
                                 max_abs_error=inf, funnel_violations=int(a[_EPIS]),
                                 funnel_violation_samples=int(a[_OUTS]),
                                 saturation_time=float(a[_SATS] * dt), control_effort=inf,
                                 max_abs_torque=inf, eso_rms_error=inf)
            self.outcomes[i] = BatchOutcome("diverged", metrics=metrics, error=error,
                                            diverged_at=error.time)
        return self.outcomes

    def _divergence(self, b, code, k, joint) -> SimulationDiverged:
        """The SimulationDiverged that simulate() raises for this run."""
        nq, nv = self.nq, self.nv
        y = self.y[b]
        state = {"q": np.array2string(y[:nq], precision=4),
                 "v": np.array2string(y[2 * nq:2 * nq + nv], precision=4)}
        name = self.names[joint] if 0 <= joint < len(self.names) else "?"
        if code == _DIV_U:
            return SimulationDiverged(float(self.times[k]), name, "commanded torque u", state)
        t = float(self.times[k + 1])
        if code == _DIV_STATE:
            return SimulationDiverged(t, name, _STATE_LABELS[int(self.div[b, 2])], state)
        return SimulationDiverged(t, name, f"speed above max_velocity="
                                  f"{self.specs[b]['scenario'].max_velocity} rad/s", state)


__all__ = ["BatchOutcome", "BatchRun", "force_probe", "simulate_batch"]
