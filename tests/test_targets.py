"""Issue 26's campaign targets (ftc_pin.campaign.targets) on rows built by hand."""

from __future__ import annotations

import math

import pytest

from ftc_pin.campaign.targets import (
    fault_tolerance_targets,
    recovery_allowance,
    targets_markdown,
)


def _row(sample, controller, ise, kind="float", onset=10.0, end=10.5, rec=1.0, **kw):
    row = {"sample": sample, "controller": controller, "status": "ok", "diverged": False,
           "ise": ise, "fault_kind": kind, "fault_onset": onset, "fault_end": end,
           "permanent": not math.isfinite(end), "recovery_time": rec, "fault_magnitude": 0.5,
           "diag_detected": True, "diag_delay": 0.01, "diag_isolated": True,
           "diag_kind_ok": True, "diag_kind_equivalent": False, "diag_alpha_error": None,
           "diag_false_alarms": 0, "diag_kind": kind}
    row.update(kw)
    return row


def test_a_hard_over_of_d_seconds_has_two_plus_three_d():
    assert recovery_allowance("float", 0.8) == 2.0
    assert recovery_allowance("hard_over", 0.8) == pytest.approx(4.4)


def test_targets_count_recovery_pairs_and_misses():
    rows = [_row(0, "bc", 1.0), _row(0, "ftbceso", 1.05),                 # within 1.1×
            _row(1, "bc", 1.0), _row(1, "ftbceso", 1.2, rec=2.5),          # 2.5 s > 2 s
            _row(2, "bc", 2.0, kind="hard_over", end=11.0),
            _row(2, "ftbceso", 0.5, kind="hard_over", end=11.0, rec=4.0),  # 4 s ≤ 2 + 3·1
            _row(3, "bc", 1.0, kind="bias", end=math.inf, rec=None),
            _row(3, "ftbceso", 0.1, kind="bias", end=math.inf, rec=None, diag_detected=False,
                 fault_magnitude=0.07)]
    t = fault_tolerance_targets(rows)
    assert (t["transient"], t["recovered"]) == (3, 2)
    assert t["paired"] == 4 and t["within_factor"] == pytest.approx(0.75)
    assert t["median_ise"] == pytest.approx(0.775) and t["baseline_median_ise"] == 1.0
    assert (t["missed"], t["missed_largest"], t["missed_below_013"]) == (1, 0.07, 1)
    assert "2/3" in targets_markdown({"hand": t})
