r"""Task presets for any arm: the paper's sinusoid, and a pick-and-place cycle (``--task``).

**Pick-and-place** (:func:`pick_and_place`) is the shape of real work: rest-to-rest
straight-line moves of the end-effector between poses above a table, with pauses to grasp and
release. It is an :class:`~ftc_pin.control.ee_path.EndEffectorPath` of ``waypoints``, so the
joint trajectory comes from the same damped least-squares CLIK (every waypoint reached within
1e-9 m where reachable, the path refused in one line where not) and each segment follows the
minimum-jerk time law (at rest at both ends).

Geometry, relative to the home end-effector position p_h, with R the arm's reach
(:func:`~ftc_pin.presets.arms.reach`) and J the translational rows of the end-effector
Jacobian at home:

* *up* û: world z projected on the well-conditioned range of J (the directions the
  end-effector moves in at home with singular values at least a tenth of the largest),
  normalised; if that projection is short (an arm moving in a horizontal plane),
  the range's direction least aligned with *across*.
* *across* â: the horizontal direction perpendicular to the base-to-end-effector line (a
  turn about the base, the usual pick-and-place motion), projected on the range of J and made
  orthogonal to û; if too short (a planar arm in a vertical plane), the horizontal radial
  direction, then any range direction orthogonal to û.
* above-pick A = p_h + s R â, pick P = A − d R û, above-place B = p_h − s R â,
  place Q = B − d R û (``span`` s, ``drop`` d).

One cycle: p_h → A → P, pause ``grasp`` → A → B → Q, pause ``grasp`` → B → p_h, pause
``dwell``. Each move lasts max(``min_move``, 15/8 ‖Δ‖ / v) with v = ``speed`` · R per second
(15/8 is the minimum-jerk profile's peak-to-mean speed ratio), so the peak end-effector speed
is at most v. The cycle repeats while it fits in the scenario's duration (at least once); the
path then holds p_h. Arms with six or more joints keep the home orientation (a top grasp)
where the CLIK can; otherwise (fewer joints, or a wrist singular at home, as the UR5's
stretched zero pose) the orientation is left free. If the CLIK cannot reach a pose either
way, the span and drop shrink by ``shrink`` (at most ``attempts`` times) before the task is
refused.

Phases (:meth:`~ftc_pin.control.ee_path.EndEffectorPath.rests` and ``motions``): a segment
between two equal waypoints, and the hold after the last, is a rest; every other segment is
motion. The fault
sampler of a campaign places faults in both (``Campaign``: half the onsets in each).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ftc_pin._validation import number
from ftc_pin.control.ee_path import EndEffectorPath
from ftc_pin.exceptions import InvalidParameter, InvalidReference, UnreachablePath

#: ``--task`` names: the paper's sinusoid around home, or the pick-and-place cycle.
TASKS = ("sinusoid", "pick-and-place")
_SHORT = 0.3     # a projected direction shorter than this (of a unit vector) is unusable
#: the directions the end-effector moves in well at home: singular values of J above this
#: fraction of the largest (a direction at 1/10 needs ten times the joint motion)
_WELL = 0.1


@dataclass(frozen=True)
class PickAndPlace:
    """The pick-and-place cycle's shape (module docstring), in fractions of the arm's reach R.

    Attributes:
        span: half the distance between pick and place, s [R].
        drop: the descent from the transfer height to the table, d [R].
        speed: the peak end-effector speed v [R per second].
        min_move: the shortest move [s].
        grasp: the pause at the pick and at the place [s].
        dwell: the pause at home at the end of each cycle [s].
        shrink: the factor span and drop shrink by when a pose is out of reach.
        attempts: how many times they may shrink.
    """

    span: float = 0.25
    drop: float = 0.12
    speed: float = 0.25
    min_move: float = 0.8
    grasp: float = 0.5
    dwell: float = 1.0
    shrink: float = 0.6
    attempts: int = 4

    def __post_init__(self):
        for name in ("span", "drop", "speed", "min_move", "grasp", "dwell"):
            number(f"PickAndPlace.{name}", getattr(self, name), low=0.0, low_open=True)
        number("PickAndPlace.shrink", self.shrink, low=0.0, low_open=True, high=1.0)
        if self.shrink == 1.0:
            raise InvalidParameter("PickAndPlace.shrink must be < 1 (the sizes must shrink), "
                                   "got 1.0.")
        number("PickAndPlace.attempts", self.attempts, low=0, integer=True)


def _unit(x: np.ndarray) -> np.ndarray:
    return x / np.linalg.norm(x)


def task_directions(model) -> tuple[np.ndarray, np.ndarray]:
    """(û, â): the *up* and *across* unit vectors of the cycle at home (module docstring)."""
    import pinocchio as pin

    home = np.asarray(model.home, dtype=float)
    p_h = np.asarray(model.ee_position(home), dtype=float)
    J = np.asarray(model.ee_jacobian(home), dtype=float)[:3]
    U, s, _ = np.linalg.svd(J)
    basis = U[:, :s.size][:, s > _WELL * max(float(s.max()), 1e-12)]   # (3, r)
    if basis.shape[1] < 2:
        raise InvalidReference(f"the pick-and-place task needs an end-effector that can move in "
                               f"at least two directions at home; {model.name}'s moves well "
                               f"(singular values of J at least 1/10 of the largest) in "
                               f"{basis.shape[1]}: use --task sinusoid.")

    def project(d: np.ndarray) -> np.ndarray:
        return basis @ (basis.T @ d)

    pin.forwardKinematics(model.model, model.data, home)
    radial = p_h - np.asarray(model.data.oMi[1].translation)
    radial[2] = 0.0
    radial = _unit(radial) if np.linalg.norm(radial) > 1e-6 else np.array([1.0, 0.0, 0.0])
    across_wish = np.cross([0.0, 0.0, 1.0], radial)
    up = project(np.array([0.0, 0.0, 1.0]))
    wishes = (across_wish, radial, *basis.T)
    if np.linalg.norm(up) >= _SHORT:
        up = _unit(up)
        return up, _first_usable(wishes, project, up)
    across = _first_usable(wishes, project, None)     # a horizontal arm: "up" lies in its plane
    return _first_usable(tuple(basis.T), project, across), across


def _first_usable(wishes, project, against: np.ndarray | None) -> np.ndarray:
    """The first wish, projected on the range and made orthogonal to ``against``, not short."""
    for wish in wishes:
        a = project(np.asarray(wish, dtype=float))
        if against is not None:
            a = a - against * (against @ a)
        if np.linalg.norm(a) >= _SHORT:
            return _unit(a)
    raise InvalidReference("no second direction for the end-effector at home; use "
                           "--task sinusoid.")   # unreachable when J has rank >= 2


def cycle_points(up: np.ndarray, across: np.ndarray, span: float,
                 drop: float) -> tuple[np.ndarray, tuple[bool, ...]]:
    """One cycle's waypoints as offsets from p_h (10, 3) [m], and which segments are pauses.

    ``span`` and ``drop`` in metres. The pause flags (9,) mark the segments between equal
    points: at the pick, at the place and at home.
    """
    A, B = span * across, -span * across
    P, Q = A - drop * up, B - drop * up
    home = np.zeros(3)
    points = np.array([home, A, P, P, A, B, Q, Q, B, home])
    pauses = tuple(bool(np.array_equal(points[k], points[k + 1])) for k in range(9))
    return points, pauses + (True,)    # and the dwell at home that closes the cycle


def pick_and_place(model, duration: float, task: PickAndPlace = PickAndPlace()) -> EndEffectorPath:
    """The pick-and-place :class:`EndEffectorPath` for ``model`` over ``duration`` [s].

    Args:
        model: a :class:`~ftc_pin.model.robot_model.RobotModel` (Pinocchio; its home).
        duration: the scenario's duration [s]; the cycle repeats while it fits (at least once).
        task: the cycle's shape.

    Raises:
        InvalidReference: the arm is not a Pinocchio model or its end-effector moves in fewer
            than two directions at home; UnreachablePath: no pose reachable after ``attempts``
            shrinks (the last CLIK refusal, with the sizes tried).
    """
    from ftc_pin.presets.arms import reach

    if not hasattr(model, "model") or not hasattr(model, "ee_frame_id"):
        raise InvalidReference("the pick-and-place task is an end-effector path: it needs a "
                               "Pinocchio arm (--robot or --urdf), not the closed-form model.")
    R = reach(model)
    up, across = task_directions(model)
    orientations = ("hold", "free") if model.nv >= 6 else ("free",)
    span, drop = task.span * R, task.drop * R
    error: UnreachablePath | None = None
    for _ in range(task.attempts + 1):
        for orientation in orientations:
            path = _cycle_path(task, R, duration, cycle_points(up, across, span, drop),
                               orientation)
            try:
                path.solve(model)
                return path
            except UnreachablePath as exc:
                error = exc
        span, drop = span * task.shrink, drop * task.shrink
    raise UnreachablePath(f"no pick-and-place cycle within reach of {model.name}'s end-effector "
                          f"after {task.attempts + 1} sizes (span down to "
                          f"{span / task.shrink:.3g} m): {error}")


def _cycle_path(task: PickAndPlace, R: float, duration: float, cycle, orientation: str
                ) -> EndEffectorPath:
    """The waypoint path of as many cycles as fit in ``duration`` (at least one)."""
    points, pauses = cycle
    v = task.speed * R
    steps = [task.grasp if pause and k < 9 else
             max(task.min_move, 15.0 / 8.0 * float(np.linalg.norm(points[k + 1] - points[k])) / v)
             for k, pause in enumerate(pauses[:9])]
    steps.append(task.dwell)
    period = float(sum(steps))
    cycles = max(1, int(duration // period))
    all_points = [points[0]]
    times = [0.0]
    for _ in range(cycles):
        for k, step in enumerate(steps):
            all_points.append(points[k + 1] if k < 9 else points[0])
            times.append(round(times[-1] + step, 9))     # no float drift in the rests' ends
    return EndEffectorPath(shape="waypoints", points=np.array(all_points), times=np.array(times),
                           orientation=orientation)


def describe(path: EndEffectorPath, model) -> str:
    """One line for the CLI: cycles, sizes, orientation and the CLIK residual of the task."""
    P = path.points
    cycles = int(sum(np.array_equal(p, np.zeros(3)) for p in P[1:]) // 2)
    span = float(np.linalg.norm(P[1] - P[5]))
    drop = float(np.linalg.norm(P[2] - P[1]))
    solution = path.solve(model)
    return (f"task: pick-and-place, {cycles} cycle(s) of {float(path.times[10]):.3g} s: pick and "
            f"place {span * 1e3:.0f} mm apart, {drop * 1e3:.0f} mm below the transfer height, "
            f"orientation {'held' if path.orientation == 'hold' else 'free'}; CLIK residual at "
            f"most {solution.max_error * 1e3:.2g} mm")


__all__ = ["describe", "PickAndPlace", "TASKS", "cycle_points", "pick_and_place", "task_directions"]
