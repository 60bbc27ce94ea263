"""From any URDF to a controllable arm: which joints to control, effort limits, home posture.

:func:`load_arm` reads a URDF path or an example-robot-data name once
(Pinocchio parses it once; :mod:`ftc_pin.model.urdf_checks` reads the same
text for the physical checks), applies the rules below and returns a
:class:`~ftc_pin.model.robot_model.RobotModel` whose ``intake``
(:class:`IntakeReport`) says what was decided, for the CLI output and
``metrics.json``.

**Joints locked by default** (held at their neutral value, removed from the
model; ``lock=[...]`` replaces the rules, ``lock=[]`` or ``--lock none``
keeps every joint), by structure, never by a table of robot names:

1. *mimic*: a joint with ``<mimic>``, and the joint it follows (a gripper's
   drive joint and its linked fingers);
2. *prismatic after the last revolute*: a prismatic joint with a revolute
   ancestor and no revolute descendant (parallel fingers);
3. *terminal branch*: where the tree splits, every branch that does not split
   again and carries under 10 % of the moving mass (fingers, wheels, casters,
   a pan-tilt head on a torso);
4. *terminal joint named like a tool*: the last joint of a chain whose name
   or child link contains gripper, finger, jaw or claw (a single-jaw gripper
   is a revolute joint like a wrist roll; this one rule reads names);
5. *moves no mass*: a joint whose subtree carries no mass, or no inertia about
   its axis in any sampled configuration (locked with a notice naming the
   links without ``<inertial>``; with ``lock`` given it is refused instead:
   :class:`~ftc_pin.model.urdf_checks.NoInertia`);
6. *no range*: a one-DoF joint whose lower limit equals its upper one, at 0 (a
   fixed joint written as a movable one; with ``lock`` given and the joint not in
   it, it is refused instead). Locked joints are held at 0, so such a joint at
   any other position is refused whatever the lock
   (:class:`~ftc_pin.exceptions.JointWithoutRange`: make it a fixed joint with
   its angle in ``<origin>``, or give it a range). A ``<limit>`` that is all
   zeros (lower = upper = effort = velocity = 0, what CAD exporters write for
   "not set") is not a range: the joint is kept, with no position limits, and
   a warning says so.

With the default rules, what remains must be one serial chain. Several
chains (a dual-arm torso, a hand) are refused with
:class:`~ftc_pin.model.urdf_checks.NotSerialArm`, in one line that lists each
candidate chain with its joints and the ``--ee`` frame that picks it
(``torso_yaw..l_elbow, l_wrist (5 joints, --ee left_hand)``); the candidates
are the chains left by the rules without rule 3, so an arm light enough to
be called a terminal branch is still offered. Rules that lock every movable
joint (a gripper or a hand on its own) are refused with
:class:`~ftc_pin.exceptions.EveryJointLocked`, one line naming each joint's
rule and the ``--lock`` that keeps them (``none``, or the joints rules 5 and 6
locked).

**``ee`` names the chain** (without ``lock``): the controlled joints are the
movable joints on the path from the base to the frame's joint, less those a
physical rule locks (1, 5, 6: mimic, no mass, no range); rules 2–4, guesses of
which joints are a gripper or a branch, do not run, and every other joint is
locked as "not on the chain to --ee FRAME". One intake line says which joints
are controlled. A frame on the fixed base (no joint moves it) is refused with
:class:`~ftc_pin.exceptions.EndEffectorOnBase`, an unknown one with
:class:`~ftc_pin.exceptions.FrameNotFound`; both list the chains. With ``lock``
given, the user has chosen the joints: every remaining chain is tracked in
joint space, the end-effector force acts on the default (or ``ee``) frame.

**Default end-effector**: the distal frame of the controlled chain, a body
frame moved by the chain's last controlled joint (never a frame on an
upstream link, nor one carried by a locked joint below it): one named like a
tool (tcp, tool0, end_effector, eef, ee_link) if there is one, else the last
in file order, a frame named for geometry (``…_visuals``, ``…_collision``) only
when there is no other (:func:`~ftc_pin.model.building.distal_frames`,
:func:`~ftc_pin.model.robot_model.choose_end_effector`). One intake line
says which frame, why and the joint that moves it.

**Missing effort limits** (zero, absent or not finite in the URDF) are
estimated from the arm's own dynamics, over 128 sampled configurations within
the joint limits plus home:

    u_m,i = 2 · max_q |G_i(q)| + a_ref · max_q M_ii(q),  a_ref = 50 rad/s²,

rounded up to two significant digits: twice the worst gravity load plus the
torque that accelerates the joint's own inertia at 50 rad/s². The default
scenario (:mod:`ftc_pin.presets.arms`) puts up to 2.5 (Coulomb friction)
+ 12.5 (end-effector force) rad/s² of disturbance on a joint, and its loss of
effectiveness leaves 60 % of the torque, so a budget below ~25 rad/s² could
not reject it even in principle (at 10 rad/s² the KUKA KR16's wrist saturates
and diverges). Real arms have far more (UR5 wrist 3: 28 N·m
on 0.017 kg·m², 1600 rad/s²). Joints with URDF limits keep them, unless a
limit is below 1.5 × the joint's gravity load at home (the arm could not hold
its own home posture: bravo7's joint 2 has 9 N·m for 9.7 N·m of gravity);
those are estimated too, and stated. ``effort_limit`` overrides all.

**Home posture**: the SRDF reference posture when example-robot-data has one;
otherwise the neutral configuration when it is well-conditioned (every
joint at least 15 % of its range from its limits and the end-effector
Jacobian's condition ratio σ_min/σ_max >= 0.05, over min(6, nv) singular
values, at the posture and at ±0.3 rad along each joint, the reference's
swing: :func:`posture_score`); otherwise the best of 256 seeded samples
around neutral by that score, within the same limit margins. The choice is
stated.
"""

from __future__ import annotations

import logging
import math
import re

import numpy as np
import pinocchio as pin

from ftc_pin.exceptions import (
    EndEffectorOnBase,
    EveryJointLocked,
    FrameNotFound,
    JointWithoutRange,
    UnknownJoint,
)
from ftc_pin.model.building import distal_frames
from ftc_pin.model.intake_report import IntakeReport
from ftc_pin.model.robot_model import (
    RobotModel,
    build_from_text,
    choose_end_effector,
    example_package_dirs,
    frame_id,
    load_example,
    lock_joints,
    urdf_package_dirs,
)
from ftc_pin.model.units import PRISMATIC_KINDS
from ftc_pin.model.urdf_checks import (
    MasslessJointsKept,
    NoInertia,
    NotSerialArm,
    arm_label,
    read_urdf,
)

logger = logging.getLogger(__name__)

#: The acceleration budget of the effort-limit estimate [rad/s²] and the gravity margin.
EFFORT_ACCELERATION = 50.0
EFFORT_GRAVITY_MARGIN = 2.0
_TOOL_WORDS = ("gripper", "finger", "jaw", "claw")
def _subtree(model: pin.Model):
    """(subtree mass per joint, children per joint) of a Pinocchio model."""
    n = model.njoints
    mass = np.zeros(n)
    for j in range(n - 1, 0, -1):
        mass[j] += model.inertias[j].mass
        mass[model.parents[j]] += mass[j]
    kids: dict[int, list[int]] = {j: [] for j in range(n)}
    for j in range(1, n):
        kids[model.parents[j]].append(j)
    return mass, kids


def sample_configurations(model: pin.Model, count: int, seed: int = 0) -> np.ndarray:
    """``count`` configurations within the joint limits (±π for unbounded joints), shape (count, nq)."""
    rng = np.random.default_rng(seed)
    lo, hi = np.full(model.nv, -math.pi), np.full(model.nv, math.pi)
    for joint in model.joints[1:]:
        if joint.nq == joint.nv == 1:
            a, b = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
            if np.isfinite(a) and np.isfinite(b) and b > a:
                lo[joint.idx_v], hi[joint.idx_v] = max(a, -math.pi), min(b, math.pi)
                if lo[joint.idx_v] >= hi[joint.idx_v]:
                    lo[joint.idx_v], hi[joint.idx_v] = a, b
    q0 = pin.neutral(model)
    return np.array([pin.integrate(model, q0, rng.uniform(lo, hi)) for _ in range(count)])


def _axis_inertia(model: pin.Model, samples: np.ndarray) -> np.ndarray:
    """Max over samples of M_ii per velocity index, shape (nv,)."""
    data = model.createData()
    return np.max([np.diag(pin.crba(model, data, q)) for q in samples], axis=0)


def _default_locks(full: pin.Model, text, samples, guess: bool = True) -> list[tuple[str, str]]:
    """The structural rules 1–5 of the module docstring on the full model.

    ``guess=False`` leaves out rules 2–4, the guesses of which joints are a gripper or a
    branch (with ``--ee`` the user said which chain to control); mimic and no mass still lock.
    """
    mass, kids = _subtree(full)
    names = list(full.names)
    total = mass[0]
    locks: dict[str, str] = {}
    for follower, leader in text.mimic.items():
        if follower in names:
            locks[follower] = f"mimic joint (follows {leader})"
        if leader in names:     # a gripper's drive, or a telescope's first stage (stretch)
            followers = [f for f, lead in text.mimic.items() if lead == leader and f in names]
            locks.setdefault(leader, f"drives mimic joints ({', '.join(followers)})")

    def ancestors(j):
        while full.parents[j] != 0:
            j = full.parents[j]
            yield j

    def descendants(j):
        for k in kids[j]:
            yield k
            yield from descendants(k)

    def prismatic(j):
        return full.joints[j].shortname() in PRISMATIC_KINDS

    for j in range(1, full.njoints):
        if guess and prismatic(j) and any(not prismatic(a) for a in ancestors(j)) and \
                all(prismatic(d) for d in descendants(j)):
            locks.setdefault(names[j], "gripper: prismatic joint after the last revolute one")
    for node in range(full.njoints):
        if len(kids[node]) < 2 or not guess:
            continue
        for k in kids[node]:
            branch = [k, *descendants(k)]
            serial = all(len(kids[b]) <= 1 for b in branch)
            if serial and mass[k] < 0.1 * total:
                for b in branch:
                    locks.setdefault(names[b], "terminal branch (finger, wheel or caster) with "
                                     f"{100 * mass[k] / max(total, 1e-300):.1f} % of the moving mass")
    child_link: dict[int, str] = {}
    for f in full.frames:
        if f.type == pin.FrameType.BODY:
            child_link.setdefault(f.parentJoint, f.name)

    def toolish(j):
        label = (names[j] + " " + child_link.get(j, "")).lower()
        return any(w in label for w in _TOOL_WORDS)

    for j in range(1, full.njoints):
        if guess and not kids[j] and toolish(j) and \
                not (full.parents[j] and toolish(full.parents[j])):
            locks.setdefault(names[j], "gripper: the last joint of its chain, the first named "
                             "like a tool")
    axis = _axis_inertia(full, samples)
    for j in range(1, full.njoints):
        joint = full.joints[j]
        if mass[j] <= 0.0:
            locks.setdefault(names[j], "moves no mass (its links have no <inertial>)")
        elif joint.nv and axis[joint.idx_v:joint.idx_v + joint.nv].max() <= 1e-12:
            locks.setdefault(names[j], "moves no inertia about its axis")
    return list(locks.items())


def _no_range_joints(full: pin.Model, label: str, user_lock: list | None) -> list[str]:
    """The one-DoF joints with lower = upper = 0 (rule 6 of the module docstring).

    Raises:
        JointWithoutRange: such a joint at another position than 0 (a lock holds it at 0), or
            at 0 and left out of a ``lock`` the user gave.
    """
    found = []
    for joint in full.joints[1:]:
        if joint.nq != 1 or joint.nv != 1:
            continue
        name = full.names[joint.id]
        lo, hi = full.lowerPositionLimit[joint.idx_q], full.upperPositionLimit[joint.idx_q]
        if not (np.isfinite(lo) and lo == hi) or _placeholder_limit(full, joint):
            continue
        if abs(lo) > 1e-12:
            raise JointWithoutRange(label, name, float(lo),
                                    "A locked joint is held at 0, outside that range: make it a "
                                    "fixed joint in the URDF with its position in <origin>, or "
                                    "give it a range (lower < upper).")
        if user_lock is not None and name not in user_lock:
            raise JointWithoutRange(label, name, 0.0, "Add it to --lock (held at 0, its one "
                                    "position), or give it a range (lower < upper) in the URDF.")
        found.append(name)
    return found


def _placeholder_limit(model: pin.Model, joint) -> bool:
    """True when the joint's ``<limit>`` is all zeros: an exporter's "not set", not a range."""
    k, v = joint.idx_q, joint.idx_v
    return bool(model.lowerPositionLimit[k] == model.upperPositionLimit[k] == 0.0
                and model.effortLimit[v] == 0.0 and model.velocityLimit[v] == 0.0)


def _kept_mimic_notices(mimic: dict, locked: set, movable: list) -> list[str]:
    """A sentence per ``<mimic>`` joint that is kept: it is simulated as an independent joint.

    Pinocchio's URDF model has no mimic constraint, and the MuJoCo plant drops its equality
    (:mod:`ftc_pin.plant.mujoco_import`), so both engines model the same arm.
    """
    return [f"joint {follower} keeps its <mimic> of {leader} unenforced: it moves as an "
            "independent joint (in Pinocchio's model and the MuJoCo plant alike); the default "
            "rules lock both (hold them still)" for follower, leader in mimic.items()
            if follower in movable and follower not in locked]


def _massless(full: pin.Model, samples) -> list[str]:
    mass, _ = _subtree(full)
    axis = _axis_inertia(full, samples)
    return [full.names[j] for j in range(1, full.njoints)
            if mass[j] <= 0.0 or (full.joints[j].nv and
                                  axis[full.joints[j].idx_v:full.joints[j].idx_v
                                       + full.joints[j].nv].max() <= 1e-12)]


def _links_without_inertial(full: pin.Model, text, joints) -> list[str]:
    """The links without ``<inertial>`` that ``joints`` move (their subtrees'), in file order."""
    _, kids = _subtree(full)
    moved: set[int] = set()
    stack = [full.getJointId(name) for name in joints]
    while stack:
        j = stack.pop()
        moved.add(j)
        stack.extend(kids[j])
    bodies = {f.name for f in full.frames
              if f.type == pin.FrameType.BODY and f.parentJoint in moved}
    return [link for link in text.no_inertial if link in bodies]


def _chains(full: pin.Model, locked: set[str]) -> list[int]:
    """Leaf joints of the tree of unlocked joints (one per chain)."""
    free = [j for j in range(1, full.njoints) if full.names[j] not in locked]
    parent = {}
    for j in free:
        p = full.parents[j]
        while p != 0 and full.names[p] in locked:
            p = full.parents[p]
        parent[j] = p
    has_child = {p for p in parent.values()}
    return [j for j in free if j not in has_child]


def _path(full: pin.Model, joint: int) -> list[int]:
    """The joints from the base to ``joint`` (included), base first."""
    out = []
    while joint != 0:
        out.append(joint)
        joint = full.parents[joint]
    return out[::-1]


def _runs(full: pin.Model, ids: list[int]) -> str:
    """Joint names of ``ids`` (base first), runs of consecutive joints written ``first..last``."""
    groups: list[list[int]] = []
    for j in ids:
        if groups and j == groups[-1][-1] + 1:
            groups[-1].append(j)
        else:
            groups.append([j])
    return ", ".join(full.names[g[0]] if len(g) == 1 else
                     f"{full.names[g[0]]}, {full.names[g[1]]}" if len(g) == 2 else
                     f"{full.names[g[0]]}..{full.names[g[-1]]}" for g in groups)


def _chain_texts(full: pin.Model, locked: set[str]) -> list[str]:
    """One text per chain of the joints not in ``locked``: "joints (N joints, --ee FRAME)".

    FRAME is the chain's default end-effector (its distal frame, :func:`choose_end_effector`).
    """
    out = []
    for leaf in _chains(full, locked):
        ids = [j for j in _path(full, leaf) if full.names[j] not in locked]
        off = [j for j in range(1, full.njoints) if j not in ids]
        frame = choose_end_effector(full, distal_frames(full, off))[0]
        out.append(f"{_runs(full, ids)} ({len(ids)} joint{'s' if len(ids) != 1 else ''}, "
                   f"--ee {frame})")
    return out


def _candidate_chains(full: pin.Model, locks, user_lock) -> list[str]:
    """The chains a refusal lists, one text each (:func:`_chain_texts`).

    Those left by the user's ``--lock``, else by the default locks without the
    terminal-branch rule (an arm that rule locked is a chain ``--ee`` can pick).
    """
    if user_lock is not None:
        return _chain_texts(full, set(user_lock))
    return _chain_texts(full, {n for n, why in locks if not why.startswith("terminal branch")})


def _some_joint_left(label: str, movable: list[str], locks, unkeepable: list[str]) -> None:
    """Raise :class:`EveryJointLocked` when the default rules lock every movable joint.

    A gripper or a hand alone (mimic fingers, a jaw named like a tool) is all "gripper": the
    refusal names each joint's rule and the ``--lock`` that keeps the joints it can (all but
    ``unkeepable``: those rules 5 and 6 lock, moving no mass or with no range, whatever rule
    came first).
    """
    if not movable or {name for name, _ in locks} < set(movable):
        return
    raise EveryJointLocked(label, locks, [name for name in movable if name in unkeepable])


def _decide_locks(full: pin.Model, text, samples, label: str, lock, ee: str | None):
    """(locks [(joint, reason)], notices) by the lock rules of the module docstring.

    Raises:
        UnknownJoint, NoInertia, JointWithoutRange, NotSerialArm, FrameNotFound,
        EndEffectorOnBase, EveryJointLocked.
    """
    movable = list(full.names[1:])
    user_lock = None if lock is None else [x for x in lock if x.lower() != "none"]
    no_range = _no_range_joints(full, label, user_lock)
    path: list[str] = []
    if ee is not None and user_lock is None and full.existFrame(ee):
        path = [full.names[j] for j in _path(full, full.frames[frame_id(full, ee)].parentJoint)]
    if user_lock is None:
        locks = _default_locks(full, text, samples, guess=not path)
        locks += [(name, "no range (lower = upper = 0 in the URDF): a fixed joint")
                  for name in no_range if name not in dict(locks)]
    else:
        for name in user_lock:
            if name not in movable:
                raise UnknownJoint(name, movable)
        keep = [m for m in _massless(full, samples) if m not in user_lock]
        if keep:
            raise MasslessJointsKept(label, keep, _links_without_inertial(full, text, keep),
                                     lock)
        locks = [(name, "--lock") for name in user_lock]
    if ee is not None and not full.existFrame(ee):
        raise FrameNotFound(ee, [f.name for f in full.frames],
                            _candidate_chains(full, locks, user_lock))
    if user_lock is not None:
        return locks, []
    locked = {name for name, _ in locks}
    unkeepable = no_range + _massless(full, samples)
    if ee is None:
        if len(_chains(full, locked)) > 1:
            raise NotSerialArm(label, _candidate_chains(full, locks, user_lock))
        _some_joint_left(label, movable, locks, unkeepable)
        return locks, []
    if not path:
        raise EndEffectorOnBase(label, ee, _candidate_chains(full, locks, user_lock))
    locks += [(name, f"not on the chain to --ee {ee}") for name in movable
              if name not in locked and name not in path]
    _some_joint_left(label, movable, locks, unkeepable)
    ids = [full.getJointId(n) for n in path if n not in locked]
    return locks, [f"controlled: {_runs(full, ids)} ({len(ids)} joints: the chain from the base "
                   f"to --ee {ee})"]


def estimate_effort_limits(robot: RobotModel, samples: int = 128,
                           home: np.ndarray | None = None) -> np.ndarray:
    """The effort-limit rule of the module docstring, per velocity index, shape (nv,).

    ``home`` (default ``robot.home``) is one of the configurations the maxima are taken over.
    """
    model = robot.model
    home = np.asarray(robot.home if home is None else home)
    qs = np.vstack([sample_configurations(model, samples, seed=1), home[None]])
    data = model.createData()
    g = np.max([np.abs(pin.computeGeneralizedGravity(model, data, q)) for q in qs], axis=0)
    m = np.max([np.diag(pin.crba(model, data, q)) for q in qs], axis=0)
    raw = EFFORT_GRAVITY_MARGIN * g + EFFORT_ACCELERATION * m
    return np.array([_round_up(x) for x in raw])


def _round_up(x: float) -> float:
    if x <= 0:
        return 0.0
    scale = 10.0 ** (math.floor(math.log10(x)) - 1)
    return math.ceil(x / scale - 1e-9) * scale


def _condition(robot: RobotModel, q: np.ndarray) -> float:
    J = np.reshape(robot.ee_jacobian(q), (6, robot.nv))
    if robot.nv <= 3:
        J = J[:3]
    s = np.linalg.svd(J, compute_uv=False)[:min(J.shape)]
    return float(s[-1] / s[0]) if s[0] > 0 else 0.0


def posture_score(robot: RobotModel, q: np.ndarray, excursion: float = 0.3) -> float:
    """The worst Jacobian condition ratio at q and at q ± ``excursion`` along each joint.

    The default scenario's references swing each joint by 0.3 rad around home,
    so a home must stay well-conditioned over that excursion, not only at the
    point: the Panda at q2 = 0.28 rad scores well itself, but its joints 1 and
    3 become coaxial at q2 = 0 inside the swing.
    """
    score = _condition(robot, q)
    for i in range(robot.nv):
        for sign in (-1.0, 1.0):
            step = np.zeros(robot.nv)
            step[i] = sign * excursion
            score = min(score, _condition(robot, robot.integrate(q, step)))
    return score


def choose_home(robot: RobotModel, count: int = 256) -> tuple[np.ndarray, str]:
    """(home, "neutral" | "chosen") by the home rule of the module docstring."""
    model = robot.model
    lo, hi = model.lowerPositionLimit.copy(), model.upperPositionLimit.copy()
    bounded = np.isfinite(lo) & np.isfinite(hi) & (hi - lo < 2 * math.pi - 1e-6) & (hi > lo)
    margin = np.where(bounded, 0.15 * (hi - lo), 0.0)
    low, high = np.where(bounded, lo + margin, -np.inf), np.where(bounded, hi - margin, np.inf)
    for joint in model.joints[1:]:
        if joint.nq != joint.nv:   # continuous joints: cos/sin, no limits
            low[joint.idx_q:joint.idx_q + joint.nq] = -np.inf
            high[joint.idx_q:joint.idx_q + joint.nq] = np.inf
    neutral = pin.neutral(model)
    inside = np.all((neutral >= low) & (neutral <= high))
    if inside and posture_score(robot, neutral) >= 0.05:
        return neutral, "neutral"
    rng = np.random.default_rng(model.nv)
    start = np.clip(neutral, low, high)
    best, best_score = start, posture_score(robot, start)
    for _ in range(count):
        q = np.clip(pin.integrate(model, start, rng.uniform(-1.0, 1.0, model.nv)), low, high)
        score = posture_score(robot, q)
        if score > best_score + 1e-9:
            best, best_score = q, score
    return best, ("neutral" if np.array_equal(best, neutral) else "chosen")


def _decide_effort_limits(probe: RobotModel, home: np.ndarray, effort_limit: float | None):
    """(limits (nv,), source, estimated joint names, notices) by the effort rule of the module docstring."""
    notices = []
    limits = np.array(probe.effort_limit, dtype=float)
    names = probe.joint_names
    missing = [i for i, x in enumerate(limits) if not (np.isfinite(x) and x > 0)]
    load = np.abs(probe.gravity(home))
    weak = [i for i in range(probe.nv) if i not in missing and limits[i] < 1.5 * load[i]]
    if weak and effort_limit is None:
        notices.append("URDF effort limits below 1.5 × the gravity load at home, replaced by the "
                       "estimate: " + ", ".join(f"{names[i]} {limits[i]:g} < 1.5 × {load[i]:.3g}"
                                                for i in weak))
        missing = sorted(missing + weak)
    if effort_limit is not None:
        return np.full(probe.nv, float(effort_limit)), "--effort-limit", (), notices
    if not missing:
        return limits, "urdf", (), notices
    guess = estimate_effort_limits(probe, home=home)
    limits[missing] = guess[missing]
    effort = [probe.joint_units[i].effort for i in missing]
    if len(set(effort)) == 1:   # one unit: said once, after the list
        listed = ", ".join(f"{names[i]} {limits[i]:g}" for i in missing) + f" {effort[0]}"
    else:                       # revolute and prismatic joints: N·m and N, per joint
        listed = ", ".join(f"{names[i]} {limits[i]:g} {u}" for i, u in zip(missing, effort))
    accels = list(dict.fromkeys(probe.joint_units[i].position + "/s²" for i in missing))
    accel = accels[0] if len(accels) == 1 else f"({' or '.join(accels)})"
    notices.append(f"effort limits estimated for {listed}: 2·max|G| + 50 {accel}·max M_ii over "
                   "sampled configurations")
    source = "estimated" if len(missing) == probe.nv else "urdf+estimated"
    return limits, source, tuple(names[i] for i in missing), notices


def limit_warnings(model: pin.Model, home: np.ndarray) -> list[str]:
    """Sentences about position limits that make a run mean little (empty when none).

    A one-DoF joint whose lower limit equals its upper one has no range (the URDF
    meant it fixed, or a typo; :func:`load_arm` locks or refuses it), unless its whole
    ``<limit>`` is zeros (an exporter's "not set": no position limits); a home posture
    outside a joint's limits starts the run, and centres the reference, where the arm
    cannot be.
    """
    out = []
    for joint in model.joints[1:]:
        if joint.nq != 1:
            continue
        name = model.names[joint.id]
        lo, hi = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
        q = float(home[joint.idx_q])
        if np.isfinite(lo) and np.isfinite(hi) and hi == lo and _placeholder_limit(model, joint):
            out.append(f"joint {name} has a <limit> of zeros (lower = upper = effort = velocity "
                       "= 0, an exporter's 'not set'): read as no position limits, so it moves "
                       "and is controlled; give it a range in the URDF if it has one")
        elif np.isfinite(lo) and np.isfinite(hi) and hi == lo:
            out.append(f"joint {name} has lower = upper = {lo:g} (no range): it is controlled "
                       "anyway; make it fixed in the URDF or --lock it")
        elif np.isfinite(lo) and np.isfinite(hi) and hi > lo and not lo - 1e-9 <= q <= hi + 1e-9:
            out.append(f"home of joint {name} ({q:.4g}) is outside its limits [{lo:g}, {hi:g}]: "
                       "the run starts and swings where the arm cannot be")
    return out


def load_arm(urdf=None, robot: str | None = None, *, lock=None, ee: str | None = None,
             load_visuals: bool = False, effort_limit: float | None = None) -> RobotModel:
    """Load an arm by the rules of the module docstring; ``result.intake`` says what was done.

    Args:
        urdf: a URDF path (exclusive with ``robot``).
        robot: an example-robot-data name.
        lock: joints to lock instead of the default rules; ``[]`` or ``["none"]`` keeps all.
        ee: end-effector frame; without ``lock``, the chain from the base to it is the one
            controlled (every other joint locked).
        load_visuals: build the visual geometry (snapshots).
        effort_limit: u_m for every joint, overriding the URDF and the estimate [N·m].

    Raises:
        UrdfNotFound, MalformedUrdf, FloatingBase, PhysicallyInvalid, NoInertia,
        NotSerialArm, UnknownRobot, UnknownJoint, FrameNotFound, EndEffectorOnBase,
        EveryJointLocked.
    """
    notices = []
    if robot is not None:
        wrapper, srdf_home, path = load_example(robot)
        text = read_urdf(path)
        full, visual = wrapper.model, (wrapper.visual_model if load_visuals else None)
        label, source = robot, "example-robot-data"
        asked = re.match(r"([a-z]+)(\d+)", robot.lower())
        got = re.match(r"([a-z]+)(\d+)", text.robot_name.lower() or path.stem.lower())
        if asked and got and asked.group(1) == got.group(1) and asked.group(2) != got.group(2):
            notices.append(f"example-robot-data's '{robot}' loads {path.name} (<robot name="
                           f"'{text.robot_name}'>): this model is a {got.group(0)}, not a "
                           f"{asked.group(0)} (pass --urdf with the file you mean)")
        package_dirs = example_package_dirs(path)
    else:
        text = read_urdf(urdf)
        path, srdf_home = text.path, None
        label, source = arm_label(path, text.robot_name), "urdf"
        package_dirs = urdf_package_dirs(path)
        full, visual = build_from_text(text, label, package_dirs, load_visuals)
    notices.extend(text.warnings)
    samples = sample_configurations(full, 32, seed=0)
    if full.nv and len(_massless(full, samples)) == full.njoints - 1:
        raise NoInertia(label, text.no_inertial or list(full.names[1:]))
    locks, lock_notices = _decide_locks(full, text, samples, label, lock, ee)
    notices.extend(lock_notices)
    lock_names = [name for name, _ in locks]
    notices.extend(_kept_mimic_notices(text.mimic, set(lock_names), list(full.names[1:])))
    model, visual, home, candidates = lock_joints(full, visual, lock_names, srdf_home, label)
    # Decide first, on a probe of the reduced model (the home and effort rules need its
    # kinematics); then build the arm once with every decision (it is never changed after).
    probe = RobotModel(model, name=label, end_effector=ee, home=home,
                       default_end_effector_candidates=candidates)
    why = "--ee" if ee is not None else choose_end_effector(model, candidates)[1]
    mover = model.frames[probe.ee_frame_id].parentJoint
    notices.append(f"end-effector: {probe.end_effector} ({why}; " + (
        f"moved by {model.names[mover]})" if mover else "fixed to the base: no joint moves it)"))
    home_source = "srdf"
    if home is None:
        home, home_source = choose_home(probe)
        if home_source == "chosen":
            notices.append("home posture chosen (no SRDF; the neutral one is singular or near a "
                           "limit): " + np.array2string(home, precision=3, separator=", "))
        else:
            notices.append("home posture: the neutral configuration (no SRDF)")
    limits, effort_source, estimated, effort_notices = _decide_effort_limits(
        probe, np.asarray(home), effort_limit)
    notices.extend(effort_notices)
    warnings = list(text.inertia_warnings) + limit_warnings(model, np.asarray(home))
    for line in warnings:        # said once, on stderr (the notices go to stdout)
        logger.warning("%s: %s", label, line)
    intake = IntakeReport(source=source, urdf=str(path), robot_name=text.robot_name,
                          locked=tuple(locks), effort_source=effort_source,
                          effort_estimated=estimated,
                          effort_limits=tuple(float(x) for x in limits),
                          home_source=home_source, notices=tuple(notices),
                          warnings=tuple(warnings))
    arm = RobotModel(model, name=label, end_effector=probe.end_effector, visual_model=visual,
                     urdf_path=path, package_dirs=package_dirs, home=home,
                     default_end_effector_candidates=candidates, locked_joints=lock_names,
                     effort_limits=limits, intake=intake)
    for line in intake.lines():
        logger.info("%s: %s", label, line)
    return arm


__all__ = ["EFFORT_ACCELERATION", "EFFORT_GRAVITY_MARGIN", "IntakeReport", "choose_home", "posture_score",
           "estimate_effort_limits", "limit_warnings", "load_arm", "sample_configurations"]
