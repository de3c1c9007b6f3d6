"""The answer's float64 recomputation without the dense product
(:func:`planner.search.best64.best_per_contact`) against the dense float64 values."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from planner.boundary import boundary_surface
from planner.grasp_prototype import load_prototype
from planner.mesh import load_mesh, mesh_from_arrays
from planner.search import candidate_at, contact_values64
from planner.search.best64 import best_per_contact
from planner.wrench import rotation_block


def _meshes():
    cyl = trimesh.creation.cylinder(radius=0.03, height=0.09, sections=12)
    cyl.apply_transform(trimesh.transformations.rotation_matrix(0.4, [1, 0, 0]))
    return {
        "cylinder": mesh_from_arrays(cyl.vertices, cyl.faces),
        "box": load_mesh("objects/box.stl"),
    }


@pytest.mark.parametrize("name", ["precision3", "barrel7", "power7f"])
@pytest.mark.parametrize("friction", [None, (0.5, 6)])
def test_best_per_contact_is_the_dense_argmax(name, friction):
    """Rows (first index of the maximum) and values equal the dense ones bit for bit,
    also with ties: the box's symmetric candidates tie exactly."""
    proto = load_prototype(name)
    ggp = proto.generalize()
    rng = np.random.default_rng(3)
    for mesh in _meshes().values():
        surface = boundary_surface(mesh, torque_scale=proto.torque_scale, friction=friction)
        rots = [np.eye(3), *Rotation.random(2, random_state=int(rng.integers(1 << 30))).as_matrix()]
        for rot in rots:
            dense = contact_values64(ggp, surface, rot)
            rows, cq = best_per_contact(
                ggp.slots, surface.wrenches @ rotation_block(rot).T, ggp.n_contacts
            )
            np.testing.assert_array_equal(rows, dense.argmax(axis=0))
            np.testing.assert_array_equal(cq, dense.max(axis=0))
            cand = candidate_at(ggp, surface, rot, 0.0)
            assert cand.objective == float(dense.max(axis=0).min())


def test_best_per_contact_a_wrong_bound_would_fail():
    """The oracle can fail: with the candidate order reversed (the best bounds last) and
    stopping after the first chunk, the answer differs from the dense one."""
    import planner.search.best64 as b64

    proto = load_prototype("power7f")
    ggp = proto.generalize()
    surface = boundary_surface(
        _meshes()["cylinder"], torque_scale=proto.torque_scale, friction=(0.5, 6)
    )
    w = surface.wrenches @ rotation_block(np.eye(3)).T
    dense = contact_values64(ggp, surface, np.eye(3))
    size, ng = ggp.slots.size, ggp.slots.n_groups
    qs = np.flatnonzero(ggp.slots.group_contact == 0)
    full = np.ascontiguousarray(ggp.slots.rows.reshape(size, ng, -1)[:, qs]).reshape(-1, 6)
    worst = np.argsort(dense[:, 0], kind="stable")[: b64.CHUNK]
    v = b64._values(full, qs.size, w[worst])
    assert v.max() < dense[:, 0].max()
