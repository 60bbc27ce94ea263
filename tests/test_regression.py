"""Trajectories reproduce, bit for bit, arrays saved by earlier code (how: tests/data/make_regression.py)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

DATA = Path(__file__).parent / "data"
sys.path.insert(0, str(DATA))
import make_regression  # noqa: E402

from ftc_pin.control.recovery import Recovery  # noqa: E402

pytestmark = pytest.mark.parity  # the engine-parity tests (run twice in CI: docs/design.md §4.1)


@pytest.fixture(scope="module")
def saved():
    with np.load(DATA / "regression_runs.npz") as data:
        return {k: np.array(data[k]) for k in data.files}


@pytest.fixture(scope="module")
def strict_runs():
    return make_regression.runs(Recovery.strict())


@pytest.fixture(scope="module")
def default_runs():
    # Damping injection acts in every run (it is a gain, not an event); every other mechanism
    # acts only outside the paper's conditions.
    return make_regression.runs(Recovery(damping=0.0))


def _assert_same(result, saved, name):
    for key in make_regression.KEYS:
        np.testing.assert_array_equal(np.asarray(getattr(result, key))[::10], saved[f"{name}/{key}"],
                                      err_msg=f"{name}/{key}")


@pytest.mark.parametrize("name", ["paper_bc", "paper_bceso", "paper_ftbceso", "ur5"])
def test_strict_run_is_bit_identical_to_the_saved_one(name, saved, strict_runs):
    """Recovery.strict(): q, v, u, τ, x̂ equal the arrays of the code before the restructuring."""
    _assert_same(strict_runs[name], saved, name)


@pytest.mark.parametrize("name", ["paper_bc", "paper_bceso", "ur5"])
def test_recovery_changes_nothing_where_no_mechanism_acts(name, saved, default_runs):
    """Runs that never leave the funnel nor saturate are bit-identical with every mechanism on
    but the damping injection."""
    _assert_same(default_runs[name], saved, name)
