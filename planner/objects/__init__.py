"""Procedural test objects (metres), and uniform subdivision for scaling benchmarks.

Every builder returns a closed, outward-wound ``trimesh.Trimesh`` in its own natural
frame (not yet moved to the centre of mass; ``planner.mesh.mesh_from_arrays`` does
that). ``CATALOGUE`` lists the objects written to ``objects/`` by
``scripts/make_objects.py``; ``as_object(barrel())`` gives the validated prototype
object. ``densify(mesh, n)`` gives a version with about ``n`` faces, same shape.
"""

from planner.objects.geometry import (
    as_object,
    densify,
    difference,
    ellipse_rings,
    loft,
    revolve,
    subdivide,
    union,
)
from planner.objects.shapes import (
    CATALOGUE,
    ObjectSpec,
    barrel,
    bottle,
    box,
    convex_polyhedron,
    cylinder,
    ellipsoid,
    hammer,
    l_bracket,
    mug,
    rounded_box,
    torus,
    toy_plane,
)

__all__ = [
    "CATALOGUE",
    "ObjectSpec",
    "as_object",
    "barrel",
    "bottle",
    "box",
    "convex_polyhedron",
    "cylinder",
    "densify",
    "difference",
    "ellipse_rings",
    "ellipsoid",
    "hammer",
    "l_bracket",
    "loft",
    "mug",
    "revolve",
    "rounded_box",
    "subdivide",
    "torus",
    "toy_plane",
    "union",
]
