"""The package's folders are layers: a module never imports a higher layer (nor the CLI)."""

from __future__ import annotations

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parent.parent / "ftc_pin"
#: Lowest first. Top-level modules (exceptions, _validation, _numba, resources) are the floor.
LAYERS = ("model", "control", "plant", "sim", "presets", "render", "experiments", "campaign", "studies",
          "report", "cli")
RANK = {name: i for i, name in enumerate(LAYERS)}


def _layer(dotted: str):
    parts = dotted.split(".")
    if parts[0] != "ftc_pin":
        return None
    if len(parts) == 1:
        return "ftc_pin"        # the package's re-exports: only the CLI may use them
    return parts[1] if parts[1] in RANK else -1


def _imports(path: Path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module, node.lineno
        elif isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, node.lineno


def test_no_module_imports_a_higher_layer():
    """Every ``ftc_pin.X`` import in layer L names a layer ≤ L; the floor imports no layer."""
    bad = []
    for path in PKG.rglob("*.py"):
        rel = path.relative_to(PKG)
        own = rel.parts[0] if len(rel.parts) > 1 else None
        if own is None and rel.name in ("__init__.py", "__main__.py"):
            continue    # the package root re-exports the public API
        own_rank = RANK.get(own, -1)
        for module, line in _imports(path):
            target = _layer(module)
            if target is None or target == -1:
                continue
            if target == "ftc_pin":
                if own != "cli":
                    bad.append(f"{rel}:{line} imports the package root")
                continue
            if RANK[target] > own_rank:
                bad.append(f"{rel}:{line} ({own or 'floor'}) imports {module}")
    assert not bad, "\n".join(bad)


def test_no_relative_imports():
    """Imports are absolute, so a module's layer is visible in every import line."""
    bad = [f"{p.relative_to(PKG)}:{line}" for p in PKG.rglob("*.py")
           for node in ast.walk(ast.parse(p.read_text()))
           if isinstance(node, ast.ImportFrom) and node.level > 0
           for line in [node.lineno]]
    assert not bad, bad


def _private_definitions():
    """{name: module} of every underscore-named function, class or method ftc_pin defines."""
    out = {}
    for path in PKG.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if (isinstance(node, (ast.FunctionDef, ast.ClassDef))
                    and node.name.startswith("_") and not node.name.startswith("__")):
                out.setdefault(node.name, set()).add(path)
    return out


def test_no_module_reads_another_modules_underscore_names():
    """Public interfaces between modules: no ``from ftc_pin.x import _y``, no ``obj._y`` of a
    private name another ftc_pin module defines (third-party attributes are not judged)."""
    private = _private_definitions()
    bad = []
    for path in PKG.rglob("*.py"):
        rel = path.relative_to(PKG)
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0 \
                    and node.module.startswith("ftc_pin"):
                bad += [f"{rel}:{node.lineno} imports {a.name} from {node.module}"
                        for a in node.names if a.name.startswith("_") and not a.name.startswith("__")]
            elif isinstance(node, ast.Attribute) and node.attr in private \
                    and not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls")) \
                    and path not in private[node.attr]:
                bad.append(f"{rel}:{node.lineno} reads .{node.attr} (defined in "
                           f"{', '.join(str(p.relative_to(PKG)) for p in private[node.attr])})")
    assert not bad, "\n".join(bad)
