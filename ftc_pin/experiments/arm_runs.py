"""``ftc-pin simulate``: BC / BCESO / FTBCESO on any URDF arm, with the paper's stages scaled.

Writes the same artefacts as ``ftc-pin reproduce`` (``metrics.json``,
``<controller>.npz``, ``fig4.png`` … ``fig8.png``) into ``--out``, for every
controller: a controller that diverged is a result (its time series stop at the
divergence, its metrics.json entry says ``"status": "diverged"`` with the time
and cause and has null error indices, its curves end with an ✕). Every file is
written atomically under the output rule of :mod:`ftc_pin._outputs` (declared by
:func:`run_files`; a file ftc_pin did not write is never replaced).
"""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path

from ftc_pin._outputs import write_text, writing_into
from ftc_pin.control.ee_path import EndEffectorPath
from ftc_pin.control.gains import GainSet
from ftc_pin.control.recovery import Recovery
from ftc_pin.presets.arms import default_gains, default_scenario
from ftc_pin.sim.fault_metrics import lost_joints
from ftc_pin.sim.metrics import result_warnings, run_metrics
from ftc_pin.sim.scenario import Scenario
from ftc_pin.sim.simulator import simulate
from ftc_pin.sim.task_metrics import has_task_metrics, task_metrics

logger = logging.getLogger(__name__)


def run_arm(robot, *, controllers=("bc", "bceso", "ftbceso"), scenario: Scenario | None = None,
            gains: GainSet | None = None, plant=None, progress=None,
            engine: str = "auto", recovery: Recovery | None = None) -> dict:
    """Run the chosen controllers on ``robot`` (the controller's model).

    Args:
        robot: the nominal model (RobotModel or TwoLinkPointMass).
        controllers: any of "bc", "bceso", "ftbceso".
        scenario: default :func:`~ftc_pin.presets.arms.default_scenario`.
        gains: default :func:`~ftc_pin.presets.arms.default_gains` (inertia-normalised rule).
        plant: the simulated model (e.g. :func:`~ftc_pin.model.payload.with_payload`); default robot.
        progress: callable(controller, fraction) or None.
        engine: the simulator's engine (see :func:`~ftc_pin.sim.simulator.simulate`).
        recovery: the fault-recovery mechanisms (default all on; ``Recovery.strict()``: the
            paper's literal law).

    Returns:
        {"scenario": ..., "gains": ..., "results": {kind: SimResult}}. A controller that
        diverged is a result too (its SimResult stops at the divergence and says why).
    """
    scenario = default_scenario(robot) if scenario is None else scenario
    gains = default_gains(robot, scenario) if gains is None else gains
    results = {}
    for kind in controllers:
        cb = None if progress is None else (lambda x, kind=kind: progress(kind, x))
        results[kind] = simulate(gains.controller(kind, robot, recovery=recovery), scenario,
                                 plant=plant, progress=cb, engine=engine,
                                 on_divergence="record")
    return {"scenario": scenario, "gains": gains, "results": results}


#: The figures of a run folder, and the files its snapshots add.
RUN_FIGURES = ("fig4.png", "fig5.png", "fig6.png", "fig7.png", "fig8.png")
SNAPSHOT_FILES = ("replay.html", "snapshots.png")
SNAPSHOT_PATTERNS = ("snapshots/*.png",)


def run_files(controllers, *, figures: bool = True, snapshots: bool = False):
    """(names, patterns) of the files a run folder of ``controllers`` holds (``simulate``)."""
    names = ("metrics.json", *(f"{k}.npz" for k in controllers),
             *(RUN_FIGURES if figures else ()), *(SNAPSHOT_FILES if snapshots else ()))
    return names, (SNAPSHOT_PATTERNS if snapshots else ())


def write_outputs(run: dict, robot, out_dir, *, plant=None, figures=True, extra=None) -> dict:
    """Write metrics.json, the npz files and figures into ``out_dir`` (each file atomically).

    Called by a command, the command's declared :class:`~ftc_pin._outputs.OutputFolder`
    applies; called directly, the folder's own earlier files of a run are replaced and
    no other file is touched.
    """
    from ftc_pin.model.units import units_of
    from ftc_pin.sim.plots import write_paper_figures

    out = Path(out_dir)
    units = units_of(robot)
    scenario, gains, results = run["scenario"], run["gains"], run["results"]
    plant_settings = next(iter(results.values())).metadata.get("plant") or {}
    summary = {
        "robot": robot.name,
        "urdf": str(getattr(robot, "urdf_path", None)),
        "joint_names": list(robot.joint_names),
        "joint_units": [u.as_dict() for u in units],   # rad and N·m, or m and N (prismatic)
        "locked_joints": list(getattr(robot, "locked_joints", ())),
        "end_effector": robot.end_effector,
        "window": [scenario.metrics_window[0], min(scenario.metrics_window[1], scenario.duration)],
        "dt": scenario.dt, "integrator": scenario.integrator, "duration": scenario.duration,
        "gains": gains.as_dict(),
        "controller_model_mass": robot.total_mass,
        "plant_mass": (plant or robot).total_mass,
        "plant": plant_settings.get("engine"),        # "pinocchio", "mujoco" or "closed form"
        "plant_settings": plant_settings,             # MuJoCo: integrator, armature, damping, ...
        "recovery": next(iter(results.values())).metadata.get("recovery"),
        "controllers": {k: controller_summary(r, scenario) for k, r in results.items()},
    }
    if has_task_metrics(scenario.reference, robot):
        summary["ee_error"] = ee_error_summary(results, robot, scenario.reference,
                                               tuple(summary["window"]))
    if extra:
        summary.update(extra)
    names, _ = run_files(results, figures=figures)
    with writing_into(out, "simulate", names=names):
        for kind, result in results.items():
            result.to_npz(out / f"{kind}.npz")
        write_text(out / "metrics.json", json.dumps(summary, indent=2))
        if figures:
            write_paper_figures(results, out, stages=[s.start for s in scenario.stages],
                                observer_run="ftbceso" if "ftbceso" in results else next(iter(results)),
                                units=units)
    return summary


def controller_summary(result, scenario: Scenario) -> dict:
    """One controller's entry of metrics.json: status, metrics, events (JSON-safe: inf → null)."""
    metrics = run_metrics(result, scenario.metrics_window, cut_to_run=True)
    m = metrics.as_dict()
    d = result.divergence
    warnings = result_warnings(result, metrics)
    for line in warnings:
        logger.warning("%s", line)
    status = "diverged" if d is not None else "degenerate" if result.degenerate else "ok"
    entry = {"status": status,
             "diverged_at": None if d is None else d.t,
             "cause": d.message if d is not None else (result.degenerate or None),
             "stopped_by": None if d is None else d.stopped_by,
             "funnel_resets": len(result.metadata.get("funnel_resets", [])),
             "observer_resets": len(result.metadata.get("observer_resets", [])),
             "lost_joints": [] if d is not None else lost_joints(result),
             "saturated_fraction": (min(1.0, m["saturation_time"] / scenario.duration)
                                    if scenario.duration > 0 else 0.0),
             "warnings": warnings,
             "diagnosis": [_json_safe(e) for e in result.diagnoses]}
    entry.update({k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                  for k, v in m.items()})
    return entry


def ee_error_summary(results: dict, robot, path: EndEffectorPath, window) -> dict:
    """metrics.json's ``ee_error``: per controller ‖p(q(t)) − p_d(t)‖ max and RMS [m], and more.

    Over the metrics ``window`` (t0, t1) [s], as ISE and IAE, so the scenario's initial
    tracking error is not counted; the run's finite samples only (a diverged run up to its
    divergence); null when none. Beside ``max_m`` and ``rms_m``, the task metrics of
    :func:`~ftc_pin.sim.task_metrics.task_metrics` (mm: RMS, max, at each waypoint; the
    settling time at each rest [s]).
    """
    out = {}
    for kind, result in results.items():
        metrics = task_metrics(result, robot, path, window)
        worst, rms = metrics.max_m, metrics.rms_m
        out[kind] = {"max_m": worst if math.isfinite(worst) else None,
                     "rms_m": rms if math.isfinite(rms) else None, **metrics.as_dict()}
    return out


def _json_safe(event: dict) -> dict:
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in event.items()}


def _units(summary: dict):
    """The summary's units per joint (all revolute when it records none)."""
    from ftc_pin.model.units import from_dicts

    return from_dicts(summary.get("joint_units"), len(summary["joint_names"]))


def diagnosis_lines(summary: dict) -> list[str]:
    """One printed line per fault diagnosis of each controller's run."""
    lines = []
    effort = dict(zip(summary["joint_names"], (u.effort for u in _units(summary))))
    for kind, m in summary["controllers"].items():
        for e in m.get("diagnosis") or []:
            est = (f", α̂ = {e['effectiveness']:.3f}" if e["kind"] == "loss_of_effectiveness"
                   else f", ũ̂ = {e['bias']:.3g} {effort.get(e['joint'], 'N·m')}"
                   if e["kind"] in ("bias", "lock_in_place") else "")
            cleared = "" if e["cleared"] is None else f", cleared at {e['cleared']:.3f} s"
            lines.append(f"{kind}: fault diagnosed at t = {e['t']:.3f} s on {e['joint']}: "
                         f"{e['kind'].replace('_', ' ')}{est}{cleared}")
    return lines


def summary_table(summary: dict) -> str:
    """Terminal table of one arm's runs (a diverged controller's row says when, a degenerate one why).

    The error columns are labelled in the joints' units (rad; m for prismatic joints; both
    when the arm has both: the indices sum over joints).
    """
    from ftc_pin.model.units import combined

    units = _units(summary)
    heads = (f"ISE [{combined(units, power='²')}]", f"IAE [{combined(units)}]",
             f"max|e| [{combined(units)}]")
    w1, w2, w3 = (max(width, len(head) + 2) for width, head in zip((13, 11, 14), heads))
    lines = [f"{summary['robot']}: {len(summary['joint_names'])} joints, end-effector "
             f"{summary['end_effector']}, window {summary['window'][0]:g}–{summary['window'][1]:g} s",
             f"{'controller':10s}{heads[0]:>{w1}s}{heads[1]:>{w2}s}{heads[2]:>{w3}s}"
             f"{'funnel exits':>14s}{'resets':>8s}{'sat. time [s]':>15s}  status"]
    for kind, m in summary["controllers"].items():
        if m["status"] == "diverged":
            lines.append(f"{kind:10s}{'—':>{w1}s}{'—':>{w2}s}{'—':>{w3}s}{m['funnel_violations']:14d}"
                         f"{m['funnel_resets']:8d}{m['saturation_time']:15.3f}  "
                         + ("law failed" if m.get("stopped_by") == "law" else "diverged")
                         + f" at t = {m['diverged_at']:.4g} s")
            continue
        lost = m.get("lost_joints") or []
        lines.append(f"{kind:10s}{m['ise']:{w1}.5f}{m['iae']:{w2}.3f}{m['max_abs_error']:{w3}.2e}"
                     f"{m['funnel_violations']:14d}{m['funnel_resets']:8d}"
                     f"{m['saturation_time']:15.3f}  "
                     + (f"degenerate: {m['cause']}" if m["status"] == "degenerate"
                        else "ok" if not lost else f"ok, lost joint(s): {', '.join(lost)} "
                        "(outside the nominal funnel for the last second)")
                     + (f", saturated {100 * m['saturated_fraction']:.0f} % of the run"
                        if m.get("warnings") else ""))
    return "\n".join(lines + ee_lines(summary) + diagnosis_lines(summary))


def ee_lines(summary: dict) -> list[str]:
    """The end-effector block of :func:`summary_table` (a path's run only; else none)."""
    ee = summary.get("ee_error")
    if not ee:
        return []

    def mm(x) -> str:
        return "—" if x is None else f"{x:.3g}"

    band = next(iter(ee.values())).get("band_mm")
    lines = [f"end-effector on its path, window {summary['window'][0]:g}–"
             f"{summary['window'][1]:g} s (settled: within {band:g} mm to the rest's end)",
             f"{'controller':10s}{'RMS [mm]':>10s}{'max [mm]':>10s}{'worst waypoint [mm]':>21s}"
             f"{'settled rests':>15s}{'worst settling [s]':>20s}"]
    for kind, m in ee.items():
        points = [x for x in m.get("waypoint_mm", []) if x is not None]
        settling = m.get("settling_s", [])
        done = [x for x in settling if x is not None]
        worst = "—" if not settling else "not settled" if len(done) < len(settling) \
            else f"{max(done):.3g}"
        lines.append(f"{kind:10s}{mm(m.get('rms_mm')):>10s}{mm(m.get('max_mm')):>10s}"
                     f"{mm(max(points) if points else None):>21s}"
                     f"{f'{len(done)}/{len(settling)}':>15s}{worst:>20s}")
    return lines


def diverged(summary: dict) -> list[str]:
    """The controllers of a summary that did not finish "ok" (diverged or degenerate)."""
    return [k for k, m in summary["controllers"].items() if m["status"] != "ok"]


def failure_line(summary: dict) -> str:
    """One stderr line naming each controller that is not "ok" and why ("" when all are).

    A stopped run (diverged, or its law failed: ``stopped_by``) is written up to there; a
    degenerate one (:mod:`ftc_pin.sim.degenerate`) is written whole, its cause said.
    """
    parts, stopped = [], False
    for kind, m in summary["controllers"].items():
        if m["status"] == "diverged":
            stopped = True
            parts.append(f"{kind} ({'its law failed' if m.get('stopped_by') == 'law' else 'diverged'})")
        elif m["status"] != "ok":
            parts.append(f"{kind} ({m['status']}: {m.get('cause') or 'no cause recorded'})")
    if not parts:
        return ""
    return (f"ftc-pin: {', '.join(parts)}: the results "
            + ("up to there are" if stopped else "are") + " written, marked so in metrics.json")
