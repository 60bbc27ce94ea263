r"""The controller port: what every control law gives the simulator, the step API and the campaigns.

A control law is a function of a named input (:class:`ControlInput`), its own parameters (a
NamedTuple) and its memory, writing the torque (below). A law of your own is that function, its
parameters and one :func:`~ftc_pin.control.registry.register_law` call; a law that needs more
(parameters derived from the arm's model, a starting memory, a subclass with extra methods)
registers its kernel for its parameter class with :func:`register_kernel` and a builder with
:func:`~ftc_pin.control.registry.register_controller`, as the built-in laws do.

Both engines call :func:`apply_law`; in the compiled loop it is resolved at compile time from
the *type* of the parameter NamedTuple (a numba ``@overload``), so the loop is compiled once per
law, cached on disk like every other kernel, and never reads a parameter or an input by position.
A law that numba can compile (``@njit``) runs in the compiled engine; any other runs in the
Python engine (``engine="auto"`` picks it), in campaigns, the survey and the step API alike.

**The law** — the one concept a controller is written in, plain Python or compiled with numba:

``law(x, p, memory, out)``

=========  ================  ======================================================================
argument   shape             meaning
=========  ================  ======================================================================
x          ControlInput      what the controller knows at step k (:class:`ControlInput`, by name)
p          NamedTuple        the law's own parameters (its fields; a frozen dataclass also serves
                             a plain-Python law)
memory     (rows, nv)        the law's own memory (an observer, an integral), updated in place;
                             rows = :attr:`Controller.state_rows` (≥ 1), zeros at t = 0 unless
                             :meth:`Controller.initial_law_state` says otherwise
out        (2, nv)           written by the law: row 0 the command u_law [N·m]; row 1 the law's
                             own error coordinate for the record (e_z (24) for backstepping, s for
                             sliding mode), x.e unless the law writes it. Row 0 is NaN on entry:
                             an entry left unwritten stops the run (a non-finite command)
=========  ================  ======================================================================

:func:`~ftc_pin.control.registry.register_law` registers a law under a name in one call (its
parameters, its memory's rows; funnel, ESO and tuning space optional). The built-in laws are
written the same way (:mod:`ftc_pin.control.backstepping`, :mod:`ftc_pin.control.baselines`).

The command stage (:func:`command`: sat(u_law) with the known limits, or u_law in strict mode),
the actuators, friction, the end-effector force and the plant are the simulator's, identical for
every law.
"""

from __future__ import annotations

import logging
import os
import time
from typing import Any, Callable, NamedTuple

import numpy as np
from numba import config as numba_config
from numba.core.dispatcher import Dispatcher
from numba.extending import overload

from ftc_pin._numba import njit
from ftc_pin.control.funnel import Funnel, FunnelKernel
from ftc_pin.control.observer import ExtendedStateObserver, ObserverGains
from ftc_pin.control.recovery import DEFAULT_RECOVERY, Recovery
from ftc_pin.exceptions import (
    ControllerFailed,
    FtcPinError,
    InvalidParameter,
    InvalidType,
    one_line,
)

logger = logging.getLogger(__name__)

#: the rows of a law's ``out`` (2, nv): the command u_law, the law's own error coordinate
LAW_U, LAW_Z = 0, 1


class ControlInput(NamedTuple):
    """What a controller knows at step k, by name (the first argument of every law).

    Attributes:
        t: time of the step t_k [s].
        dt: the control period [s] (the command is held over it).
        k: the step's index (t = k·dt in a run).
        q: measured configuration x1, shape (nq,).
        v: measured velocity x2, shape (nv,) [rad/s].
        e: tracking error e1 = q ⊖ q_d (20), shape (nv,) [rad].
        q_ref: the reference configuration q_d, shape (nq,).
        v_ref: the reference velocity ẋd, shape (nv,) [rad/s].
        a_ref: the reference acceleration ẍd, shape (nv,) [rad/s²].
        M: the controller model's mass matrix M(q), shape (nv, nv) (11).
        C: its Coriolis matrix C(q, v), shape (nv, nv).
        G: its gravity torque G(q), shape (nv,) [N·m].
        x3_hat: the ESO's estimate x̂3 (19) of the lumped disturbance, shape (nv,) [rad/s²]
            (every controller has an ESO beside it; a law that does not compensate ignores it).
        mu: μ, μ̇, μ̈ of the run-time funnel per joint (21), shape (3, nv).
        s1: σ1 of the funnel (20), shape (nv,): its lower bound is −σ1 μ.
        s2: σ2 of the funnel, shape (nv,): its upper bound is σ2 μ.
        u_prev: the command sent at the previous step through the known saturation sat(u) (13)
            — the scenario's limits u_m, whether or not the command stage saturated it (zeros
            at k = 0): what an observer of the law may be driven by (anti-windup), [N·m].
    """

    t: float
    dt: float
    k: int
    q: np.ndarray
    v: np.ndarray
    e: np.ndarray
    q_ref: np.ndarray
    v_ref: np.ndarray
    a_ref: np.ndarray
    M: np.ndarray
    C: np.ndarray
    G: np.ndarray
    x3_hat: np.ndarray
    mu: np.ndarray
    s1: np.ndarray
    s2: np.ndarray
    u_prev: np.ndarray


def control_input(nv: int, nq: int | None = None, **fields) -> ControlInput:
    """A :class:`ControlInput` for nv joints, every field at rest except those given.

    For calling a law by itself (a test, a notebook): t = dt = 0, k = 0, zero vectors, M the
    identity, C zero, μ = 1 (μ̇ = μ̈ = 0), σ1 = σ2 = 1; nq defaults to nv.

    Raises:
        InvalidParameter: a field name that :class:`ControlInput` has not.
    """
    nq = nv if nq is None else int(nq)
    names = tuple(ControlInput.__annotations__)
    unknown = sorted(set(fields) - set(names))
    if unknown:
        raise InvalidParameter(f"ControlInput has no field {', '.join(unknown)}; its fields: "
                               + ", ".join(names) + ".")
    mu = np.zeros((3, nv))
    mu[0] = 1.0
    rest: dict[str, Any] = dict(t=0.0, dt=0.0, k=0, q=np.zeros(nq), v=np.zeros(nv),
                                e=np.zeros(nv), q_ref=np.zeros(nq), v_ref=np.zeros(nv), a_ref=np.zeros(nv),
                                M=np.eye(nv), C=np.zeros((nv, nv)), G=np.zeros(nv),
                                x3_hat=np.zeros(nv), mu=mu, s1=np.ones(nv), s2=np.ones(nv),
                                u_prev=np.zeros(nv))
    rest.update(fields)
    return ControlInput(**rest)


#: the wall time one call of a plain-Python law may take [s] (its first call excepted): beyond
#: it the run stops with :class:`~ftc_pin.exceptions.ControllerFailed` (a 30 s run at 1 kHz at
#: 1 s a step would take eight hours)
LAW_STEP_LIMIT = 1.0

#: the compiled kernel of each parameter NamedTuple class
_KERNELS: dict[type, Callable] = {}


def register_kernel(params_type: type, kernel) -> None:
    """Make ``kernel`` (a function with the law signature) the law of ``params_type``.

    Args:
        params_type: the law's parameter class (one class per law): a :class:`typing.NamedTuple`
            (any law), or a frozen dataclass (a plain-Python law).
        kernel: the law ``law(x, p, memory, out)``: compiled with numba's ``njit`` (it then runs
            in the compiled engine) or a plain Python function (the Python engine).

    Raises:
        InvalidType: ``params_type`` is not a NamedTuple class, or ``kernel`` is not callable.
        InvalidParameter: another kernel is registered for it already.
    """
    if not isinstance(params_type, type) or params_type in (tuple, dict, list, float, int):
        raise InvalidType(f"a law's parameters must be a NamedTuple class (or, for a plain-Python "
                          f"law, a frozen dataclass), got {params_type!r}.")
    if not callable(kernel):
        raise InvalidType(f"a law's kernel must be a function with the law signature (compiled "
                          f"with njit), got {kernel!r}.")
    old = _KERNELS.get(params_type)
    if old is not None and old is not kernel:
        raise InvalidParameter(f"{params_type.__qualname__} already has a kernel "
                               f"({getattr(old, '__name__', old)}); use one NamedTuple per law.")
    _KERNELS[params_type] = kernel


def kernel_for(params) -> Callable:
    """The registered kernel of a parameter NamedTuple (instance or class)."""
    cls = params if isinstance(params, type) else type(params)
    try:
        return _KERNELS[cls]
    except KeyError:
        raise InvalidParameter(f"no law kernel registered for {cls.__qualname__}; call "
                               "ftc_pin.control.port.register_kernel(params_type, kernel).") from None


def is_compiled(params_type: type) -> bool:
    """True when the kernel of ``params_type`` is a numba dispatcher (the compiled engine's kind)."""
    kernel = kernel_for(params_type)
    return _is_named_tuple(params_type) and bool(getattr(numba_config, "DISABLE_JIT", False)
                                                 or isinstance(kernel, Dispatcher))


def _is_named_tuple(cls: type) -> bool:
    return issubclass(cls, tuple) and hasattr(cls, "_fields")


def compiled_kernel(params_type: type) -> Callable:
    """The kernel of ``params_type``, checked to be one the compiled engine can call.

    Raises:
        InvalidParameter: no kernel is registered for it, or it is a plain Python function (not
            compiled with numba's ``njit``), which the compiled engine cannot call.
    """
    kernel = kernel_for(params_type)
    if not _is_named_tuple(params_type):
        raise InvalidParameter(f"the law parameters {params_type.__qualname__} are not a "
                               "NamedTuple, which the compiled engine cannot read: make them a "
                               "typing.NamedTuple (and the law njit), or run with "
                               "engine='python'.")
    if not is_compiled(params_type):
        name = getattr(kernel, "__qualname__", repr(kernel))
        raise InvalidParameter(f"the law kernel {name} of {params_type.__qualname__} is a plain "
                               "Python function, which the compiled engine cannot call: decorate "
                               "it with njit (from ftc_pin._numba import njit), or run with "
                               "engine='python'.")
    return kernel


def apply_law(p, x, memory, out):
    """Run the law of ``p`` on the input ``x`` (see the module docstring); the Python engine's path.

    ``out[LAW_U]`` is filled with NaN first and ``out[LAW_Z]`` with ``x.e`` (in both engines):
    a command entry the kernel leaves unwritten is NaN, which the run's check of the command
    stops, never a stale or uninitialised value.

    Raises:
        ControllerFailed: the kernel raised (a wrong shape written into ``out`` included), or
            a plain-Python kernel took longer than :data:`LAW_STEP_LIMIT` for one step.
    """
    out[LAW_U].fill(np.nan)
    out[LAW_Z] = x.e
    kernel = kernel_for(p)
    timed = not isinstance(kernel, Dispatcher)      # a compiled law is not timed
    start = time.perf_counter() if timed else 0.0
    try:
        kernel(x, p, memory, out)
    except FtcPinError:
        raise
    except Exception as exc:  # noqa: BLE001 - the user's law: its error, named, in one line
        raise ControllerFailed(law_where(kernel, exc), x.t, "raised " + one_line(exc)) from exc
    if not timed or x.t <= 0.0:
        return
    took = time.perf_counter() - start
    if took > LAW_STEP_LIMIT:
        raise ControllerFailed(law_where(kernel, None), x.t, f"took {took:.3g} s for one step "
                               f"(the limit of a plain-Python law is {LAW_STEP_LIMIT:g} s)")


def law_where(kernel, exc: BaseException | None) -> str:
    """The kernel's name, and the file:line of the innermost frame of ``exc`` in its module."""
    name = getattr(kernel, "__qualname__", repr(kernel))
    code = getattr(kernel, "__code__", None)
    if code is None:
        return name
    line = code.co_firstlineno
    tb = exc.__traceback__ if exc is not None else None
    while tb is not None:
        if tb.tb_frame.f_code.co_filename == code.co_filename:
            line = tb.tb_lineno
        tb = tb.tb_next
    return f"{name} ({os.path.basename(code.co_filename)}:{line})"


@overload(apply_law)
def _apply_law_compiled(p, x, memory, out):
    """The compiled loop's path: the kernel is chosen from the NamedTuple's type at compile time."""
    kernel = _KERNELS.get(getattr(p, "instance_class", None))
    if kernel is None:
        return None

    def impl(p, x, memory, out):
        out[LAW_U].fill(np.nan)        # as apply_law: an entry left unwritten is NaN
        out[LAW_Z] = x.e
        kernel(x, p, memory, out)

    return impl


@njit(cache=True)
def command(u_law, limits, saturate, u, over):
    """The torque the controller sends: sat(u_law) with the known limits (13), or u_law.

    Args:
        u_law: the law's output, shape (nv,) [N·m].
        limits: the actuators' known limits u_m, shape (nv,) [N·m].
        saturate: True with :attr:`Recovery.saturate_command` (anti-windup), else u = u_law.
        u: output, shape (nv,): the command, which also drives the ESO (19).
        over: output, shape (nv,) bool: |u_law| > u_m (the law asked for more than the joint
            can give).
    """
    for i in range(u_law.shape[0]):
        x = u_law[i]
        over[i] = x > limits[i] or x < -limits[i]
        if saturate and over[i]:
            x = min(max(x, -limits[i]), limits[i])
        u[i] = x


class LawOutput(NamedTuple):
    """One evaluation of a law (:meth:`Controller.evaluate`), shapes (nv,).

    Attributes:
        u: the law's command u_law [N·m] (before the command stage).
        z: the law's own error coordinate (e_z, s, or e1).
    """

    u: np.ndarray
    z: np.ndarray


class Controller:
    """A control law bound to its nominal model: everything the simulator needs from a controller.

    Args:
        model: the controller's nominal model (an :class:`~ftc_pin.model.protocol.ArmModel`).
        name: the registry name, e.g. "ftbceso".
        params: the law's packed parameters (a NamedTuple with a registered kernel).
        funnel: the performance funnel (20)–(21). Every controller is measured against it
            (exits are recorded for all); laws of the prescribed-performance family also use it.
        observer_gains: the ESO (19) that runs beside every controller (it records the lumped
            disturbance estimate; BCESO and FTBCESO also compensate with it).
        recovery: the simulator's switches and the funnel's reset rule
            (:class:`~ftc_pin.control.recovery.Recovery`; default all mechanisms on).
        state_rows: rows of the law's own memory (≥ 1).
        settings: a JSON-friendly description of the law's parameters (recorded in results).
    """

    def __init__(self, model, *, name: str, params, funnel: Funnel,
                 observer_gains: ObserverGains, recovery: Recovery | None = None,
                 state_rows: int = 1, settings: dict[str, Any] | None = None):
        recovery = DEFAULT_RECOVERY if recovery is None else recovery
        if not isinstance(recovery, Recovery):
            raise InvalidType(f"recovery must be a Recovery, got {type(recovery).__name__}.")
        if not isinstance(funnel, Funnel):
            raise InvalidType(f"funnel must be a Funnel, got {type(funnel).__name__}.")
        kernel_for(params)      # fails now, with the fix, rather than inside the loop
        if int(state_rows) < 1:
            raise InvalidParameter(f"state_rows must be >= 1, got {state_rows!r}.")
        self.model = model
        self.name = str(name)
        self.law_params = params
        self.funnel = funnel
        self.recovery = recovery
        self.observer = ExtendedStateObserver(model, observer_gains)
        self.state_rows = int(state_rows)
        self.settings = dict(settings or {})
        self.funnel_kernel: FunnelKernel = funnel.kernel(recovery.funnel_reset,
                                                         recovery.reset_margin)

    def initial_law_state(self, e1: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The law's memory at t = 0, shape (state_rows, nv); zeros unless a law overrides it."""
        return np.zeros((self.state_rows, self.model.nv))

    def tracking_error(self, q: np.ndarray, reference_position: np.ndarray) -> np.ndarray:
        """e1 = x1 ⊖ x1d (20), shape (nv,) [rad] (``difference`` for continuous joints)."""
        m = self.model
        return q - reference_position if m.is_euclidean else m.difference(reference_position, q)

    def evaluate(self, x: ControlInput, memory: np.ndarray) -> LawOutput:
        """Evaluate the law once on ``x``; ``memory`` (state_rows, nv) is advanced in place."""
        out = np.empty((2, self.model.nv))
        apply_law(self.law_params, x, memory, out)
        return LawOutput(out[LAW_U].copy(), out[LAW_Z].copy())

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r}, model={getattr(self.model, 'name', '?')!r})"
