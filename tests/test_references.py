"""Every dotted ``ftc_pin.…`` name in docstrings, comments, the README and docs/ resolves."""

from __future__ import annotations

import ast
import importlib
import re
from pathlib import Path

import ftc_pin.exceptions as exceptions
from ftc_pin.control.sources import ENTRY_POINT_GROUP

ROOT = Path(__file__).resolve().parent.parent
PKG = ROOT / "ftc_pin"
DOTTED = re.compile(r"(?<![\w/.])ftc_pin(?:\.[A-Za-z_]\w*)+")


def _resolves(name: str) -> bool:
    parts = name.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        for attr in parts[cut:]:
            if not hasattr(obj, attr):
                return False
            obj = getattr(obj, attr)
        return True
    return False


def _texts():
    for path in sorted(PKG.rglob("*.py")):
        yield path, path.read_text()
    for path in [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]:
        yield path, path.read_text()


def test_every_dotted_name_resolves():
    bad = []
    for path, text in _texts():
        for match in DOTTED.finditer(text):
            name = match.group(0).rstrip(".")
            if name.endswith(("_py", "_json")):      # file names such as ftc_pin.toml keep
                continue
            if name == ENTRY_POINT_GROUP:       # the plugins' entry-point group, not a module
                continue
            if not _resolves(name):
                line = text.count("\n", 0, match.start()) + 1
                bad.append(f"{path.relative_to(ROOT)}:{line}: {name}")
    assert not bad, "names that do not resolve:\n" + "\n".join(bad)


PATH = re.compile(r"(?<![\w/.])ftc_pin/[\w/]+\.(?:py|cpp)")


def test_every_package_path_named_in_the_docs_exists():
    bad = [f"{path.relative_to(ROOT)}: {m.group(0)}" for path, text in _texts()
           for m in PATH.finditer(text) if not (ROOT / m.group(0)).exists()]
    assert not bad, bad


def test_every_error_class_is_an_ftc_pin_error_defined_in_exceptions():
    """No module defines an exception class of its own outside exceptions.py, none bare."""
    bad = []
    for path in PKG.rglob("*.py"):
        if path.name == "exceptions.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef):
                bases = {ast.unparse(b) for b in node.bases}
                if any(b.endswith(("Error", "Exception")) for b in bases):
                    bad.append(f"{path.relative_to(ROOT)}: class {node.name}({', '.join(bases)})")
    assert not bad, bad
    for name in dir(exceptions):
        obj = getattr(exceptions, name)
        if isinstance(obj, type) and issubclass(obj, Exception) and obj.__module__ == exceptions.__name__:
            assert issubclass(obj, exceptions.FtcPinError), name


def test_no_bare_builtin_raise_in_library_code():
    """Library code raises FtcPinError subclasses, not KeyError/ValueError/… (tests read the AST)."""
    builtin = {"KeyError", "ValueError", "TypeError", "RuntimeError", "Exception", "OSError",
               "IndexError", "AttributeError"}
    bad = []
    for path in PKG.rglob("*.py"):
        tree = ast.parse(path.read_text())
        getattr_lines = {n.lineno for f in ast.walk(tree) if isinstance(f, ast.FunctionDef)
                         and f.name == "__getattr__" for n in ast.walk(f) if hasattr(n, "lineno")}
        for node in ast.walk(tree):
            if isinstance(node, ast.Raise) and node.exc is not None:
                exc = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
                name = ast.unparse(exc)
                if name == "AttributeError" and node.lineno in getattr_lines:
                    continue        # __getattr__'s protocol (PEP 562, attribute look-up)
                if name in builtin:
                    bad.append(f"{path.relative_to(ROOT)}:{node.lineno}: raise {name}")
    assert not bad, bad


def test_importing_the_floor_loads_neither_pinocchio_nor_numba():
    import subprocess
    import sys

    code = ("import sys, ftc_pin.exceptions, ftc_pin._validation, ftc_pin; "
            "print(sorted(m for m in ('pinocchio', 'numba') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr
