"""Contact wrenches (paper section 3; design section 2).

A frictionless point contact at point ``p`` (object frame, origin at the centre of
mass) with outward unit normal ``n`` applies the unit force ``f = -n``; its wrench
is ``w = [f, lam * (p x f)]``. In the plane the torque is the scalar
``lam * (px*fy - py*fx)``, so a planar wrench has 3 numbers and a spatial one 6.

With Coulomb friction of coefficient ``mu`` the cone is linearized by ``m`` unit
edge forces ``f_k = normalize(-n + mu (cos a_k t1 + sin a_k t2))``,
``a_k = 2 pi k / m`` (in the plane, the two edges ``-n +- mu t``). Each edge is one
*primitive* wrench, so wrench sets have shape ``(contacts, primitives, dim)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner._validate import finite_array
from planner.exceptions import InvalidInputError

_MIN_NORMAL = 1e-12


@dataclass(frozen=True)
class Friction:
    """Linearized Coulomb friction cone.

    Attributes:
        mu: Friction coefficient (>= 0).
        edges: Number of cone edges; exactly 2 in the plane, at least 3 in space.
    """

    mu: float
    edges: int

    def __post_init__(self) -> None:
        if not np.isfinite(self.mu) or self.mu < 0:
            raise InvalidInputError(
                f"friction coefficient mu must be finite and >= 0, got {self.mu}"
            )
        if int(self.edges) != self.edges or self.edges < 2:
            raise InvalidInputError(
                f"friction cone edges must be an integer >= 2, got {self.edges}"
            )


FrictionLike = Friction | tuple[float, int] | None


def as_friction(friction: FrictionLike) -> Friction | None:
    """Accept ``None``, a ``(mu, edges)`` tuple or a :class:`Friction`."""
    if friction is None or isinstance(friction, Friction):
        return friction
    try:
        mu, edges = friction
    except (TypeError, ValueError):
        raise InvalidInputError(
            f"friction must be None, a (mu, edges) tuple or a Friction, got {friction!r}"
        ) from None
    if isinstance(edges, float) and not float(edges).is_integer():
        raise InvalidInputError(f"friction cone edges must be an integer, got {edges}")
    return Friction(float(mu), int(edges))


def wrench_dim(space_dim: int) -> int:
    """Wrench-space dimension for a 2-D (3) or 3-D (6) object."""
    if space_dim == 2:
        return 3
    if space_dim == 3:
        return 6
    raise InvalidInputError(f"objects are 2-D or 3-D, got dimension {space_dim}")


def unit_normals(normals: ArrayLike, name: str = "normals") -> NDArray[np.float64]:
    """Normalize an ``(n, dim)`` array of normals, rejecting zero vectors."""
    arr = finite_array(normals, name, ndim=2)
    norm = np.linalg.norm(arr, axis=1)
    bad = np.flatnonzero(norm < _MIN_NORMAL)
    if bad.size:
        raise InvalidInputError(f"{name} has zero-length vectors at rows {bad.tolist()[:10]}")
    return arr / norm[:, None]


def tangent_frames(normals: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Two unit tangents ``t1, t2`` per unit normal, ``(t1, t2, n)`` right-handed."""
    helper = np.zeros_like(normals)
    use_x = np.abs(normals[:, 0]) < 0.9
    helper[use_x, 0] = 1.0
    helper[~use_x, 1] = 1.0
    t1 = helper - np.sum(helper * normals, axis=1, keepdims=True) * normals
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(normals, t1)
    return t1, t2


def cone_forces(normals: NDArray[np.float64], friction: Friction | None) -> NDArray[np.float64]:
    """Unit primitive forces ``(n, k, dim)`` for unit ``normals`` ``(n, dim)``."""
    n, dim = normals.shape
    if friction is None:
        return -normals[:, None, :]
    if dim == 2:
        if friction.edges != 2:
            raise InvalidInputError(
                f"a planar friction cone has exactly 2 edges, got {friction.edges}"
            )
        tangent = np.stack([-normals[:, 1], normals[:, 0]], axis=1)
        forces = -normals[:, None, :] + friction.mu * np.stack([tangent, -tangent], axis=1)
    else:
        if friction.edges < 3:
            raise InvalidInputError(
                f"a spatial friction cone needs at least 3 edges, got {friction.edges}"
            )
        t1, t2 = tangent_frames(normals)
        angles = 2.0 * np.pi * np.arange(friction.edges) / friction.edges
        tang = (
            np.cos(angles)[None, :, None] * t1[:, None, :]
            + np.sin(angles)[None, :, None] * t2[:, None, :]
        )
        forces = -normals[:, None, :] + friction.mu * tang
    return forces / np.linalg.norm(forces, axis=2, keepdims=True)


def wrenches_from_forces(
    points: NDArray[np.float64], forces: NDArray[np.float64], torque_scale: float
) -> NDArray[np.float64]:
    """Wrenches ``[f, lam * (p x f)]`` for points ``(n, dim)`` and forces ``(n, k, dim)``."""
    p = points[:, None, :]
    if points.shape[1] == 2:
        torque = (p[..., 0] * forces[..., 1] - p[..., 1] * forces[..., 0])[..., None]
    else:
        torque = np.cross(np.broadcast_to(p, forces.shape), forces)
    return np.concatenate([forces, torque_scale * torque], axis=-1)


def contact_wrenches(
    points: ArrayLike,
    normals: ArrayLike,
    *,
    torque_scale: float,
    friction: FrictionLike = None,
) -> NDArray[np.float64]:
    """Unit contact wrenches of point contacts.

    Args:
        points: Contact points ``(c, 2)`` or ``(c, 3)`` in the object frame [m], origin
            at the centre of mass.
        normals: Outward surface normals at the points, same shape (normalized here).
        torque_scale: The paper's ``lam`` [1/m]: torque-to-force conversion factor.
        friction: ``None`` for frictionless contacts (the paper's model), or
            ``(mu, edges)`` / :class:`Friction` for a linearized Coulomb cone.

    Returns:
        Wrenches ``(c, k, d)``: ``k = 1`` frictionless, ``k = edges`` with friction;
        ``d = 3`` in the plane, ``6`` in space.
    """
    pts = finite_array(points, "points", ndim=2)
    nrm = unit_normals(normals)
    if pts.shape != nrm.shape:
        raise InvalidInputError(
            f"points {pts.shape} and normals {nrm.shape} must have the same shape"
        )
    wrench_dim(pts.shape[1])
    lam = float(torque_scale)
    if not np.isfinite(lam) or lam <= 0:
        raise InvalidInputError(f"torque_scale must be finite and > 0, got {torque_scale}")
    return wrenches_from_forces(pts, cone_forces(nrm, as_friction(friction)), lam)


def rotation_block(rotation: ArrayLike) -> NDArray[np.float64]:
    """Wrench-space map ``B`` of an object rotation ``R`` about its centre of mass.

    Space: ``B = blockdiag(R, R)`` (6x6). Plane: ``R`` is 2x2, the force rotates and the
    scalar torque is unchanged (3x3). Rotating the object maps ``w`` to ``B w``.
    """
    r = finite_array(rotation, "rotation", ndim=2)
    if r.shape == (2, 2):
        b = np.eye(3)
        b[:2, :2] = r
        return b
    if r.shape == (3, 3):
        b = np.zeros((6, 6))
        b[:3, :3] = r
        b[3:, 3:] = r
        return b
    raise InvalidInputError(f"rotation must be 2x2 or 3x3, got {r.shape}")


def as_wrench_set(wrenches: ArrayLike, name: str = "wrenches") -> NDArray[np.float64]:
    """Return wrenches as ``(c, k, d)``; ``(c, d)`` means one primitive per contact."""
    arr = finite_array(wrenches, name, ndim=(2, 3))
    if arr.ndim == 2:
        arr = arr[:, None, :]
    if arr.shape[0] == 0 or arr.shape[1] == 0:
        raise InvalidInputError(f"{name} is empty: shape {arr.shape}")
    if arr.shape[2] < 2:
        raise InvalidInputError(f"{name} must have wrench dimension >= 2, got {arr.shape[2]}")
    return arr
