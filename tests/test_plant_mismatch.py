"""The MuJoCo mismatch study (issue 25): rows that measure what the plant adds, kept when a run fails."""

from __future__ import annotations

import numpy as np

from ftc_pin.experiments.plant_mismatch import (
    MismatchCase,
    mismatch_figure,
    mismatch_markdown,
    mismatch_study,
)
from ftc_pin.plant.mujoco_plant import MujocoOptions
from ftc_pin.presets.paper import paper_robot

CASES = (MismatchCase("rk4", MujocoOptions(integrator="rk4"), parity=True),
         MismatchCase("armature 0.1", MujocoOptions(armature=0.1)))


def test_mismatch_rows_measure_the_gap_each_effect_adds(tmp_path):
    """Pinocchio row: gap 0; parity (rk4): O(dt) gap; armature 0.1 kg·m²: a larger one."""
    rows = mismatch_study(paper_robot(), ("bc",), cases=CASES, duration=1.0)
    by_plant = {r.plant: r for r in rows}
    assert list(by_plant) == ["pinocchio", "rk4", "armature 0.1"]
    assert by_plant["pinocchio"].gap_rms == 0.0
    assert 0.0 < by_plant["rk4"].gap_rms < 1e-3
    assert by_plant["armature 0.1"].gap_rms > 2 * by_plant["rk4"].gap_rms      # 3.9x measured
    assert all(r.status == "ok" and np.isfinite(r.ise) for r in rows)
    table = mismatch_markdown(rows)
    assert "| bc |" in table and "armature 0.1" in table
    mismatch_figure(rows, tmp_path / "m.png")
    assert (tmp_path / "m.png").stat().st_size > 10_000
