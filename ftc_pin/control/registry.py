"""The controller registry: a name (``"ftbceso"``, ``"ctc"``, …) → the builder of that controller.

Every place that lets a user pick a controller — ``simulate --controller``, campaigns, ``tune``,
the survey — takes its list from here (:func:`controller_names`), so adding a law is one module
(:mod:`ftc_pin.control.port` says what it holds) plus one :func:`register_controller` call.

A builder takes ``(model, gains, recovery)``: the controller's nominal model, the arm's
:class:`~ftc_pin.control.gains.GainSet` (the backstepping gains, the funnel every controller is
measured against and the ESO bandwidth — a baseline derives its own parameters from the model and
these by its documented rule) and the :class:`~ftc_pin.control.recovery.Recovery` switches, and
returns a :class:`~ftc_pin.control.port.Controller`.

The laws shipped with ftc_pin are imported on the first look-up (:data:`BUILTIN_LAWS`), then
the installed plugin packages' law modules (entry points); a law of your own registers when its
module is imported — by you, or by naming it ``FILE.py:NAME`` / ``pkg.mod:NAME`` wherever a
controller is named (:func:`parse_controller`; :mod:`ftc_pin.control.sources`).
"""

from __future__ import annotations

import importlib
import re
from dataclasses import dataclass
from typing import Any, Callable

from ftc_pin.control import sources
from ftc_pin.exceptions import InvalidParameter

#: the modules of the laws shipped with ftc_pin (each registers its controllers on import)
BUILTIN_LAWS = (
    "ftc_pin.control.backstepping",
    "ftc_pin.control.baselines.pd_gravity",
    "ftc_pin.control.baselines.computed_torque",
    "ftc_pin.control.baselines.ladrc",
    "ftc_pin.control.baselines.sliding_mode",
    "ftc_pin.control.baselines.super_twisting",
    "ftc_pin.control.baselines.nftsm",
    "ftc_pin.control.baselines.ppc",
    "ftc_pin.control.baselines.pid",
)


@dataclass(frozen=True)
class ControllerEntry:
    """One registered controller.

    Attributes:
        name: the registry name (lower case).
        build: ``build(model, gains, recovery) -> Controller``.
        summary: one line for help texts and tables.
        reference: the source of the law (a citation).
        family: the group it belongs to in tables ("paper" for BC, BCESO, FTBCESO; "baseline").
        module: how to import the module that registered it (its name, or ``file:`` and its
            path: :func:`~ftc_pin.control.sources.reference_of`), imported by a campaign's
            workers, so a law of your own runs on a process pool or a Dask cluster too.
        tuning_space: what ``ftc-pin tune`` may move
            (:class:`~ftc_pin.control.tuning_space.TuningSpace`), or None: not tunable.
    """

    name: str
    build: Callable
    summary: str
    reference: str
    family: str
    module: str
    tuning_space: Any = None
    origin: str = "built-in"


_ENTRIES: dict[str, ControllerEntry] = {}
_loaded = False
_loading = False
#: a controller name: a lower-case identifier (it names files, table columns, CLI lists)
_NAME = re.compile(r"[a-z_][a-z0-9_]*")


def register_controller(name: str, build: Callable, *, summary: str, reference: str,
                        family: str = "baseline", tuning_space: Any = None) -> None:
    """Register a controller builder under ``name`` (see the module docstring).

    ``tuning_space``: the controller's :class:`~ftc_pin.control.tuning_space.TuningSpace`
    (its decision variables for ``ftc-pin tune``, declared once, here); None: not tunable.

    A law of your own is checked against the shipped laws: they are loaded first (a name they
    take is refused, and the registry stays whole).

    Raises:
        InvalidParameter: the name is not a lower-case identifier (letters, digits, "_", not
            starting with a digit), is "all", or is taken by another builder.
    """
    key = name if isinstance(name, str) else ""
    if not _NAME.fullmatch(key) or key == "all":
        raise InvalidParameter(f"a controller name is a lower-case identifier (letters, digits "
                               f"and _, e.g. 'my_pid') other than 'all', got {name!r}.")
    if getattr(build, "__module__", None) not in BUILTIN_LAWS:
        _load_builtins()
    old = _ENTRIES.get(key)
    if old is not None and old.build is not build:
        raise InvalidParameter(f"controller '{key}' is registered already ({old.summary}); "
                               "register yours under another name.")
    module = getattr(build, "__module__", "") or ""
    _ENTRIES[key] = ControllerEntry(key, build, summary, reference, family,
                                    sources.reference_of(module), tuning_space,
                                    sources.origin_of(module, module in BUILTIN_LAWS))


def _load_builtins() -> None:
    """Import the shipped laws once (:data:`BUILTIN_LAWS`; a failed import is tried again)."""
    global _loaded, _loading
    if _loaded or _loading:
        return
    _loading = True
    try:
        for module in BUILTIN_LAWS:
            importlib.import_module(module)
        _loaded = True
        sources.load_plugins()      # installed packages' laws (entry points), after the built-ins
    finally:
        _loading = False


def controller_names() -> tuple[str, ...]:
    """Every registered controller's name, the paper's three first, then in registration order."""
    _load_builtins()
    paper = [n for n, e in _ENTRIES.items() if e.family == "paper"]
    return tuple(paper + [n for n in _ENTRIES if n not in paper])


def registered_names() -> tuple[str, ...]:
    """The names registered so far, in registration order (loads nothing)."""
    return tuple(_ENTRIES)


def controller_entry(name: str) -> ControllerEntry:
    """The :class:`ControllerEntry` of ``name``.

    Raises:
        InvalidParameter: no such controller (the message lists the registered ones).
    """
    _load_builtins()
    key = str(name).lower()
    try:
        return _ENTRIES[key]
    except KeyError:
        raise InvalidParameter(f"unknown controller '{name}'; choose one of "
                               + ", ".join(controller_names()) + ".") from None


def build_controller(name: str, model, gains, *, recovery=None):
    """Build the controller ``name`` for ``model`` from the arm's ``gains`` (a GainSet)."""
    return controller_entry(name).build(model, gains, recovery)


def tuning_space(name: str):
    """The :class:`~ftc_pin.control.tuning_space.TuningSpace` controller ``name`` declared.

    Raises:
        InvalidParameter: no such controller, or it declared no tuning space.
    """
    entry = controller_entry(name)
    if entry.tuning_space is None:
        tunable = [n for n in controller_names() if _ENTRIES[n].tuning_space is not None]
        raise InvalidParameter(f"controller '{entry.name}' declares no tuning space, so "
                               "ftc-pin tune cannot tune it; tunable: " + ", ".join(tunable)
                               + " (register it with tuning_space=...).")
    return entry.tuning_space


def law_modules(names) -> tuple[str, ...]:
    """The modules that register the controllers ``names`` (for :func:`import_laws`)."""
    return tuple(sorted({controller_entry(n).module for n in names} - {""}))


def import_laws(modules) -> None:
    """Import law modules by reference (in a worker process, before it builds their controllers).

    A reference is a module name or ``file:`` and a path (:func:`~ftc_pin.control.sources.
    reference_of`).
    """
    for module in modules:
        sources.import_reference(module)


def parse_controller(text: str) -> str:
    """One controller: a registered name, ``FILE.py:NAME`` or ``pkg.mod:NAME`` → its name."""
    text = str(text).strip()
    if sources.is_source_spec(text):
        return sources.load_spec(text)
    return controller_entry(text).name


def parse_controllers(text: str) -> tuple[str, ...]:
    """``"all"`` or a comma-separated list of controllers (:func:`parse_controller`) → names."""
    if str(text).strip().lower() == "all":
        return controller_names()
    items = [n.strip() for n in str(text).split(",") if n.strip()]
    if not items:
        raise InvalidParameter("no controller named; give 'all' or names separated by commas.")
    return tuple(parse_controller(n) for n in items)
