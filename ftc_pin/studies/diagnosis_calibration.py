r"""Where the diagnoser's constants come from: the fault-free residual and deviation, per joint (issue 26).

The diagnoser (:mod:`ftc_pin.sim.diagnosis`) must raise no alarm on what the scenario does
without a fault — friction, the end-effector force, a payload the model lacks, the initial
error — so its threshold and its fit's noise are set from fault-free runs, measured here on a
**calibration seed** that is not the seed the campaigns report on (seed 1 against seed 0).

For each fault-free sample of the arm's default campaign (``fault_kinds=("none",)``: payload,
force, its onset and the initial error still sampled), FTBCESO's default-law run records the
residual innovation ρ (N·m); the deviation of each step is deconvolved from it as the diagnoser
does, δ_k = ρ_k + (ρ_{k+1} − ρ_k)/(K_O dt). Per joint, after ``settle``, in fractions of the
joint's u_m: the standard deviation and the 99th percentile of |δ| (what the fit's noise
``fit_noise`` must cover) and the largest |ρ| (what the threshold's constant part ``floor``
must stay above: its margin is floor / max|ρ|).

``python examples/diagnosis_calibration.py`` writes the table.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ftc_pin.sim.diagnosis import DEFAULT_DIAGNOSIS, DiagnosisSettings, deconvolve


@dataclass(frozen=True)
class JointNoise:
    """One joint's fault-free figures over a set of runs (fractions of u_m; maxima over runs).

    Attributes:
        arm: the arm's name.
        joint: the joint's name.
        limit: u_m [N·m].
        deviation_std: the largest per-run standard deviation of δ / u_m.
        deviation_p99: the largest per-run 99th percentile of |δ| / u_m.
        residual_max: the largest |ρ| / u_m.
        runs: fault-free runs measured.
    """

    arm: str
    joint: str
    limit: float
    deviation_std: float
    deviation_p99: float
    residual_max: float
    runs: int


def deconvolved_deviation(residual: np.ndarray, k_o: float, dt: float) -> np.ndarray:
    """The residual's input, step by step, shape (T−1, nv) (:func:`~ftc_pin.sim.diagnosis.deconvolve`)."""
    residual = np.ascontiguousarray(residual, dtype=float)
    return deconvolve(residual[:-1], residual[1:], k_o * dt)


def fault_free_noise(source, runs: int = 20, seed: int = 1,
                     settings: DiagnosisSettings = DEFAULT_DIAGNOSIS,
                     duration: float | None = None) -> list[JointNoise]:
    """:class:`JointNoise` per joint over ``runs`` fault-free samples of seed ``seed``.

    ``source`` is a :class:`~ftc_pin.campaign.RobotSource`; FTBCESO, the default law, the arm's
    default campaign without faults (module docstring).
    """
    import dataclasses

    from ftc_pin.campaign import Campaign, CampaignSpec
    from ftc_pin.sim.simulator import simulate

    campaign = Campaign.create(source, runs=runs, seed=seed, controllers=("ftbceso",),
                               spec=CampaignSpec(fault_kinds=("none",)))
    robot = source.load()
    nv = robot.nv
    std, p99, rmax = np.zeros(nv), np.zeros(nv), np.zeros(nv)
    limits = np.zeros(nv)
    for sid in range(runs):
        sample = campaign.sample(sid)
        scenario = campaign.scenario_for(sample, robot)
        if duration is not None:
            scenario = dataclasses.replace(scenario, duration=float(duration))
        plant = campaign.robot.plant(sample.payload_kg, None)
        result = simulate(campaign.gains.controller("ftbceso", robot), scenario,
                          None if plant is robot else plant, diagnosis=settings)
        limits = scenario.saturation.resolve(robot)
        late = result.t >= settings.settle
        delta = deconvolved_deviation(result.residual, settings.observer_gain,
                                      scenario.dt)[late[:-1]]
        std = np.maximum(std, delta.std(axis=0) / limits)
        p99 = np.maximum(p99, np.percentile(np.abs(delta), 99, axis=0) / limits)
        rmax = np.maximum(rmax, np.abs(result.residual[late]).max(axis=0) / limits)
    return [JointNoise(robot.name, name, float(limits[j]), float(std[j]), float(p99[j]),
                       float(rmax[j]), runs) for j, name in enumerate(robot.joint_names)]


def noise_markdown(rows: list[JointNoise],
                   settings: DiagnosisSettings = DEFAULT_DIAGNOSIS) -> str:
    """One table: per joint the fault-free figures against the constants they set."""
    lines = [f"Diagnoser constants: fit_noise = {settings.fit_noise:g} u_m, "
             f"floor = {settings.floor:g} u_m.", "",
             "| arm | joint | u_m [N·m] | std δ / u_m | p99 abs δ / u_m | max abs ρ / u_m "
             "| fit_noise / std δ | floor / max abs ρ |",
             "|---|---|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r.arm} | {r.joint} | {r.limit:g} | {r.deviation_std:.1e} | "
                     f"{r.deviation_p99:.1e} | {r.residual_max:.1e} | "
                     f"{settings.fit_noise / max(r.deviation_std, 1e-300):.1f} | "
                     f"{settings.floor / max(r.residual_max, 1e-300):.1f} |")
    return "\n".join(lines) + "\n"


__all__ = ["JointNoise", "deconvolved_deviation", "fault_free_noise", "noise_markdown"]
