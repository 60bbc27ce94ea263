"""The diagnoser's findings as events, and how they are scored against the fault injected.

Issue 26. :func:`diagnosis_events` turns the records of :mod:`ftc_pin.sim.diagnosis` (a kind
code per joint and step, α̂, ũ̂) into :class:`DiagnosisEvent` (``SimResult.diagnoses``,
``metrics.json``); :func:`diagnosis_score` gives a campaign its ``diag_*`` columns: detection,
delay, isolation, coverage, kind (with :func:`accepted_kinds`: a lock whose held torque cannot be
told from a float's or a hard-over's), |α̂ − α| and false alarms (docs/recovery.md §7).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ftc_pin.sim.diagnosis import DEFAULT_DIAGNOSIS, HEALTHY, KIND_NAMES, PENDING


class DiagnosisEvent(NamedTuple):
    """One diagnosis of a run.

    Attributes:
        t: detection time [s].
        joint: the joint isolated.
        kind: a fault kind name (:data:`KIND_NAMES`): the last kind decided during the alarm
            ("pending": none was, the run or the deviation ended first).
        classified_at: when the kind was decided [s] (None: pending).
        effectiveness: α̂ at the end of the alarm (or of the run) — loss of effectiveness.
        bias: ũ̂ at the end of the alarm [N·m].
        cleared: when the alarm ended [s] (None: it stood to the end).
    """

    t: float
    joint: str
    kind: str
    classified_at: float | None
    effectiveness: float
    bias: float
    cleared: float | None

    def as_dict(self) -> dict:
        """JSON-friendly view."""
        return dict(self._asdict())


def diagnosis_events(t, names, kind, alpha, bias) -> list[DiagnosisEvent]:
    """The events of a run from its records (kind codes (n, nv), α̂, ũ̂), in time order.

    An alarm is a run of codes other than HEALTHY; a return from a decided kind to PENDING — the
    restart of :func:`~ftc_pin.sim.diagnosis.diagnosis_step`: the fault as classified no longer
    shows, it ended or changed — ends that diagnosis (``cleared`` then) and begins the next one.
    Vectorised over the steps (a 30 s run has 30 001 rows per joint).
    """
    events = []
    codes_all = np.asarray(kind)
    n = codes_all.shape[0]
    for j, name in enumerate(names):
        codes = codes_all[:, j]
        active = codes != HEALTHY
        if not active.any():
            continue
        prev = np.concatenate(([HEALTHY], codes[:-1]))
        starts = np.flatnonzero(active & ((prev == HEALTHY)
                                          | ((codes == PENDING) & (prev != PENDING))))
        stops = np.flatnonzero(~active & (prev != HEALTHY))    # the first healthy step after
        for i, start in enumerate(starts):
            end = int(starts[i + 1]) if i + 1 < len(starts) else n
            later = stops[stops > start]
            if len(later) and later[0] < end:
                end = int(later[0])
            decided = np.flatnonzero(codes[start:end] != PENDING)
            classified = None if len(decided) == 0 else int(start + decided[0])
            label = KIND_NAMES[PENDING] if classified is None else KIND_NAMES[int(codes[end - 1])]
            last = end - 1
            events.append(DiagnosisEvent(
                float(t[start]), name, label,
                None if classified is None else float(t[classified]),
                float(alpha[last, j]), float(bias[last, j]),
                float(t[end]) if end < n else None))
    return sorted(events, key=lambda e: e.t)


#: the campaign's diagnosis columns (:func:`diagnosis_score`)
SCORE_COLUMNS = ("diag_detected", "diag_delay", "diag_joints", "diag_isolated", "diag_coverage",
                 "diag_kind", "diag_kind_ok", "diag_kind_equivalent", "diag_alpha_error",
                 "diag_false_alarms")
#: an alarm raised this long after a transient fault ended is a false alarm [s]
LATE = 0.5
#: a lock holding less than this fraction of u_m delivers what a float delivers, one holding
#: more than 1 − this what a hard-over delivers, to within twice the threshold's constant part
#: (``DiagnosisSettings.floor``): no residual tells them apart, and either name is scored right
INDISTINGUISHABLE = 2.0 * DEFAULT_DIAGNOSIS.floor


def accepted_kinds(fault_kind: str, held: float | None, limit: float | None) -> set[str]:
    """The names a diagnosis of ``fault_kind`` is scored right with.

    The injected kind; for a lock-in-place whose held torque ``held`` [N·m] is within
    :data:`INDISTINGUISHABLE` u_m of 0, also "float", and within it of ±u_m, also "hard_over"
    (the torques they deliver differ by less than the detection threshold).
    """
    names = {fault_kind}
    if fault_kind == "lock_in_place" and held is not None and limit:
        if abs(held) <= INDISTINGUISHABLE * limit:
            names.add("float")
        if abs(held) >= (1.0 - INDISTINGUISHABLE) * limit:
            names.add("hard_over")
    return names


def diagnosis_score(events, fault_kind: str, fault_joints, onset: float, end: float,
                    value: float, held=None, limits=None) -> dict:
    """How a run's diagnoses match the fault injected (the campaign's columns).

    Args:
        events: the run's diagnoses (dicts of :class:`DiagnosisEvent`).
        fault_kind: the injected kind ("none": a fault-free run).
        fault_joints: the joints it hits.
        onset: the fault's onset [s].
        end: its end [s] (inf for a fault that never ends).
        value: α for a loss of effectiveness.
        held: per faulted joint, the torque its actuator delivered at the onset [N·m] (what a
            lock holds), or None.
        limits: per joint, u_m [N·m], or None.

    Returns:
        diag_detected (an alarm on a faulted joint within the fault: from the onset to
        :data:`LATE` after its end), diag_delay [s] (the first such alarm after the onset; None
        if undetected), diag_joints (every joint alarmed within the fault), diag_isolated
        (detected, and no joint the fault does not hit alarmed within it), diag_coverage (the
        share of the faulted joints alarmed: below 1 when a fault on every joint is too small
        to show on some), diag_kind (the kinds named by each faulted joint's first alarm that
        named one — an alarm withdrawn undecided, "pending", is passed over —,
        space-separated; "pending" if none did), diag_kind_ok (every one of them in
        :func:`accepted_kinds`),
        diag_kind_equivalent (right only by the lock/float or lock/hard-over equivalence),
        diag_alpha_error (median over the faulted joints of |α̂ − α|, loss of effectiveness
        only), diag_false_alarms (alarms of a fault-free run, before the onset, or later than
        :data:`LATE` after a transient fault's end).
    """
    joints = set(fault_joints) if fault_kind != "none" else set()
    held = held or {}
    limits = limits or {}
    within, false = [], 0
    for e in events:
        t = float(e["t"])
        if fault_kind == "none" or t < onset - 1e-9 or t > end + LATE:
            false += 1
        else:
            within.append(e)
    first: dict = {}
    named: dict = {}        # a joint's first alarm that named a kind (a withdrawn one did not)
    for e in within:
        first.setdefault(e["joint"], e)
        if e["kind"] != KIND_NAMES[PENDING]:
            named.setdefault(e["joint"], e)
    detected = any(j in joints for j in first)
    delay = (min(float(e["t"]) for j, e in first.items() if j in joints) - onset
             if detected else None)
    # the faulted joints' diagnoses: a joint whose alarms were all withdrawn undecided named
    # nothing (it counts in the coverage, not in the kinds); if no joint named one, "pending"
    hit = {j: e for j, e in named.items() if j in joints}
    kinds = (" ".join(sorted({e["kind"] for e in hit.values()})) if hit
             else KIND_NAMES[PENDING] if detected else "")
    kind_ok = bool(hit) and all(e["kind"] in accepted_kinds(fault_kind, held.get(j),
                                                            limits.get(j))
                                for j, e in hit.items())
    strict = bool(hit) and all(e["kind"] == fault_kind for e in hit.values())
    alpha_error = None
    if fault_kind == "loss_of_effectiveness" and hit:     # only alarms that named a kind
        alpha_error = float(np.median([abs(float(e["effectiveness"]) - value)
                                       for e in hit.values()]))
    return {"diag_detected": detected, "diag_delay": delay,
            "diag_joints": " ".join(sorted(first)),
            "diag_isolated": detected and set(first) <= joints,
            "diag_coverage": (sum(j in joints for j in first) / len(joints)
                              if joints else None),
            "diag_kind": kinds, "diag_kind_ok": bool(kind_ok),
            "diag_kind_equivalent": bool(kind_ok and not strict),
            "diag_alpha_error": alpha_error, "diag_false_alarms": false}


__all__ = ["DiagnosisEvent", "INDISTINGUISHABLE", "LATE", "SCORE_COLUMNS", "accepted_kinds",
           "diagnosis_events", "diagnosis_score"]
