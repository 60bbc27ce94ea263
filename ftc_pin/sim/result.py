"""Simulation results as one data object, with stable export keys.

Array keys (``T`` samples at t = k·dt, k = 0..n_steps):

============================  ==============  =====================================
key                           shape           meaning
============================  ==============  =====================================
``t``                         (T,)            time [s]
``q``                         (T, nq)         joint configuration
``v``                         (T, nv)         joint velocity x2 [rad/s]
``position``                  (T, nv)         q ⊖ neutral: joint angles (= q without continuous joints)
``position_ref``              (T, nv)         q_d ⊖ neutral
``q_ref``                     (T, nq)         reference configuration q_d
``v_ref``                     (T, nv)         reference velocity ẋd [rad/s]
``e``                         (T, nv)         tracking error e1 = q ⊖ q_d [rad]
``z``                         (T, nv)         transformed error (24)
``u``                         (T, nv)         command [N·m], held over the step: sat(u_law) with the
                                              known limits (u_law itself in strict mode)
``tau``                       (T, nv)         torque applied to the plant, (12) [N·m]
``x_hat``                     (T, 3, nv)      ESO state x̂1 (as offset from neutral), x̂2, x̂3
``disturbance``               (T, nv)         true lumped disturbance Δd of (16) relative to u [N·m]
``disturbance_estimate``      (T, nv)         ESO estimate −M x̂3 [N·m]
``mu``                        (T, nv)         funnel width μ_i(t) of the run [rad] (21), per joint
                                              (differs from the nominal μ(t) after a reset)
``lower``, ``upper``          (T, nv)         funnel bounds −σ1 μ_i, σ2 μ_i [rad]
``outside``                   (T, nv) bool    e1 left the run's funnel (20) at that sample
                                              (the sample of a funnel reset, if resets are on)
``saturated``                 (T, nv) bool    the law asked for |u_law| > u_m
============================  ==============  =====================================

Optional keys (a result of ftc_pin ≥ issue 26; older files load without them), the fault
diagnoser's records (:mod:`ftc_pin.sim.diagnosis`): ``residual`` (T, nv) the momentum
residual's innovation ρ [N·m]; ``diagnosis_kind`` (T, nv) int8 the kind code (0: no alarm);
``alpha_hat``, ``bias_hat`` (T, nv) the estimates α̂ and ũ̂ [N·m] (1 and 0 without an alarm).
The diagnoses as events: ``metadata["diagnosis"]`` (:attr:`SimResult.diagnoses`).
"""

from __future__ import annotations

import csv
import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ftc_pin._outputs import atomic_write
from ftc_pin.exceptions import InvalidParameter, InvalidType, OutputPathError, ResultFileError

ARRAY_KEYS = ("t", "q", "v", "position", "position_ref", "q_ref", "v_ref", "e", "z", "u", "tau", "x_hat",
              "disturbance", "disturbance_estimate", "mu", "lower", "upper", "outside", "saturated")
_META_KEYS = ("robot", "controller", "joint_names", "dt", "integrator")
_REQUIRED_ARRAYS = ARRAY_KEYS


def _export_path(path, suffix: str | None) -> Path:
    """The file an export writes: ``path`` (with ``suffix`` appended when it lacks it).

    Raises:
        InvalidType: not a path; OutputPathError: empty, or an existing folder.
    """
    import os

    if not isinstance(path, (str, os.PathLike)) or not str(path).strip():
        raise InvalidType(f"the export path must be a file name (str or Path), got {path!r}.")
    path = Path(path)
    if path.is_dir():
        raise OutputPathError(path, "is a folder; give a file name"
                                    + (f" ending in {suffix}." if suffix else "."))
    if suffix and path.suffix.lower() != suffix:
        path = path.with_name(path.name + suffix)
    if path.is_dir():
        raise OutputPathError(path, "is a folder; give another file name.")
    return path


@dataclass(frozen=True)
class FunnelViolation:
    """One episode of e1 outside the funnel.

    Attributes:
        joint: joint name.
        start: first sample time outside [s].
        end: last sample time outside [s].
        samples: number of samples outside.
    """

    joint: str
    start: float
    end: float
    samples: int


@dataclass(frozen=True)
class Divergence:
    """Where and why a run diverged (its result stops at the last finite step).

    Attributes:
        t: time of the first non-finite (or too fast) value [s].
        joint: the joint it appeared on.
        quantity: what was not finite (e.g. "joint velocity v").
        message: the one-line explanation (that of :class:`~ftc_pin.exceptions.SimulationDiverged`).
        stopped_by: "divergence" (a non-finite or too fast state) or "law" (the law raised or
            stalled: :class:`~ftc_pin.exceptions.ControllerFailed`).
    """

    t: float
    joint: str
    quantity: str
    message: str
    stopped_by: str = "divergence"


@dataclass
class SimResult:
    """Time series of one run (see the module table) plus metadata.

    Attributes:
        arrays: the time series, keyed as in :data:`ARRAY_KEYS`.
        robot: robot label; controller: controller label.
        joint_names: one name per DoF (nv).
        dt: step [s]; integrator: scheme name.
        metadata: free-form JSON-friendly extras (gains, scenario summary).
    """

    arrays: dict
    robot: str
    controller: str
    joint_names: list
    dt: float
    integrator: str
    metadata: dict = field(default_factory=dict)

    def __post_init__(self):
        missing = [k for k in ARRAY_KEYS if k not in self.arrays]
        if missing:
            raise InvalidParameter(f"SimResult is missing arrays: {missing}; build it with "
                                   "simulate() or SimResult.from_npz.")
        for value in self.arrays.values():
            value.flags.writeable = False

    def __getattr__(self, name):
        arrays = self.__dict__.get("arrays")
        if arrays is not None and name in arrays:
            return arrays[name]
        raise AttributeError(name)

    @property
    def nv(self) -> int:
        """Number of joints (velocity dimension)."""
        return len(self.joint_names)

    @property
    def divergence(self) -> Divergence | None:
        """How the run diverged, or None for a run that finished (see ``simulate(on_divergence=)``)."""
        d = self.metadata.get("divergence")
        return None if d is None else Divergence(float(d["t"]), str(d["joint"]),
                                                 str(d["quantity"]), str(d["message"]),
                                                 str(d.get("stopped_by", "divergence")))

    @property
    def degenerate(self) -> str:
        """Why the finished run means nothing ("" when it does): :mod:`ftc_pin.sim.degenerate`."""
        return str(self.metadata.get("degenerate") or "")

    @property
    def diagnoses(self) -> list[dict]:
        """The fault diagnoses of the run, in time order.

        ``metadata["diagnosis"]``: detection time, joint, kind, α̂, ũ̂, when cleared
        (:class:`~ftc_pin.sim.diagnosis_events.DiagnosisEvent`).
        """
        return list(self.metadata.get("diagnosis") or [])

    def window_mask(self, t0: float, t1: float) -> np.ndarray:
        """Boolean mask of samples with t0 <= t <= t1 (a small tolerance on the grid)."""
        t = self.arrays["t"]
        tol = 1e-9
        return (t >= t0 - tol) & (t <= t1 + tol)

    def funnel_violations(self) -> list[FunnelViolation]:
        """Episodes of e1 outside the funnel, per joint, in time order."""
        out = []
        t = self.arrays["t"]
        for j, name in enumerate(self.joint_names):
            mask = self.arrays["outside"][:, j].astype(np.int8)
            edges = np.diff(np.concatenate([[0], mask, [0]]))
            starts = np.flatnonzero(edges == 1)
            ends = np.flatnonzero(edges == -1) - 1
            for s, e in zip(starts, ends):
                out.append(FunnelViolation(name, float(t[s]), float(t[e]), int(e - s + 1)))
        return sorted(out, key=lambda v: v.start)

    # ------------------------------------------------------------ export
    def to_npz(self, path) -> Path:
        """Write all arrays and the metadata (as JSON under ``meta``) to ``path``, atomically.

        A name without the ``.npz`` suffix gets it (as ``np.savez`` does); the path
        returned is the file written.

        Raises:
            OutputPathError: ``path`` is a folder, or a file ftc_pin may not replace.
            WriteFailed: the file could not be written (nothing is left behind).
        """
        path = _export_path(path, ".npz")
        meta = {"robot": self.robot, "controller": self.controller,
                "joint_names": list(self.joint_names), "dt": self.dt,
                "integrator": self.integrator, "metadata": self.metadata}
        return atomic_write(path, lambda tmp: np.savez_compressed(
            tmp, **self.arrays, meta=np.array(json.dumps(meta))))

    @classmethod
    def from_npz(cls, path) -> "SimResult":
        """Read a file written by :meth:`to_npz`.

        Raises:
            ResultFileError: the file is missing, not an .npz archive, or not one
                :meth:`to_npz` wrote (no ``meta`` entry, truncated arrays).
        """
        path = Path(path)
        if not path.is_file():
            raise ResultFileError(f"result file not found: '{path}'. Check the path.")
        if not zipfile.is_zipfile(path):
            raise ResultFileError(f"'{path}' is not an .npz archive (corrupt, truncated or "
                                  "another kind of file). Re-run the simulation to write it again.")
        def refuse(why: str) -> ResultFileError:
            return ResultFileError(f"'{path}' is not a result file written by SimResult.to_npz "
                                   f"({why[:80]}). Re-run the simulation to write it again.")

        try:
            with np.load(path, allow_pickle=False) as data:
                meta = json.loads(str(data["meta"]))   # KeyError without one: not ours
                arrays = {k: np.array(data[k]) for k in data.files if k != "meta"}
        except (OSError, ValueError, KeyError, TypeError, IndexError, EOFError,
                zipfile.BadZipFile) as exc:
            raise refuse((str(exc).splitlines() or [type(exc).__name__])[0]) from None
        if not isinstance(meta, dict):
            raise refuse(f"its 'meta' entry is {type(meta).__name__}, not an object")
        missing = [k for k in _META_KEYS if k not in meta] + \
            [k for k in _REQUIRED_ARRAYS if k not in arrays]
        if missing:
            raise refuse(f"it lacks {', '.join(missing)}")
        try:
            return cls(arrays=arrays, robot=meta["robot"], controller=meta["controller"],
                       joint_names=meta["joint_names"], dt=meta["dt"],
                       integrator=meta["integrator"], metadata=meta.get("metadata") or {})
        except (ValueError, TypeError, AttributeError) as exc:   # arrays of the wrong kind
            raise refuse((str(exc).splitlines() or [type(exc).__name__])[0]) from None

    def to_csv(self, path) -> Path:
        """Write one row per sample, atomically; vector columns are named ``<key>_<joint>``.

        Raises:
            OutputPathError: ``path`` is a folder, or a file ftc_pin may not replace.
            WriteFailed: the file could not be written (nothing is left behind).
        """
        path = _export_path(path, None)
        a = self.arrays
        names = self.joint_names
        columns = [("t", a["t"])]
        for key in ("v", "v_ref", "e", "z", "u", "tau", "disturbance",
                    "disturbance_estimate", "lower", "upper"):
            for j, n in enumerate(names):
                columns.append((f"{key}_{n}", a[key][:, j]))
        for i in range(a["q"].shape[1]):
            columns.append((f"q_{i}", a["q"][:, i]))
            columns.append((f"q_ref_{i}", a["q_ref"][:, i]))
        for s, label in enumerate(("x1_hat", "x2_hat", "x3_hat")):
            for j, n in enumerate(names):
                columns.append((f"{label}_{n}", a["x_hat"][:, s, j]))
        mu = np.asarray(a["mu"])
        if mu.ndim == 1:                      # results written before per-joint funnels
            columns.append(("mu", mu))
        else:
            columns.extend((f"mu_{n}", mu[:, j]) for j, n in enumerate(names))
        data = np.column_stack([c[1] for c in columns])

        def write(tmp: Path) -> None:
            with tmp.open("w", newline="") as fh:
                writer = csv.writer(fh)
                writer.writerow([c[0] for c in columns])
                writer.writerows(data.tolist())

        return atomic_write(path, write)

    def plot(self, kind: str = "errors", ax=None):
        """Quick look: "outputs", "errors", "controls", "observer" or "disturbance"."""
        import ftc_pin.sim.plots as plots

        return plots.quick_plot(self, kind, ax=ax)
