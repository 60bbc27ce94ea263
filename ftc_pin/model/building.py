"""Building a Pinocchio model from URDF text.

Parsing (urdfdom's diagnostics captured into the error), locked joints, package paths.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

import numpy as np
import pinocchio as pin

from ftc_pin._validation import vector
from ftc_pin.exceptions import FloatingBase, InvalidState, MalformedUrdf, NoMovableJoint, UnknownJoint
from ftc_pin.model.urdf_checks import UrdfText

logger = logging.getLogger(__name__)

FLOATING_JOINTS = ("JointModelFreeFlyer", "JointModelPlanar", "JointModelSpherical",
                    "JointModelSphericalZYX", "JointModelTranslation")


def check_vector(name: str, value, size: int) -> np.ndarray:
    """Return ``value`` as a float vector of shape (size,), or raise InvalidState.

    Args:
        name: what the vector is, for the message ("q", "v", ...).
        value: array-like.
        size: expected length.
    """
    return vector(name, value, size, error=InvalidState,
                  what="configuration coordinate (nq)" if name == "q" else "degree of freedom (nv)")


def build_from_text(text: UrdfText, label: str, package_dirs, load_visuals: bool):
    """(full pin.Model, visual GeometryModel or None) from a URDF read by :func:`read_urdf`.

    Pinocchio parses the text already in memory (``buildModelFromXML``), so the
    file is read once.

    Raises:
        MalformedUrdf: Pinocchio cannot build it.
        FloatingBase: it has a floating joint.
    """
    full = _build_model(text.path, text.text)
    for joint in full.joints[1:]:   # a planar joint may still be locked: RobotModel refuses it
        if joint.shortname() in FLOATING_JOINTS and joint.shortname() != "JointModelPlanar":
            raise FloatingBase(label, full.names[joint.id])
    visual = None
    if load_visuals:
        try:
            visual = pin.buildGeomFromUrdfString(full, text.text, pin.GeometryType.VISUAL,
                                                 package_dirs=list(package_dirs))
        except (RuntimeError, ValueError) as exc:  # meshes missing: dynamics still fine
            logger.warning("visual geometry of %s not loaded (%s): the dynamics are unaffected, "
                           "pictures show no meshes; fix the mesh file or its path in the URDF",
                           text.path, mesh_error_line(exc))
    return full, visual


#: Lines of the mesh loader's (coal's) error that locate its source code, not the cause.
_LOADER_CONTEXT = ("From file:", "in function:", "at line:", "Hint:")


def mesh_error_line(exc: BaseException | str) -> str:
    """A mesh loader's error on one line: the cause, without its source-code location.

    Pinocchio's mesh loader (coal, through assimp) raises a six-line message ("From file:
    …assimp.cpp", "in function: …", "at line: 91", "message: Could not load resource X",
    the parser's reason, "Hint: …"); this keeps "Could not load resource X: reason".
    """
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    cause = [ln.removeprefix("message:").strip().rstrip(".") for ln in lines
             if not ln.startswith(_LOADER_CONTEXT)]
    return ": ".join(c for c in cause if c) or type(exc).__name__


def _build_model(path: Path, text: str) -> pin.Model:
    """pin.buildModelFromXML(text), with urdfdom's messages (written to fd 2) captured for the error.

    urdfdom names the cause ("link 'x' is not unique") on the process's stderr
    and Pinocchio only raises "does not contain a valid URDF model"; the cause
    goes into the one-line MalformedUrdf instead of extra terminal lines.
    """
    import sys
    import tempfile

    sys.stderr.flush()
    saved = os.dup(2)
    error = None
    with tempfile.TemporaryFile() as capture:
        os.dup2(capture.fileno(), 2)
        try:
            model = pin.buildModelFromXML(text)
        except (RuntimeError, ValueError) as exc:
            model, error = None, exc
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        capture.seek(0)
        printed = capture.read().decode(errors="replace")
    causes = [ln.strip()[len("Error:"):].strip() for ln in printed.splitlines()
              if ln.strip().startswith("Error:")]
    if error is not None:
        reason = causes[0] if causes else str(error).strip().splitlines()[0]
        raise MalformedUrdf(str(path), reason.rstrip(".")) from error
    if printed.strip():
        logger.warning("URDF parser on %s: %s", path, " ".join(printed.split()))
    return model


#: Words of a frame name that says it carries geometry, not a point of the arm.
GEOMETRY_WORDS = ("visual", "collision")


def distal_frames(full: pin.Model, locked_ids) -> list[str]:
    """The default end-effector candidates: body frames on the last controlled joint of each chain.

    A chain's last controlled joint is an unlocked joint with no unlocked descendant;
    its frames are the links it moves and the links fixed to them (frames carried by a
    locked joint below it are not candidates). Ordered worst to best, so the last one
    is the default: a frame named for geometry (``…_visuals``, ``…_collision``) first,
    then in file order (a URDF lists a chain's links from base to tip, and a frame
    fixed to an upstream link, which the file may list last, is never a candidate).

    Args:
        full: the model before locking.
        locked_ids: ids of the joints to lock.
    """
    locked = set(locked_ids)
    free = [j for j in range(1, full.njoints) if j not in locked]
    inner = set()
    for j in free:
        p = full.parents[j]
        while p != 0:
            inner.add(p)
            p = full.parents[p]
    leaves = {j for j in free if j not in inner}
    kinds = (pin.FrameType.BODY, pin.FrameType.OP_FRAME)
    ranked = [(not any(w in f.name.lower() for w in GEOMETRY_WORDS), i, f.name)
              for i, f in enumerate(full.frames) if f.type in kinds and f.parentJoint in leaves]
    return [name for *_, name in sorted(ranked)]


def lock_joints(full: pin.Model, visual: pin.GeometryModel | None, locked: list[str],
                 home: np.ndarray | None, label: str):
    """Remove ``locked`` joints (held at neutral); return model, visual, home, EE candidates."""
    movable = [full.names[j.id] for j in full.joints[1:]]
    for name in locked:
        if name not in movable:
            raise UnknownJoint(name, movable)
    locked_ids = [full.getJointId(name) for name in locked]
    candidates = distal_frames(full, locked_ids)
    if home is not None:
        home = check_vector("home", home, full.nq)
    if not locked_ids:
        return full, visual, home, candidates
    q_ref = pin.neutral(full)
    if home is not None:
        # keep the home posture of the unlocked joints; locked ones at neutral
        q_ref_home = home.copy()
        for jid in locked_ids:
            j = full.joints[jid]
            q_ref_home[j.idx_q:j.idx_q + j.nq] = q_ref[j.idx_q:j.idx_q + j.nq]
        q_ref = q_ref_home
    if visual is not None:
        model, visual = pin.buildReducedModel(full, visual, locked_ids, q_ref)
    else:
        model = pin.buildReducedModel(full, locked_ids, q_ref)
    reduced_home = None
    if home is not None:
        reduced_home = np.concatenate([
            q_ref[full.joints[full.getJointId(model.names[j.id])].idx_q:
                  full.joints[full.getJointId(model.names[j.id])].idx_q + j.nq]
            for j in model.joints[1:]
        ]) if model.nq else np.zeros(0)
    if model.nv == 0:
        raise NoMovableJoint(label)
    logger.info("%s: locked joints %s at neutral", label, ", ".join(locked))
    return model, visual, reduced_home, candidates


def urdf_package_dirs(path: Path) -> list[str]:
    """Default ``package://`` roots of a URDF: its folder and the two above."""
    path = Path(path)
    return [str(path.parent), str(path.parent.parent), str(path.parent.parent.parent)]
