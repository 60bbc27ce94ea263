"""numpy's CPU dispatch on this machine: what it found, and what to disable to take the other path.

``python .ci/numpy_dispatch.py`` prints the baseline, the dispatched features numpy found and those
disabled by ``NPY_DISABLE_CPU_FEATURES``; ``--features`` prints only the found dispatched
features, space-separated, the value of ``NPY_DISABLE_CPU_FEATURES`` that sends every numpy ufunc
to its baseline loop (on an AVX-512 machine: no AVX-512 kernels; on an AVX2 one: no AVX2 kernels).
The features come from :func:`ftc_pin.provenance.numpy_dispatch`, what every provenance record says.
"""

from __future__ import annotations

import os
import sys

from ftc_pin.provenance import numpy_dispatch

found = numpy_dispatch()
if "--features" in sys.argv:
    print(" ".join(found))
else:
    print(f"numpy dispatched features found: {' '.join(found) or 'none'}; "
          f"NPY_DISABLE_CPU_FEATURES={os.environ.get('NPY_DISABLE_CPU_FEATURES', '')!r}")
