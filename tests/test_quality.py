"""Grasp quality Q = 1/kappa_m (paper eqs. 1-4) against oracles and hand-derived cases."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_ellipsoid_contacts
from oracles import cdd_quality, lp_polytope_quality

from planner import (
    BallTask,
    EllipsoidTask,
    InvalidInputError,
    PolytopeTask,
    contact_wrenches,
    grasp_quality,
    hull_facets,
)

CASES = [  # (space dim, friction, contacts)
    (2, None, 7),
    (2, (0.4, 2), 4),
    (3, None, 14),
    (3, (0.5, 6), 5),
]


def _force_closure_grasps(space: int, friction, contacts: int, count: int, seed: int):
    """Random force-closure grasps on random ellipsoids/ellipses."""
    rng = np.random.default_rng(seed)
    found = []
    while len(found) < count:
        axes = rng.uniform(0.5, 1.5, size=space)
        p, n = random_ellipsoid_contacts(rng, contacts, axes)
        w = contact_wrenches(p, n, torque_scale=1.0 / axes.max(), friction=friction)
        if grasp_quality(w) > 1e-3:
            found.append(w)
    return found


@pytest.mark.parametrize("space, friction, contacts", CASES)
def test_quality_matches_cddlib_to_1e9(space, friction, contacts) -> None:
    """50 grasps per case, 200 in all: 3-D and 6-D wrench spaces, with and without friction."""
    d = 3 if space == 2 else 6
    rng = np.random.default_rng(7)
    m = rng.normal(size=(d, d))
    ellipsoid = EllipsoidTask(m @ m.T / d + 0.2 * np.eye(d))
    for w in _force_closure_grasps(space, friction, contacts, 50, seed=space * 10 + contacts):
        expected = cdd_quality(w, BallTask().support)
        assert abs(grasp_quality(w) - expected) <= 1e-9
        expected_e = cdd_quality(w, ellipsoid.support)
        assert abs(grasp_quality(w, ellipsoid) - expected_e) <= 1e-9


@pytest.mark.parametrize("space, friction, contacts", CASES)
def test_polytope_task_matches_a_linear_program(space, friction, contacts) -> None:
    d = 3 if space == 2 else 6
    rng = np.random.default_rng(8)
    vertices = np.vstack([np.diag(rng.uniform(0.5, 2, d)), -np.diag(rng.uniform(0.5, 2, d))])
    vertices = np.vstack([vertices, rng.normal(size=(4, d)) * 0.8])
    task = PolytopeTask(vertices)
    for w in _force_closure_grasps(space, friction, contacts, 12, seed=100 + space + contacts):
        assert abs(grasp_quality(w, task) - lp_polytope_quality(w, vertices)) <= 1e-8


def _square_grasp(a: float):
    """Eight contacts on the square [-1,1]^2, two per side at +-a from the midpoint.

    Their wrenches are (+-1, 0, +-t) and (0, +-1, +-t), t = lam*a, lam = 1/sqrt(2): the
    hull is a diamond prism: top and bottom facets at distance t, four sides at 1/sqrt(2).
    """
    pts, nrm = [], []
    for s in (a, -a):
        pts += [[1, s], [-1, s], [s, 1], [s, -1]]
        nrm += [[1, 0], [-1, 0], [0, 1], [0, -1]]
    return contact_wrenches(pts, nrm, torque_scale=1 / np.sqrt(2))


@pytest.mark.parametrize("a", [0.1, 0.5, 0.9])
def test_planar_square_grasp_by_hand(a: float) -> None:
    w = _square_grasp(a)
    t = a / np.sqrt(2)
    assert grasp_quality(w) == pytest.approx(min(t, 1 / np.sqrt(2)), abs=1e-12)
    s1, s2, s3 = 0.5, 2.0, 0.3
    task = EllipsoidTask(np.diag([s1**2, s2**2, s3**2]))
    assert grasp_quality(w, task) == pytest.approx(min(t / s3, 1 / np.hypot(s1, s2)), abs=1e-12)
    facets = hull_facets(w[:, 0])
    assert facets is not None and facets.normals.shape[0] == 6  # merged, not triangulated


def test_two_contacts_give_zero() -> None:
    assert (
        grasp_quality(contact_wrenches([[1, 0], [-1, 0]], [[1, 0], [-1, 0]], torque_scale=1)) == 0.0
    )
    assert (
        grasp_quality(
            contact_wrenches([[1, 0, 0], [-1, 0, 0]], [[1, 0, 0], [-1, 0, 0]], torque_scale=1)
        )
        == 0.0
    )
    # Even with friction, an antipodal pinch cannot resist torque about its axis.
    w = contact_wrenches(
        [[1, 0, 0], [-1, 0, 0]], [[1, 0, 0], [-1, 0, 0]], torque_scale=1, friction=(0.8, 8)
    )
    assert grasp_quality(w) == 0.0


def test_one_sided_grasp_is_not_force_closure() -> None:
    rng = np.random.default_rng(9)
    p, n = random_ellipsoid_contacts(rng, 30)
    top = n[:, 2] > 0.1  # all normals up: no contact can push the object up
    assert grasp_quality(contact_wrenches(p[top], n[top], torque_scale=1.0)) == 0.0


def _sphere(rng, n):
    return random_ellipsoid_contacts(rng, n, (0.05, 0.05, 0.05))


def _cylinder(rng, n):
    theta = rng.uniform(0, 2 * np.pi, n)
    z = rng.uniform(-0.1, 0.1, n)
    side = np.stack([0.03 * np.cos(theta), 0.03 * np.sin(theta), z], 1)
    side_n = np.stack([np.cos(theta), np.sin(theta), 0 * z], 1)
    r = 0.03 * np.sqrt(rng.uniform(0, 1, 4))
    phi = rng.uniform(0, 2 * np.pi, 4)
    caps = np.stack([r * np.cos(phi), r * np.sin(phi), [0.1, 0.1, -0.1, -0.1]], 1)
    caps_n = np.array([[0, 0, 1], [0, 0, 1], [0, 0, -1], [0, 0, -1.0]])
    return np.vstack([side, caps]), np.vstack([side_n, caps_n])


@pytest.mark.parametrize("shape", [_sphere, _cylinder])
def test_surfaces_of_revolution_need_friction(shape) -> None:
    """Every normal meets the axis: no frictionless torque about it, so Q = 0; friction helps."""
    rng = np.random.default_rng(10)
    p, n = shape(rng, 24)
    lam = 1.0 / np.linalg.norm(p, axis=1).max()
    assert grasp_quality(contact_wrenches(p, n, torque_scale=lam)) == 0.0
    q = grasp_quality(contact_wrenches(p, n, torque_scale=lam, friction=(0.5, 8)))
    assert q > 0.05


def test_quality_is_rotation_invariant_for_the_ball() -> None:
    rng = np.random.default_rng(11)
    for w in _force_closure_grasps(3, (0.5, 4), 5, 5, seed=3):
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        b = np.zeros((6, 6))
        b[:3, :3] = b[3:, 3:] = q
        assert grasp_quality(w @ b.T) == pytest.approx(grasp_quality(w), abs=1e-10)


def test_adding_wrenches_never_lowers_quality() -> None:
    rng = np.random.default_rng(12)
    for w in _force_closure_grasps(3, None, 14, 10, seed=4):
        extra = rng.normal(size=(3, 6))
        more = np.concatenate([w[:, 0], extra])
        assert grasp_quality(more) >= grasp_quality(w) - 1e-12


def test_flat_wrench_sets_give_zero() -> None:
    w = np.zeros((10, 6))
    w[:, :5] = np.random.default_rng(13).normal(size=(10, 5))
    assert grasp_quality(w) == 0.0
    assert grasp_quality(np.zeros((8, 3))) == 0.0


@pytest.mark.parametrize(
    "wrenches, match",
    [
        (np.full((5, 6), np.nan), "NaN"),
        (np.ones(6), "2-D or 3-D"),
        (np.ones((2, 2, 2, 6)), "2-D or 3-D"),
        (np.ones((0, 6)), "empty"),
        (np.ones((4, 1)), "dimension"),
        ([["a", "b"]], "numeric"),
    ],
)
def test_bad_wrenches_raise(wrenches, match) -> None:
    with pytest.raises(InvalidInputError, match=match):
        grasp_quality(wrenches)


def test_task_of_wrong_dimension_raises() -> None:
    with pytest.raises(InvalidInputError, match="dimension"):
        grasp_quality(np.eye(6), EllipsoidTask(np.eye(3)))
    with pytest.raises(InvalidInputError, match="Task"):
        grasp_quality(np.eye(6), "ball")  # type: ignore[arg-type]
