"""Payload mismatch: the plant carries a point mass at its end-effector that the controller's model lacks."""

from __future__ import annotations

import logging

import numpy as np

from ftc_pin._validation import number
from ftc_pin.exceptions import InvalidParameter

logger = logging.getLogger(__name__)


#: Rated payloads [kg] (manufacturers' data sheets) for the payload-mismatch default.
RATED_PAYLOAD_KG = {"ur3": 3.0, "ur5": 5.0, "ur10": 10.0, "panda": 3.0, "z1": 2.0,
                    "kinova": 2.6, "xarm7": 3.5, "two_link_point_mass": 1.0}


def with_payload(model, mass: float, *, name_suffix: str = "+payload"):
    r"""A copy of ``model`` with a point mass at its end-effector (the *plant* of a mismatch run).

    The payload is a point mass ``mass`` at the end-effector frame's origin, with a tiny
    isotropic rotational inertia (1e-6·m kg·m², so the body stays physically valid), added
    to the inertia of the joint that carries the end-effector frame, in a copy of the
    Pinocchio model:

    .. math:: \mathcal I_j \leftarrow \mathcal I_j + {}^{j}X_{ee}\,\mathcal I_{payload}

    This is exactly what Pinocchio's URDF parser does with a link fixed to the end-effector
    (it merges a fixed link's inertia into its parent joint's body), so it equals editing the
    URDF and reading it again (tests/test_plant.py checks M and G against such an edit made
    with yourdfpy), without writing, caching or re-reading a file. Every other decision of
    ``model`` (locked joints, home, end-effector, effort limits, intake) is carried over
    (:meth:`~ftc_pin.model.robot_model.RobotModel.with_model`). The returned model's
    ``total_mass`` is the original plus ``mass``; its ``urdf_path`` is None (no payload on a
    payload).

    Raises:
        InvalidParameter: non-positive mass, or a model not loaded from a URDF.
    """
    import pinocchio as pin

    mass = number("payload", mass, low=0.0, low_open=True, unit="kg")
    if getattr(model, "urdf_path", None) is None:
        raise InvalidParameter("a payload needs a URDF-based RobotModel (from_urdf/from_example).")
    plant_model = pin.Model(model.model)
    frame = plant_model.frames[model.ee_frame_id]
    point = pin.Inertia(mass, np.zeros(3), np.eye(3) * 1e-6 * max(mass, 1e-3))
    joint = frame.parentJoint
    plant_model.inertias[joint] = plant_model.inertias[joint] + frame.placement.act(point)
    plant = model.with_model(plant_model, name=model.name + name_suffix)
    logger.info("plant %s: +%.3f kg at %s (joint %s)", plant.name, mass, frame.name,
                plant_model.names[joint])
    return plant


def rated_payload(model) -> float:
    """Rated payload [kg] of a known arm; otherwise 10 % of the arm's mass."""
    return RATED_PAYLOAD_KG.get(model.name, 0.1 * model.total_mass)
