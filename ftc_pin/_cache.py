"""Where ftc_pin keeps what it compiles: the Pinocchio kernel and numba's compiled functions.

``$FTC_PIN_CACHE_DIR`` or ``~/.cache/ftc_pin`` (``$XDG_CACHE_HOME/ftc_pin``); a per-user folder under
the system's temporary directory when that one cannot be written, with a warning.
"""

from __future__ import annotations

import hashlib
import logging
import os
import tempfile
from pathlib import Path

logger = logging.getLogger(__name__)


def cache_dir() -> Path:
    """Where compiled code is kept: ``$FTC_PIN_CACHE_DIR`` or ``~/.cache/ftc_pin``.

    When that folder cannot be created or written, a per-user folder under the
    system's temporary directory is used instead, with a warning.
    """
    env = os.environ.get("FTC_PIN_CACHE_DIR")
    if env:
        wanted = Path(env)
    else:
        base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
        wanted = Path(base) / "ftc_pin"
    try:
        wanted.mkdir(parents=True, exist_ok=True)
        if os.access(wanted, os.W_OK | os.X_OK):
            probe = tempfile.NamedTemporaryFile(dir=wanted, prefix=".write-test-")
            probe.close()
            return wanted
    except OSError:
        pass
    fallback = Path(tempfile.gettempdir()) / f"ftc_pin-cache-{os.getuid()}"
    logger.warning("cache folder %s is not writable; using %s instead (set "
                   "FTC_PIN_CACHE_DIR to a writable folder to keep compiled code)", wanted, fallback)
    fallback.mkdir(parents=True, exist_ok=True)
    return fallback


def numba_cache_dir(package_root: Path) -> Path:
    """The numba cache folder for this exact source of ftc_pin's compiled functions.

    numba invalidates a cached function when *its own* file changes, not when a compiled
    function it calls from another file does: after an edit of ``control/funnel.py`` the
    cached ``sim/compiled_loop.run_steps`` would still run the old ``funnel_check``. The
    folder is therefore named after a digest of every module that compiles with numba, so
    any edit of one of them starts a fresh cache (one compilation, about a minute).
    """
    digest = hashlib.sha256()
    for path in sorted(package_root.rglob("*.py")):
        text = path.read_bytes()
        if b"njit" in text:
            digest.update(path.relative_to(package_root).as_posix().encode())
            digest.update(text)
    return cache_dir() / "numba" / digest.hexdigest()[:16]
