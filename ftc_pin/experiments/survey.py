"""The default scenario on many arms: one table row per URDF, the evidence that gains carry.

:func:`survey` loads each :class:`SurveyEntry` exactly as ``ftc-pin simulate
--urdf PATH`` / ``--robot NAME`` does with no other flag (the intake rules of
:mod:`ftc_pin.model.intake`, the default scenario and gains of
:mod:`ftc_pin.presets.arms`), runs BC, BCESO and FTBCESO, and returns one
row per arm: source, nq/nv, locked joints, where the effort limits came from,
the ISE of each controller, FTBCESO's funnel exits after the initial
transient (episodes starting at or after the metrics window's start, 2 s),
µs per simulated step of the FTBCESO run, and a status. A broken file or a
diverged run is a row with its status, never an exception.

:func:`default_corpus` lists the paper's 2-link URDF (scaled default scenario,
not the paper's own gains) and real arm URDFs shipped by PyPI packages:
example-robot-data (its own loader), pybullet's ``pybullet_data`` and the
Robotics Toolbox's ``rtb-data``; entries of packages that are not installed
are skipped with a notice (``pip install 'ftc-pin[survey]'``).
"""

from __future__ import annotations

import csv
import importlib
import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

from ftc_pin._outputs import atomic_write, save_figure, write_text, writing_into
from ftc_pin.exceptions import FtcPinError

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class SurveyEntry:
    """One arm of a survey.

    Attributes:
        label: the row's name.
        source: where the URDF comes from (package name).
        robot: an example-robot-data name, or None.
        urdf: a URDF path, or None.
    """

    label: str
    source: str
    robot: str | None = None
    urdf: str | None = None


#: example-robot-data arms (fixed base, one chain once grippers are locked).
EXAMPLE_ARMS = ("ur3", "ur5", "ur10", "ur3_limited", "ur5_limited", "ur10_limited", "ur5_gripper",
                "panda", "z1", "xarm7", "kinova", "talos_arm", "bravo7_no_ee", "bravo7_gripper")
#: (package module, path function, relative URDF paths).
PACKAGE_ARMS = (
    ("pybullet_data", "getDataPath", ("kuka_iiwa/model.urdf", "franka_panda/panda.urdf",
                                      "xarm/xarm6_robot.urdf", "xarm/xarm6_with_gripper.urdf")),
    ("rtbdata", None, ("xacro/abb_irb140_description/urdf/irb140.urdf",
                       "xacro/kuka_description/kuka_lbr_iiwa/urdf/lbr_iiwa_14_r820.urdf",
                       "xacro/kuka_description/kuka_kr16/urdf/kr16_2.urdf",
                       "xacro/kuka_description/kuka_kr120/urdf/kr120r2500pro.urdf",
                       "xacro/kuka_description/kuka_kr210/urdf/kr210l150.urdf",
                       "xacro/unimation_puma560_description/urdf/puma560_robot.urdf",
                       "xacro/lynxmotion_al5d_description/urdf/al5d_robot.urdf")),
)
_PACKAGE_NAMES = {"pybullet_data": "pybullet", "rtbdata": "rtb-data"}


def default_corpus() -> list[SurveyEntry]:
    """The real arms of :data:`EXAMPLE_ARMS` and :data:`PACKAGE_ARMS` that are installed."""
    from example_robot_data import getModelPath

    from ftc_pin.resources import two_link_urdf

    entries = [SurveyEntry("paper 2-link", "ftc_pin", urdf=str(two_link_urdf()))]
    entries += [SurveyEntry(name, "example-robot-data", robot=name) for name in EXAMPLE_ARMS]

    ur = Path(getModelPath("ur_description/urdf/ur3_robot.urdf")) / "ur_description/urdf/ur3_robot.urdf"
    if ur.is_file():   # the real UR3 (the 'ur3' loader reads ur5_robot.urdf)
        entries.insert(2, SurveyEntry("ur3_robot.urdf", "example-robot-data", urdf=str(ur)))
    for module, getter, paths in PACKAGE_ARMS:
        try:
            mod = importlib.import_module(module)
        except ImportError:
            logger.warning("survey: %s is not installed (pip install %s): its %d arms are skipped",
                           module, _PACKAGE_NAMES[module], len(paths))
            continue
        # an installed package's module: __file__ is set
        root = Path(getattr(mod, getter)()) if getter else Path(cast(str, mod.__file__)).parent
        for rel in paths:
            entries.append(SurveyEntry(Path(rel).stem if module == "rtbdata" else
                                       f"{Path(rel).parent.name}/{Path(rel).stem}",
                                       _PACKAGE_NAMES[module], urdf=str(root / rel)))
    return entries


def parse_entries(items) -> list[SurveyEntry]:
    """Entries from command-line words: an existing path (or a *.urdf) is a URDF, else a robot name."""
    from ftc_pin.model.urdf_checks import arm_label

    out = []
    for item in items:
        if item.endswith(".urdf") or Path(item).exists():
            out.append(SurveyEntry(arm_label(item), "path", urdf=item))
        else:
            out.append(SurveyEntry(item, "example-robot-data", robot=item))
    return out


#: the paper's three, the survey's default controllers
PAPER_THREE = ("bc", "bceso", "ftbceso")
COLUMNS = ("arm", "source", "nq", "nv", "locked", "effort_limits", "ise_bc", "ise_bceso",
           "ise_ftbceso", "ftbceso_exits", "us_per_step", "status")
#: the MuJoCo plant's columns (``mujoco`` given): FTBCESO's RMS joint gap to the Pinocchio run
#: [rad], its ISE on MuJoCo, and what happened there
MUJOCO_COLUMNS = ("mujoco_gap_rms", "mujoco_ise_ftbceso", "mujoco_status")


#: the start of a row's status when MuJoCo did not import the arm
NOT_ON_MUJOCO = "not run on MuJoCo"


def not_on_mujoco(row) -> bool:
    """Whether ``row`` asked for the MuJoCo plant and MuJoCo did not import its arm."""
    return str(row.get("mujoco_status", "")).startswith("not imported")


def columns(controllers=PAPER_THREE, mujoco: bool = False) -> tuple[str, ...]:
    """The table's columns for these controllers (BC and FTBCESO among them) and plants."""
    ise = tuple(f"ise_{k}" for k in controllers)
    return (COLUMNS[:6] + ise + COLUMNS[9:11] + (MUJOCO_COLUMNS if mujoco else ())
            + ("status",))


def survey_arm(entry: SurveyEntry, *, duration: float = 30.0, engine: str = "auto",
               controllers=PAPER_THREE, mujoco=None) -> dict:
    """One row of the table (see the module docstring); never raises an FtcPinError.

    ``controllers``: registered names (BC and FTBCESO among them: the status compares them);
    ``mujoco``: :class:`~ftc_pin.plant.mujoco_plant.MujocoOptions` to run FTBCESO on the MuJoCo
    plant too and record its gap, or None. A row asked for the MuJoCo plant is "ok" only when
    it ran there without diverging; an arm MuJoCo cannot import is "not run on MuJoCo (…)".
    """
    from ftc_pin.model.loading import load_robot
    from ftc_pin.presets.arms import default_gains, default_scenario
    from ftc_pin.sim.metrics import run_metrics
    from ftc_pin.sim.simulator import simulate

    row: dict[str, Any] = dict.fromkeys(columns(controllers, mujoco is not None), "")
    row.update(arm=entry.label, source=entry.source)
    try:
        robot, _ = load_robot(entry.urdf, entry.robot)
    except FtcPinError as exc:
        row["status"] = f"refused: {exc}"
        return row
    intake = robot.intake
    row.update(nq=robot.nq, nv=robot.nv, locked=len(intake.locked),
               effort_limits=intake.effort_source)
    try:
        scenario = default_scenario(robot, duration=duration)
        gains = default_gains(robot, scenario)
        status = []
        reference = None
        for kind in controllers:
            start = time.perf_counter()
            result = simulate(gains.controller(kind, robot), scenario, engine=engine,
                              on_divergence="record")
            wall = time.perf_counter() - start
            metrics = run_metrics(result, scenario.metrics_window, cut_to_run=True)
            row[f"ise_{kind}"] = metrics.ise
            if result.divergence is not None:
                status.append(f"{kind} diverged")
            elif result.degenerate:         # finished, but no evidence (sim/degenerate.py)
                status.append(f"{kind} degenerate: {result.degenerate}")
            if kind == "ftbceso":
                reference = result
                t0 = scenario.metrics_window[0]
                row["ftbceso_exits"] = sum(1 for v in result.funnel_violations() if v.start >= t0)
                row["us_per_step"] = 1e6 * wall / max(len(result.arrays["t"]) - 1, 1)
        if mujoco is not None and reference is not None:
            _mujoco_columns(row, robot, gains, scenario, engine, mujoco, reference)
    except FtcPinError as exc:
        row["status"] = f"error: {exc}"
        return row
    ok = (not status and row["ftbceso_exits"] == 0
          and math.isfinite(row["ise_ftbceso"]) and row["ise_ftbceso"] < row["ise_bc"])
    row["status"] = "ok" if ok else "; ".join(status) or (
        "FTBCESO leaves the funnel" if row["ftbceso_exits"] else "FTBCESO ISE not below BC")
    if mujoco is not None and row["mujoco_status"] != "ok":     # asked for, not run well there
        where = (f"{NOT_ON_MUJOCO} ({row['mujoco_status']})"
                 if not_on_mujoco(row)
                 else f"FTBCESO {row['mujoco_status'] or 'not run'} on MuJoCo")
        row["status"] = where if ok else f"{row['status']}; {where}"
    return row


def _mujoco_columns(row, robot, gains, scenario, engine, options, reference) -> None:
    """FTBCESO on the MuJoCo plant of the same URDF: its gap to ``reference`` and its ISE."""
    import numpy as np

    from ftc_pin.plant.mujoco_plant import MujocoPlant
    from ftc_pin.sim.metrics import run_metrics
    from ftc_pin.sim.simulator import simulate

    try:
        plant = MujocoPlant.from_robot(robot, options)
    except FtcPinError as exc:          # an import limitation: one line, the row stays
        row["mujoco_status"] = f"not imported: {exc}"
        return
    result = simulate(gains.controller("ftbceso", robot), scenario, plant=plant, engine=engine,
                      on_divergence="record")
    m = min(len(result.t), len(reference.t))
    row["mujoco_gap_rms"] = float(np.sqrt(np.mean((result.q[:m] - reference.q[:m]) ** 2)))
    row["mujoco_ise_ftbceso"] = run_metrics(result, scenario.metrics_window, cut_to_run=True).ise
    row["mujoco_status"] = "diverged" if result.divergence is not None else "ok"


def survey(entries, *, duration: float = 30.0, engine: str = "auto", progress=None,
           controllers=PAPER_THREE, mujoco=None) -> list[dict]:
    """Rows of :func:`survey_arm` for ``entries``; ``progress(i, n, label)`` before each arm."""
    rows = []
    for i, entry in enumerate(entries):
        if progress is not None:
            progress(i, len(entries), entry.label)
        rows.append(survey_arm(entry, duration=duration, engine=engine, controllers=controllers,
                               mujoco=mujoco))
    return rows


def _fmt(value) -> str:
    if isinstance(value, float):
        return f"{value:.3g}"
    return str(value)


def survey_files(stem: str = "survey") -> tuple[str, ...]:
    """The files ``ftc-pin survey --name STEM`` writes (declared before any work).

    Raises:
        OutputPathError: ``stem`` is not a plain file name (a folder part, "..", empty), which
            would put the files outside ``--out``.
    """
    from ftc_pin.exceptions import OutputPathError
    from ftc_pin.provenance import PROVENANCE_FILE

    text = str(stem)
    if not text.strip() or text in (".", "..") or any(c in text for c in ("/", "\\", "\0")) \
            or Path(text).is_absolute():
        raise OutputPathError(text, "--name must be a plain file name (no folder, no '..'): the "
                                    "files go into --out; give the folder with --out and the "
                                    "name alone, e.g. --out results/survey --name arms.")
    return (f"{stem}.csv", f"{stem}.md", f"{stem}.png", PROVENANCE_FILE)


def write_table(rows, out_dir, *, stem: str = "survey", command: str | None = None,
                settings: dict | None = None) -> dict:
    """Write ``stem``.csv, .md and .png into ``out_dir`` with their provenance; return their paths.

    Each file is written atomically under the output rule of :mod:`ftc_pin._outputs`.

    Args:
        rows: rows of :func:`survey_arm`.
        out_dir: the folder (created).
        stem: the files' name without suffix.
        command: the command line recorded in ``provenance.json`` (default: this process's).
        settings: what else decided the rows (duration, engine, the arms asked for).
    """
    from ftc_pin.provenance import write_provenance

    out = Path(out_dir)
    names = survey_files(stem)      # a plain name, checked before anything is written
    paths = {k: out / f"{stem}.{k}" for k in ("csv", "md", "png")}

    def write_csv(tmp: Path) -> None:
        with open(tmp, "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=list(rows[0]) if rows else list(COLUMNS))
            writer.writeheader()
            writer.writerows(rows)

    with writing_into(out, "survey", names=names):
        atomic_write(paths["csv"], write_csv)
        write_text(paths["md"], markdown(rows))
        plot(rows, paths["png"])
        write_provenance(out, paths.values(), command=command,
                         settings={"law": "default (Recovery(): every recovery mechanism on)",
                                   "scenario": "presets/arms.py default_scenario, default_gains",
                                   **(settings or {})})
    return paths


def markdown(rows) -> str:
    """The table as GitHub Markdown (statuses cut to one short line)."""
    keys = list(rows[0]) if rows else list(COLUMNS)
    kinds = [k[4:] for k in keys if k.startswith("ise_")]
    mj = [k for k in MUJOCO_COLUMNS if k in keys]
    names = {"mujoco_gap_rms": "MuJoCo gap [rad]", "mujoco_ise_ftbceso": "ISE FTBCESO on MuJoCo",
             "mujoco_status": "MuJoCo"}
    head = (["arm", "source", "nq/nv", "locked", "effort limits"]
            + [f"ISE {k.upper()} [rad²]" if i == 0 else f"ISE {k.upper()}"
               for i, k in enumerate(kinds)]
            + ["FTBCESO exits", "µs/step"] + [names[k] for k in mj] + ["status"])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        status = str(r["status"])
        status = status if len(status) <= 90 else status[:87] + "..."
        cells = ([r["arm"], r["source"], f"{r['nq']}/{r['nv']}", r["locked"], r["effort_limits"]]
                 + [_fmt(r[f"ise_{k}"]) for k in kinds]
                 + [r["ftbceso_exits"], _fmt(r["us_per_step"])]
                 + [_fmt(r[k]) if k != "mujoco_status" else str(r[k])[:60] for k in mj]
                 + [status])
        lines.append("| " + " | ".join(str(c).replace("|", "/") for c in cells) + " |")
    return "\n".join(lines) + "\n"


def plot(rows, path) -> None:
    """ISE of the three controllers per arm (log scale); arms that did not run are left out."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    ran = [r for r in rows if isinstance(r["ise_bc"], float)]
    kinds = [k[4:] for k in (rows[0] if rows else COLUMNS) if k.startswith("ise_")]
    fig, ax = plt.subplots(figsize=(max(6.0, (0.15 * len(kinds) + 0.05) * len(ran) + 2), 4.2))
    x = np.arange(len(ran))
    width = 0.8 / max(len(kinds), 1)
    palette = plt.get_cmap("tab10")
    for k, kind in enumerate(kinds):
        values = [max(r[f"ise_{kind}"], 1e-12) if isinstance(r[f"ise_{kind}"], float) else np.nan
                  for r in ran]
        ax.bar(x + (k - (len(kinds) - 1) / 2) * width, values, width=width,
               color=palette(k % 10), label=kind.upper())
    for i, r in enumerate(ran):
        if r["ftbceso_exits"]:
            ax.annotate(f"{r['ftbceso_exits']} exits", (i, r["ise_ftbceso"]), fontsize=6,
                        rotation=90, ha="center", va="bottom")
    ax.set_yscale("log")
    ax.set_xticks(x, [r["arm"] for r in ran], rotation=70, ha="right", fontsize=7)
    ax.set_ylabel("ISE over 2–30 s [rad²]")
    ax.set_title(f"Default scenario and gains on {len(ran)} arms, no per-arm flag")
    ax.legend(fontsize=8, ncol=3, loc="lower left")
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)


__all__ = ["COLUMNS", "EXAMPLE_ARMS", "MUJOCO_COLUMNS", "NOT_ON_MUJOCO", "PACKAGE_ARMS",
           "PAPER_THREE", "SurveyEntry", "columns", "default_corpus", "markdown", "not_on_mujoco",
           "parse_entries", "plot", "survey", "survey_arm", "write_table"]
