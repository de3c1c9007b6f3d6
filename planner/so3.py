"""Orientations: a hierarchical grid over SO(3) with provable covering radii.

The grid is the *cubed hypersphere*: every unit quaternion ``q`` (up to sign) has a
largest coordinate ``a``; dividing by ``q_a`` puts it on the face ``x_a = 1`` of the
cube ``[-1, 1]^4``. Each of the 4 faces (charts) is cut into cubes of half-width ``h``
in *equiangular* coordinates ``u`` (``x = tan(pi u / 4)``, which makes the cells far
more even than a plain cube grid); a cell's orientation is its normalized centre. Cells split
into 8 children, which makes branch and bound natural (design section 6).

Covering radius of a cell, exactly: the rotation angle between unit quaternions at
angle ``theta`` on the 3-sphere is ``2 theta``, and ``{y : angle(c, y) <= alpha}`` is a
convex cone for ``alpha < 90 deg``, so the angle from the centre ``c`` is quasi-convex
in ``y`` and its maximum over the (convex) cell is at one of its 8 corners. The
radius is that maximum, doubled: a bound on every rotation of the cell, not an
estimate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner._validate import finite_array
from planner.exceptions import InvalidInputError
from planner.rotations import (  # noqa: F401  (re-exported: the search imports them here)
    matrix_to_quaternion,
    quaternion_to_matrix,
    rotation_angle,
)


@dataclass(frozen=True)
class Cells:
    """A set of cells of the cubed-hypersphere grid, all of one size.

    Attributes:
        chart: ``(n,)`` which quaternion coordinate (0 = w, 1 = x, 2 = y, 3 = z) is 1.
        centre: ``(n, 3)`` the cell centres in equiangular chart coordinates ``u``.
        half: Half-width ``h`` of the cells in ``u``.
    """

    chart: NDArray[np.intp]
    centre: NDArray[np.float64]
    half: float

    def __len__(self) -> int:
        return int(self.chart.shape[0])

    def quaternions(self) -> NDArray[np.float64]:
        """Unit quaternions ``(n, 4)`` (wxyz) of the cell centres."""
        return chart_to_quaternion(self.chart, _gnomonic(self.centre))

    def rotations(self) -> NDArray[np.float64]:
        """Rotation matrices ``(n, 3, 3)`` of the cell centres."""
        return quaternion_to_matrix(self.quaternions())

    def radius(self) -> NDArray[np.float64]:
        """Covering radius of each cell [rad]: the largest rotation angle from the centre's
        rotation to any rotation of the cell (attained at a corner)."""
        corners = self.half * np.array(np.meshgrid(*[[-1.0, 1.0]] * 3, indexing="ij"))
        corners = corners.reshape(3, -1).T  # (8, 3)
        # The cell is a box in u, and so in x (the map is separable and monotone).
        c = np.concatenate([np.ones((len(self), 1)), _gnomonic(self.centre)], axis=1)
        y = np.concatenate(
            [np.ones((len(self), 8, 1)), _gnomonic(self.centre[:, None, :] + corners[None])],
            axis=2,
        )
        cos = np.einsum("nd,nkd->nk", c, y) / (
            np.linalg.norm(c, axis=1)[:, None] * np.linalg.norm(y, axis=2)
        )
        return 2.0 * np.arccos(np.clip(cos.min(axis=1), -1.0, 1.0))

    def children(self) -> Cells:
        """The 8 half-size children of every cell."""
        h = self.half / 2.0
        offsets = h * np.array(np.meshgrid(*[[-1.0, 1.0]] * 3, indexing="ij")).reshape(3, -1).T
        centre = (self.centre[:, None, :] + offsets[None, :, :]).reshape(-1, 3)
        return Cells(np.repeat(self.chart, 8), centre, h)

    def subset(self, index: NDArray[np.intp] | NDArray[np.bool_]) -> Cells:
        return Cells(self.chart[index], self.centre[index], self.half)


def initial_cells(divisions: int) -> Cells:
    """All ``4 * divisions**3`` cells of half-width ``1 / divisions``."""
    if divisions < 2:
        raise InvalidInputError(f"divisions must be >= 2, got {divisions}")
    h = 1.0 / divisions
    ticks = -1.0 + h * (2 * np.arange(divisions) + 1)
    grid = np.array(np.meshgrid(ticks, ticks, ticks, indexing="ij")).reshape(3, -1).T
    chart = np.repeat(np.arange(4), grid.shape[0])
    return Cells(chart, np.tile(grid, (4, 1)), h)


def divisions_for_radius(radius: float) -> int:
    """The fewest divisions whose every cell has covering radius <= ``radius`` [rad]."""
    if not 0 < radius < np.pi:
        raise InvalidInputError(f"covering radius must be in (0, pi), got {radius}")
    d = 2
    while _centre_cell_radius(d) > radius:
        d += 1
    return d


def _centre_cell_radius(divisions: int) -> float:
    """Largest cell radius at ``divisions``: the cell nearest the chart's centre."""
    h = 1.0 / divisions
    c = np.zeros((1, 3)) if divisions % 2 else np.full((1, 3), h)
    return float(Cells(np.zeros(1, dtype=np.intp), c, h).radius()[0])


def _gnomonic(u: NDArray[np.float64]) -> NDArray[np.float64]:
    """Equiangular chart coordinates ``u`` in [-1, 1] to cube coordinates ``x``."""
    return np.tan(np.pi / 4.0 * u)


def chart_to_quaternion(
    chart: NDArray[np.intp], coords: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Map chart coordinates to unit quaternions (wxyz)."""
    n = chart.shape[0]
    x = np.empty((n, 4))
    free = np.array([[b for b in range(4) if b != a] for a in range(4)])
    x[np.arange(n), chart] = 1.0
    rows = np.arange(n)[:, None]
    x[rows, free[chart]] = coords
    return x / np.linalg.norm(x, axis=1, keepdims=True)


def check_rotation(r: ArrayLike, name: str = "rotation") -> NDArray[np.float64]:
    """Validate a 3x3 rotation matrix."""
    m = finite_array(r, name, ndim=2)
    if m.shape != (3, 3):
        raise InvalidInputError(f"{name} must be 3x3, got {m.shape}")
    if not np.allclose(m @ m.T, np.eye(3), atol=1e-6) or np.linalg.det(m) < 0:
        raise InvalidInputError(f"{name} is not a rotation matrix (orthonormal, det +1)")
    return m
