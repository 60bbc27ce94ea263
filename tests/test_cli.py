"""The command line: outputs, and ftc_pin errors as one stderr line with exit code 2."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest


def _cli(*args):
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-m", "ftc_pin.cli", *args], capture_output=True,
                          text=True, env=env, timeout=300)


def test_verify_prints_error_table_and_passes():
    """`ftc-pin verify` prints M, C, G, J max errors below 1e-12 and exits 0."""
    proc = _cli("verify", "--states", "300")
    assert proc.returncode == 0, proc.stderr
    rows = {line.split()[0]: float(line.split()[1]) for line in proc.stdout.splitlines()
            if line[:1] in "MCGJ" and len(line.split()) == 2}
    assert set(rows) == {"M", "C", "G", "J"}
    assert max(rows.values()) < 1e-12


def test_dynamics_prints_terms_at_a_state():
    """`ftc-pin dynamics --urdf` prints M, C and G; G at q = 0 is Appendix A's (16.1865, 3.924)."""
    from ftc_pin import two_link_urdf

    proc = _cli("dynamics", "--urdf", str(two_link_urdf()), "--q", "0", "0", "--v", "0", "0")
    assert proc.returncode == 0, proc.stderr
    assert "M(q)" in proc.stdout and "C(q, v)" in proc.stdout
    g_line = next(line for line in proc.stdout.splitlines() if line.startswith("G(q)"))
    assert "16.1865" in g_line and "3.924" in g_line


@pytest.mark.parametrize("args,needle", [
    (("dynamics", "--robot", "not_a_robot"), "Unknown robot"),
    (("dynamics", "--urdf", "/no/such.urdf"), "not found"),
    (("dynamics", "--robot", "ur5", "--q", "1", "2"), "--q"),
    (("dynamics", "--robot", "ur5", "--lock", "elbow"), "Unknown joint"),
    (("dynamics", "--robot", "anymal"), "floating base"),
    (("snapshot", "--robot", "ur5", "--size", "big"), "--size"),
])
def test_errors_are_one_line_exit_2(args, needle):
    """Bad input: exit code 2, exactly one stderr line naming the problem, no traceback."""
    proc = _cli(*args)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, proc.stderr
    assert needle in lines[0]
    assert "Traceback" not in proc.stderr
