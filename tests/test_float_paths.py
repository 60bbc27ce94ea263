"""One floating-point path for both engines, on every CPU (docs/design.md, "One floating-point path").

numpy dispatches its float64 transcendental ufuncs on the CPU it finds (an AVX-512 ``sin`` or
``arctan2`` may differ from the C library's in the last ulp; on AVX2, ``tanh`` already does), while
numba-compiled code calls the C library. Any numpy transcendental on the Python engine's step path
would make the engines' bit-for-bit agreement hold on some CPUs only. These tests pin the rule
(``math.*``, i.e. libm, for every scalar on that path) and the one tabulation both engines share.
"""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest

from ftc_pin.control.reference import SinusoidReference, libm_sin_cos

PACKAGE = Path(__file__).resolve().parents[1] / "ftc_pin"

#: The modules whose code runs at every step of the Python engine (the skeleton run as Python and
#: the models it calls), and the reference both engines read.
STEP_PATH = ["sim/steps.py", "sim/model_kernels.py", "sim/layout.py", "sim/integrators.py",
             "model/robot_model.py", "model/two_link.py", "plant/mujoco_plant.py",
             "plant/mujoco_import.py", "plant/actuators.py", "plant/disturbances.py",
             "control/port.py", "control/reference.py", "control/observer.py"]

#: numpy ufuncs whose float64 loops numpy dispatches on the CPU (SVML / its own SIMD kernels).
DISPATCHED = {"sin", "cos", "tan", "arcsin", "arccos", "arctan", "arctan2", "sinh", "cosh", "tanh",
              "arcsinh", "arccosh", "arctanh", "exp", "exp2", "expm1", "log", "log2", "log10",
              "log1p", "power", "float_power", "cbrt", "hypot"}


def _numpy_transcendentals(path: Path) -> list[str]:
    tree = ast.parse(path.read_text())
    found = []
    for node in ast.walk(tree):
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                and isinstance(node.func.value, ast.Name) and node.func.value.id in ("np", "numpy")
                and node.func.attr in DISPATCHED):
            found.append(f"{path.name}:{node.lineno} np.{node.func.attr}")
    return found


@pytest.mark.parametrize("module", STEP_PATH)
def test_the_step_path_calls_no_cpu_dispatched_numpy_function(module):
    """A numpy transcendental on the step path is the bug of issue 32 (Kinova, AVX-512): refused."""
    assert _numpy_transcendentals(PACKAGE / module) == []


def test_the_guard_finds_a_numpy_transcendental(tmp_path):
    """The AST check itself sees ``np.arctan2`` (so the test above can fail)."""
    probe = tmp_path / "probe.py"
    probe.write_text("import numpy as np\nx = np.arctan2(1.0, 2.0)\ny = np.abs(x)\n")
    assert [f.split()[-1] for f in _numpy_transcendentals(probe)] == ["np.arctan2"]


def test_the_tabulated_reference_is_the_c_librarys_sine_and_cosine():
    """libm_sin_cos equals Python's math.sin/math.cos (libm, undispatched) entry for entry."""
    arg = np.random.default_rng(7).uniform(-50.0, 50.0, (500, 7))
    s, c = libm_sin_cos(arg)
    assert s.shape == c.shape == arg.shape
    assert all(s[i, j] == math.sin(arg[i, j]) and c[i, j] == math.cos(arg[i, j])
               for i in range(arg.shape[0]) for j in range(arg.shape[1]))


def test_the_sinusoid_is_tabulated_through_the_c_library():
    """SinusoidReference.sample_many's offset is A·sin(ωt + φ) + b with libm's sine, exactly."""
    ref = SinusoidReference(amplitude=(0.5, 0.25), frequency=(0.1, 0.3), phase=(0.0, 1.0),
                            bias=(0.0, 0.1))
    t = np.arange(0, 2001) * 1e-3
    sample = ref.sample_many(t, 2)
    A, w, phi, b = ref.arrays(2)
    for k in (0, 1, 777, 2000):
        for j in range(2):
            assert sample.offset[k, j] == A[j] * math.sin(t[k] * w[j] + phi[j]) + b[j]
            assert sample.velocity[k, j] == A[j] * w[j] * math.cos(t[k] * w[j] + phi[j])
