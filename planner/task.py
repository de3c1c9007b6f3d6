"""Task wrench spaces (paper eq. 2; design section 3).

A task wrench space ``TS`` is a convex set with the origin in its interior. All the
planner needs of it is its support function ``h(u) = max_{t in TS} t.u``, evaluated
for many directions at once.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import ConvexHull, QhullError

from planner._validate import finite_array
from planner.exceptions import InvalidInputError


class Task(ABC):
    """A convex task wrench space described by its support function."""

    @property
    @abstractmethod
    def dim(self) -> int | None:
        """Wrench-space dimension, or ``None`` if the task fits any dimension."""

    @abstractmethod
    def _support(self, directions: NDArray[np.float64]) -> NDArray[np.float64]: ...

    def support(self, directions: ArrayLike) -> NDArray[np.float64]:
        """Support function ``h(u)`` for directions ``(n, d)`` -> ``(n,)``."""
        u = finite_array(directions, "directions", ndim=2)
        self.check_dim(u.shape[1])
        return self._support(u)

    def check_dim(self, dim: int) -> None:
        if self.dim is not None and self.dim != dim:
            raise InvalidInputError(
                f"{type(self).__name__} has dimension {self.dim} but the wrenches have {dim}"
            )

    @abstractmethod
    def to_dict(self) -> dict[str, object]:
        """A JSON-serializable description (see :func:`task_from_dict`)."""


@dataclass(frozen=True)
class BallTask(Task):
    """The paper's ``TS_ball``: ``{w : |w| <= radius}`` in any dimension.

    Attributes:
        radius: Ball radius, in wrench units (> 0).
    """

    radius: float = 1.0

    def __post_init__(self) -> None:
        if not np.isfinite(self.radius) or self.radius <= 0:
            raise InvalidInputError(f"BallTask radius must be finite and > 0, got {self.radius}")

    @property
    def dim(self) -> int | None:
        return None

    def _support(self, directions: NDArray[np.float64]) -> NDArray[np.float64]:
        return self.radius * np.linalg.norm(directions, axis=1)

    def to_dict(self) -> dict[str, object]:
        return {"type": "ball", "radius": self.radius}


@dataclass(frozen=True, eq=False)
class EllipsoidTask(Task):
    """Ellipsoid ``{t : t' A^-1 t <= 1}`` with ``A`` symmetric positive definite.

    Its support function is ``h(u) = sqrt(u' A u)``; ``A = r^2 I`` is the ball of
    radius ``r``.

    Attributes:
        matrix: The shape matrix ``A`` ``(d, d)``.
    """

    matrix: NDArray[np.float64]
    _chol: NDArray[np.float64] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        a = finite_array(self.matrix, "EllipsoidTask matrix", ndim=2)
        if a.shape[0] != a.shape[1] or a.shape[0] < 2:
            raise InvalidInputError(f"EllipsoidTask matrix must be square (d >= 2), got {a.shape}")
        if not np.allclose(a, a.T, rtol=1e-10, atol=1e-12 * max(1.0, np.abs(a).max())):
            raise InvalidInputError("EllipsoidTask matrix must be symmetric")
        try:
            chol = np.linalg.cholesky(a)
        except np.linalg.LinAlgError:
            raise InvalidInputError("EllipsoidTask matrix must be positive definite") from None
        object.__setattr__(self, "matrix", a)
        object.__setattr__(self, "_chol", chol)

    @property
    def dim(self) -> int | None:
        return int(self.matrix.shape[0])

    def _support(self, directions: NDArray[np.float64]) -> NDArray[np.float64]:
        # u' A u = |L' u|^2 with A = L L'.
        return np.linalg.norm(directions @ self._chol, axis=1)

    def to_dict(self) -> dict[str, object]:
        return {"type": "ellipsoid", "matrix": self.matrix.tolist()}


@dataclass(frozen=True, eq=False)
class PolytopeTask(Task):
    """Polytope ``conv{t_k}`` given by its vertices; the origin must be interior.

    Attributes:
        vertices: Task wrenches ``(m, d)`` whose hull is the task space.
    """

    vertices: NDArray[np.float64]

    def __post_init__(self) -> None:
        v = finite_array(self.vertices, "PolytopeTask vertices", ndim=2)
        d = v.shape[1]
        if d < 2 or v.shape[0] < d + 1:
            raise InvalidInputError(
                f"PolytopeTask needs at least d+1 vertices in d >= 2 dimensions, got {v.shape}"
            )
        try:
            hull = ConvexHull(v)
        except QhullError:
            raise InvalidInputError("PolytopeTask vertices do not span the wrench space") from None
        # hull.equations: n.x + off <= 0 inside; the origin is interior iff off < 0.
        scale = np.abs(v).max()
        if np.max(hull.equations[:, -1]) >= -1e-9 * scale:
            raise InvalidInputError("PolytopeTask must contain the origin in its interior")
        object.__setattr__(self, "vertices", v)

    @property
    def dim(self) -> int | None:
        return int(self.vertices.shape[1])

    def _support(self, directions: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.max(directions @ self.vertices.T, axis=1)

    def to_dict(self) -> dict[str, object]:
        return {"type": "polytope", "vertices": self.vertices.tolist()}


def as_task(task: Task | None) -> Task:
    """``None`` means the unit ball ``TS_ball``."""
    if task is None:
        return BallTask()
    if not isinstance(task, Task):
        raise InvalidInputError(f"task must be a Task (BallTask, ...) or None, got {task!r}")
    return task


def task_from_dict(data: dict[str, object]) -> Task:
    """Inverse of :meth:`Task.to_dict`."""
    kind = data.get("type")
    if kind == "ball":
        return BallTask(float(data.get("radius", 1.0)))  # type: ignore[arg-type]
    if kind == "ellipsoid":
        return EllipsoidTask(np.asarray(data["matrix"], dtype=float))
    if kind == "polytope":
        return PolytopeTask(np.asarray(data["vertices"], dtype=float))
    raise InvalidInputError(f"unknown task type {kind!r}; valid: 'ball', 'ellipsoid', 'polytope'")
