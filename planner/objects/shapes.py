"""The procedural test objects (metres) and the catalogue written to ``objects/``.

Every builder returns a closed, outward-wound ``trimesh.Trimesh`` in its own natural
frame (not yet moved to the centre of mass; ``as_object`` / ``mesh_from_arrays``
does that).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import trimesh
from numpy.typing import ArrayLike

from planner.exceptions import InvalidInputError
from planner.objects.geometry import (
    difference,
    ellipse_rings,
    grid_box,
    loft,
    outward,
    revolve,
    split_quads_convex,
    subdivide,
    union,
)

# --------------------------------------------------------------------------- objects


def barrel(
    a: float = 0.04,
    b: float = 0.028,
    height: float = 0.12,
    taper: float = 0.8,
    segments: int = 24,
    rings: int = 8,
) -> trimesh.Trimesh:
    """The 3D prototype object: a faceted elliptic barrel, axis z, centred at the origin.

    The cross-section at height ``z`` is the ellipse with semi-axes ``s(z) a`` (x) and
    ``s(z) b`` (y), ``s(z) = 1 - (1 - taper) (2 z / height)^2`` (1 at mid-height,
    ``taper`` at the flat caps ``z = +-height/2``). It is sampled at ``rings + 1``
    heights (``rings`` bands; ``rings`` even puts a ring at mid-height) and at
    ``segments`` angles ``2 pi k / segments`` (point 0 on the x semi-axis). Convex.
    Faces: ``2 * segments * (rings + 1)``.
    """
    if segments < 3 or rings < 1 or not 0.0 < taper <= 1.0:
        raise InvalidInputError("barrel needs segments >= 3, rings >= 1, 0 < taper <= 1")
    z = np.linspace(-0.5 * height, 0.5 * height, rings + 1)
    s = 1.0 - (1.0 - taper) * (2.0 * z / height) ** 2
    centres = np.stack([np.zeros_like(z), np.zeros_like(z), z], axis=1)
    ring_pts = ellipse_rings(centres, a * s, b * s, segments)
    return loft(ring_pts, [0.0, 0.0, z[0]], [0.0, 0.0, z[-1]])


def box(extents: ArrayLike = (0.10, 0.06, 0.04), k: int = 7) -> trimesh.Trimesh:
    """Box centred at the origin, each of its 12 triangles split into ``k * k``."""
    return subdivide(trimesh.creation.box(extents=np.asarray(extents, dtype=np.float64)), k)


def rounded_box(
    extents: ArrayLike = (0.10, 0.06, 0.04), radius: float = 0.01, arc_segments: int = 6
) -> trimesh.Trimesh:
    """Box with edges and corners rounded to ``radius``: the points of the box within
    ``radius`` of the inner box ``half_extents - radius`` (a Minkowski sum).

    Built from a grid on the box surface pushed onto the rounded surface; each
    90-degree arc has ``arc_segments`` segments.
    """
    half = 0.5 * np.asarray(extents, dtype=np.float64)
    inner = half - radius
    if np.any(inner <= 0):
        raise InvalidInputError("radius must be smaller than half of every extent")
    n_half = max(1, arc_segments // 2)
    zone = radius * np.tan(0.25 * np.pi * np.arange(n_half + 1) / n_half)
    coords = []
    for h_in in inner:
        flat = np.linspace(-h_in, h_in, max(2, int(np.ceil(2 * h_in / 0.01)) + 1))
        coords.append(np.concatenate([-(h_in + zone[::-1]), flat[1:-1], h_in + zone]))
    q, quads = grid_box(*coords)
    c = np.clip(q, -inner, inner)
    d = q - c
    p = c + radius * d / np.linalg.norm(d, axis=1, keepdims=True)
    return outward(p, split_quads_convex(p, quads))


def ellipsoid(semi_axes: ArrayLike = (0.06, 0.04, 0.03), subdivisions: int = 3) -> trimesh.Trimesh:
    """Ellipsoid centred at the origin: an icosphere (20 * 4**subdivisions faces) scaled."""
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    return outward(np.asarray(sphere.vertices) * np.asarray(semi_axes), np.asarray(sphere.faces))


def cylinder(radius: float = 0.03, height: float = 0.12, segments: int = 128) -> trimesh.Trimesh:
    """Circular cylinder (a regular ``segments``-gon prism), axis z, centred at the origin.

    A surface of revolution: no frictionless grasp of it is force closure.
    """
    h = 0.5 * height
    return revolve([(0.0, -h), (radius, -h), (radius, h), (0.0, h)], segments)


def torus(
    major_radius: float = 0.04, minor_radius: float = 0.015, major: int = 48, minor: int = 24
) -> trimesh.Trimesh:
    """Torus about z centred at the origin (``major * minor * 2`` faces)."""
    return trimesh.creation.torus(
        major_radius, minor_radius, major_sections=major, minor_sections=minor
    )


def bottle(segments: int = 48) -> trimesh.Trimesh:
    """A closed bottle, 20.7 cm tall: body radius 3.5 cm, shoulder, neck radius 1.35 cm, lip."""
    r_body, fillet, r_neck = 0.035, 0.006, 0.0135
    t = np.linspace(0.0, 0.5 * np.pi, 5)
    bottom = np.stack([r_body - fillet + fillet * np.sin(t), fillet - fillet * np.cos(t)], 1)
    u = np.linspace(0.0, 1.0, 10)
    shoulder = np.stack(
        [r_neck + (r_body - r_neck) * 0.5 * (1 + np.cos(np.pi * u)), 0.13 + 0.045 * u], 1
    )
    profile = np.vstack(
        [
            [[0.0, 0.0]],
            bottom,
            shoulder,
            [[r_neck, 0.195], [0.0165, 0.196], [0.0165, 0.204], [0.0145, 0.207], [0.0, 0.207]],
        ]
    )
    return revolve(profile, segments)


def mug(segments: int = 64) -> trimesh.Trimesh:
    """A mug: cup of radius 4 cm, height 10 cm, wall 4 mm, bottom 6 mm, with a ring
    handle (torus section, tube radius 6.5 mm) on the +x side. Not convex."""
    radius, height, wall, floor = 0.04, 0.10, 0.004, 0.006
    profile = [
        (0.0, 0.0),
        (radius - 0.003, 0.0),
        (radius, 0.003),
        (radius, height),
        (radius - wall, height),
        (radius - wall, floor),
        (0.0, floor),
    ]
    cup = revolve(profile, segments)
    handle = trimesh.creation.torus(0.026, 0.0065, major_sections=48, minor_sections=16)
    handle.apply_transform(trimesh.transformations.rotation_matrix(0.5 * np.pi, [1, 0, 0]))
    handle.apply_translation([radius + 0.002, 0.0, 0.5 * height])
    cavity = revolve(
        [
            (0.0, floor),
            (radius - wall, floor),
            (radius - wall, height + 0.01),
            (0.0, height + 0.01),
        ],
        segments,
    )
    return difference(union(cup, handle), cavity)


def l_bracket(k: int = 2) -> trimesh.Trimesh:
    """An L-bracket: legs 8 cm and 6 cm, 4 cm wide, 5 mm thick, one 8 mm hole in each.
    Not convex (one concave edge); faces split ``k * k``."""
    base = trimesh.creation.box(extents=(0.08, 0.04, 0.005))
    base.apply_translation([0.04, 0.0, 0.0025])
    upright = trimesh.creation.box(extents=(0.005, 0.04, 0.06))
    upright.apply_translation([0.0025, 0.0, 0.03])
    hole_z = trimesh.creation.cylinder(radius=0.004, height=0.02, sections=24)
    hole_z.apply_translation([0.05, 0.0, 0.0])
    hole_x = trimesh.creation.cylinder(radius=0.004, height=0.02, sections=24)
    hole_x.apply_transform(trimesh.transformations.rotation_matrix(0.5 * np.pi, [0, 1, 0]))
    hole_x.apply_translation([0.0, 0.0, 0.04])
    return subdivide(difference(union(base, upright), hole_z, hole_x), k)


def hammer(segments: int = 32) -> trimesh.Trimesh:
    """A hammer-like tool, 24.5 cm: an elliptic handle (3.2 x 2.2 cm, tapering) along z
    and a head (8 x 2.6 x 3 cm box with a cylindrical striking face) on top."""
    z = np.linspace(0.0, 0.225, 6)
    s = 1.0 - 0.15 * (z / 0.225)
    centres = np.stack([np.zeros_like(z), np.zeros_like(z), z], axis=1)
    handle = loft(ellipse_rings(centres, 0.016 * s, 0.011 * s, segments), [0, 0, 0], [0, 0, z[-1]])
    head = trimesh.creation.box(extents=(0.08, 0.026, 0.03))
    head.apply_translation([-0.01, 0.0, 0.23])
    face = trimesh.creation.cylinder(radius=0.015, height=0.03, sections=segments)
    face.apply_transform(trimesh.transformations.rotation_matrix(0.5 * np.pi, [0, 1, 0]))
    face.apply_translation([0.04, 0.0, 0.23])
    return subdivide(union(handle, head, face), 2)


def convex_polyhedron(seed: int = 7, n_points: int = 24, k: int = 4) -> trimesh.Trimesh:
    """An irregular convex polyhedron about 7 x 8 x 6 cm: the hull of ``n_points``
    seeded random points near an ellipsoid; faces split ``k * k``."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n_points, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    pts = d * np.array([0.05, 0.04, 0.035]) * rng.uniform(0.85, 1.0, size=(n_points, 1))
    hull = trimesh.convex.convex_hull(pts)
    return subdivide(outward(np.asarray(hull.vertices), np.asarray(hull.faces)), k)


def toy_plane(segments: int = 32) -> trimesh.Trimesh:
    """A toy plane as in the paper's Fig. 6, 20 cm long along x (nose at -x), z up.

    Fuselage: a body of revolution, radius 1.75 cm (3.5 cm diameter), an elliptic nose
    and a tail cone rising to the fin. Wings: tapered, swept, NACA-0012-like sections,
    span 18 cm, chord 5.5 -> 3 cm, with dihedral, low on the fuselage. Tailplane:
    span 7 cm; fin: 4.5 cm tall. One closed mesh (boolean union).
    """
    length, radius = 0.2, 0.0175
    x0, x_nose_end, x_tail_start = -0.5 * length, -0.06, 0.03
    phi = np.linspace(0.0, 0.5 * np.pi, 10)[1:]
    x_nose = x_nose_end - (x_nose_end - x0) * np.cos(phi)
    r_nose = radius * np.sin(phi)
    x_mid = np.linspace(x_nose_end, x_tail_start, 6)[1:]
    u = np.linspace(0.0, 1.0, 11)[1:]
    x_tail = x_tail_start + (0.5 * length - x_tail_start) * u
    r_tail = 0.004 + (radius - 0.004) * 0.5 * (1.0 + np.cos(np.pi * u))
    xs = np.concatenate([x_nose, x_mid, x_tail])
    rs = np.concatenate([r_nose, np.full(len(x_mid), radius), r_tail])
    zc = np.where(
        xs > x_tail_start, 0.009 * ((xs - x_tail_start) / (0.5 * length - x_tail_start)) ** 2, 0.0
    )
    centres = np.stack([xs, np.zeros_like(xs), zc], axis=1)
    fuselage = loft(ellipse_rings(centres, rs, rs, segments, axis=0), [x0, 0, 0], centres[-1])

    wing = _lifting_surface(
        span=0.09, root=(-0.035, 0.055, -0.007), tip=(-0.012, 0.03, 0.0), axis=1
    )
    tailplane = _lifting_surface(
        span=0.035, root=(0.068, 0.03, 0.008), tip=(0.082, 0.018, 0.009), axis=1
    )
    fin = _lifting_surface(
        span=0.045, root=(0.056, 0.042, 0.006), tip=(0.082, 0.02, 0.0), axis=2, one_sided=True
    )
    return union(fuselage, wing, tailplane, fin)


def _lifting_surface(
    span: float,
    root: tuple[float, float, float],
    tip: tuple[float, float, float],
    axis: int,
    one_sided: bool = False,
    n_chord: int = 10,
) -> trimesh.Trimesh:
    """A tapered wing-like loft of symmetric 12 % airfoil sections.

    ``root`` and ``tip`` are (leading-edge x, chord, offset) [m]; the span runs along
    ``axis`` (1: y, mirrored to both sides unless ``one_sided``; 2: z, upward from the
    root offset) and the section thickness along the remaining axis.
    """
    xc = 0.5 * (1.0 - np.cos(np.linspace(0.0, np.pi, n_chord + 1)))  # 0 (LE) .. 1 (TE)
    half = 0.6 * (
        0.2969 * np.sqrt(xc) - 0.126 * xc - 0.3516 * xc**2 + 0.2843 * xc**3 - 0.1036 * xc**4
    )
    section = np.concatenate(
        [np.stack([xc, half], 1)[:-1], np.stack([xc[::-1], -half[::-1]], 1)[:-1]]
    )  # (2 n_chord, 2) closed loop, LE at index 0, TE at index n_chord
    thick_axis = 2 if axis == 1 else 1
    stations = [(0.0, root), (span, tip)] if one_sided else [(-span, tip), (0.0, root), (span, tip)]
    rings = []
    for pos, (le, chord, offset) in stations:
        ring = np.zeros((len(section), 3))
        ring[:, 0] = le + chord * section[:, 0]
        ring[:, thick_axis] = chord * section[:, 1]
        ring[:, axis] = pos
        ring[:, 2] += offset
        rings.append(ring)
    rings_arr = np.asarray(rings)
    return loft(rings_arr, rings_arr[0].mean(axis=0), rings_arr[-1].mean(axis=0))


# --------------------------------------------------------------------------- catalogue


@dataclass(frozen=True)
class ObjectSpec:
    """One object of ``objects/``.

    Attributes:
        name: File stem (``objects/<name>.stl``).
        description: What it is, for ``objects/README.md``.
        build: Builder returning the closed mesh [m].
    """

    name: str
    description: str
    build: Callable[[], trimesh.Trimesh]


CATALOGUE: tuple[ObjectSpec, ...] = (
    ObjectSpec("toy_plane", "toy plane (paper Fig. 6): fuselage, wings, tailplane, fin", toy_plane),
    ObjectSpec(
        "prototype_barrel",
        "THE 3D prototype: elliptic barrel 4.0 x 2.8 cm semi-axes, 0.8x at the caps, 12 cm",
        barrel,
    ),
    ObjectSpec("box", "box 10 x 6 x 4 cm", box),
    ObjectSpec("rounded_box", "box 10 x 6 x 4 cm with 1 cm rounded edges", rounded_box),
    ObjectSpec("ellipsoid", "ellipsoid, semi-axes 6 x 4 x 3 cm", ellipsoid),
    ObjectSpec("mug", "mug with a ring handle (hollow cup)", mug),
    ObjectSpec("bottle", "closed bottle: body, shoulder, neck, lip", bottle),
    ObjectSpec("l_bracket", "L-bracket with a hole in each leg", l_bracket),
    ObjectSpec("hammer", "hammer-like tool: elliptic handle and head", hammer),
    ObjectSpec("torus", "torus, radii 4 cm and 1.5 cm", torus),
    ObjectSpec(
        "convex_polyhedron",
        "irregular convex polyhedron (hull of 24 seeded points)",
        convex_polyhedron,
    ),
    ObjectSpec(
        "cylinder",
        "circular cylinder r 3 cm, h 12 cm (surface of revolution: no frictionless closure)",
        cylinder,
    ),
)
"""The objects written to ``objects/`` by ``scripts/make_objects.py``, in table order."""
