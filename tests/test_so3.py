"""The SO(3) grid: covering radii are bounds, children cover parents, conversions."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from planner import InvalidInputError
from planner.so3 import (
    Cells,
    check_rotation,
    divisions_for_radius,
    initial_cells,
    matrix_to_quaternion,
    quaternion_to_matrix,
    rotation_angle,
)


def _locate(q: np.ndarray, divisions: int) -> tuple[np.ndarray, np.ndarray]:
    """Chart and cell index of unit quaternions (independent of the grid code)."""
    a = np.argmax(np.abs(q), axis=1)
    q = q * np.sign(q[np.arange(len(q)), a])[:, None]
    free = np.array([[b for b in range(4) if b != c] for c in range(4)])[a]
    x = np.take_along_axis(q, free, axis=1) / q[np.arange(len(q)), a][:, None]
    u = 4.0 / np.pi * np.arctan(x)
    idx = np.clip(np.floor((u + 1.0) / 2.0 * divisions), 0, divisions - 1).astype(int)
    return a, idx


@pytest.mark.parametrize("divisions", [4, 8, 16])
def test_every_rotation_is_within_its_cells_radius(divisions: int) -> None:
    cells = initial_cells(divisions)
    radius = cells.radius()
    rots = Rotation.random(20000, random_state=divisions)
    xyzw = rots.as_quat()
    q = np.column_stack([xyzw[:, 3], xyzw[:, :3]])
    chart, idx = _locate(q, divisions)
    flat = chart * divisions**3 + idx[:, 0] * divisions**2 + idx[:, 1] * divisions + idx[:, 2]
    centres = cells.rotations()[flat]
    angles = rotation_angle(rots.as_matrix(), centres)
    assert np.all(angles <= radius[flat] + 1e-12)
    # The bound is not loose: some rotation comes close to it.
    assert angles.max() > 0.8 * radius.max()


def test_children_cover_their_parent_and_halve_the_radius() -> None:
    parent = initial_cells(4).subset(np.array([0, 37, 200]))
    kids = parent.children()
    assert len(kids) == 24
    rng = np.random.default_rng(0)
    for p in range(3):
        # Random points of the parent cell lie in one of its children.
        u = parent.centre[p] + parent.half * rng.uniform(-1, 1, size=(500, 3))
        mine = kids.subset(np.arange(8 * p, 8 * p + 8))
        inside = np.all(np.abs(u[:, None, :] - mine.centre[None]) <= mine.half + 1e-12, axis=2)
        assert np.all(inside.sum(axis=1) >= 1)
    assert kids.radius().max() < 0.6 * parent.radius().max()


@pytest.mark.parametrize("degrees", [40.0, 20.0, 10.0, 5.0])
def test_divisions_for_radius_meets_the_radius(degrees: float) -> None:
    d = divisions_for_radius(np.radians(degrees))
    assert initial_cells(d).radius().max() <= np.radians(degrees)
    assert initial_cells(d - 1).radius().max() > np.radians(degrees)


def test_quaternion_conversions_match_scipy() -> None:
    rots = Rotation.random(50, random_state=1)
    xyzw = rots.as_quat()
    q = np.column_stack([xyzw[:, 3], xyzw[:, :3]])
    np.testing.assert_allclose(quaternion_to_matrix(q), rots.as_matrix(), atol=1e-12)
    for r, qq in zip(rots.as_matrix(), q, strict=True):
        back = matrix_to_quaternion(r)
        assert back[0] >= 0
        np.testing.assert_allclose(np.abs(back @ qq), 1.0, atol=1e-12)


def test_rotation_angle_by_hand() -> None:
    rz = Rotation.from_euler("z", 30, degrees=True).as_matrix()
    assert rotation_angle(np.eye(3), rz) == pytest.approx(np.radians(30))


def test_grid_centres_are_distinct_rotations() -> None:
    q = initial_cells(4).quaternions()
    dots = np.abs(q @ q.T) - np.eye(len(q))
    assert dots.max() < 1 - 1e-6


def test_bad_input() -> None:
    with pytest.raises(InvalidInputError, match="divisions"):
        initial_cells(1)
    with pytest.raises(InvalidInputError, match="radius"):
        divisions_for_radius(0.0)
    with pytest.raises(InvalidInputError, match="rotation"):
        check_rotation(np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(InvalidInputError, match="3x3"):
        check_rotation(np.eye(2))
    assert isinstance(initial_cells(2), Cells)
