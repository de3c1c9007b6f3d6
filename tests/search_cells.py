"""Shared set-up of the search's cell-bound tests (test_search_cellbound,
test_search_certificate, test_search): a prototype's evaluator on a mesh, rotations
sampled in a cell, and the exhaustive finer search a certificate must never be beaten
by."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from planner.boundary import FACE, boundary_surface
from planner.grasp_prototype import load_prototype
from planner.search import OrientationEvaluator
from planner.selection import subsample
from planner.so3 import initial_cells
from planner.wrench import contact_wrenches


def setup(name, mesh, keep=None, friction=(0.5, 6)):
    """(prototype, GGP, surface, evaluator at threshold 0) of prototype ``name`` on
    ``mesh``; ``keep``: only these candidate kinds."""
    proto = load_prototype(name)
    ggp = proto.generalize()
    surface = boundary_surface(mesh, torque_scale=proto.torque_scale, friction=friction)
    if keep is not None:
        surface = subsample(surface, np.flatnonzero(np.isin(surface.kind, keep)))
    return proto, ggp, surface, OrientationEvaluator(ggp, surface, 0.0, mesh.face_areas)


def cell_rotations(rng, centre, radius, n):
    """``n`` rotations within ``radius`` of ``centre`` (a third of them at ``radius``),
    and ``centre`` first."""
    axes = rng.normal(size=(n, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angle = rng.uniform(0, radius, n)
    angle[: n // 3] = radius
    return [centre] + [
        centre @ Rotation.from_rotvec(a * t).as_matrix() for a, t in zip(axes, angle, strict=True)
    ]


def exhaustive_best(ggp, mesh, torque_scale, face_spacing, divisions, n_random):
    """The best objectives an exhaustive finer search finds: a grid of ``divisions``
    plus ``n_random`` random rotations on a surface sampled every ``face_spacing``;
    (their screened lower values, and the exact float64 max-min of the best five)."""
    fine = boundary_surface(mesh, torque_scale=torque_scale, face_spacing=face_spacing)
    ev = OrientationEvaluator(ggp, fine, 0.0, mesh.face_areas)
    rots = np.concatenate(
        [
            initial_cells(divisions).rotations(),
            Rotation.random(n_random, random_state=9).as_matrix(),
        ]
    )
    values = ev.evaluate(rots).lower
    exact = [
        float(ev.contact_values(r[None], exact=True)[0].max(axis=1).min())
        for r in rots[np.argsort(values)[-5:]]
    ]
    return values, exact


def face_piece_wrenches(mesh, surface, proto, rng, friction):
    """Wrenches of each face candidate at a random point of its face (else its own)."""
    pts = surface.points.copy()
    face = surface.kind == FACE
    tri = mesh.vertices[mesh.faces[surface.feature[face]]]
    a, b = rng.uniform(size=(2, tri.shape[0]))
    flip = a + b > 1
    a[flip], b[flip] = 1 - a[flip], 1 - b[flip]
    pts[face] = (
        tri[:, 0] + a[:, None] * (tri[:, 1] - tri[:, 0]) + b[:, None] * (tri[:, 2] - tri[:, 0])
    )
    return contact_wrenches(
        pts, surface.normals, torque_scale=proto.torque_scale, friction=friction
    )
