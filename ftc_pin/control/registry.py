"""The controller registry: a name (``"ftbceso"``, ``"ctc"``, …) → the builder of that controller.

Every place that lets a user pick a controller — ``simulate --controller``, campaigns, ``tune``,
the survey — takes its list from here (:func:`controller_names`), so adding a law is a function
``law(x, p, memory, out)`` (:mod:`ftc_pin.control.port`) plus one :func:`register_law` call
(:func:`register_kernel <ftc_pin.control.port.register_kernel>` and
:func:`register_controller`, which it composes, serve a law whose controller needs more).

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
    if old is not None and old.build is not build and not _same_law(old.build, build):
        raise InvalidParameter(f"controller '{key}' is registered already ({old.summary}); "
                               "register yours under another name.")
    module = getattr(build, "__module__", "") or ""
    _ENTRIES[key] = ControllerEntry(key, build, summary, reference, family,
                                    sources.reference_of(module), tuning_space,
                                    sources.origin_of(module, module in BUILTIN_LAWS))


def register_law(name: str, law: Callable, params: Any, *, summary: str, reference: str = "",
                 family: str = "user", memory: int = 1, funnel: Any = None, observer: Any = None,
                 tuning_space: Any = None) -> None:
    """Register a control law under ``name``: the one call a law of your own needs.

    Args:
        name: the controller's name (a lower-case identifier, not a built-in's).
        law: ``law(x, p, memory, out)`` (:mod:`ftc_pin.control.port`): ``x`` the step's
            :class:`~ftc_pin.control.port.ControlInput`, ``p`` the parameters, ``memory`` its
            (rows, nv) memory, ``out[0]`` the torque it writes. Plain Python runs everywhere
            (the Python engine); compiled with numba's ``njit`` it runs in the compiled engine.
        params: the law's own parameters — a NamedTuple (or, for a plain-Python law, a frozen
            dataclass) of scalars and per-joint arrays — or a function ``(model, gains) -> one``
            when they depend on the arm (``model`` the nominal model, ``gains`` its GainSet).
        summary: one line for ``ftc-pin controllers`` and help texts.
        reference: where the law comes from (a citation, a URL).
        family: its group in tables (default "user").
        memory: rows of the law's memory (zeros at t = 0).
        funnel: the :class:`~ftc_pin.control.funnel.Funnel` its runs are measured against;
            default the arm's GainSet's.
        observer: the :class:`~ftc_pin.control.observer.ObserverGains` of the ESO beside it;
            default the GainSet's bandwidth.
        tuning_space: what ``ftc-pin tune`` may move (a
            :class:`~ftc_pin.control.tuning_space.TuningSpace`); default: not tunable.

    Raises:
        InvalidType: ``law`` is not callable, or ``params`` is a class (give an instance).
        InvalidParameter: the name is taken or not an identifier, ``memory`` < 1.
    """
    from ftc_pin.control.observer import ObserverGains
    from ftc_pin.control.port import Controller, register_kernel
    from ftc_pin.exceptions import InvalidType

    if not callable(law):
        raise InvalidType(f"register_law('{name}', law, ...): law must be a function "
                          f"law(x, p, memory, out), got {type(law).__name__}.")
    if isinstance(params, type):
        raise InvalidType(f"register_law('{name}', ...): params must be an instance of "
                          f"{params.__name__} (or a function (model, gains) -> one), not the "
                          "class itself.")
    derived = callable(params) and not isinstance(params, tuple)
    rows = int(memory)
    if rows < 1:
        raise InvalidParameter(f"register_law('{name}', ...): memory must be >= 1 rows, got "
                               f"{memory!r}.")
    if not derived:
        register_kernel(type(params), law)

    def build(model, gains, recovery):
        p = params(model, gains) if derived else params
        if derived:
            register_kernel(type(p), law)
        return Controller(model, name=name, params=p,
                          funnel=gains.funnel if funnel is None else funnel,
                          observer_gains=(ObserverGains(gains.eso_bandwidth) if observer is None
                                          else observer),
                          recovery=recovery, state_rows=rows, settings=_settings(p))

    build.__module__ = getattr(law, "__module__", None) or __name__
    build.__qualname__ = f"register_law.<{name}>"
    build.__doc__ = summary
    build._law = law            # type: ignore[attr-defined]  # the same law registered again
    register_controller(name, build, summary=summary, reference=reference or build.__module__,
                        family=family, tuning_space=tuning_space)


def _settings(params) -> dict[str, Any]:
    """A law's parameters as JSON-friendly settings (a NamedTuple's or a dataclass's fields)."""
    import dataclasses

    import numpy as np

    if hasattr(params, "_asdict"):
        items = params._asdict()
    elif dataclasses.is_dataclass(params):
        items = {f.name: getattr(params, f.name) for f in dataclasses.fields(params)}
    else:
        return {}
    return {k: (np.asarray(v).tolist() if isinstance(v, np.ndarray) else v)
            for k, v in items.items()}


def _same_law(old: Callable, new: Callable) -> bool:
    """Two :func:`register_law` builders of one law (its module imported again)."""
    a, b = getattr(old, "_law", None), getattr(new, "_law", None)
    return (a is not None and b is not None and getattr(a, "__module__", 1) ==
            getattr(b, "__module__", 2) and getattr(a, "__qualname__", 1) ==
            getattr(b, "__qualname__", 2))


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
