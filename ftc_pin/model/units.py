"""The physical units of each joint's quantities: rad and N·m, or m and N for a prismatic joint.

Labels only (figures, ``metrics.json``, the terminal's tables and intake lines): no number
depends on them. A joint is prismatic when Pinocchio built it as one
(``JointModelPX/PY/PZ``, ``JointModelPrismaticUnaligned``); every other one-DoF joint
(revolute, continuous, helical) turns, in rad.
"""

from __future__ import annotations

from dataclasses import dataclass

#: Pinocchio's prismatic joint kinds (``joint.shortname()``).
PRISMATIC_KINDS = ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned")


@dataclass(frozen=True)
class JointUnits:
    """The units of one degree of freedom.

    Attributes:
        kind: "revolute" or "prismatic".
        position: of q and e1 ("rad" or "m"); velocity: of v ("rad/s" or "m/s");
        effort: of u, τ, Δd and the effort limit ("N·m" or "N").
    """

    kind: str
    position: str
    velocity: str
    effort: str

    def as_dict(self) -> dict:
        """JSON-ready form (an entry of ``metrics.json``'s ``joint_units``)."""
        return {"kind": self.kind, "position": self.position, "velocity": self.velocity,
                "effort": self.effort}


REVOLUTE = JointUnits("revolute", "rad", "rad/s", "N·m")
PRISMATIC = JointUnits("prismatic", "m", "m/s", "N")


def joint_units(model) -> tuple[JointUnits, ...]:
    """The units per velocity index of a ``pin.Model``, shape (nv,)."""
    out: list[JointUnits] = []
    for joint in model.joints[1:]:
        out += [PRISMATIC if joint.shortname() in PRISMATIC_KINDS else REVOLUTE] * joint.nv
    return tuple(out)


def units_of(robot, nv: int | None = None) -> tuple[JointUnits, ...]:
    """``robot.joint_units``, or all revolute for an arm that does not say (the closed form)."""
    units = getattr(robot, "joint_units", None)
    if units is None:
        return (REVOLUTE,) * (robot.nv if nv is None else nv)
    return tuple(units)


def from_dicts(entries, nv: int) -> tuple[JointUnits, ...]:
    """The units a ``metrics.json`` summary records (all revolute when it has none)."""
    if not entries:
        return (REVOLUTE,) * nv
    return tuple(PRISMATIC if e.get("kind") == "prismatic" else REVOLUTE for e in entries)


def combined(units, field: str = "position", power: str = "") -> str:
    """One label for a quantity summed or maxed over joints: "rad²", "m²", or "rad², m²" mixed."""
    seen: list[str] = []
    for u in units:
        value = getattr(u, field)
        if value not in seen:
            seen.append(value)
    return ", ".join(f"{value}{power}" for value in seen or [getattr(REVOLUTE, field)])


__all__ = ["JointUnits", "PRISMATIC", "PRISMATIC_KINDS", "REVOLUTE", "combined", "from_dicts",
           "joint_units", "units_of"]
