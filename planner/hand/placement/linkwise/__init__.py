"""Hand placement inside the independent contact regions (paper Sec. 11).

Modules: `regions` (one threshold t > 0 per orientation), `context` (the scene and
prototype shared by the strategies), `surface` (the object's signed distance and
projection), `kinematics` (vectorized finger FK), `palm` (palm poses), `fingers` (each
finger's starts: sampled or fanned), `settle` (closing a finger onto the object in
MuJoCo), `strategy` (the strategies' interface), `checks` (the verdict on MuJoCo's
contacts), `driver` (`place_hand`); the values returned are `planner.hand.placement.types`'.
"""

from planner.hand.placement.linkwise.driver import place_hand
from planner.hand.placement.types import (
    CollisionSummary,
    IKSummary,
    PlacedContact,
    Placement,
)

__all__ = ["CollisionSummary", "IKSummary", "PlacedContact", "Placement", "place_hand"]
