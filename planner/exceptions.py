"""Exception hierarchy of the planner.

Exceptions are for misuse and bad input. Expected outcomes of planning (no force
closure, an IK failure, a collision, a failed squeeze) are returned as values with
a reason, never raised.
"""

from __future__ import annotations


class PlannerError(Exception):
    """Base class of every exception raised by the planner."""


class InvalidInputError(PlannerError, ValueError):
    """An argument is malformed: wrong shape, NaN/inf, zero normal, bad parameter."""


class PrototypeError(PlannerError):
    """A grasp prototype cannot be generalized (for example its quality is zero)."""


class MeshError(InvalidInputError):
    """A mesh file cannot be loaded or repaired into a usable object."""


class ModelError(PlannerError):
    """The hand model or a scene built from it is inconsistent."""
