"""Every example runs headless (CI runs them all, as python-control does), shortened where it can."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
ARGS = {
    "reproduce_paper.py": [],
    "tune_paper_gains.py": ["--duration", "2.5", "--maxiter", "1", "--popsize", "1",
                            "--workers", "1"],
    "ur5_ftbceso.py": ["--duration", "0.5"],
    "panda_ftbceso.py": ["--duration", "0.5"],
    "compare_arms.py": ["--arms", "two_link", "z1", "--duration", "0.5"],
    "fault_campaign.py": ["--runs", "3", "--duration", "0.5"],
    "recovery_ablation.py": [],
    "fault_cases.py": [],
    "campaign_table.py": ["--demo"],
    "plant_gap.py": ["--duration", "0.5"],
    "plant_mismatch.py": ["--arms", "paper", "--controllers", "bc", "--duration", "0.5"],
    "diagnosis_calibration.py": ["--arms", "paper", "--runs", "1", "--duration", "2"],
    "fault_tolerance_targets.py": [],
    "unsampled_faults.py": [],      # given a campaign folder it makes itself (below)
}


def test_every_example_is_listed():
    """No example is left out of this test (add new ones to ARGS)."""
    found = {p.name for p in EXAMPLES.glob("*.py")}
    assert found <= set(ARGS), found - set(ARGS)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(ARGS))
def test_example_runs(name, tmp_path):
    """The example exits 0 headless and writes its output folder."""
    if not (EXAMPLES / name).exists():
        pytest.fail(f"{name} is listed but missing")
    out = tmp_path / "out"
    extra = [] if name == "tune_paper_gains.py" else ["--out", str(out)]
    if name == "fault_tolerance_targets.py":       # reads a campaign: make a small one
        assert subprocess.run([sys.executable, "-m", "ftc_pin", "campaign", "--paper", "--runs",
                               "2", "--duration", "1", "--controllers", "bc", "ftbceso",
                               "--no-plots", "--quiet", "--out", str(out)],
                              capture_output=True, timeout=600).returncode == 0
        extra = [str(out)]
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.run([sys.executable, str(EXAMPLES / name), *ARGS[name], *extra, "--no-show"],
                          capture_output=True, text=True, env=env, timeout=900, cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    if extra:
        assert any(out.iterdir())
