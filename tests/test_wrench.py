"""Contact wrenches: hand-derived values, cone geometry and bad input."""

from __future__ import annotations

import numpy as np
import pytest

from planner import Friction, InvalidInputError, contact_wrenches, rotation_block


def test_planar_frictionless_wrench_by_hand() -> None:
    # Contact at (1, 0.5) with outward normal +x: force (-1, 0), torque
    # px*fy - py*fx = 1*0 - 0.5*(-1) = 0.5, scaled by lam = 2.
    w = contact_wrenches([[1.0, 0.5]], [[3.0, 0.0]], torque_scale=2.0)
    assert w.shape == (1, 1, 3)
    np.testing.assert_allclose(w[0, 0], [-1.0, 0.0, 1.0], atol=1e-15)


def test_spatial_frictionless_wrench_by_hand() -> None:
    # p = (0, 0.1, 0.2), n = +y: f = (0, -1, 0), p x f = (0.1*0 - 0.2*(-1), 0.2*0 - 0*0,
    # 0*(-1) - 0.1*0) = (0.2, 0, 0).
    w = contact_wrenches([[0.0, 0.1, 0.2]], [[0.0, 1.0, 0.0]], torque_scale=10.0)
    np.testing.assert_allclose(w[0, 0], [0, -1, 0, 2.0, 0, 0], atol=1e-15)


def test_single_primitive_rows_are_2d_accepted_by_other_calls() -> None:
    w = contact_wrenches(np.eye(3), np.eye(3), torque_scale=1.0)
    assert w.shape == (3, 1, 6)


@pytest.mark.parametrize("mu, edges", [(0.5, 4), (0.3, 8), (1.0, 3), (0.0, 5)])
def test_spatial_cone_edges_make_the_friction_angle(mu: float, edges: int) -> None:
    rng = np.random.default_rng(1)
    normals = rng.normal(size=(20, 3))
    points = rng.normal(size=(20, 3))
    w = contact_wrenches(points, normals, torque_scale=1.0, friction=(mu, edges))
    assert w.shape == (20, edges, 6)
    n = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    f = w[..., :3]
    np.testing.assert_allclose(np.linalg.norm(f, axis=2), 1.0, atol=1e-12)
    # Every edge makes the angle atan(mu) with the inward normal -n.
    cosang = np.einsum("ckd,cd->ck", f, -n)
    np.testing.assert_allclose(cosang, 1.0 / np.sqrt(1.0 + mu**2), atol=1e-12)
    # The edges are evenly spread: their mean is along -n.
    mean = f.mean(axis=1)
    np.testing.assert_allclose(np.cross(mean, -n), 0.0, atol=1e-12)
    # Torques are lam * p x f for every edge.
    np.testing.assert_allclose(w[..., 3:], np.cross(points[:, None, :], f), atol=1e-12)


def test_planar_cone_has_the_two_edges() -> None:
    w = contact_wrenches([[0.0, -1.0]], [[0.0, -1.0]], torque_scale=1.0, friction=(0.5, 2))
    f = w[0, :, :2]
    expected = np.array([[0.5, 1.0], [-0.5, 1.0]]) / np.sqrt(1.25)
    np.testing.assert_allclose(sorted(f.tolist()), sorted(expected.tolist()), atol=1e-15)
    # Torque of each: px*fy - py*fx with p = (0, -1): fx.
    np.testing.assert_allclose(w[0, :, 2], f[:, 0], atol=1e-15)


def test_friction_dataclass_and_tuple_agree() -> None:
    a = contact_wrenches([[1, 0, 0]], [[1, 0, 0]], torque_scale=1.0, friction=(0.4, 6))
    b = contact_wrenches([[1, 0, 0]], [[1, 0, 0]], torque_scale=1.0, friction=Friction(0.4, 6))
    np.testing.assert_array_equal(a, b)


def test_rotation_block_maps_wrenches_of_rotated_contacts() -> None:
    rng = np.random.default_rng(2)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    r = q * np.sign(np.linalg.det(q))
    p, n = rng.normal(size=(5, 3)), rng.normal(size=(5, 3))
    w = contact_wrenches(p, n, torque_scale=0.7)
    w_rot = contact_wrenches(p @ r.T, n @ r.T, torque_scale=0.7)
    np.testing.assert_allclose(w_rot[:, 0], w[:, 0] @ rotation_block(r).T, atol=1e-12)


@pytest.mark.parametrize(
    "points, normals, kwargs, match",
    [
        ([[np.nan, 0, 0]], [[1, 0, 0]], {}, "NaN"),
        ([[np.inf, 0, 0]], [[1, 0, 0]], {}, "NaN or infinite"),
        ([[0, 0, 0]], [[np.nan, 0, 0]], {}, "NaN"),
        ([[0, 0, 0]], [[0, 0, 0]], {}, "zero-length"),
        ([[0, 0, 0]], [[1, 0]], {}, "same shape"),
        ([0, 0, 0], [1, 0, 0], {}, "2-D"),
        ([[0, 0, 0, 0]], [[1, 0, 0, 0]], {}, "2-D or 3-D"),
        ([[0, 0, 0]], [[1, 0, 0]], {"friction": (-0.1, 4)}, "mu"),
        ([[0, 0, 0]], [[1, 0, 0]], {"friction": (0.5, 2)}, "at least 3"),
        ([[0, 0]], [[1, 0]], {"friction": (0.5, 4)}, "exactly 2"),
        ([[0, 0, 0]], [[1, 0, 0]], {"friction": (0.5, 4.5)}, "integer"),
        ([[0, 0, 0]], [[1, 0, 0]], {"friction": 0.5}, "tuple"),
        ([[0, 0, 0]], [[1, 0, 0]], {"torque_scale": 0.0}, "torque_scale"),
        ([[0, 0, 0]], [[1, 0, 0]], {"torque_scale": np.nan}, "torque_scale"),
        ("abc", [[1, 0, 0]], {}, "numeric"),
    ],
)
def test_bad_input_raises_a_clear_error(points, normals, kwargs, match) -> None:
    kwargs = {"torque_scale": 1.0, **kwargs}
    with pytest.raises(InvalidInputError, match=match):
        contact_wrenches(points, normals, **kwargs)
