"""REPORT.md of ``ftc-pin reproduce``: Table 3 under the paper's law first, the extension second.

:func:`report_markdown` writes, in this order: Table 3 of the paper's law
(``Recovery.strict()``) with ISE/IAE in rad and deg, the ratios to FTBCESO, the
paper's numbers beside them, funnel exits and ESO fidelity; what matches and what
cannot; the gains and the law they were chosen under
(:data:`~ftc_pin.presets.paper.PAPER_GAINS_PROVENANCE`); Figs. 4–8; then the
**extension** table — ftc_pin's default law with every recovery mechanism — and
what the mechanisms change there, and why (docs/recovery.md); the pose snapshots;
the two gain studies (:func:`studies_markdown`, each with the law it ran and its
provenance); Theorem 1's bound.
"""

from __future__ import annotations

import functools
import json
import shutil
from pathlib import Path

from ftc_pin._outputs import atomic_write
from ftc_pin.presets.paper import (
    PAPER_GAINS_CHOICE,
    PAPER_GAINS_PROVENANCE,
    PAPER_GAINS_RECORD,
    PAPER_TABLE3,
)
from ftc_pin.provenance import record_for
from ftc_pin.sim.metrics import FIDELITY_SETTLE

NAMES = {"bc": "BC (54)", "bceso": "BCESO (55)", "ftbceso": "FTBCESO (45)"}

#: The heading of the extension section (tests look for it; never "Table 3").
EXTENSION_HEADING = "## Extension (not the paper): ftc_pin's default law, every recovery mechanism on"


def default_studies_dir() -> Path:
    """``docs/studies`` of the source tree (the committed results of ``ftc-pin study``)."""
    return Path(__file__).resolve().parents[2] / "docs" / "studies"


def shipped_record(studies: Path) -> dict | None:
    """Ratios and gains of the search record the shipped gains round (None without pareto.json)."""
    path = studies / "pareto" / "pareto.json"
    if not path.is_file():
        return None
    records = json.loads(path.read_text())["records"]
    if len(records) <= PAPER_GAINS_RECORD:
        return None
    rec = records[PAPER_GAINS_RECORD]
    return {"index": PAPER_GAINS_RECORD, "ratios": rec["score"]["ratios"], "gains": rec["gains"]}


def _record_check(summary: dict) -> str:
    """The shipped record's ratios in the search beside this run's, under both laws."""
    rec = summary.get("gains_record")
    if not rec:
        return ""
    r, e = rec["ratios"], summary.get("extension", {}).get("ratios")
    s = summary["ratios"]
    text = (f" Check: record {rec['index']} scored ISE {r['ise_bc']:.2f} / {r['ise_bceso']:.2f}, "
            f"IAE {r['iae_bc']:.2f} / {r['iae_bceso']:.2f} (BC / BCESO over FTBCESO) in that "
            f"search; this Table 3, with the gains rounded to three digits, gives "
            f"{s['ise']['bc']:.2f} / {s['ise']['bceso']:.2f}, {s['iae']['bc']:.2f} / "
            f"{s['iae']['bceso']:.2f}")
    if e:
        text += (f"; the default law would give {e['ise']['bc']:.2f} / {e['ise']['bceso']:.2f}, "
                 f"{e['iae']['bc']:.2f} / {e['iae']['bceso']:.2f}")
    return text + "."


def _paper_ratio(kind: str, key: str) -> float:
    return PAPER_TABLE3[kind][key] / PAPER_TABLE3["ftbceso"][key]


def _table3_lines(block: dict) -> list[str]:
    """Table 3 of one law's block (metrics.json layout) as Markdown, the paper beside it."""
    c = block["controllers"]
    lines = ["| controller | ISE [deg²] | paper ISE | ISE / FTBCESO | paper | IAE [deg] | paper IAE "
             "| IAE / FTBCESO | paper | ISE [rad²] | IAE [rad] | funnel exits | max abs error [rad] "
             "| ESO Δd fidelity (j1 / j2) | ESO x̂1 fidelity (j1 / j2) |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for kind, m in c.items():
        p = PAPER_TABLE3[kind]
        fd = " / ".join(f"{x:.3f}" for x in m["eso_fidelity"])
        fx = " / ".join(f"{x:.3f}" for x in m["eso_position_fidelity"])
        r = {key: m[f"{key}_deg"] / c["ftbceso"][f"{key}_deg"] for key in ("ise", "iae")}
        lines.append(f"| {NAMES[kind]} | {m['ise_deg']:.1f} | {p['ise']:.0f} | {r['ise']:.2f} | "
                     f"{_paper_ratio(kind, 'ise'):.2f} | {m['iae_deg']:.1f} | {p['iae']:.0f} | "
                     f"{r['iae']:.2f} | {_paper_ratio(kind, 'iae'):.2f} | {m['ise']:.5f} | "
                     f"{m['iae']:.3f} | {m['funnel_violations']} | {m['max_abs_error']:.2e} | "
                     f"{fd} | {fx} |")
    return lines


def _ordered(c: dict, keys=("ise", "iae")) -> bool:
    return all(c["bc"][k] > c["bceso"][k] > c["ftbceso"][k] for k in keys)


def _extension_section(summary: dict) -> list[str]:
    """The extension table: the default law beside the paper's, what changes and why."""
    ext = summary.get("extension")
    lines = [EXTENSION_HEADING, ""]
    if not ext:
        return lines + ["Not run (`extension=False`).", ""]
    s, d = summary["controllers"], ext["controllers"]
    lines += ["The same three runs, same gains, with ftc_pin's default law (`Recovery()`: every "
              "mechanism of `ftc_pin.control.recovery.Recovery` on; `docs/recovery.md`). This is **not the "
              "paper's controller** and not its Table 3; it shows what ftc_pin's extensions change "
              "on the paper's scenario.", "",
              "| controller | ISE [deg²] extension | ISE [deg²] paper's law | change | IAE [deg] "
              "extension | IAE [deg] paper's law | change | funnel exits | ESO Δd fidelity "
              "(j1 / j2) |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for kind in s:
        a, b = d[kind], s[kind]
        fd = " / ".join(f"{x:.3f}" for x in a["eso_fidelity"])
        lines.append(f"| {NAMES[kind]} | {a['ise_deg']:.1f} | {b['ise_deg']:.1f} | "
                     f"{(a['ise_deg'] - b['ise_deg']) / b['ise_deg']:+.1%} | {a['iae_deg']:.1f} | "
                     f"{b['iae_deg']:.1f} | {(a['iae_deg'] - b['iae_deg']) / b['iae_deg']:+.1%} | "
                     f"{a['funnel_violations']} | {fd} |")
    rs, rd = summary["ratios"], ext["ratios"]
    lines += ["", "| ratio | extension | paper's law | paper |", "|---|---:|---:|---:|"]
    for key in ("ise", "iae"):
        for kind in ("bc", "bceso"):
            lines.append(f"| {key.upper()} {NAMES[kind].split()[0]} / FTBCESO | {rd[key][kind]:.2f} | "
                         f"{rs[key][kind]:.2f} | {_paper_ratio(kind, key):.2f} |")
    ev_d = ext.get("events", {})
    resets = sum(v["funnel_resets"] + v["observer_resets"] for v in ev_d.values())
    sat = {k: v["saturated_samples"] for k, v in ev_d.items() if v["saturated_samples"]}
    damping = ext.get("recovery", {}).get("damping")
    gap_s, gap_d = rs["ise"]["bceso"] - 1, rd["ise"]["bceso"] - 1
    lines += ["", "What the mechanisms change, and why:", "",
              "- **Five of the six act only outside the paper's conditions** (an error leaving the "
              "funnel, a command above u_m): consistent exit rule, saturated command driving the "
              "ESO, funnel and ESO re-initialisation, observer watchdog. Here "
              + ("no funnel or ESO reset occurred" if resets == 0
                 else f"{resets} funnel/ESO reset(s) occurred")
              + "; " + ("no command exceeds u_m." if not sat else
                        "the law asks for more than u_m in "
                        + ", ".join(f"{NAMES[k]} {n}" for k, n in sat.items())
                        + " sample(s): the default law sends sat(u_law) and drives the ESO with "
                        "it, the paper's law drives the ESO with the raw u_law, as (19) prints it.")]
    change = {k: (d[k]["ise_deg"] - s[k]["ise_deg"]) / s[k]["ise_deg"] for k in s}
    most = max(change, key=lambda k: abs(change[k]))
    effect = (("every controller's ISE falls" if all(v < 0 for v in change.values()) else
               "every controller's ISE rises" if all(v > 0 for v in change.values()) else
               "the controllers' ISE moves both ways")
              + f", {NAMES[most].split()[0]}'s most ({change[most]:+.0%})")
    if damping:
        lines.append(
            f"- **The damping injection acts at every step** (u gets −λd M e2, λd = {damping:g} "
            "rad/s): a larger, configuration-scaled K20 (V̇2 gains −λd e2ᵀ M e2), chosen because "
            "the paper's K20 leaves the e–e2 loop lightly damped near the funnel's end (ζ ≈ 0.13), "
            "where an ESO of comparable bandwidth oscillates after a loss of effectiveness, and "
            "because after a funnel reset the e2 loop has only K20 (`docs/recovery.md` §6). It is "
            f"what changes this table: {effect}, so the "
            "finite-time terms' gain over BCESO (ISE BCESO / FTBCESO − 1) goes from "
            f"{gap_s:+.0%} under the paper's law to {gap_d:+.0%} here (paper: "
            f"{_paper_ratio('bceso', 'ise') - 1:+.0%}): the injected damping already does much "
            "of what K11, K21 and β add. The ordering BC > BCESO > FTBCESO is "
            + ("kept" if _ordered(d, ("ise_deg", "iae_deg")) else "**not** kept") + ".")
    lines.append("- The shipped gains were not tuned for this law (see *Under which law the gains "
                 "were chosen* above); the mechanisms earn their keep under faults the paper does "
                 "not simulate (`ftc-pin campaign`, docs/results/fault_tolerance.md).")
    return lines + [""]


def report_markdown(summary: dict, figure_paths, snapshot_note=None, study_lines=()) -> str:
    """REPORT.md (module docstring): the paper's law's Table 3 first, the extension second."""
    c = summary["controllers"]
    order_ok = _ordered(c)
    inside = all(c[k]["funnel_violations"] == 0 for k in ("bceso", "ftbceso"))
    g = summary["gains"]
    f = g["funnel"]
    r = summary["ratios"]
    lines = [
        "# Reproduction of the FTBCESO paper (IEEE Access 9, 2021), Section IV",
        "",
        f"Plant and controller model: Pinocchio on `{Path(summary['urdf']).name}` "
        f"(point-mass 2-link arm, Table 1; equal to Appendix A to 1e-12, `ftc-pin verify`). "
        f"{summary['duration']:g} s at {summary['dt'] * 1e3:g} ms with {summary['integrator'].upper()} "
        "(Bogacki–Shampine, Simulink's ode3); four stages: friction + saturation (u_m = 100 N·m) "
        "from 0 s, end-effector force F_x = 5 N from 10 s, loss of effectiveness α = 0.6 for "
        "t > 15 s, bias ũ = 5 N·m for t ≥ 20 s.",
        "",
        "## Table 3 — the paper's law",
        "",
        "Law: **the paper's** (31)–(33)/(45) as printed — `Recovery.strict()`, no recovery "
        "mechanism; gains: the shipped `PAPER_GAINS` (below), chosen under this same law. "
        f"Sums over the 1 ms samples with {summary['window'][0]:g} s ≤ t ≤ {summary['window'][1]:g} s, "
        "ISE (56) = Σ e1ᵀe1, IAE (57) = Σ Σ |e1i|; the ratios are to FTBCESO (unit-free, so "
        "comparable with the paper whatever its unit). Paper: ISE 2613 : 423 : 225, IAE "
        "4989 : 3105 : 2475.",
        "",
        *_table3_lines(summary),
    ]
    settle = c["ftbceso"].get("fidelity_settle", FIDELITY_SETTLE)
    lines += ["", "ESO fidelity (`ftc_pin/sim/metrics.py`), per joint, over the window minus the "
              f"{settle:g} s after each stage switch (10, 15, 20 s): Δd: RMS(Δd̂ − Δd) / RMS(Δd) with "
              "Δd̂ = −M x̂3 (what Fig. 8 shows; 0 is a perfect estimate, 1 as bad as Δd̂ = 0); x̂1: "
              "RMS(x̂1 − x1) / RMS(x1 − mean x1), the estimate's error against the joint's swing "
              "(what Fig. 7 shows). A sinusoid delayed by τ scores 2|sin(ωτ/2)| on both. BC runs the "
              "ESO without using it.",
              "",
              "## Where this matches the paper, and where it cannot",
              "",
              "- **Ordering.** ISE and IAE are " + ("strictly ordered BC > BCESO > FTBCESO, as in the "
                                                    "paper" if order_ok else
                                                    "NOT strictly ordered BC > BCESO > FTBCESO: "
                                                    "this run does not reproduce the paper") + ".",
              f"- **The finite-time terms' gain over BCESO.** ISE BCESO / FTBCESO = "
              f"{r['ise']['bceso']:.2f} (paper {_paper_ratio('bceso', 'ise'):.2f}), IAE "
              f"{r['iae']['bceso']:.2f} (paper {_paper_ratio('bceso', 'iae'):.2f}).",
              *(f"- **{NAMES[k]} diverged** at t = {d['diverged_at']:.4g} s ({d['cause']}); its "
                "indices are infinite and its curves stop there." for k, d in
                summary.get("divergences", {}).items()),
              "- **Output constraint.** BCESO and FTBCESO "
              f"{'never leave the funnel' if inside else 'LEAVE the funnel'}; "
              f"BC leaves it {c['bc']['funnel_violations']} time(s).",
              "- **Magnitudes cannot be matched exactly.** The paper's Table 2 (all gains and funnel "
              "parameters) is missing from its text, so the gains below are ftc_pin's, chosen by "
              "`ftc-pin study pareto` (a multi-objective search over this very scenario, as the paper "
              "used a genetic algorithm: Table 3's ratios against the ESO's fidelity, see below). The "
              "paper does not state Table 3's units either: its numbers are consistent with e1 in "
              "degrees (an error of a few tenths of a degree), so both units are reported; the rad "
              "column is the literal (56)–(57).",
              "- **Fixed interpretations** (docs/design.md §3): Table 3's middle column is BCESO; the "
              "end-effector force acts from 10 s to the end; σ3 = ω³; H and Ψ from (24)–(30), not "
              "Appendix B's typos; τ = α sat(u) + ũ simulated exactly; F_c = 0.4 I.",
              "",
              "## Gains used (Remark 7: BCESO inherits BC's, FTBCESO keeps BCESO's and adds K11, K21, β)",
              "",
              f"- BC: K10 = {g['k10']}, K20 = {g['k20']}",
              f"- BCESO: the same, plus the ESO with bandwidth ω = {g['eso_bandwidth']} rad/s "
              "(σ1 = 3ω, σ2 = 3ω², σ3 = ω³)",
              f"- FTBCESO: the same, plus K11 = {g['k11']}, K21 = {g['k21']}, β = {g['beta']} "
              f"(sig_ε smoothing ε = {g['smoothing']} in α1 only)",
              f"- Funnel: μ0 = {f['mu0']} rad, μ∞ = {f['mu_inf']} rad, κf = {f['decay']} 1/s, "
              f"σ1 = {f['sigma_lower']}, σ2 = {f['sigma_upper']}",
              f"- Cross term −Λ H e_z with Λ = {g.get('z_weight', 1.0)} (1 is the paper's law (33) exactly)",
              "",
              "### Under which law the gains were chosen",
              "",
              (PAPER_GAINS_PROVENANCE + _record_check(summary)
               if summary.get("gains_law") == "strict" else
               "These are not the shipped gains: no provenance is known for them."),
              "",
              "## Figures (the paper's law)",
              ""]
    captions = {
        "fig4.png": "Fig. 4 — joint outputs against the reference",
        "fig5.png": "Fig. 5 — tracking errors inside the funnel (zoomed inset)",
        "fig6.png": "Fig. 6 — control signals",
        "fig7.png": "Fig. 7 — measured vs ESO-estimated positions (FTBCESO)",
        "fig8.png": "Fig. 8 — true lumped uncertainty vs ESO estimate (FTBCESO)",
    }
    for path in figure_paths:
        name = Path(path).name
        lines += [f"![{captions.get(name, name)}]({name})", ""]
    lines += _extension_section(summary)
    if snapshot_note:
        lines += ["## Pose snapshots (the paper's law, FTBCESO)", "", snapshot_note, ""]
    lines += list(study_lines)
    th = summary.get("theorem1")
    if th:
        lines += ["## Beside the theory (Theorem 1 with (49))", "",
                  f"For FTBCESO's gains over the configurations visited: κ1 = {th['kappa1']:.3g}, "
                  f"κ2 = {th['kappa2']:.3g}; the ESO's worst estimation error after 2 s, "
                  f"ε = {th['epsilon']:.3g} N·m, gives φ = ½ε² = {th['phi']:.3g}, a residual set "
                  f"V2 ≤ {th['residual_V']:.3g} (38) reached within T_r ≤ {th['settling_time_s']:.3g} s "
                  f"from V2(0) = {th['V0']:.3g} (39, with θ0 = {th['theta0']}). (39) is evaluated as "
                  "Lemma 1 (3) with b = (1+β)/2; the printed (39) has typos (see metrics.py).", ""]
    lines += [f"Simulation wall time: {summary['wall_time_s']:.1f} s for the paper's law's three "
              "30 s runs (on a machine's first run this includes the one-time compilation of the "
              "compiled loop and its Pinocchio kernel)."]
    return "\n".join(lines) + "\n"


def _point_text(p: dict) -> str:
    r = p["ratios"]
    return (f"ratios ISE {r['ise_bc']:.2f} / {r['ise_bceso']:.2f}, IAE {r['iae_bc']:.2f} / "
            f"{r['iae_bceso']:.2f} (worst factor {p['ratio_factor']:.2f}×), ESO fidelity "
            f"{p['fidelity'][0]:.3f} / {p['fidelity'][1]:.3f}, ω = {p['gains']['eso_bandwidth']:.3g} rad/s")


def _shown(path: Path) -> str:
    """``path`` relative to the source tree when inside it (e.g. docs/studies/pareto), else absolute."""
    root = default_studies_dir().parents[1]
    try:
        return str(path.resolve().relative_to(root))
    except ValueError:
        return str(path)


def _study_law(summary: dict, path: Path) -> str:
    """Which law a committed study ran and which code made it (summary.json, provenance.json)."""
    rec = record_for(path) or {}
    law = summary.get("law") or rec.get("settings", {}).get("law")
    commit = rec.get("git_commit")
    made = (f"Made by ftc_pin {rec.get('ftc_pin_version', '?')} at commit {commit[:10]}"
            + (" (uncommitted changes)" if rec.get("git_dirty") else "") if commit else
            "No provenance record")
    if law == "strict":
        text = "Law: the paper's (`Recovery.strict()`, the law of Table 3 above)."
    elif law == "default":
        text = "Law: ftc_pin's default (every recovery mechanism), **not** Table 3's."
    elif law:
        text = f"Law: **{law}** — neither Table 3's law nor today's default."
    else:
        text = "Law: not recorded."
    return f"{text} {made}" + (f"; {rec['note']}" if rec.get("note") else "") + "."


def studies_markdown(studies: Path, out: Path) -> list[str]:
    """REPORT.md's sections on the two studies of ``ftc-pin study`` (figures copied into ``out``)."""
    lines = ["## Choosing the missing gains: Table 3 against the ESO's fidelity", "",
             PAPER_GAINS_CHOICE, ""]
    pareto = studies / "pareto" / "summary.json"
    if pareto.exists():
        s = json.loads(pareto.read_text())
        atomic_write(out / "pareto_front.png",
                     functools.partial(shutil.copyfile, pareto.parent / "pareto_front.png"))
        lines += [f"Search: `{s['command']}` ({s['evaluations']} gain sets, {s['feasible']} feasible, "
                  f"{s['meeting_target']} meeting ratios within 1.6× with fidelity ≤ 0.15; full "
                  f"table in `{_shown(pareto.parent)}/README.md`). {_study_law(s, pareto)}", "",
                  "![Pareto front: worst Table 3 ratio factor against ESO fidelity](pareto_front.png)", ""]
        for key, label in (("best_meeting_target", "Best point meeting both targets"),
                           ("best_ratio_with_fidelity_target", "Best ratios with fidelity ≤ 0.15"),
                           ("best_fidelity_with_ratio_target", "Best fidelity with every ratio within 1.6×")):
            p = s.get(key)
            lines.append(f"- {label}: "
                         + (_point_text(p) if p else "**none: no gain set found achieves it**"))
        pk = s.get("peakiness")
        if pk:
            lines.append(f"- What no point found achieves: P = (ISE BC/FTBCESO) / (IAE BC/FTBCESO)² is "
                         f"{pk['paper']:.2f} in the paper (BC's error far peakier than FTBCESO's) but at "
                         f"most {pk['max_feasible']:.2f} over the feasible points found "
                         f"({pk['max_with_fidelity_target']:.2f} with fidelity ≤ 0.15), so with a tracking "
                         "ESO the two BC ratios cannot both come closer than "
                         f"{pk['implied_min_factor_with_fidelity_target']:.2f}× to the paper's.")
        lines.append("")
    else:
        lines += [f"(No search results in `{studies}/pareto`; make them with "
                  f"`ftc-pin study pareto --out {studies}/pareto`.)", ""]
    lines += ["## How robust is the ordering to the missing gains?", ""]
    ordering = studies / "ordering" / "summary.json"
    if ordering.exists():
        s = json.loads(ordering.read_text())
        for name in ("ordering_variants.png", "ordering_by_gain.png"):
            atomic_write(out / name, functools.partial(shutil.copyfile, ordering.parent / name))
        lines += [f"Study: `{s['command']}`: {s['n']} gain sets, each gain the shipped value × a "
                  f"log-uniform factor in [1/{s['factor']:g}, {s['factor']:g}] (K20 ≥ 0.55, Remark 6), "
                  "β uniform on [0.2, 0.9] (Remark 7 kept); details in "
                  f"`{_shown(ordering.parent)}/README.md`. {_study_law(s, ordering)}", "",
                  "| scenario | ordered on ISE [95 % Wilson] | ordered on IAE | both "
                  "| BCESO and FTBCESO stay in the funnel |", "|---|---|---|---|---|"]
        for name, f in s["fractions"].items():
            cells = [f"{f[k]['fraction']:.3f} [{f[k]['ci95'][0]:.3f}, {f[k]['ci95'][1]:.3f}]"
                     for k in ("ise", "iae", "both", "inside")]
            lines.append(f"| {name} (n = {f['ise']['n']}) | " + " | ".join(cells) + " |")
        lines += ["", "![ordering by scenario](ordering_variants.png)", "",
                  "![ordering against each gain](ordering_by_gain.png)", ""]
    else:
        lines += [f"(No study results in `{studies}/ordering`; make them with "
                  f"`ftc-pin study ordering --out {studies}/ordering`.)", ""]
    return lines
