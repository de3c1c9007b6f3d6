"""Task wrench spaces: support functions against brute force, and validation."""

from __future__ import annotations

import numpy as np
import pytest

from planner import BallTask, EllipsoidTask, InvalidInputError, PolytopeTask, task_from_dict


def _brute_support(points: np.ndarray, u: np.ndarray) -> np.ndarray:
    return np.max(u @ points.T, axis=1)


def test_ball_support_is_radius_times_norm() -> None:
    u = np.array([[3.0, 4.0, 0.0], [0.0, 0.0, -2.0]])
    np.testing.assert_allclose(BallTask(2.0).support(u), [10.0, 4.0])


def test_ellipsoid_support_matches_boundary_sampling() -> None:
    rng = np.random.default_rng(3)
    m = rng.normal(size=(6, 6))
    a = m @ m.T + 0.5 * np.eye(6)
    task = EllipsoidTask(a)
    # Boundary points t = L z, |z| = 1, with A = L L'.
    z = rng.normal(size=(200000, 6))
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    pts = z @ np.linalg.cholesky(a).T
    assert np.allclose(np.einsum("nd,de,ne->n", pts, np.linalg.inv(a), pts), 1.0)
    u = rng.normal(size=(5, 6))
    exact = task.support(u)
    sampled = _brute_support(pts, u)
    assert np.all(sampled <= exact + 1e-12)
    assert np.all(sampled >= 0.97 * exact)


def test_ellipsoid_of_r2_identity_is_a_ball() -> None:
    u = np.random.default_rng(4).normal(size=(10, 3))
    np.testing.assert_allclose(EllipsoidTask(4.0 * np.eye(3)).support(u), BallTask(2.0).support(u))


def test_polytope_support_is_the_vertex_max() -> None:
    v = np.array([[1, 0, 0], [-1, 0, 0], [0, 2, 0], [0, -1, 0], [0, 0, 1], [0, 0, -3.0]])
    task = PolytopeTask(v)
    np.testing.assert_allclose(task.support([[0, 0, -1.0], [1, 1, 0]]), [3.0, 2.0])


def test_round_trip_through_dict() -> None:
    for task in (
        BallTask(0.5),
        EllipsoidTask(np.diag([1.0, 2.0, 3.0])),
        PolytopeTask(np.vstack([np.eye(3), -np.eye(3)])),
    ):
        u = np.random.default_rng(5).normal(size=(4, 3))
        np.testing.assert_allclose(task_from_dict(task.to_dict()).support(u), task.support(u))


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: BallTask(0.0), "radius"),
        (lambda: BallTask(-1.0), "radius"),
        (lambda: EllipsoidTask(np.array([[1.0, 2.0], [0.0, 1.0]])), "symmetric"),
        (lambda: EllipsoidTask(np.diag([1.0, -1.0])), "positive definite"),
        (lambda: EllipsoidTask(np.ones((2, 3))), "square"),
        (lambda: EllipsoidTask(np.diag([1.0, np.nan])), "NaN"),
        (lambda: PolytopeTask(np.array([[1.0, 1.0], [2.0, 1.0], [1.0, 2.0]])), "origin"),
        (lambda: PolytopeTask(np.array([[1.0, 0.0], [-1.0, 0.0], [2.0, 0.0]])), "span"),
        (lambda: PolytopeTask(np.array([[1.0, 0.0], [-1.0, 0.0]])), "d\\+1"),
        (lambda: task_from_dict({"type": "cube"}), "valid"),
    ],
)
def test_bad_tasks_raise(make, match) -> None:
    with pytest.raises(InvalidInputError, match=match):
        make()


def test_dimension_mismatch_raises() -> None:
    with pytest.raises(InvalidInputError, match="dimension"):
        EllipsoidTask(np.eye(3)).support(np.ones((1, 6)))
