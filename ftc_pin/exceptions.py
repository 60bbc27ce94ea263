"""Exceptions raised by ftc_pin.

Every error derives from :class:`FtcPinError`, so a caller (and the CLI) can
catch one class. Each message names the problem *and* the fix; the exception
objects also carry the data needed to debug (paths, names, times, states).

Bad values are also the built-in exception a Python caller expects: an
:class:`InvalidParameter` is a ``ValueError``, an :class:`InvalidType` (a value
of the wrong type) is both a ``ValueError`` and a ``TypeError``.

Each class carries the command line's exit code (``exit_code``), one per kind
of failure: 1 a run failed (diverged, incomplete, a verification mismatch),
2 bad input or usage, 3 a missing dependency (compiler, browser, optional
package); 130 is an interrupt (Ctrl-C).
"""

from __future__ import annotations

from typing import Sequence

#: Exit codes of the ``ftc-pin`` command line (documented in its --help and docs/cli.md).
EXIT_OK, EXIT_RUN_FAILED, EXIT_BAD_INPUT, EXIT_MISSING_DEPENDENCY, EXIT_INTERRUPTED = 0, 1, 2, 3, 130


class FtcPinError(Exception):
    """Base class of every ftc_pin error.

    Attributes:
        exit_code: the command line's exit status for this kind of failure.
    """

    exit_code = EXIT_BAD_INPUT


# --- robot description -----------------------------------------------------


class RobotDescriptionError(FtcPinError):
    """A robot description (URDF or example-robot-data name) cannot be used."""


class PhysicallyInvalid(RobotDescriptionError):
    """A link's mass or inertia, or a joint's axis, is not physical."""

    def __init__(self, source: str, what: str, name: str, reason: str):
        self.source, self.what, self.name, self.reason = source, what, name, reason
        super().__init__(
            f"'{source}': {what} '{name}' {reason}. Fix the URDF ({what} '{name}'): masses must be "
            "finite and positive, inertias symmetric positive semi-definite, joint axes non-zero.")


class NoInertia(RobotDescriptionError):
    """No movable joint of the arm moves any mass (a kinematics-only URDF)."""

    def __init__(self, source: str, links):
        self.source, self.links = source, list(links)
        shown = ", ".join(self.links[:8]) + (" ..." if len(self.links) > 8 else "")
        super().__init__(
            f"'{source}' has no mass on its moving links (links without <inertial>: {shown}): it is a "
            "kinematics-only description. Add <inertial> (mass, origin, inertia) to each moving link.")


class NotSerialArm(RobotDescriptionError):
    """The movable joints form several chains (dual arm, hand, mobile base).

    Attributes:
        source: the arm's label.
        chains: one text per candidate chain, "its joints (N joints, --ee FRAME)".
    """

    def __init__(self, source: str, chains: Sequence[str]):
        self.source, self.chains = source, list(chains)
        super().__init__(
            f"'{source}' is not one serial arm: its movable joints form {len(self.chains)} chains: "
            + "; ".join(self.chains) + ". Pass --ee FRAME to control the chain from the base to "
            "FRAME (every other joint is locked), or --lock JOINT... (--lock none controls every "
            "chain).")


class EndEffectorOnBase(RobotDescriptionError):
    """``--ee`` names a frame fixed to the base: no joint moves it, so there is no chain to control."""

    def __init__(self, source: str, frame: str, chains: Sequence[str]):
        self.source, self.frame, self.chains = source, frame, list(chains)
        super().__init__(
            f"'{source}': --ee {frame} is fixed to the base (no joint moves it), so no chain leads "
            "to it. Pass --ee with the frame of the chain to control: " + "; ".join(self.chains)
            + ".")


class UrdfNotFound(RobotDescriptionError):
    """The URDF path does not exist."""

    def __init__(self, path: str, fix: str = "Check the path, or use --robot NAME for an "
                                              "example-robot-data arm."):
        self.path = str(path)
        super().__init__(f"URDF file not found: '{self.path}'. {fix}")


class MalformedUrdf(RobotDescriptionError):
    """The file exists but is not a URDF Pinocchio can parse."""

    def __init__(self, path: str, reason: str,
                 fix: str = "The file must be well-formed XML with a <robot> root element (try "
                            "`check_urdf` or an XML validator)."):
        self.path = str(path)
        self.reason = reason
        super().__init__(f"Cannot parse URDF '{self.path}': {reason}. {fix}")


class FloatingBase(RobotDescriptionError):
    """The robot has a floating (or planar) base joint: not a fixed-base arm."""

    def __init__(self, source: str, joint: str):
        self.source = source
        self.joint = joint
        super().__init__(
            f"'{source}' has a floating base (joint '{joint}'). ftc_pin controls "
            "fixed-base manipulators: fix the base in the URDF (remove the "
            "floating joint) or pick a fixed-base arm."
        )


class NoMovableJoint(RobotDescriptionError):
    """The description has no actuated (movable) joint."""

    def __init__(self, source: str):
        self.source = source
        super().__init__(
            f"'{source}' has no movable joint (all joints are fixed or locked). "
            "Unlock at least one joint, or check the URDF's joint types."
        )


class EveryJointLocked(NoMovableJoint):
    """The default lock rules lock every movable joint: a gripper or a hand on its own.

    The URDF has movable joints, so "no movable joint" would contradict the file: the line
    names each joint with the rule that locked it and the ``--lock`` that keeps them.

    Attributes:
        source: the description's label.
        locks: (joint, reason) of every movable joint, in the rules' order.
        fix: the ``--lock`` value to pass: ``none``, or the joints no rule can keep (no mass,
            no range), which stay locked.
    """

    def __init__(self, source: str, locks: Sequence[tuple[str, str]], fix: Sequence[str]):
        self.source, self.locks, self.fix = source, list(locks), list(fix)
        groups: dict[str, list[str]] = {}
        for name, why in self.locks:      # the rule's name, without its details
            groups.setdefault(why.split(" (")[0], []).append(name)
        said = "; ".join(f"{', '.join(names)}: {why}" for why, names in groups.items())
        n = len(self.locks)
        keep = (f"--lock none to control {'them' if n > 1 else 'it'}" if not self.fix else
                f"--lock {','.join(self.fix)} (no mass or no range: kept locked) to control the "
                "others")
        RobotDescriptionError.__init__(
            self,
            f"'{source}' has nothing left to control: the default rules lock "
            f"{'all ' + str(n) + ' of its movable joints' if n > 1 else 'its one movable joint'} "
            f"({said}). Pass {keep}.")


class UnknownRobot(RobotDescriptionError):
    """The example-robot-data name is unknown or not a fixed-base URDF arm."""

    def __init__(self, name: str, valid: Sequence[str]):
        self.name = name
        self.valid = list(valid)
        super().__init__(
            f"Unknown robot '{name}'. Valid example-robot-data arms: "
            + ", ".join(self.valid)
        )


class UnknownJoint(RobotDescriptionError):
    """A joint name (to lock, or for a fault) is not in the model."""

    def __init__(self, name: str, valid: Sequence[str], locked: str | None = None):
        self.name = name
        self.valid = list(valid)
        self.locked = locked
        if locked is not None:   # the arm has it, but the intake removed it
            super().__init__(
                f"Joint '{name}' is locked ({locked}), so nothing acts on it; the controlled "
                f"joints are {', '.join(self.valid)}. Name one of those, or control it with "
                "--lock (the joints to lock instead, or --lock none).")
            return
        super().__init__(
            f"Unknown joint '{name}'. Joints of this model: " + ", ".join(self.valid)
        )


class FrameNotFound(RobotDescriptionError):
    """The end-effector frame is not in the model.

    Attributes:
        name: the frame asked for.
        valid: the model's frames.
        chains: one text per chain of the model, "its joints (N joints, --ee FRAME)" (may be
            empty).
    """

    def __init__(self, name: str, valid: Sequence[str], chains: Sequence[str] = ()):
        self.name = name
        self.valid = list(valid)
        self.chains = list(chains)
        pick = ("Pass --ee with the frame of the chain to control: " + "; ".join(self.chains)
                + ". ") if self.chains else ""
        super().__init__(
            f"Frame '{name}' not found. {pick}Frames of this model: " + ", ".join(self.valid)
        )


class MissingEffortLimits(RobotDescriptionError):
    """The URDF gives zero or no effort limits, which saturation needs."""

    def __init__(self, joints: Sequence[str]):
        self.joints = list(joints)
        super().__init__(
            "Zero or missing effort limits for joints: "
            + ", ".join(self.joints)
            + ". Add <limit effort=...> to the URDF or pass an explicit effort "
            "limit (--effort-limit N·m, or Saturation(limits=...))."
        )


# --- numbers ----------------------------------------------------------------


class MujocoImportError(RobotDescriptionError):
    """MuJoCo cannot build a plant of this arm from its URDF, or its import disagrees with Pinocchio."""

    def __init__(self, robot: str, reason: str):
        self.robot = robot
        self.reason = reason
        super().__init__(f"No MuJoCo plant for '{robot}': {reason}.")


class InvalidState(FtcPinError, ValueError):
    """A state vector (q, v, a, tau...) has the wrong shape or is not finite."""


class InvalidParameter(FtcPinError, ValueError):
    """A parameter (gain, funnel, scenario field, step...) is out of range."""


class InvalidType(InvalidParameter, TypeError):
    """A value has the wrong type (a string where a number belongs, a bool as a time...)."""


class ResourceLimit(InvalidParameter):
    """A request that would allocate far more memory (or processes) than this machine has."""


class UsageError(InvalidParameter):
    """Command-line options that contradict each other or do not apply together."""


class OutputPathError(FtcPinError, ValueError):
    """An output path cannot be written, or would overwrite what was not asked to be replaced."""

    def __init__(self, path, reason: str):
        self.path = str(path)
        self.reason = reason
        super().__init__(f"output '{self.path}': {reason}")


class ResultFileError(FtcPinError, ValueError):
    """A saved result file (.npz) is missing, corrupt or not one ftc_pin wrote."""


class ProvenanceMissing(ResultFileError):
    """A result file to publish has no provenance record (``ftc_pin/provenance.py``)."""


class InvalidGain(InvalidParameter):
    """A controller or observer gain has the wrong shape or sign."""


class InitialErrorOutsideFunnel(InvalidParameter):
    """Remark 2 violated: the initial tracking error is not inside the funnel."""

    def __init__(self, joint: str, error: float, lower: float, upper: float):
        self.joint = joint
        self.error = error
        self.lower = lower
        self.upper = upper
        super().__init__(
            f"Initial error of joint '{joint}' is {error:.6g} rad, outside the "
            f"funnel ({lower:.6g}, {upper:.6g}) at t = 0 (Remark 2). Increase "
            "mu0 (or sigma), or build the funnel with Funnel.containing(e0)."
        )


class ScenarioError(InvalidParameter):
    """A scenario file or mapping has an unknown or ill-typed key."""


class InvalidReference(InvalidParameter):
    """A reference trajectory is ill-formed: NaN, times not increasing, wrong shape, unknown profile."""


class ReferenceFileError(InvalidReference):
    """A recorded reference's file is missing, unreadable, of an unknown kind, or a bag without it.

    (A bag without the topic or message type asked for.)
    """


class UnreachablePath(InvalidReference):
    """An end-effector path the arm cannot follow: the CLIK residual exceeds its tolerance.

    (Out of reach, through a singularity, or blocked by a joint limit; the message names the
    time, the residual and the point.)
    """


class ReferenceBeyondLimits(InvalidReference):
    """A reference leaves the arm's position or velocity limits, or is not finite, at some sample.

    Attributes:
        joint: the joint's name; sample: where (a time, a waypoint); quantity: "position",
        "velocity" or "value"; value, limit: the reference's value and the limit it breaks.
    """

    def __init__(self, joint: str, sample: str, quantity: str, value: float, limit: float,
                 fix: str):
        self.joint, self.sample, self.quantity = joint, sample, quantity
        self.value, self.limit = value, limit
        if quantity == "value":
            what = f"is {value!r} (not finite)"
        else:
            side = "upper" if value > limit else "lower"
            side = "" if quantity == "velocity" else side + " "
            what = (f"{quantity} {value:.6g} is beyond its {side}{quantity} limit {limit:.6g}")
        super().__init__(f"reference of joint '{joint}' at {sample}: {what}. {fix}")


# --- running ------------------------------------------------------------------


class RunFailed(FtcPinError):
    """A run did not complete what was asked (tasks failed, a campaign is incomplete)."""

    exit_code = EXIT_RUN_FAILED


class WriteFailed(RunFailed, OSError):
    """An output file could not be written while running (a full disk, permissions); nothing is left.

    Raised by :func:`ftc_pin._outputs.atomic_write`, which removes its temporary
    file, so neither a truncated nor a 0-byte file remains at ``path``.
    """

    def __init__(self, path, cause: BaseException | str):
        self.path = str(path)
        self.cause = cause
        why = getattr(cause, "strerror", None) or str(cause)
        super().__init__(f"cannot write '{self.path}': {why}; nothing was written there. Free "
                         "space or fix the permissions, then run again.")

    def __str__(self) -> str:   # OSError's own __str__ would show (errno, strerror)
        return str(self.args[0])


class MissingDependency(FtcPinError):
    """Something the command needs is not installed (a compiler, a browser, an optional package)."""

    exit_code = EXIT_MISSING_DEPENDENCY


class SimulationDiverged(FtcPinError):
    """The simulation produced a non-finite value; no result is returned."""

    exit_code = EXIT_RUN_FAILED

    def __init__(self, time: float, joint: str, quantity: str, last_state: dict,
                 problem: str = "is not finite"):
        self.time = time
        self.joint = joint
        self.quantity = quantity
        self.last_state = last_state
        super().__init__(
            f"Simulation diverged at t = {time:.6g} s: {quantity} of joint "
            f"'{joint}' {problem}. Last finite state: "
            + ", ".join(f"{k}={v}" for k, v in last_state.items())
            + ". Reduce the step (dt), the gains, or the disturbance magnitudes."
        )


class ControllerFailed(RunFailed):
    """A control law raised, or took longer than its limit for one step: the run stops there.

    Attributes:
        law: the law's kernel (its qualified name, and ``file:line`` where it failed).
        time: the step's time [s].
        controller: the controller's name, once known (the simulator adds it).
        joint, quantity: as :class:`SimulationDiverged`'s, for a result that records it.
    """

    joint = ""
    quantity = "the controller's law"

    def __init__(self, law: str, time: float, problem: str, controller: str = "",
                 when: str = ""):
        self.law, self.time, self.problem, self.controller = law, float(time), problem, controller
        self.when = when or f"at t = {self.time:.6g} s"
        who = f"the {controller} controller's law {law}" if controller else f"the law {law}"
        super().__init__(f"{who} {problem} {self.when}; fix the law and run again.")

    def with_controller(self, name: str) -> "ControllerFailed":
        """This failure naming the controller ``name`` (itself when it names one already)."""
        if self.controller:
            return self
        return ControllerFailed(self.law, self.time, self.problem, name, self.when)


class RenderError(FtcPinError):
    """Off-screen rendering failed."""

    exit_code = EXIT_RUN_FAILED


class BrowserNotFound(RenderError, MissingDependency):
    """No headless Chromium/Chrome was found."""

    exit_code = EXIT_MISSING_DEPENDENCY


class NativeKernelUnavailable(MissingDependency):
    """The compiled loop's Pinocchio kernel cannot be built or cannot represent this model."""


class CampaignError(FtcPinError):
    """A campaign cannot run as asked (e.g. DIR holds another campaign)."""


class SchedulerUnavailable(CampaignError):
    """No Dask scheduler could be reached at a well-formed address: the campaign ran nothing (exit 1)."""

    exit_code = EXIT_RUN_FAILED


class PlanarJoint(FloatingBase):
    """A planar joint (3 degrees of freedom in a plane) left unlocked: ftc_pin controls 1-DoF joints."""

    def __init__(self, source: str, joint: str):
        RobotDescriptionError.__init__(
            self,
            f"'{source}': joint '{joint}' is a planar joint (it moves its link in a plane: 3 "
            "degrees of freedom), which ftc_pin cannot control (it controls revolute, continuous "
            f"and prismatic joints): lock it with --lock {joint} (this replaces the default locks: "
            "name any other joint to lock too; lock=[...] in the API), make it fixed in the URDF, "
            "or replace it by prismatic and revolute joints.")
        self.source = source
        self.joint = joint


class JointWithoutRange(RobotDescriptionError):
    """A movable joint whose lower position limit equals its upper one: it cannot move."""

    def __init__(self, source: str, joint: str, position: float, fix: str):
        self.source, self.joint, self.position = source, joint, position
        super().__init__(
            f"'{source}': joint '{joint}' has lower = upper = {position:g} (no range: it cannot "
            f"move, yet it would be controlled). {fix}")


def one_line(exc: BaseException) -> str:
    """``Type: message`` of ``exc`` on one line (for a line that names a foreign error)."""
    return " ".join(f"{type(exc).__name__}: {exc}".split())
