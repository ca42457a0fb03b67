"""Which collision shapes of the cell may touch which (PhysX collision groups).

A task's object may carry two sets of shapes (``YodoTaskEnv.object_contact_hull``, the gear):
its exact convex parts, and one convex hull of them all (``build_actor(contact_hull=True)``).
The fingers and the flat supports (the table, a shaft's base) meet only the hull; everything else
(the shaft, the obstacle, the arm's other links) meets only the exact parts.

Why the hull is enough there: a body lies in a half-space exactly when its convex hull does, so
against a support's flat top wider than the object (the table; a shaft's base, wider than its
gear) the hull is exact; a finger pad is a flat face pressed
on the object, which meets the object where its plane meets the hull. Only a pad's edge could
differ, where it would dip into a gap between two teeth, or pass the end of the part (where
the hull may bridge a step, as over a cell's terminal nub). Why it pays: a gear is 50-150 convex
parts and a pad's face spans many of them; every pair whose bounds overlap costs narrow-phase
and solver time in each substep, and a contact on an articulation link (a finger) costs most,
since the solver propagates it through the arm at every iteration. Holding a gear cost about
twice as much per step as with the hull (``yodo bench sim``). The fits that carry the task's
tolerances (bore on shaft, cell in tray or on platform) stay exact.

SAPIEN's rule: shapes A and B collide iff (A.g0 & B.g1) or (A.g1 & B.g0), given that their
ignore/id groups (g2, g3; ManiSkill uses them to drop the robot's self-collisions) allow it.
Here g0 is what a shape is and g1 what it touches; the defaults (1, 1) of every other shape
stand for "the rest of the cell".
"""

from __future__ import annotations

from typing import Iterable

import sapien

CELL = 1  # every shape not listed here: arm links, receptacle, spring, obstacle
FLAT = 2  # the flat supports and the finger pads
PART = 4  # an exact convex part of a grasped object
HULL = 8  # a grasped object's convex hull

ROLES = {
    "support": (FLAT, CELL | HULL),
    "finger": (FLAT, CELL | FLAT | HULL),  # the pads touch the supports too
    "part": (PART, CELL | PART),
    "hull": (HULL, 0),
}


def assign(shapes: Iterable[sapien.physx.PhysxCollisionShape], role: str) -> None:
    """Give shapes a role of ``ROLES``, keeping their ignore and id groups."""
    if role not in ROLES:
        raise ValueError(f"unknown contact role {role!r}; known: {', '.join(ROLES)}")
    for shape in shapes:
        groups = shape.get_collision_groups()
        groups[0], groups[1] = ROLES[role]
        shape.set_collision_groups(groups)


def collide(a: tuple[int, int], b: tuple[int, int]) -> bool:
    """Whether shapes of (g0, g1) groups a and b touch (ignore groups aside)."""
    return bool((a[0] & b[1]) or (a[1] & b[0]))
