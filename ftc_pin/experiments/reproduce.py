"""``ftc-pin reproduce``: the paper's Table 3 and Figures 4–8 from one command.

Runs BC, BCESO and FTBCESO on Section IV's scenario with Pinocchio dynamics
of ``urdf/two_link_point_mass.urdf`` under **the paper's law** (``Recovery.strict()``:
the law (31)–(33)/(45) as printed, no recovery mechanism) with the shipped gains
:data:`~ftc_pin.presets.paper.PAPER_GAINS`, and writes into the output folder:
``metrics.json``, ``bc.npz`` / ``bceso.npz`` / ``ftbceso.npz`` (keys of
:mod:`ftc_pin.sim.result`), ``fig4.png`` … ``fig8.png``, the pose snapshots,
``REPORT.md`` (:mod:`ftc_pin.experiments.paper_report`) and ``provenance.json``.
Table 3, the ratios, the figures and the snapshots are the paper's law's. The same
three runs under ftc_pin's default law (every recovery mechanism, ``Recovery()``)
are an *extension* (``metrics.json["extension"]``, REPORT.md's second table):
what the mechanisms change, never Table 3.
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path

from ftc_pin._outputs import write_text, writing_into
from ftc_pin.control.gains import GainSet
from ftc_pin.control.recovery import Recovery
from ftc_pin.experiments.paper import run_paper, table3
from ftc_pin.experiments.paper_report import (
    NAMES,
    default_studies_dir,
    report_markdown,
    shipped_record,
    studies_markdown,
)
from ftc_pin.presets.paper import PAPER_GAINS, PAPER_GAINS_LAW, PAPER_TABLE3, paper_robot
from ftc_pin.provenance import PROVENANCE_FILE, environment, project_path, write_provenance
from ftc_pin.sim.metrics import FIDELITY_SETTLE
from ftc_pin.sim.plots import write_paper_figures
from ftc_pin.sim.scenario import paper_scenario

logger = logging.getLogger(__name__)

#: The two laws of a reproduction: Table 3's (the paper's) and the extension's (ftc_pin's default).
LAWS = {"strict": "the paper's law (Recovery.strict(): (31)–(33)/(45) as printed, no recovery "
                  "mechanism)",
        "default": "ftc_pin's default law (Recovery(): every recovery mechanism, damping "
                   "injection included; docs/recovery.md) — an extension, not the paper"}


def _ratios(controllers: dict) -> dict:
    """{"ise": {"bc", "bceso"}, "iae": {...}}: X / FTBCESO of the indices in degrees."""
    return {key: {k: controllers[k][f"{key}_deg"] / controllers["ftbceso"][f"{key}_deg"]
                  for k in ("bc", "bceso")} for key in ("ise", "iae")}


def _law_block(results, metrics, recovery: Recovery, law: str) -> dict:
    controllers = {kind: metrics[kind].as_dict() for kind in results}
    return {
        "law": law, "description": LAWS[law], "recovery": recovery.as_dict(),
        "controllers": controllers, "ratios": _ratios(controllers),
        "divergences": {kind: {"diverged_at": r.divergence.t, "cause": r.divergence.message}
                        for kind, r in results.items() if r.divergence is not None},
        "events": {kind: {"funnel_resets": len(r.metadata["funnel_resets"]),
                          "observer_resets": len(r.metadata["observer_resets"]),
                          "saturated_samples": int(r.saturated.any(axis=1).sum())}
                   for kind, r in results.items()},
    }


def reproduce(out_dir, *, gains: GainSet = PAPER_GAINS, progress=None, figures: bool = True,
              snapshots: bool = True, engine: str = "auto", extension: bool = True,
              studies=None, command: str | None = None) -> dict:
    """Run the paper's experiment under the paper's law and write every artefact into ``out_dir``.

    Args:
        out_dir: output folder (created).
        gains: the gain set (default :data:`~ftc_pin.presets.paper.PAPER_GAINS`).
        progress: callable(controller, fraction) or None (the paper's law's runs).
        figures: write fig4–fig8.
        snapshots: key-moment PNGs, contact sheet (headless Chromium) and replay.html;
            without a browser the PNGs are skipped and REPORT.md says why.
        engine: the simulator's engine (see :func:`~ftc_pin.sim.simulator.simulate`).
        extension: also run ftc_pin's default law (every recovery mechanism) and report it
            as the extension table (metrics.json ``"extension"``; never Table 3).
        studies: folder holding ``pareto/`` and ``ordering/`` written by ``ftc-pin study``
            (default :func:`default_studies_dir`); their figures are copied into ``out_dir``
            and their findings quoted in REPORT.md, or REPORT.md says how to make them.
        command: the command line recorded in ``provenance.json`` (default: this process's).

    Returns:
        The content of ``metrics.json`` as a dict: the paper's law's Table 3 at the top level
        (``"law": "strict"``, ``"controllers"``, ``"ratios"``, …), the extension under
        ``"extension"`` (same keys).
    """
    out = Path(out_dir)
    with writing_into(out, "reproduce", names=REPRODUCE_FILES, patterns=SNAPSHOT_PATTERNS):
        return _reproduce(out, gains, progress, figures, snapshots, engine, extension, studies,
                          command)


#: The files ``ftc-pin reproduce`` writes (declared before any work), and its snapshots.
REPRODUCE_FILES = ("metrics.json", "bc.npz", "bceso.npz", "ftbceso.npz", "fig4.png", "fig5.png",
                   "fig6.png", "fig7.png", "fig8.png", "REPORT.md", "replay.html", "snapshots.png",
                   "pareto_front.png", "ordering_by_gain.png", "ordering_variants.png",
                   PROVENANCE_FILE)
SNAPSHOT_PATTERNS = ("snapshots/*.png",)


def _reproduce(out: Path, gains, progress, figures, snapshots, engine, extension, studies,
               command) -> dict:
    scenario = paper_scenario()
    robot = paper_robot()
    stage_starts = [st.start for st in scenario.stages]
    strict = Recovery.strict()
    start = time.perf_counter()
    results = run_paper(gains, scenario=scenario, robot=robot, progress=progress, engine=engine,
                        recovery=strict)
    elapsed = time.perf_counter() - start
    metrics = table3(results, scenario.metrics_window, stage_starts)
    summary = {
        "robot": robot.name,
        "urdf": project_path(robot.urdf_path),
        "joint_names": list(robot.joint_names),
        "window": list(scenario.metrics_window),
        "dt": scenario.dt,
        "integrator": scenario.integrator,
        "duration": scenario.duration,
        "gains": gains.as_dict(),
        "gains_law": PAPER_GAINS_LAW if gains == PAPER_GAINS else None,
        **_law_block(results, metrics, strict, "strict"),
        "paper_table3": PAPER_TABLE3,
        "paper_ratios": {key: {k: PAPER_TABLE3[k][key] / PAPER_TABLE3["ftbceso"][key]
                               for k in ("bc", "bceso")} for key in ("ise", "iae")},
        "wall_time_s": elapsed,
    }
    if extension:
        default = Recovery()
        ext_results = run_paper(gains, scenario=scenario, robot=robot, engine=engine,
                                recovery=default)
        summary["extension"] = _law_block(
            ext_results, table3(ext_results, scenario.metrics_window, stage_starts), default,
            "default")
    studies_dir = default_studies_dir() if studies is None else Path(studies)
    if gains == PAPER_GAINS:
        summary["gains_record"] = shipped_record(studies_dir)
    summary["theorem1"] = _theorem1(gains, robot, results["ftbceso"])
    written = [out / "metrics.json"]
    for kind, result in results.items():
        result.to_npz(out / f"{kind}.npz")
        written.append(out / f"{kind}.npz")
    summary["environment"] = environment()
    _say_if_not_the_pinned_set(summary["environment"])
    write_text(out / "metrics.json", json.dumps(summary, indent=2))
    figure_paths = []
    if figures:
        figure_paths = write_paper_figures(results, out, stages=[s.start for s in scenario.stages])
        written += [Path(p) for p in figure_paths]
    snapshot_note = None
    if snapshots:
        snapshot_note = _write_snapshots(results["ftbceso"], scenario, out)
        summary["snapshots"] = snapshot_note
        written += [p for p in (out / "snapshots.png", out / "replay.html") if p.is_file()]
        written += sorted((out / "snapshots").glob("*.png"))
    study_lines = studies_markdown(studies_dir, out)
    write_text(out / "REPORT.md", report_markdown(summary, figure_paths, snapshot_note, study_lines))
    written.append(out / "REPORT.md")
    written += [out / n for n in ("pareto_front.png", "ordering_variants.png",
                                  "ordering_by_gain.png") if (out / n).is_file()]
    write_provenance(out, written, command=command,
                     settings={"law": "strict", "recovery": strict.as_dict(),
                               "extension": extension, "gains": gains.as_dict(),
                               "engine": engine, "scenario": "paper_scenario()",
                               "robot": robot.name})
    return summary


def _say_if_not_the_pinned_set(env: dict) -> None:
    """Warn when the packages are not constraints.txt's (the set the README's numbers came from)."""
    check = env.get("constraints")
    if check is not None and not check["matches"]:
        logger.warning("this environment is not the pinned set of %s (%s): the tables may differ "
                       "from the README's in the last digits; install with -c constraints.txt to "
                       "reproduce them exactly", check["file"],
                       ", ".join(f"{n} {v[0]} vs {v[1]}" for n, v in check["differs"].items()))


def _theorem1(gains: GainSet, robot, result) -> dict:
    """Theorem 1 / (49) for the FTBCESO run: κ1, κ2 over the visited M(q), φ = ½ ε², T_r."""
    import numpy as np

    from ftc_pin.control.backstepping import backstepping_gains
    from ftc_pin.sim.metrics import finite_time_bound

    after = result.t >= 2.0
    eps = float(np.abs(result.disturbance_estimate[after] - result.disturbance[after]).max())
    z, e2 = result.z[0], result.v[0]  # V2(0) = ½ z0ᵀ z0 + ½ e2ᵀ M e2 with α1(0) ≈ 0 at rest
    V0 = 0.5 * float(z @ z) + 0.5 * float(e2 @ robot.mass_matrix(result.q[0]) @ e2)
    bound = finite_time_bound(backstepping_gains(gains, "ftbceso"), robot,
                              configurations=result.q[::1000], disturbance_bound=eps,
                              initial_lyapunov=V0)
    return {"kappa1": bound.kappa1, "kappa2": bound.kappa2, "epsilon": eps, "phi": bound.phi,
            "residual_V": bound.residual, "settling_time_s": bound.settling_time,
            "theta0": bound.theta0, "V0": V0}


def _write_snapshots(result, scenario, out: Path) -> str:
    import ftc_pin.render.snapshots as snap

    return snap.write_run_snapshots(paper_robot(), result, scenario.stages, out)


def _table_lines(block: dict, title: str) -> list[str]:
    lines = [title,
             f"{'':14s}{'ISE [deg²]':>12s}{'paper':>7s}{'/FT':>7s}{'paper':>7s}{'IAE [deg]':>11s}"
             f"{'paper':>7s}{'/FT':>7s}{'paper':>7s}{'ISE [rad²]':>12s}{'IAE [rad]':>11s}"
             f"{'exits':>7s}{'ESO Δd fid.':>14s}{'ESO x̂1 fid.':>14s}"]
    c = block["controllers"]
    for kind, m in c.items():
        p = PAPER_TABLE3[kind]
        fd = "/".join(f"{x:.3f}" for x in m["eso_fidelity"])
        fx = "/".join(f"{x:.3f}" for x in m["eso_position_fidelity"])
        r = {key: m[f"{key}_deg"] / c["ftbceso"][f"{key}_deg"] for key in ("ise", "iae")}
        pr = {key: p[key] / PAPER_TABLE3["ftbceso"][key] for key in ("ise", "iae")}
        lines.append(f"{NAMES[kind]:14s}{m['ise_deg']:12.1f}{p['ise']:7.0f}{r['ise']:7.2f}"
                     f"{pr['ise']:7.2f}{m['iae_deg']:11.1f}{p['iae']:7.0f}{r['iae']:7.2f}"
                     f"{pr['iae']:7.2f}{m['ise']:12.5f}{m['iae']:11.3f}"
                     f"{m['funnel_violations']:7d}{fd:>14s}{fx:>14s}")
    return lines


def table3_text(summary: dict) -> str:
    """Table 3 (the paper's law) and, below it, the extension table, as aligned text."""
    w = summary["window"]
    lines = _table_lines(summary, f"Table 3 — the paper's law (Recovery.strict()), shipped gains; "
                                  f"samples from t = {w[0]:g} s to {w[1]:g} s (sums over 1 ms "
                                  "samples, (56)–(57)); /FT = ratio to FTBCESO")
    lines.append(f"ESO fidelity per joint (1/2), over the window minus {FIDELITY_SETTLE:g} s after each "
                 "stage switch: RMS(Δd̂−Δd)/RMS(Δd) and RMS(x̂1−x1)/RMS(x1−mean x1); 0 = perfect. "
                 "(BC runs the ESO without using it.)")
    ext = summary.get("extension")
    if ext:
        lines += [""] + _table_lines(ext, "Extension, not Table 3 — ftc_pin's default law (every "
                                          "recovery mechanism, Recovery()), same gains; see "
                                          "REPORT.md")
    return "\n".join(lines)
