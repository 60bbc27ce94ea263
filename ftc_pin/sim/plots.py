"""Figures of runs, in the layout of the paper's Figures 4–8.

matplotlib draws them (headless with the Agg backend). Each function takes
``{controller: SimResult}`` (or one result) and returns the Figure; the
``figure_*`` names follow the paper's numbering:

* Fig. 4: joint outputs against the reference;
* Fig. 5: tracking errors inside the funnel bounds, with a zoomed inset;
* Fig. 6: commanded control signals;
* Fig. 7: measured vs ESO-estimated positions;
* Fig. 8: true lumped uncertainty Δd vs the ESO estimate −M x̂3.

Stage boundaries are drawn as dotted vertical lines.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ftc_pin._outputs import save_figure

# Paper's colours: BC black/blue-dashed, BCESO blue, FTBCESO red.
STYLE = {
    "bc": dict(color="tab:blue", linestyle="--", linewidth=1.0, label="BC (54)"),
    "bceso": dict(color="tab:blue", linestyle="-", linewidth=1.0, label="BCESO (55)"),
    "ftbceso": dict(color="tab:red", linestyle="-", linewidth=1.2, label="FTBCESO (45)"),
    # the baselines (ftc_pin.control.baselines): colours the paper's three do not use
    "pdg": dict(color="tab:gray", linestyle=":", linewidth=1.0, label="PD+G"),
    "ctc": dict(color="tab:orange", linestyle="-", linewidth=1.0, label="CTC"),
    "ladrc": dict(color="tab:green", linestyle="-", linewidth=1.0, label="LADRC"),
    "smc": dict(color="tab:purple", linestyle="--", linewidth=1.0, label="SMC"),
    "stsmc": dict(color="tab:brown", linestyle="-", linewidth=1.0, label="STSMC"),
    "nftsm": dict(color="tab:cyan", linestyle="-.", linewidth=1.0, label="NFTSM"),
    "ppc": dict(color="tab:olive", linestyle="-", linewidth=1.0, label="PPC"),
}


def _pyplot():
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
        try:
            matplotlib.use("Agg")
        except (ImportError, ValueError):  # pragma: no cover
            pass
    import matplotlib.pyplot as plt

    return plt


def _style(kind: str) -> dict:
    return dict(STYLE.get(kind, dict(linewidth=1.0, label=kind)))


def _stages(ax, stages):
    """Dotted lines at the stage starts that fall inside the plotted run."""
    end = ax.dataLim.x1
    for start in stages:
        if 0 < start < end:
            ax.axvline(start, color="0.5", linestyle=":", linewidth=0.8)


def _axes(nv: int, title: str, figsize_per_row=2.2):
    plt = _pyplot()
    height = max(3.0, figsize_per_row * nv + 0.8)
    fig, axes = plt.subplots(nv, 1, sharex=True, figsize=(9, height), squeeze=False)
    fig.suptitle(title, y=1.0 - 0.12 / height, verticalalignment="top")   # see _finish
    return fig, axes[:, 0]


def _finish(fig, axes, xlabel="time t [s]"):
    """Title, legend and margins at fixed distances in inches from the figure's edges.

    Fixed margins instead of ``tight_layout``: that draws every figure once more to measure
    it, which was 40 % of the time ``simulate`` spent on its five figures (2.9 of 6.1 s on the
    UR5). The y labels are two short lines and only the bottom axes carries tick labels
    (shared x), so the margins below hold for every arm.
    """
    import math

    axes[-1].set_xlabel(xlabel)
    handles, labels = axes[0].get_legend_handles_labels()
    width, height = fig.get_size_inches()
    rows = math.ceil(len(labels) / 5) if labels else 0
    fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 1.0 - 0.42 / height),
               fontsize=8, ncol=min(len(labels), 5) or 1, frameon=False)
    top = 0.42 + 0.22 * rows + 0.12
    fig.subplots_adjust(left=1.05 / width, right=1.0 - 0.2 / width, bottom=0.55 / height,
                        top=1.0 - top / height, hspace=0.18)
    return fig


def _base(results: dict):
    """The run that lasted longest (the reference and funnel are drawn from it)."""
    return max(results.values(), key=lambda r: len(r.t))


def _run_style(kind: str, result) -> dict:
    """The controller's line style; a diverged run's label says when it diverged."""
    style = dict(_style(kind))
    d = result.divergence
    if d is not None:
        style["label"] = f"{style.get('label', kind)} (diverged at {d.t:.3g} s)"
    return style


def _limit_to_finished(ax, results: dict, values) -> None:
    """Keep a diverged run's blow-up from squashing the finished runs' curves."""
    finished = [values(r) for r in results.values() if r.divergence is None]
    if len(finished) == len(results) or not finished:
        return
    lo = min(float(np.min(v)) for v in finished)
    hi = max(float(np.max(v)) for v in finished)
    pad = 0.3 * max(hi - lo, 1e-6)
    ax.set_ylim(lo - pad, hi + pad)


def _mark_divergence(ax, kind: str, result, values) -> None:
    """An ✕ at the last finite sample of a diverged run."""
    if result.divergence is not None and len(result.t):
        ax.plot(result.t[-1], values[-1], marker="x", markersize=8, linestyle="none",
                color=_style(kind).get("color", "k"))


def figure_outputs(results: dict, stages=(), units=None):
    """Fig. 4: q_i(t) of each controller against the reference [rad, or m: ``units``]."""
    first = _base(results)
    units = _units(units, first.nv)
    fig, axes = _axes(first.nv, "Fig. 4 — joint outputs and reference")
    t = first.t
    ref = _angles(first, "q_ref")
    for i, ax in enumerate(axes):
        ax.plot(t, ref[:, i], color="k", linewidth=1.6, label="reference $x_{1d}$")
        for kind, r in results.items():
            ax.plot(r.t, _angles(r, "q")[:, i], **_run_style(kind, r))
            _mark_divergence(ax, kind, r, _angles(r, "q")[:, i])
        _limit_to_finished(ax, results, lambda r, i=i: _angles(r, "q")[:, i])
        ax.set_ylabel(f"{first.joint_names[i]}\n[{units[i].position}]")
        _stages(ax, stages)
    return _finish(fig, axes)


def figure_errors(results: dict, stages=(), zoom=(2.0, None), units=None):
    """Fig. 5: e1_i(t) with the funnel bounds −σ1 μ, σ2 μ [rad, or m], and a zoomed inset."""
    first = _base(results)
    units = _units(units, first.nv)
    fig, axes = _axes(first.nv, "Fig. 5 — tracking errors inside the funnel", 2.6)
    t = first.t
    t1 = zoom[1] if zoom[1] is not None else t[-1]
    t0 = zoom[0] if zoom[0] < t1 else t[0] + 0.5 * (t1 - t[0])   # a run shorter than the zoom
    for i, ax in enumerate(axes):
        ax.plot(t, first.upper[:, i], color="k", linestyle="-.", linewidth=0.9, label="upper bound")
        ax.plot(t, first.lower[:, i], color="tab:blue", linestyle="-.", linewidth=0.9,
                label="lower bound")
        for kind, r in results.items():
            ax.plot(r.t, r.e[:, i], **_run_style(kind, r))
            _mark_divergence(ax, kind, r, r.e[:, i])
        _limit_to_finished(ax, results, lambda r, i=i: r.e[:, i])
        ax.set_ylabel(f"$e_{{1}}$ {first.joint_names[i]}\n[{units[i].position}]")
        _stages(ax, stages)
        # zoomed inset of the errors after the transient
        inset = ax.inset_axes([0.42, 0.50, 0.56, 0.46], zorder=10)
        mask = (t >= t0) & (t <= t1)
        peak = 0.0
        for kind, r in results.items():
            if r.divergence is not None:
                continue
            m = (r.t >= t0) & (r.t <= t1)
            inset.plot(r.t[m], r.e[m, i], **{k: v for k, v in _style(kind).items() if k != "label"})
            peak = max(peak, float(np.abs(r.e[m, i]).max()) if m.any() else 0.0)
        inset.plot(t[mask], first.upper[mask, i], color="k", linestyle="-.", linewidth=0.7)
        inset.plot(t[mask], first.lower[mask, i], color="tab:blue", linestyle="-.", linewidth=0.7)
        if peak > 0:
            inset.set_ylim(-1.3 * peak, 1.3 * peak)
        inset.set_xlim(t0, t1)
        inset.tick_params(labelsize=7)
        inset.patch.set_facecolor("white")
        inset.patch.set_alpha(1.0)
        inset.set_title(f"zoom {t0:g}–{t1:g} s", fontsize=7)
        _stages(inset, stages)
    return _finish(fig, axes)


def figure_controls(results: dict, stages=(), units=None):
    """Fig. 6: commanded u_i(t) [N·m, or N]."""
    first = _base(results)
    units = _units(units, first.nv)
    fig, axes = _axes(first.nv, "Fig. 6 — control signals (commanded u)")
    for i, ax in enumerate(axes):
        for kind, r in results.items():
            ax.plot(r.t, r.u[:, i], **_run_style(kind, r))
            _mark_divergence(ax, kind, r, r.u[:, i])
        _limit_to_finished(ax, results, lambda r, i=i: r.u[:, i])
        ax.set_ylabel(f"$u$ {first.joint_names[i]}\n[{units[i].effort}]")
        _stages(ax, stages)
    return _finish(fig, axes)


def figure_observer(result, stages=(), units=None):
    """Fig. 7: measured q_i against the ESO estimate x̂1_i [rad, or m]."""
    units = _units(units, result.nv)
    fig, axes = _axes(result.nv, f"Fig. 7 — measured and ESO-estimated positions ({result.controller})")
    q = _angles(result, "q")
    for i, ax in enumerate(axes):
        ax.plot(result.t, q[:, i], color="k", linewidth=1.6, label="measured $x_1$")
        ax.plot(result.t, result.x_hat[:, 0, i], color="tab:red", linestyle="--", linewidth=1.0,
                label=r"ESO $\hat x_1$")
        ax.set_ylabel(f"{result.joint_names[i]}\n[{units[i].position}]")
        _stages(ax, stages)
    return _finish(fig, axes)


def figure_disturbance(result, stages=(), units=None):
    """Fig. 8: true lumped uncertainty Δd (16) and the ESO estimate −M x̂3 [N·m, or N]."""
    units = _units(units, result.nv)
    fig, axes = _axes(result.nv, f"Fig. 8 — lumped uncertainty and ESO estimate ({result.controller})")
    for i, ax in enumerate(axes):
        ax.plot(result.t, result.disturbance[:, i], color="k", linewidth=1.4,
                label=r"true $\Delta d$")
        ax.plot(result.t, result.disturbance_estimate[:, i], color="tab:red", linestyle="--",
                linewidth=1.0, label=r"ESO $-M\hat x_3$")
        lo, hi = np.percentile(result.disturbance[:, i], [0.5, 99.5])
        pad = 0.3 * max(hi - lo, 1e-3)
        ax.set_ylim(lo - pad, hi + pad)
        ax.set_ylabel(rf"$\Delta d$ {result.joint_names[i]}" + f"\n[{units[i].effort}]")
        _stages(ax, stages)
    return _finish(fig, axes)


def _units(units, nv: int) -> tuple:
    """``units`` as a tuple of nv :class:`~ftc_pin.model.units.JointUnits`; None: all revolute."""
    from ftc_pin.model.units import REVOLUTE

    return (REVOLUTE,) * nv if units is None else tuple(units)


def _angles(result, key: str) -> np.ndarray:
    """Joint angles (nv columns): ``position`` / ``position_ref`` (offsets from neutral)."""
    return result.arrays["position" if key == "q" else "position_ref"]


def write_paper_figures(results: dict, out_dir, stages=(10.0, 15.0, 20.0), observer_run="ftbceso",
                        dpi=120, units=None) -> list[Path]:
    """Write fig4.png … fig8.png into ``out_dir`` (each atomically); returns their paths.

    ``units``: per joint (:class:`~ftc_pin.model.units.JointUnits`), for the axis labels;
    None: every joint revolute (rad, N·m).
    """
    plt = _pyplot()
    out_dir = Path(out_dir)
    observed = results.get(observer_run) or next(iter(results.values()))
    figures = [
        ("fig4.png", figure_outputs(results, stages, units=units)),
        ("fig5.png", figure_errors(results, stages, units=units)),
        ("fig6.png", figure_controls(results, stages, units=units)),
        ("fig7.png", figure_observer(observed, stages, units=units)),
        ("fig8.png", figure_disturbance(observed, stages, units=units)),
    ]
    paths = []
    for name, fig in figures:
        path = out_dir / name
        save_figure(fig, path, dpi=dpi)
        plt.close(fig)
        paths.append(path)
    return paths


def quick_plot(result, kind: str = "errors", ax=None):
    """One figure of one run (``SimResult.plot``)."""
    makers = {"outputs": lambda: figure_outputs({result.controller: result}),
              "errors": lambda: figure_errors({result.controller: result}),
              "controls": lambda: figure_controls({result.controller: result}),
              "observer": lambda: figure_observer(result),
              "disturbance": lambda: figure_disturbance(result)}
    if kind not in makers:
        from ftc_pin.exceptions import InvalidParameter

        raise InvalidParameter(f"unknown plot '{kind}'; choose one of {', '.join(makers)}.")
    return makers[kind]()
