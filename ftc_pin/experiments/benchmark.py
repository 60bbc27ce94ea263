"""Speed of the simulation loop, measured against a bare Pinocchio computed-torque loop.

For each arm, in one process: the median wall time of a full FTBCESO run
(ESO and every disturbance of the scenario: the paper's for the 2-link arm,
the scaled default for the others; 30 s at 1 ms with ODE3 unless told), and of
a *baseline*: a computed-torque controller written as plainly as a user would,
on raw Pinocchio calls (``crba``, ``computeCoriolisMatrix``,
``computeGeneralizedGravity``, ``aba``), integrated with the same ODE3 at the
same step and recording q, v, τ. Printed: wall time, real-time factor, µs per
control step, FTBCESO / baseline ratio, and the recorded result's size.

FTBCESO is timed with the default engine (the compiled loop of
:mod:`ftc_pin.sim.steps`, where the model allows it) and, for reference,
with the readable Python loop (``engine="python"``); both give the same
trajectory. The closed-form 2-link arm runs Appendix A's compiled formulas in
the same loop.

``ur5_mujoco`` is the same UR5 run against the MuJoCo plant
(:class:`~ftc_pin.plant.mujoco_plant.MujocoPlant`, defaults: ``implicitfast``, parity settings),
and its baseline the same computed-torque law written as plainly on raw MuJoCo calls
(``mj_step1``, ``mj_fullM``, ``qfrc_bias``, ``mj_step2``, one ``implicitfast`` step
per millisecond): each plant's run is read against a bare loop of its own engine.

Run ``python benchmarks/run.py`` or ``ftc-pin bench`` (``--json`` ends with one
JSON line).
"""

from __future__ import annotations

import statistics
import time

import numpy as np
import pinocchio as pin

from ftc_pin.exceptions import InvalidParameter, NativeKernelUnavailable

ARMS = ("twolink_closed_form", "twolink", "ur5", "panda7", "ur5_mujoco")


def _arm(name):
    from ftc_pin.model.robot_model import RobotModel
    from ftc_pin.presets.arms import default_gains, default_scenario
    from ftc_pin.presets.paper import PAPER_GAINS, paper_robot
    from ftc_pin.sim.scenario import paper_scenario

    if name == "twolink_closed_form":
        robot = paper_robot(closed_form=True)
        return robot, paper_scenario(), PAPER_GAINS, paper_robot()
    if name == "twolink":
        robot = paper_robot()
        return robot, paper_scenario(), PAPER_GAINS, robot
    if name in ("ur5", "ur5_mujoco"):
        robot = RobotModel.from_example("ur5", load_visuals=False)
    elif name == "panda7":
        robot = RobotModel.from_example(
            "panda", load_visuals=False,
            locked_joints=("panda_finger_joint1", "panda_finger_joint2"))
    else:
        raise InvalidParameter(f"unknown benchmark arm '{name}'; choose one of "
                               + ", ".join(ARMS) + ".")
    scenario = default_scenario(robot)
    return robot, scenario, default_gains(robot, scenario), robot


def baseline_computed_torque(model: pin.Model, q0, v0, reference, duration: float, dt: float):
    """Computed torque τ = M(q)(q̈d + Kd ė + Kp e) + C v + G with ODE3, plain Pinocchio calls.

    Args:
        model: Pinocchio model (revolute/prismatic joints: q + dt·v is exact here).
        q0: initial configuration, shape (nq,).
        v0: initial velocity, shape (nv,).
        reference: SinusoidReference.
        duration: simulated time [s].
        dt: step [s].

    Returns:
        (q, v, tau) arrays over the n + 1 samples.
    """
    data = model.createData()
    n = int(round(duration / dt))
    nv = model.nv
    kp, kd = 100.0, 20.0
    qs = np.empty((n + 1, nv))
    vs = np.empty((n + 1, nv))
    taus = np.empty((n + 1, nv))
    ref = reference.sample_many(np.arange(n + 1) * dt, nv)
    q, v = np.array(q0, dtype=float), np.array(v0, dtype=float)
    for k in range(n + 1):
        qd, vd, ad = ref.offset[k], ref.velocity[k], ref.acceleration[k]
        M = pin.crba(model, data, q)
        C = pin.computeCoriolisMatrix(model, data, q, v)
        G = pin.computeGeneralizedGravity(model, data, q)
        tau = M @ (ad + kd * (vd - v) + kp * (qd - q)) + C @ v + G
        qs[k], vs[k], taus[k] = q, v, tau
        if k == n:
            break
        a1 = pin.aba(model, data, q, v, tau)
        q2, v2 = q + 0.5 * dt * v, v + 0.5 * dt * a1
        a2 = pin.aba(model, data, q2, v2, tau)
        q3, v3 = q + 0.75 * dt * v2, v + 0.75 * dt * a2
        a3 = pin.aba(model, data, q3, v3, tau)
        q = q + dt * (2 / 9 * v + 1 / 3 * v2 + 4 / 9 * v3)
        v = v + dt * (2 / 9 * a1 + 1 / 3 * a2 + 4 / 9 * a3)
    return qs, vs, taus


def baseline_mujoco_computed_torque(mj_model, q0, v0, reference, duration: float, dt: float):
    """The computed-torque law of :func:`baseline_computed_torque` on raw MuJoCo calls.

    Per step: ``mj_step1`` (positions, velocities, the mass matrix, ``qfrc_bias`` at the state),
    τ = M(q̈d + Kd ė + Kp e) + qfrc_bias into ``qfrc_applied``, ``mj_step2`` (one step of the
    model's integrator, ``dt`` = its timestep). Joints in MuJoCo's order (the UR5's equals
    Pinocchio's; hinge joints: qpos = q).

    Returns:
        (q, v, tau) arrays over the n + 1 samples.
    """
    import mujoco

    data = mujoco.MjData(mj_model)
    mj_model.opt.timestep = dt
    n = int(round(duration / dt))
    nv = mj_model.nv
    kp, kd = 100.0, 20.0
    qs, vs, taus = np.empty((n + 1, nv)), np.empty((n + 1, nv)), np.empty((n + 1, nv))
    ref = reference.sample_many(np.arange(n + 1) * dt, nv)
    data.qpos[:], data.qvel[:] = q0, v0
    M = np.zeros((nv, nv))
    for k in range(n + 1):
        mujoco.mj_step1(mj_model, data)
        mujoco.mj_fullM(mj_model, data, M)
        q, v = data.qpos, data.qvel
        tau = M @ (ref.acceleration[k] + kd * (ref.velocity[k] - v)
                   + kp * (ref.offset[k] - q)) + data.qfrc_bias
        qs[k], vs[k], taus[k] = q, v, tau
        if k == n:
            break
        data.qfrc_applied[:] = tau
        mujoco.mj_step2(mj_model, data)
    return qs, vs, taus


def bench_arm(name: str, *, repeats: int = 3, duration: float | None = None) -> dict:
    """Median timings of FTBCESO (both engines) and the baseline on one arm, same process.

    ``ftbceso_s`` is the compiled engine's (the Python loop's if the kernel
    cannot be built here); ``python_engine_s`` is the readable Python loop's.
    """
    import dataclasses

    from ftc_pin.sim.simulator import simulate

    robot, scenario, gains, baseline_robot = _arm(name)
    plant = None
    if name.endswith("_mujoco"):
        from ftc_pin.plant.mujoco_plant import MujocoPlant

        plant = MujocoPlant.from_robot(robot)
    if duration is not None:
        scenario = dataclasses.replace(scenario, duration=duration,
                                       metrics_window=(0.0, duration))
    controller = gains.controller("ftbceso", robot)
    warm = dataclasses.replace(scenario, duration=0.01)
    engine = "compiled"
    try:
        simulate(controller, warm, plant, engine="compiled")        # JIT / kernel warm-up
    except NativeKernelUnavailable:
        engine = "python"
    simulate(controller, warm, plant, engine="python")
    q0, v0 = scenario.initial_state(robot)
    times: dict[str, list[float]] = {"ftbceso": [], "python": [], "baseline": []}
    size_mb = 0.0
    for _ in range(repeats):
        start = time.perf_counter()
        result = simulate(controller, scenario, plant, engine=engine)
        times["ftbceso"].append(time.perf_counter() - start)
        size_mb = sum(a.nbytes for a in result.arrays.values()) / 1e6
        if engine == "compiled":
            start = time.perf_counter()
            simulate(controller, scenario, plant, engine="python")
            times["python"].append(time.perf_counter() - start)
        else:
            times["python"].append(times["ftbceso"][-1])
        start = time.perf_counter()
        if plant is None:
            baseline_computed_torque(baseline_robot.model, q0, v0, scenario.reference,
                                     scenario.duration, scenario.dt)
        else:
            baseline_mujoco_computed_torque(plant.model, q0, v0, scenario.reference,
                                            scenario.duration, scenario.dt)
        times["baseline"].append(time.perf_counter() - start)
    ft = statistics.median(times["ftbceso"])
    py = statistics.median(times["python"])
    base = statistics.median(times["baseline"])
    return {"nv": robot.nv, "plant": "pinocchio" if plant is None else "mujoco",
            "duration_s": scenario.duration, "dt": scenario.dt, "engine": engine,
            "ftbceso_s": ft, "baseline_s": base, "ratio": ft / base,
            "realtime_factor": scenario.duration / ft,
            "python_engine_s": py, "python_engine_ratio": py / base,
            "baseline_realtime_factor": scenario.duration / base,
            "us_per_step": ft / scenario.n_steps * 1e6,
            "baseline_us_per_step": base / scenario.n_steps * 1e6,
            "result_mb": size_mb, "repeats": repeats,
            "ftbceso_all_s": times["ftbceso"], "python_engine_all_s": times["python"],
            "baseline_all_s": times["baseline"]}


def run(arms=ARMS, *, repeats: int = 3, duration: float | None = None, stream=None) -> dict:
    """Benchmark every arm; prints a table to ``stream`` (if given); returns {"arms": {...}}."""
    out = {}
    if stream is not None:
        stream.write(f"{'arm':22s}{'nv':>3s}{'engine':>9s}{'FTBCESO [s]':>13s}{'x real time':>12s}"
                     f"{'us/step':>9s}{'baseline [s]':>14s}{'ratio':>7s}{'python loop [s]':>17s}"
                     f"{'its ratio':>10s}{'result MB':>11s}\n")
    for name in arms:
        r = bench_arm(name, repeats=repeats, duration=duration)
        out[name] = r
        if stream is not None:
            stream.write(f"{name:22s}{r['nv']:3d}{r['engine']:>9s}{r['ftbceso_s']:13.3f}"
                         f"{r['realtime_factor']:12.1f}{r['us_per_step']:9.1f}"
                         f"{r['baseline_s']:14.3f}{r['ratio']:7.2f}{r['python_engine_s']:17.3f}"
                         f"{r['python_engine_ratio']:10.2f}{r['result_mb']:11.1f}\n")
            stream.flush()
    return {"arms": out}



