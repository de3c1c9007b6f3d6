"""Fingertip placement inside the regions at one threshold t > 0 (fingertip prototypes).

Modules: `reach` (each finger's sphere-centre workspace in the palm frame: a joint grid
and its refinement), `targets` (the regions as sphere-centre targets, palm poses
scored by what the fingers reach), `check` (the chained pose checked on MuJoCo's
contacts), `driver` (`place_hand`).
"""

from planner.hand.placement.tips.driver import is_fingertip_prototype, place_hand

__all__ = ["is_fingertip_prototype", "place_hand"]
