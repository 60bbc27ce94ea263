"""The benchmark harness runs and its baseline is a real controller (timings are not asserted)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

from ftc_pin.control.reference import SinusoidReference
from ftc_pin.experiments.benchmark import baseline_computed_torque, bench_arm
from ftc_pin.presets.paper import paper_robot


def test_bench_arm_reports_every_figure():
    """bench_arm returns positive times, the ratio and real-time factor consistent with them."""
    r = bench_arm("twolink", repeats=1, duration=0.2)
    for key in ("ftbceso_s", "baseline_s", "ratio", "realtime_factor", "us_per_step", "result_mb",
                "python_engine_s"):
        assert r[key] > 0, key
    assert r["engine"] == "compiled"   # the kernel builds here (CI installs g++)
    assert r["ratio"] == r["ftbceso_s"] / r["baseline_s"]
    assert r["realtime_factor"] == 0.2 / r["ftbceso_s"]


def test_baseline_tracks_its_reference():
    """The baseline computed-torque loop tracks a sinusoid (so it does real work, not a stub)."""
    arm = paper_robot()
    ref = SinusoidReference.paper()
    q, v, tau = baseline_computed_torque(arm.model, np.array([0.2, 0.0]), np.zeros(2), ref, 3.0, 1e-3)
    qd = ref.sample(3.0, 2).offset
    assert np.abs(q[-1] - qd).max() < 1e-3
    assert np.abs(q[0] - qd).max() > 0.1 or np.abs(q[0] - ref.sample(0.0, 2).offset).max() > 0.1


def test_bench_cli_json_line():
    """`benchmarks/run.py --json` ends with one JSON line {"arms": {...}} with the named fields."""
    proc = subprocess.run([sys.executable, "benchmarks/run.py", "--arms", "twolink", "--repeats",
                           "1", "--duration", "0.1", "--json"], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout.strip().splitlines()[-1])
    for key in ("ftbceso_s", "baseline_s", "ratio", "realtime_factor", "us_per_step"):
        assert key in data["arms"]["twolink"]


def test_mujoco_baseline_is_the_pinocchio_baseline_on_the_other_engine():
    """The bare MuJoCo computed-torque loop tracks, and follows the Pinocchio loop to O(dt)."""
    from ftc_pin.experiments.benchmark import baseline_mujoco_computed_torque
    from ftc_pin.plant.mujoco_plant import MujocoPlant

    arm = paper_robot()
    plant = MujocoPlant.from_robot(arm)
    ref = SinusoidReference.paper()
    q0 = np.array([0.2, 0.0])
    q_mj, _, _ = baseline_mujoco_computed_torque(plant.model, q0, np.zeros(2), ref, 3.0, 1e-3)
    q_pin, _, _ = baseline_computed_torque(arm.model, q0, np.zeros(2), ref, 3.0, 1e-3)
    assert np.abs(q_mj[-1] - ref.sample(3.0, 2).offset).max() < 1e-3
    gap = np.abs(q_mj - q_pin).max()
    assert 1e-9 < gap < 1e-2        # two integrators (implicitfast vs ODE3): close, not equal
