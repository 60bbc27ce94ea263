r"""The controller port: what every control law gives the simulator, the step API and the campaigns.

A control law is **one module** holding

1. a frozen parameter dataclass (the user's view: gains with units, validated),
2. a :class:`typing.NamedTuple` of arrays and scalars its kernel reads *by field name*
   (the packed view, built once per controller),
3. a compiled kernel with the one law signature below, registered for that NamedTuple class
   with :func:`register_kernel`,
4. a builder registered under a name (``"ftbceso"``, ``"ctc"``, …) with
   :func:`ftc_pin.control.registry.register_controller`.

Both engines call :func:`apply_law`; in the compiled loop it is resolved at compile time from
the *type* of the parameter NamedTuple (a numba ``@overload``), so the loop is compiled once per
law, cached on disk like every other kernel, and never reads a parameter by position.

**The law signature** (every argument's shape, per control step k at t_k; nv joints):

``law(p, state, t, dt, e1, v, xd_dot, xd_ddot, x3_hat, M, C, G, mu, u_prev, out)``

=========  ================  ======================================================================
argument   shape             meaning
=========  ================  ======================================================================
p          NamedTuple        the law's packed parameters (its own fields)
state      (rows, nv)        the law's own memory (an observer, an integral), updated in place;
                             rows = :attr:`Controller.state_rows` (≥ 1), zeros at t = 0 unless
                             :meth:`Controller.initial_law_state` says otherwise
t, dt      scalars [s]       time of the step and the control period
e1         (nv,) [rad]       tracking error q ⊖ q_d (20)
v          (nv,) [rad/s]     measured velocity x2
xd_dot     (nv,) [rad/s]     reference velocity ẋd
xd_ddot    (nv,) [rad/s²]    reference acceleration ẍd
x3_hat     (nv,) [rad/s²]    the monitor ESO's x̂3 (19) (every controller has one; laws that do not
                             compensate with it ignore it)
M, C, G    (nv,nv),(nv,nv),  the controller model's M(q), C(q, v), G(q) (11)
           (nv,)
mu         (3, nv)           μ, μ̇, μ̈ of the run-time funnel per joint (21) (prescribed-performance
                             laws use it; the others ignore it)
u_prev     (nv,) [N·m]       the command sent at the previous step through the known saturation
                             sat(u) (13) — the scenario's limits u_m, whether or not the command
                             stage saturated it (zeros at k = 0): what an observer of the law may
                             be driven by (anti-windup)
out        (2, nv)           written by the law: row 0 the command u_law [N·m]; row 1 the law's
                             own error coordinate for the record (e_z (24) for backstepping, s for
                             sliding mode; e1 where the law has none). NaN on entry: a command
                             entry left unwritten stops the run (a non-finite command)
=========  ================  ======================================================================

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

#: the wall time one call of a plain-Python law may take [s] (its first call excepted): beyond
#: it the run stops with :class:`~ftc_pin.exceptions.ControllerFailed` (a 30 s run at 1 kHz at
#: 1 s a step would take eight hours)
LAW_STEP_LIMIT = 1.0

#: the compiled kernel of each parameter NamedTuple class
_KERNELS: dict[type, Callable] = {}


def register_kernel(params_type: type, kernel) -> None:
    """Make ``kernel`` (a numba ``njit`` function with the law signature) the law of ``params_type``.

    Args:
        params_type: the law's parameter :class:`typing.NamedTuple` class (one class per law).
        kernel: the compiled law.

    Raises:
        InvalidType: ``params_type`` is not a NamedTuple class, or ``kernel`` is not callable.
        InvalidParameter: another kernel is registered for it already.
    """
    if not (isinstance(params_type, type) and issubclass(params_type, tuple)
            and hasattr(params_type, "_fields")):
        raise InvalidType(f"a law's parameters must be a NamedTuple class, got {params_type!r}.")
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
    return bool(getattr(numba_config, "DISABLE_JIT", False) or isinstance(kernel, Dispatcher))


def compiled_kernel(params_type: type) -> Callable:
    """The kernel of ``params_type``, checked to be one the compiled engine can call.

    Raises:
        InvalidParameter: no kernel is registered for it, or it is a plain Python function (not
            compiled with numba's ``njit``), which the compiled engine cannot call.
    """
    kernel = kernel_for(params_type)
    if not is_compiled(params_type):
        name = getattr(kernel, "__qualname__", repr(kernel))
        raise InvalidParameter(f"the law kernel {name} of {params_type.__qualname__} is a plain "
                               "Python function, which the compiled engine cannot call: decorate "
                               "it with njit (from ftc_pin._numba import njit), or run with "
                               "engine='python'.")
    return kernel


def apply_law(p, state, t, dt, e1, v, xd_dot, xd_ddot, x3_hat, M, C, G, mu, u_prev, out):
    """Run the law of ``p`` (see the module docstring); the Python engine's path.

    ``out`` is filled with NaN first (in both engines): an entry the kernel leaves unwritten
    is NaN, which the run's check of the command stops, never a stale or uninitialised value.

    Raises:
        ControllerFailed: the kernel raised (a wrong shape written into ``out`` included), or
            a plain-Python kernel took longer than :data:`LAW_STEP_LIMIT` for one step.
    """
    out.fill(np.nan)
    kernel = kernel_for(p)
    timed = not isinstance(kernel, Dispatcher)      # a compiled law is not timed
    start = time.perf_counter() if timed else 0.0
    try:
        kernel(p, state, t, dt, e1, v, xd_dot, xd_ddot, x3_hat, M, C, G, mu, u_prev, out)
    except FtcPinError:
        raise
    except Exception as exc:  # noqa: BLE001 - the user's law: its error, named, in one line
        raise ControllerFailed(law_where(kernel, exc), t, "raised " + one_line(exc)) from exc
    if not timed or t <= 0.0:
        return
    took = time.perf_counter() - start
    if took > LAW_STEP_LIMIT:
        raise ControllerFailed(law_where(kernel, None), t, f"took {took:.3g} s for one step (the "
                               f"limit of a plain-Python law is {LAW_STEP_LIMIT:g} s)")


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
def _apply_law_compiled(p, state, t, dt, e1, v, xd_dot, xd_ddot, x3_hat, M, C, G, mu, u_prev,
                        out):
    """The compiled loop's path: the kernel is chosen from the NamedTuple's type at compile time."""
    kernel = _KERNELS.get(getattr(p, "instance_class", None))
    if kernel is None:
        return None

    def impl(p, state, t, dt, e1, v, xd_dot, xd_ddot, x3_hat, M, C, G, mu, u_prev, out):
        out.fill(np.nan)           # as apply_law: an entry left unwritten is NaN
        kernel(p, state, t, dt, e1, v, xd_dot, xd_ddot, x3_hat, M, C, G, mu, u_prev, out)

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

    def evaluate(self, t: float, dt: float, e1, v, xd_dot, xd_ddot, x3_hat, terms, mu,
                 u_prev, state) -> LawOutput:
        """Evaluate the law once (the port's signature; ``terms``: M, C, G of the model at (q, v)).

        ``state`` (state_rows, nv) is advanced in place.
        """
        out = np.empty((2, self.model.nv))
        apply_law(self.law_params, state, float(t), float(dt), e1, v, xd_dot, xd_ddot, x3_hat,
                  terms.mass_matrix, terms.coriolis_matrix, terms.gravity, mu, u_prev, out)
        return LawOutput(out[LAW_U].copy(), out[LAW_Z].copy())

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r}, model={getattr(self.model, 'name', '?')!r})"
