"""Pinocchio's C++ algorithms, callable from numba: the dynamics of the compiled loop.

The compiled simulation loop (:mod:`ftc_pin.sim.steps`) runs entirely in
numba, so it cannot call Pinocchio's Python bindings. It calls Pinocchio's
C++ instead, through a small C shim, ``native/pinocchio_kernel.cpp``:
``ftc_aba``, ``ftc_terms`` (CRBA + ``computeCoriolisMatrix`` +
``computeGeneralizedGravity``), ``ftc_frame_jacobian_linear`` (the end-effector's linear Jacobian),
``ftc_integrate`` and ``ftc_difference``. The shim uses the explicit template
instantiations of ``libpinocchio_default`` — the very library under the
``pinocchio`` Python package — so its numbers are Pinocchio's (the tests
check them bit for bit against the Python calls).

The shim is compiled once per machine, the first time it is needed, with the
system C++ compiler (``$CXX``, else ``c++`` / ``g++``) against the headers of
the ``pin`` wheel and of ``cmeel-eigen`` (about a minute on a 2-core machine: 54 s idle, 102 s
under load, the serialisation headers included),
and cached in ``$FTC_PIN_CACHE_DIR`` (default ``~/.cache/ftc_pin``) under a
name that hashes the source, the Pinocchio version, the compile command, the
Eigen version and the compiler. ``ftc-pin
build-kernel`` compiles it ahead of time.

A :class:`NativeModel` hands the shim the exact ``pin.Model`` (serialised by
Pinocchio itself), so every joint type Pinocchio builds from a URDF runs; if the
shim cannot be compiled or loaded, :class:`~ftc_pin.exceptions.NativeKernelUnavailable`
is raised and ``engine="auto"`` falls back to the Python loop with a warning.

Version contract: the shim includes ``<pinocchio/multibody.hpp>`` and the
``src/serialization`` layout, which exist from Pinocchio 4.0 on (hence
``pin>=4.0`` in pyproject.toml). Its compile definitions and include
directories are read from the wheel's own CMake package config
(:func:`usage_requirements`), not copied by hand.
"""

from __future__ import annotations

import ctypes
import fcntl
import functools
import hashlib
import logging
import os
import re
import shutil
import subprocess
import tempfile
import weakref
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin

from ftc_pin._cache import cache_dir
from ftc_pin.exceptions import NativeKernelUnavailable

logger = logging.getLogger(__name__)

#: The CMake target of the wheel whose usage requirements the shim is compiled with.
_TARGET = "pinocchio::pinocchio_default"
_FLAGS = ("-O2", "-ffp-contract=off", "-std=c++17", "-shared", "-fPIC", "-fvisibility=hidden",
          "-fvisibility-inlines-hidden")
_LIBRARIES = ("pinocchio_default", "boost_serialization")
_PROPERTY = re.compile(r'^\s*(INTERFACE_\w+)\s+"([^"]*)"', re.M)
_GENEX = re.compile(r"\$<TARGET_PROPERTY:([\w:]+),(\w+)>")


def _source() -> bytes:
    return (resources.files("ftc_pin.model") / "native" / "pinocchio_kernel.cpp").read_bytes()


def pinocchio_prefix() -> Path:
    """The install prefix of the ``pin`` wheel (holds ``include/pinocchio`` and ``lib``)."""
    here = Path(pin.__file__).resolve()
    for parent in here.parents:
        if (parent / "include" / "pinocchio").is_dir() and (parent / "lib").is_dir():
            return parent
    raise NativeKernelUnavailable(
        f"Pinocchio's C++ headers were not found above {here}. The compiled loop needs the "
        "'pin' wheel from PyPI (pip install pin); or run with engine='python'.")


def _eigen_include(prefix: Path) -> Path:
    candidates = [os.environ.get("EIGEN_INCLUDE_DIR", ""), str(prefix / "include" / "eigen3"),
                  "/usr/include/eigen3", "/usr/local/include/eigen3"]
    for c in candidates:
        if c and (Path(c) / "Eigen" / "Core").is_file():
            return Path(c)
    raise NativeKernelUnavailable(
        "Eigen's headers were not found (looked in " + ", ".join(c for c in candidates if c)
        + "). Install them with 'pip install cmeel-eigen' (a dependency of ftc_pin), or set "
        "EIGEN_INCLUDE_DIR; or run with engine='python'.")


def _compiler() -> str:
    for name in (os.environ.get("CXX", ""), "c++", "g++", "clang++"):
        found = shutil.which(name) if name else None
        if found:
            return found
    raise NativeKernelUnavailable(
        "no C++ compiler was found ($CXX, c++, g++, clang++). Install one "
        "(apt-get install g++) to use the compiled loop, or run with engine='python'.")


def _cmake_targets(prefix: Path) -> dict[str, dict[str, str]]:
    """Every imported target's INTERFACE_* properties from the prefix's ``*Targets.cmake`` files."""
    targets: dict[str, dict[str, str]] = {}
    for path in sorted((prefix / "lib" / "cmake").glob("*/*Targets.cmake")):
        text = path.read_text(errors="replace")
        for match in re.finditer(r"set_target_properties\(([\w:]+) PROPERTIES(.*?)\n\)", text, re.S):
            props = dict(_PROPERTY.findall(match.group(2)))
            targets.setdefault(match.group(1), {}).update(
                {k: v.replace("${_IMPORT_PREFIX}", str(prefix)).replace("\\$", "$")
                 for k, v in props.items()})
    return targets


def usage_requirements(prefix: Path, target: str = _TARGET) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(compile definitions, include directories) a CMake consumer of ``target`` gets.

    Read from the installed wheel's own CMake package config (``lib/cmake/*/*Targets.cmake``),
    following ``INTERFACE_LINK_LIBRARIES`` and ``$<TARGET_PROPERTY:…>`` through the targets the
    prefix defines, so the shim is compiled with exactly the flags Pinocchio was built for.

    Raises:
        NativeKernelUnavailable: the prefix has no CMake config for ``target``.
    """
    targets = _cmake_targets(prefix)
    if target not in targets:
        raise NativeKernelUnavailable(
            f"the CMake package config of {target} was not found under {prefix / 'lib' / 'cmake'}; "
            "the compiled loop needs the 'pin' wheel from PyPI (pip install 'pin>=4'), "
            "or run with engine='python'.")
    defines: list[str] = []
    includes: list[str] = []
    seen: set[str] = set()

    def expand(value: str) -> list[str]:
        value = _GENEX.sub(lambda m: targets.get(m.group(1), {}).get(m.group(2), ""), value)
        return [x for x in value.split(";") if x and "$<" not in x]

    def visit(name: str) -> None:
        if name in seen or name not in targets:
            return
        seen.add(name)
        props = targets[name]
        for item in expand(props.get("INTERFACE_COMPILE_DEFINITIONS", "")):
            if item not in defines:
                defines.append(item)
        for item in expand(props.get("INTERFACE_INCLUDE_DIRECTORIES", "")):
            if item not in includes:
                includes.append(item)
        for dep in expand(props.get("INTERFACE_LINK_LIBRARIES", "")):
            visit(dep)

    visit(target)
    return tuple(defines), tuple(includes)


def _eigen_version(eigen: Path) -> str:
    """Eigen's version from its headers ("3.4.1"), or "unknown"."""
    macros = eigen / "Eigen" / "src" / "Core" / "util" / "Macros.h"
    try:
        text = macros.read_text(errors="replace")
    except OSError:
        return "unknown"
    parts = [re.search(rf"#define EIGEN_{k}_VERSION (\d+)", text) for k in ("WORLD", "MAJOR", "MINOR")]
    found = [m for m in parts if m is not None]
    return ".".join(m.group(1) for m in found) if len(found) == len(parts) else "unknown"


def _compiler_identity(compiler: str) -> str:
    """The compiler's path and the first line of ``--version`` (part of the cache key)."""
    try:
        proc = subprocess.run([compiler, "--version"], capture_output=True, text=True, timeout=30)
        first = (proc.stdout.strip().splitlines() or [""])[0]
    except (OSError, subprocess.SubprocessError):
        first = ""
    return f"{compiler} {first}"


def _build_command(compiler: str, source: Path, output: Path, prefix: Path, eigen: Path):
    lib = prefix / "lib"
    defines, includes = usage_requirements(prefix)
    incs = [*includes, str(eigen)]
    return ([compiler, *_FLAGS, *(f"-D{d}" for d in defines), *(f"-I{i}" for i in dict.fromkeys(incs)),
             str(source), "-o", str(output), f"-L{lib}", *(f"-l{x}" for x in _LIBRARIES),
             f"-Wl,-rpath,{lib}"])


def library_path(*, build: bool = True) -> Path:
    """Path of the compiled shim for this Pinocchio; compiles it when missing and ``build``.

    The file name hashes everything that changes the binary: the source, the
    Pinocchio version and prefix, the compile command (flags and the wheel's
    compile definitions), the Eigen version, and the compiler (path and
    ``--version``).

    Raises:
        NativeKernelUnavailable: no compiler, no headers, or the compilation failed
            (the message carries the compiler's last lines and the command).
    """
    prefix = pinocchio_prefix()
    eigen = _eigen_include(prefix)
    source = _source()
    compiler = _compiler()
    command = _build_command(compiler, Path("SRC"), Path("OUT"), prefix, eigen)
    key = hashlib.sha256(b"\0".join([source, pin.__version__.encode(), str(prefix).encode(),
                                     " ".join(command).encode(), _eigen_version(eigen).encode(),
                                     _compiler_identity(compiler).encode()])).hexdigest()[:16]
    target = cache_dir() / f"pinocchio_kernel-{pin.__version__}-{key}.so"
    if target.is_file() or not build:
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    with open(target.with_suffix(".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)   # one builder at a time (e.g. campaign workers)
        if not target.is_file():
            _compile(compiler, source, target, prefix, eigen)
    return target


def _compile(compiler: str, source: bytes, target: Path, prefix: Path, eigen: Path) -> None:
    # A warning so that the one long wait is explained (the CLI shows warnings only).
    logger.warning("compiling ftc_pin's Pinocchio kernel, once for this machine (about a "
                   "minute), into %s", target)
    with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
        src = Path(tmp) / "pinocchio_kernel.cpp"
        src.write_bytes(source)
        out = Path(tmp) / target.name
        cmd = _build_command(compiler, src, out, prefix, eigen)
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            lines = proc.stderr.strip().splitlines()
            errors = [line for line in lines if ": error:" in line or ": fatal error:" in line]
            tail = "\n".join(errors[:10] or lines[-15:])   # the errors, not the warnings after them
            raise NativeKernelUnavailable(
                f"compiling the Pinocchio kernel failed (exit {proc.returncode}):\n{tail}\n"
                f"command: {' '.join(cmd)}\nRun with engine='python' meanwhile.")
        os.replace(out, target)   # atomic: a reader never sees a half-written library


def load_library() -> ctypes.CDLL:
    """Compile (if needed) and load the shim, making its symbols visible to numba.

    Raises:
        NativeKernelUnavailable: as :func:`library_path`; a failure is remembered
            for the rest of the process (no second minute-long attempt).
    """
    lib, error = _load_once()
    if error is not None:
        raise error
    return lib


@functools.lru_cache(maxsize=None)
def _load_once():
    try:
        return _load(), None
    except NativeKernelUnavailable as exc:
        return None, exc


def _load() -> ctypes.CDLL:
    import llvmlite.binding as llvm

    path = str(library_path())
    lib = ctypes.CDLL(path)
    llvm.load_library_permanently(path)   # numba resolves ftc_* by name (compiled_loop)
    d, p = ctypes.POINTER(ctypes.c_double), ctypes.c_void_p
    lib.ftc_model_from_string.restype = p
    lib.ftc_model_from_string.argtypes = [ctypes.c_char_p, ctypes.c_long, ctypes.c_long]
    lib.ftc_model_free.argtypes = [p]
    lib.ftc_last_error.restype = ctypes.c_char_p
    for name in ("ftc_model_nq", "ftc_model_nv"):
        getattr(lib, name).argtypes = [p]
        getattr(lib, name).restype = ctypes.c_int
    lib.ftc_aba.argtypes = [p, d, d, d, d]
    lib.ftc_terms.argtypes = [p, d, d, d, d, d]
    lib.ftc_frame_jacobian_linear.argtypes = [p, d, d]
    lib.ftc_integrate.argtypes = [p, d, d, d]
    lib.ftc_difference.argtypes = [p, d, d, d]
    return lib


def _ptr(a: np.ndarray):
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


class NativeModel:
    """A RobotModel's Pinocchio model copied into the shim (one model + data).

    The copy is exact: the Python ``pin.Model`` is serialised with
    ``saveToString()`` (Pinocchio's boost text archive, 17 significant digits
    per double) and loaded by ``Model::loadFromString`` in the shim, so every
    joint type Pinocchio builds from a URDF — aligned or unaligned revolute,
    prismatic and continuous joints, helical, universal, mimic — runs in the
    compiled loop with the same numbers as the Python calls.

    Args:
        robot: a :class:`~ftc_pin.model.robot_model.RobotModel`.

    Attributes:
        handle: the C pointer, as an int (passed to the compiled loop).
        nq, nv: sizes.

    The methods below call the shim from Python (for tests and checks); the
    compiled loop calls the same entry points from numba.

    Raises:
        NativeKernelUnavailable: the object has no Pinocchio model, the shim could not
            load it, or the shim could not be compiled.
    """

    def __init__(self, robot):
        model = getattr(robot, "model", None)
        if not isinstance(model, pin.Model):
            raise NativeKernelUnavailable(
                f"the compiled loop needs a Pinocchio model; {type(robot).__name__} has none "
                "(the closed-form 2-link arm runs with engine='python').")
        text = model.saveToString().encode()
        lib = load_library()
        handle = lib.ftc_model_from_string(text, len(text), int(robot.ee_frame_id))
        if not handle:
            raise NativeKernelUnavailable(
                f"the shim could not load the model of {robot.name}: "
                f"{lib.ftc_last_error().decode()}. Run with engine='python'.")
        self.handle = int(handle)
        self.params = np.empty(0)    # the compiled loop's marker of a shim model
        self.nq, self.nv = lib.ftc_model_nq(handle), lib.ftc_model_nv(handle)
        if (self.nq, self.nv) != (model.nq, model.nv):
            lib.ftc_model_free(handle)
            raise NativeKernelUnavailable(
                f"the shim's copy of {robot.name} has nq={self.nq}, nv={self.nv}, expected "
                f"nq={model.nq}, nv={model.nv}. Run with engine='python'.")
        self._lib = lib
        weakref.finalize(self, lib.ftc_model_free, ctypes.c_void_p(self.handle))

    def forward_dynamics(self, q, v, tau) -> np.ndarray:
        """ABA(q, v, τ), shape (nv,)."""
        out = np.empty(self.nv)
        q, v, tau = (np.ascontiguousarray(x, dtype=float) for x in (q, v, tau))
        self._lib.ftc_aba(self.handle, _ptr(q), _ptr(v), _ptr(tau), _ptr(out))
        return out

    def dynamics_terms(self, q, v):
        """(M, C, G) at (q, v)."""
        M, C, G = np.empty((self.nv, self.nv)), np.empty((self.nv, self.nv)), np.empty(self.nv)
        q, v = (np.ascontiguousarray(x, dtype=float) for x in (q, v))
        self._lib.ftc_terms(self.handle, _ptr(q), _ptr(v), _ptr(M), _ptr(C), _ptr(G))
        return M, C, G

    def linear_jacobian(self, q) -> np.ndarray:
        """The end-effector's world-aligned linear Jacobian, shape (3, nv)."""
        out = np.empty((3, self.nv))
        q = np.ascontiguousarray(q, dtype=float)
        self._lib.ftc_frame_jacobian_linear(self.handle, _ptr(q), _ptr(out))
        return out

    def integrate(self, q, v) -> np.ndarray:
        """The configuration q ⊕ v, shape (nq,)."""
        out = np.empty(self.nq)
        q, v = (np.ascontiguousarray(x, dtype=float) for x in (q, v))
        self._lib.ftc_integrate(self.handle, _ptr(q), _ptr(v), _ptr(out))
        return out

    def difference(self, q0, q1) -> np.ndarray:
        """q1 ⊖ q0, shape (nv,)."""
        out = np.empty(self.nv)
        q0, q1 = (np.ascontiguousarray(x, dtype=float) for x in (q0, q1))
        self._lib.ftc_difference(self.handle, _ptr(q0), _ptr(q1), _ptr(out))
        return out



