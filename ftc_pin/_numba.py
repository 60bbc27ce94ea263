"""numba's ``njit`` when available; otherwise the same functions run as plain Python.

ftc_pin depends on numba (it compiles the per-joint control law and the
observer's output injection, the only pure-Python numerics on the hot path);
the fallback keeps the code importable where numba cannot be installed, and
``NUMBA_DISABLE_JIT=1`` runs the very same source uncompiled for debugging.

Compiled functions are cached in a folder named after a digest of ftc_pin's numba modules
(:func:`ftc_pin._cache.numba_cache_dir`): numba alone would keep running a stale copy of a
function called from another, edited, file.
"""

from pathlib import Path

try:
    from numba import config as _config
    from numba import njit

    if not _config.CACHE_DIR:  # type: ignore[attr-defined]  # set at import; NUMBA_CACHE_DIR wins
        from ftc_pin._cache import numba_cache_dir

        _config.CACHE_DIR = str(  # type: ignore[attr-defined]  # numba reads it per decoration
            numba_cache_dir(Path(__file__).resolve().parent))
except ImportError:  # pragma: no cover
    def njit(*args, **kwargs):  # type: ignore[no-redef]  # numba's decorator, as a no-op
        if args and callable(args[0]):
            return args[0]
        return lambda f: f

__all__ = ["njit"]
