"""Colours for the viewer: a heat-map colour scale and distinct per-contact colours.

Pure numpy (no viser): the scene module turns per-face values (e.g. the maximum
contact quality ``cq_i`` on each face, :attr:`planner.regions.ContactRegion.face_quality`)
into vertex colours of an unshared-vertex copy of the mesh, so each face shows its
own value exactly.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.exceptions import InvalidInputError

#: Control points of the heat map (a viridis-like scale), 0 -> low, 1 -> high, RGB 0-255.
HEAT_STOPS: NDArray[np.float64] = np.array(
    [
        [68, 1, 84],
        [59, 82, 139],
        [33, 145, 140],
        [94, 201, 98],
        [253, 231, 37],
    ],
    dtype=np.float64,
)
#: Colour of faces below the heat map's lower end (no quality, e.g. ``cq_i <= 0``).
BELOW_COLOR: tuple[int, int, int] = (150, 150, 155)
#: Distinct contact colours (RGB 0-255), cycled for more than ten contacts.
CONTACT_COLORS: tuple[tuple[int, int, int], ...] = (
    (230, 25, 75),
    (60, 180, 75),
    (0, 130, 200),
    (245, 130, 48),
    (145, 30, 180),
    (70, 240, 240),
    (240, 50, 230),
    (210, 245, 60),
    (0, 128, 128),
    (170, 110, 40),
)


def contact_color(i: int) -> tuple[int, int, int]:
    """The colour of contact ``i`` (distinct for the first ten, then cycled)."""
    if i < 0:
        raise InvalidInputError(f"contact index must be >= 0, got {i}")
    return CONTACT_COLORS[i % len(CONTACT_COLORS)]


def heat_colors(
    values: ArrayLike, vmin: float = 0.0, vmax: float | None = None
) -> NDArray[np.uint8]:
    """RGB colours ``(n, 3)`` uint8 of ``values`` ``(n,)`` on the heat scale.

    ``vmin`` maps to the low end and ``vmax`` (default: the largest finite value) to
    the high end; values below ``vmin`` or not finite get :data:`BELOW_COLOR`.
    """
    v = np.asarray(values, dtype=np.float64).ravel()
    finite = np.isfinite(v)
    if vmax is None:
        vmax = float(v[finite].max()) if finite.any() else vmin + 1.0
    if not np.isfinite(vmin) or not np.isfinite(vmax):
        raise InvalidInputError(f"vmin and vmax must be finite, got {vmin}, {vmax}")
    span = vmax - vmin if vmax > vmin else 1.0
    t = np.clip((np.where(finite, v, vmin) - vmin) / span, 0.0, 1.0)
    x = t * (len(HEAT_STOPS) - 1)
    lo = np.minimum(np.floor(x).astype(np.int64), len(HEAT_STOPS) - 2)
    frac = (x - lo)[:, None]
    rgb = HEAT_STOPS[lo] * (1.0 - frac) + HEAT_STOPS[lo + 1] * frac
    out = np.rint(rgb).astype(np.uint8)
    out[~finite | (v < vmin)] = BELOW_COLOR
    return out


def unshared_face_colors(
    vertices: ArrayLike, faces: ArrayLike, face_rgb: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.uint8]]:
    """Vertex colours from per-face colours: every face gets its own three vertices.

    Args:
        vertices: ``(V, 3)`` mesh vertices.
        faces: ``(F, 3)`` vertex indices.
        face_rgb: ``(F, 3)`` colours, 0-255.

    Returns:
        ``(3F, 3)`` vertices, ``(F, 3)`` faces ``[[0, 1, 2], [3, 4, 5], ...]`` and
        ``(3F, 3)`` uint8 vertex colours (face ``f``'s colour on its three corners).
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    c = np.asarray(face_rgb)
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3:
        raise InvalidInputError(f"need vertices (V, 3) and faces (F, 3), got {v.shape}, {f.shape}")
    if c.shape != (f.shape[0], 3):
        raise InvalidInputError(f"face_rgb must be ({f.shape[0]}, 3), got {c.shape}")
    out_v = v[f.ravel()]
    out_f = np.arange(3 * f.shape[0], dtype=np.int64).reshape(-1, 3)
    return out_v, out_f, np.repeat(c.astype(np.uint8), 3, axis=0)
