"""Hand placement: the hand put on the target at the search's orientations (paper Sec. 11).

Two methods behind one interface (`PlacementMethod`: mesh, prototype and synthesis in,
a `Placement` value out; every pose that passes the method's checks is offered to
`validate`, which accepts it or says why not):

- `approach` (`planner.hand.placement.approach`): approach and close, then mink IK
  toward region rows; `grasp plan`'s `auto` portfolio uses it.
- `linkwise` (`planner.hand.placement.linkwise`): the palm on its region, each finger
  configured given the palm, then chained, at one threshold t > 0; "in regions" is a
  verdict on MuJoCo's contacts (`--prototype library`).

`types` holds the values both return. Frames: the target object's (origin at its COM).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any, Protocol

from planner.exceptions import InvalidInputError
from planner.hand.placement.types import CollisionSummary, IKSummary, PlacedContact, Placement

METHODS = ("approach", "linkwise", "tips")


class PlacementMethod(Protocol):
    """What `grasp plan` calls to place the hand (both methods' `place_hand`)."""

    def __call__(
        self,
        mesh: Any,
        prototype: Any,
        synthesis: Any,
        *,
        friction: Any = None,
        validate: Callable[[Any], str | None] | None = None,
        **options: Any,
    ) -> Any:
        """Place the hand on `mesh` (COM frame) at `synthesis`' orientations."""
        ...


def method(name: str) -> PlacementMethod:
    """The `place_hand` of method `name` (one of `METHODS`), imported on first use."""
    if name not in METHODS:
        raise InvalidInputError(f"unknown placement method {name!r}; valid: {list(METHODS)}")
    module = importlib.import_module(f"planner.hand.placement.{name}")
    place: PlacementMethod = module.place_hand
    return place


__all__ = [
    "METHODS",
    "CollisionSummary",
    "IKSummary",
    "PlacedContact",
    "Placement",
    "PlacementMethod",
    "method",
]
