"""The numba cache follows ftc_pin's source: an edited compiled module never runs stale."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from ftc_pin._cache import numba_cache_dir

pytestmark = pytest.mark.compat  # run at the newest and lowest allowed versions in CI (.ci/run)


def _tree(root: Path, kernel: str, other: str) -> Path:
    pkg = root / "pkg"
    (pkg / "sub").mkdir(parents=True, exist_ok=True)
    (pkg / "sub" / "kernel.py").write_text(kernel)
    (pkg / "notes.py").write_text(other)
    return pkg


def test_cache_folder_changes_with_any_compiled_module(tmp_path, monkeypatch):
    """An edit of a module that uses njit names a new folder; an edit elsewhere does not."""
    monkeypatch.setenv("FTC_PIN_CACHE_DIR", str(tmp_path / "cache"))
    pkg = _tree(tmp_path, "from x import njit\n@njit\ndef f(): return 1\n", "A = 1\n")
    first = numba_cache_dir(pkg)
    _tree(tmp_path, "from x import njit\n@njit\ndef f(): return 1\n", "A = 2\n")
    assert numba_cache_dir(pkg) == first
    _tree(tmp_path, "from x import njit\n@njit\ndef f(): return 2\n", "A = 2\n")
    second = numba_cache_dir(pkg)
    assert second != first
    assert second.parent == tmp_path / "cache" / "numba"


def test_ftc_pin_points_numba_at_its_source_digest(tmp_path):
    """Importing ftc_pin sets numba's cache folder to the digest of the installed source."""
    code = ("import numba, ftc_pin.control.funnel, ftc_pin\n"
            "from pathlib import Path\n"
            "from ftc_pin._cache import numba_cache_dir\n"
            "root = Path(ftc_pin.__file__).resolve().parent\n"
            "print(numba.config.CACHE_DIR == str(numba_cache_dir(root)))\n")
    env = {"FTC_PIN_CACHE_DIR": str(tmp_path), "PATH": "/usr/bin:/bin",
           "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "True"
