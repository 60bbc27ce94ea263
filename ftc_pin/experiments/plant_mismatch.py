r"""Plant mismatch: which controllers keep their funnel when the MuJoCo plant is not their model (issue 25).

Every controller is built on the arm's Pinocchio model (its nominal model, as always) and run
on the arm's default scenario (:func:`~ftc_pin.presets.arms.default_scenario`: friction,
saturation, the end-effector force, the faults) against

* the Pinocchio plant (plant = model: the reference row of each controller), and
* the MuJoCo plant compiled from the same URDF under each :class:`MismatchCase`: MuJoCo's
  own integrators at parity (``implicitfast``, ``rk4``), then one effect at a time that only
  the plant has — rotor **armature** (0.01, 0.1 kg·m² added to M's diagonal: the reflected
  inertia of geared motors, which URDFs usually omit), viscous **joint damping** (0.5, 2
  N·m·s/rad), and **joint ranges** enforced (MuJoCo's soft limit constraint; Pinocchio's
  plant has none).

Per run: ISE and max |e| over the scenario's metrics window, the funnel's exit episodes and
samples outside it (the output constraint the paper is about: *kept* means 0 exits), the
RMS and max joint gap to the same controller on the Pinocchio plant, and whether it diverged
(a diverged run is a row like the others). The default law (``Recovery()``) runs, as in every
any-arm workflow.

``python examples/plant_mismatch.py`` runs it on the paper's arm, the UR5 and the Panda and
writes the table and figure of docs/results/mujoco.md's mismatch study.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ftc_pin.plant.mujoco_plant import MujocoOptions


@dataclass(frozen=True)
class MismatchCase:
    """One MuJoCo plant setting.

    Attributes:
        label: its name in tables ("armature 0.1").
        options: the :class:`~ftc_pin.plant.mujoco_plant.MujocoOptions` it builds.
        parity: True when the plant has nothing the model lacks (only the integrator differs).
    """

    label: str
    options: MujocoOptions = field(default_factory=MujocoOptions)
    parity: bool = False


#: the cases of the study (docs/results/mujoco.md) (module docstring)
DEFAULT_CASES: tuple[MismatchCase, ...] = (
    MismatchCase("implicitfast", MujocoOptions(), parity=True),
    MismatchCase("rk4", MujocoOptions(integrator="rk4"), parity=True),
    MismatchCase("armature 0.01", MujocoOptions(armature=0.01)),
    MismatchCase("armature 0.1", MujocoOptions(armature=0.1)),
    MismatchCase("damping 0.5", MujocoOptions(damping=0.5)),
    MismatchCase("damping 2", MujocoOptions(damping=2.0)),
    MismatchCase("ranges enforced", MujocoOptions(enforce_ranges=True)),
)


@dataclass(frozen=True)
class MismatchRow:
    """One controller on one plant.

    Attributes:
        arm, controller, plant: the arm's name, the registry name, "pinocchio" or the case label.
        status: "ok", "diverged" or "error".
        ise: Σ e1² over the metrics window [rad²] (NaN when it did not run).
        max_abs_error: max |e1| over the window [rad].
        funnel_exits: exit episodes from the funnel (whole run).
        funnel_samples: samples outside the funnel (whole run).
        gap_rms, gap_max: RMS and max of q_plant − q_pinocchio over the run [rad] (0 for the
            Pinocchio row; NaN when either run stopped early).
        message: why it diverged or failed, else "".
    """

    arm: str
    controller: str
    plant: str
    status: str
    ise: float
    max_abs_error: float
    funnel_exits: int
    funnel_samples: int
    gap_rms: float
    gap_max: float
    message: str = ""

    @property
    def kept_funnel(self) -> bool:
        """Ran to the end without leaving the funnel."""
        return self.status == "ok" and self.funnel_exits == 0


def _row(arm: str, controller: str, plant: str, outcome, reference) -> MismatchRow:
    m = outcome.metrics
    gap_rms = gap_max = float("nan")
    if outcome.result is not None and reference is not None and \
            outcome.result.q.shape == reference.q.shape:
        gap = outcome.result.q - reference.q
        gap_rms, gap_max = float(np.sqrt(np.mean(gap ** 2))), float(np.abs(gap).max())
    if m is None:
        return MismatchRow(arm, controller, plant, outcome.status, float("nan"), float("nan"),
                           -1, -1, gap_rms, gap_max, outcome.message)
    return MismatchRow(arm, controller, plant, outcome.status, float(m.ise),
                       float(m.max_abs_error), int(m.funnel_violations),
                       int(m.funnel_violation_samples), gap_rms, gap_max, outcome.message or "")


def mismatch_study(robot, controllers: Sequence[str], *, cases: Sequence[MismatchCase] = DEFAULT_CASES,
                   duration: float = 30.0, progress=None) -> list[MismatchRow]:
    """Run ``controllers`` on the Pinocchio plant and on each MuJoCo case (module docstring).

    Args:
        robot: the arm (a URDF-based :class:`~ftc_pin.model.robot_model.RobotModel`).
        controllers: registry names.
        cases: the MuJoCo settings.
        duration: simulated time [s] of the default scenario.
        progress: called with (controller, plant label) before each run, or None.

    Returns:
        One :class:`MismatchRow` per controller and plant, the Pinocchio row first.
    """
    from ftc_pin.plant.mujoco_plant import MujocoPlant
    from ftc_pin.presets.arms import default_gains, default_scenario
    from ftc_pin.sim.outcome import run_outcome

    scenario = default_scenario(robot, duration=duration)
    gains = default_gains(robot, scenario)
    plants = [(case.label, MujocoPlant.from_robot(robot, case.options)) for case in cases]
    rows: list[MismatchRow] = []
    for name in controllers:
        controller = gains.controller(name, robot)
        if progress is not None:
            progress(name, "pinocchio")
        reference = run_outcome(controller, scenario, keep_result=True)
        ref_result = reference.result if reference.status == "ok" else None
        rows.append(_row(robot.name, name, "pinocchio", reference, ref_result))
        for label, plant in plants:
            if progress is not None:
                progress(name, label)
            outcome = run_outcome(controller, scenario, plant, keep_result=True)
            rows.append(_row(robot.name, name, label, outcome, ref_result))
    return rows


def mismatch_markdown(rows: Sequence[MismatchRow]) -> str:
    """One table per arm: controllers down, plants across; each cell ``exits · ISE`` (✗ = diverged)."""
    lines: list[str] = []
    for arm in dict.fromkeys(r.arm for r in rows):
        mine = [r for r in rows if r.arm == arm]
        plants = list(dict.fromkeys(r.plant for r in mine))
        lines += [f"**{arm}** — funnel exits · ISE [rad²] over the metrics window "
                  "(0 exits: the funnel kept; ✗: diverged)", "",
                  "| controller | " + " | ".join(plants) + " |",
                  "|---|" + "---:|" * len(plants)]
        for controller in dict.fromkeys(r.controller for r in mine):
            cells = []
            for plant in plants:
                r = next(x for x in mine if x.controller == controller and x.plant == plant)
                if r.status != "ok":
                    cells.append("✗" if r.status == "diverged" else "error")
                else:
                    cells.append(f"{r.funnel_exits} · {r.ise:.3g}")
            lines.append(f"| {controller} | " + " | ".join(cells) + " |")
        gaps = [r for r in mine if r.plant != "pinocchio" and np.isfinite(r.gap_rms)]
        if gaps:
            lines += ["", "RMS joint gap to the Pinocchio plant [rad], median over controllers: "
                      + ", ".join(f"{p} {np.median([r.gap_rms for r in gaps if r.plant == p]):.2g}"
                                  for p in plants if any(r.plant == p for r in gaps)) + "."]
        lines.append("")
    return "\n".join(lines)


def mismatch_figure(rows: Sequence[MismatchRow], path) -> None:
    """Per arm, a grid controllers × plants: colour log10(ISE / ISE on Pinocchio), text = exits."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ftc_pin._outputs import save_figure

    arms = list(dict.fromkeys(r.arm for r in rows))
    fig, axes = plt.subplots(1, len(arms), figsize=(5.2 * len(arms), 4.6), squeeze=False)
    image = None
    for ax, arm in zip(axes[0], arms):
        mine = [r for r in rows if r.arm == arm]
        plants = list(dict.fromkeys(r.plant for r in mine))
        names = list(dict.fromkeys(r.controller for r in mine))
        grid = np.full((len(names), len(plants)), np.nan)
        for i, c in enumerate(names):
            base = next(r for r in mine if r.controller == c and r.plant == "pinocchio")
            for j, p in enumerate(plants):
                r = next(x for x in mine if x.controller == c and x.plant == p)
                text = "✗" if r.status != "ok" else str(r.funnel_exits)
                if r.status == "ok" and base.status == "ok" and base.ise > 0:
                    grid[i, j] = np.log10(max(r.ise, 1e-300) / base.ise)
                ax.text(j, i, text, ha="center", va="center", fontsize=8,
                        color="black" if r.kept_funnel else "crimson")
        image = ax.imshow(grid, cmap="coolwarm", vmin=-1, vmax=1, aspect="auto")
        ax.set_xticks(range(len(plants)), plants, rotation=40, ha="right", fontsize=8)
        ax.set_yticks(range(len(names)), names, fontsize=8)
        ax.set_title(f"{arm}", fontsize=10)
    if image is not None:
        fig.colorbar(image, ax=axes[0].tolist(), shrink=0.8,
                     label="log10(ISE / ISE on Pinocchio's plant)")
    fig.suptitle("Funnel exits per controller and plant (red: left the funnel or diverged)",
                 fontsize=10)
    save_figure(fig, path, dpi=110, bbox_inches="tight")
    plt.close(fig)
