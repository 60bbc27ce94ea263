"""Where a controller's code comes from: a file, a module or an installed plugin package.

A controller is known to ftc_pin by its registry name (:mod:`ftc_pin.control.registry`). Its
module registers it when imported, so bringing a law of your own is importing its module; this
module does that from the three places a user keeps one, without editing ftc_pin:

``path/to/my_law.py:NAME``
    a Python file, imported under a private module name (:func:`load_file`);
``my_package.my_law:NAME``
    an importable module (:func:`load_module`);
an entry point of the group ``ftc_pin.controllers``
    a pip-installed package's ``pyproject.toml`` declares
    ``[project.entry-points."ftc_pin.controllers"] NAME = "my_package.my_law"``; every such
    module is imported on the registry's first look-up (:func:`load_plugins`), so its laws are
    listed by ``ftc-pin controllers`` and taken by ``--controllers all``.

In each case ``NAME`` is the name the module registers (:func:`~ftc_pin.control.registry.
register_controller`). A campaign's workers, on a process pool or a Dask cluster, import the
same module by its *reference* (:func:`reference_of`: the module name, or ``file:`` and the
file's absolute path), so a law from a file runs there too.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import logging
import sys
from importlib.metadata import entry_points
from pathlib import Path

from ftc_pin.exceptions import InvalidParameter

logger = logging.getLogger(__name__)

#: the entry-point group a plugin package declares its law modules in
ENTRY_POINT_GROUP = "ftc_pin.controllers"
#: the prefix of a reference to a law module loaded from a file
FILE_PREFIX = "file:"

#: private module name → the file it was loaded from
_FILE_MODULES: dict[str, Path] = {}
#: module name → the plugin distribution ("name version") that declared it
_PLUGIN_MODULES: dict[str, str] = {}


class ControllerSourceError(InvalidParameter):
    """A controller's file or module cannot be found or imported, or does not register it."""


def is_source_spec(text: str) -> bool:
    """True for ``FILE.py:NAME`` or ``pkg.mod:NAME`` (a registry name has no colon)."""
    return ":" in str(text)


def load_spec(spec: str) -> str:
    """Import the module of ``FILE.py:NAME`` / ``pkg.mod:NAME``; the registry name NAME, checked.

    Raises:
        ControllerSourceError: the file or module is missing or fails to import, or it did not
            register NAME (the message lists what it registered).
    """
    from ftc_pin.control import registry

    place, _, name = str(spec).rpartition(":")
    name = name.strip().lower()
    if not place or not name:
        raise ControllerSourceError(f"a controller from a file or module is 'FILE.py:NAME' or "
                                    f"'package.module:NAME', got {spec!r}.")
    module = load_file(place) if _looks_like_path(place) else load_module(place)
    mine = [n for n in registry.registered_names()
            if registry.controller_entry(n).module == reference_of(module)]
    if name not in mine:
        raise ControllerSourceError(
            f"{place} was imported but registers no controller '{name}' (it registers: "
            f"{', '.join(mine) or 'none'}); call ftc_pin.register_controller('{name}', build, "
            "...) in it, or name one of those.")
    return name


def _looks_like_path(place: str) -> bool:
    return place.endswith(".py") or "/" in place or "\\" in place


def load_file(path: str | Path) -> str:
    """Import a Python file once (by its resolved path); its private module name.

    Raises:
        ControllerSourceError: no such file, not a ``.py`` file, or importing it failed.
    """
    file = Path(path).expanduser()
    try:
        is_file = file.is_file()
    except OSError as exc:             # a name too long, a folder that cannot be searched
        raise ControllerSourceError(f"controller file {file} cannot be read ({exc.strerror}); "
                                    "give the path of a readable .py file.") from exc
    if not is_file:
        raise ControllerSourceError(f"controller file {file} does not exist (or is not a file); "
                                    "give the path of a .py file that registers the controller.")
    if file.suffix != ".py":
        raise ControllerSourceError(f"controller file {file} is not a .py file; give a Python "
                                    "module that registers the controller.")
    file = file.resolve()
    digest = hashlib.sha256(str(file).encode()).hexdigest()[:12]
    stem = "".join(c if c.isalnum() else "_" for c in file.stem)
    name = f"ftc_pin_user_laws.{stem}_{digest}"
    if name in sys.modules:
        return name
    spec = importlib.util.spec_from_file_location(name, file)
    if spec is None or spec.loader is None:
        raise ControllerSourceError(f"cannot import {file} as a Python module.")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module          # numba's cache and pickling look the module up by name
    _FILE_MODULES[name] = file
    try:
        spec.loader.exec_module(module)
    except InvalidParameter:
        _forget(name)
        raise
    except Exception as exc:  # noqa: BLE001 - the user's module: its error, in one line
        _forget(name)
        raise ControllerSourceError(f"importing controller file {file} failed: "
                                    f"{_one_line(exc)}; fix the file and run again.") from exc
    return name


def load_module(module: str) -> str:
    """Import a module by its dotted name; the name.

    Raises:
        ControllerSourceError: no such module, or importing it failed.
    """
    try:
        importlib.import_module(module)
    except ModuleNotFoundError as exc:
        raise ControllerSourceError(
            f"no module named {exc.name!r} (for controller module {module!r}); install the "
            "package that holds it, or give its file as path/to/file.py:NAME.") from exc
    except InvalidParameter:
        raise
    except Exception as exc:  # noqa: BLE001 - the user's module: its error, in one line
        raise ControllerSourceError(f"importing controller module {module} failed: "
                                    f"{_one_line(exc)}; fix it and run again.") from exc
    return module


def reference_of(module: str) -> str:
    """How another process imports ``module``: its name, or ``file:`` + the file it came from."""
    file = _FILE_MODULES.get(module)
    return module if file is None else FILE_PREFIX + str(file)


def import_reference(reference: str) -> None:
    """Import a module by its :func:`reference_of` (in a campaign's worker process)."""
    if reference.startswith(FILE_PREFIX):
        load_file(reference[len(FILE_PREFIX):])
    else:
        load_module(reference)


def origin_of(module: str, builtin: bool) -> str:
    """Where a law module came from, for listings: built-in, plugin, file or module."""
    if builtin:
        return "built-in"
    if module in _PLUGIN_MODULES:
        return "plugin " + _PLUGIN_MODULES[module]
    file = _FILE_MODULES.get(module)
    return f"file {file}" if file is not None else f"module {module}"


def load_plugins() -> list[str]:
    """Import every law module declared in the ``ftc_pin.controllers`` entry-point group.

    A plugin that fails to import, or whose entry point's name it does not register, is
    passed over with one warning line naming the package and the cause: an installed package
    never stops ftc_pin from running. Returns the names the plugins registered.
    """
    from ftc_pin.control import registry

    found: list[str] = []
    for point in entry_points(group=ENTRY_POINT_GROUP):
        dist = point.dist
        label = f"{dist.name} {dist.version}" if dist is not None else point.value
        module = point.value.partition(":")[0].strip()
        _PLUGIN_MODULES.setdefault(module, label)
        try:
            point.load()
        except Exception as exc:  # noqa: BLE001 - someone else's package: one line, go on
            logger.warning("controller plugin %r of %s not loaded: %s", point.name, label,
                           _one_line(exc))
            continue
        if point.name.lower() not in registry.registered_names():
            logger.warning("controller plugin %r of %s: module %s registers no controller of "
                           "that name", point.name, label, module)
            continue
        found.append(point.name.lower())
    return found


def _forget(name: str) -> None:
    sys.modules.pop(name, None)
    _FILE_MODULES.pop(name, None)


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return f"{type(exc).__name__}: {text}" if not isinstance(exc, InvalidParameter) else text
