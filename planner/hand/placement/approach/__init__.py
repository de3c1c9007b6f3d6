"""Approach-and-close placement, then mink IK toward region rows (paper Sec. 11).

Modules: `driver` (`place_hand`: approach phase, IK phase, deferred poses), `close`
(palm poses on the palm region, fingers closed onto the object), `placer` (the scene and
the rigid fit shared by the phases), `targets` (region rows per contact), `ik` (mink
IK on the hand's MJCF model).
"""

from planner.hand.placement.approach.driver import place_hand
from planner.hand.placement.types import CollisionSummary, IKSummary, PlacedContact, Placement

__all__ = ["CollisionSummary", "IKSummary", "PlacedContact", "Placement", "place_hand"]
