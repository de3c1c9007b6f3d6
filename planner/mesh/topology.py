"""Topological repairs on triangle index arrays: winding, holes, orientation, parts.

Pure functions on ``(V, 3)`` float vertices and ``(F, 3)`` int faces; they return new
arrays and counts, and the caller (``planner.mesh.repair``) records what changed.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components

Vertices = NDArray[np.float64]
Faces = NDArray[np.int64]


def directed_edges(f: Faces) -> NDArray[np.int64]:
    """(3F, 2) the edges of every face in winding order; row ``3 i + k`` is face ``i``'s."""
    return f[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)


def edge_keys(edges: NDArray[np.int64], directed: bool = False) -> NDArray[np.int64]:
    """(E,) one int64 per edge (E, 2): ``a * n + b``, with ``a < b`` unless ``directed``."""
    n = int(edges.max()) + 1 if len(edges) else 1
    a, b = (edges.T if directed else np.sort(edges, axis=1).T).astype(np.int64)
    return a * n + b


def edge_report(f: Faces) -> tuple[int, int, int]:
    """Counts of boundary (1 face), non-manifold (3+ faces) and misoriented edges.

    An edge is misoriented when two faces traverse it in the same direction.
    """
    directed = directed_edges(f)
    _, counts = np.unique(edge_keys(directed), return_counts=True)
    _, dir_counts = np.unique(edge_keys(directed, directed=True), return_counts=True)
    return (
        int(np.count_nonzero(counts == 1)),
        int(np.count_nonzero(counts > 2)),
        int(np.count_nonzero(dir_counts > 1)),
    )


def components_from_pairs(pairs: NDArray[np.int64], n: int) -> tuple[int, NDArray[np.int64]]:
    """Connected components of the graph on ``n`` nodes with edges ``pairs`` (P, 2)."""
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    n_parts, labels = connected_components(graph, directed=False)
    return int(n_parts), labels.astype(np.int64)


def vertex_components(f: Faces, n_vertices: int) -> tuple[int, NDArray[np.int64]]:
    """Parts connected through shared vertices: count and (V,) part label per vertex."""
    return components_from_pairs(np.concatenate([f[:, [0, 1]], f[:, [1, 2]]]), n_vertices)


def fix_winding(f: Faces) -> tuple[Faces, int]:
    """Flip faces so that neighbours traverse their shared edge in opposite directions.

    Breadth-first over the faces of each edge-connected part (through edges with
    exactly two faces), keeping the majority orientation of the part. Returns the new
    faces and the number flipped. A non-orientable part keeps some misoriented edges.
    """
    n_f = len(f)
    directed = directed_edges(f)
    key = edge_keys(directed)
    order = np.argsort(key, kind="stable")
    k = key[order]
    start = np.flatnonzero(np.r_[True, k[1:] != k[:-1]])
    count = np.diff(np.r_[start, len(k)])
    first, second = order[start[count == 2]], order[start[count == 2] + 1]
    same = np.all(directed[first] == directed[second], axis=1)
    if not np.any(same):
        return f, 0
    pairs = np.stack([first // 3, second // 3], axis=1)
    n_parts, labels = components_from_pairs(pairs, n_f)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n_f, n_f)).tocsr()
    lookup = np.sort(pairs, axis=1) @ np.array([n_f, 1])
    by_key = np.argsort(lookup)
    flip = np.zeros(n_f, dtype=bool)
    for part in range(n_parts):
        root = int(np.argmax(labels == part))
        nodes, pred = breadth_first_order(graph, root, directed=False, return_predecessors=True)
        child = nodes[1:].astype(np.int64)  # scipy gives int32: keys below overflow it
        parent = pred[child].astype(np.int64)
        tree_key = np.minimum(child, parent) * n_f + np.maximum(child, parent)
        relation = same[by_key[np.searchsorted(lookup, tree_key, sorter=by_key)]]
        for node, up, rel in zip(child.tolist(), parent.tolist(), relation.tolist(), strict=True):
            flip[node] = flip[up] ^ rel
        if 2 * np.count_nonzero(flip[nodes]) > len(nodes):
            flip[nodes] = ~flip[nodes]
    fixed = f.copy()
    fixed[flip] = fixed[flip][:, ::-1]
    return fixed, int(np.count_nonzero(flip))


def fill_holes(v: Vertices, f: Faces, max_edges: int) -> tuple[Vertices, Faces, int]:
    """Close boundary loops of at most ``max_edges`` edges (needs a consistent winding).

    A triangular hole gets one face; larger loops a fan around a new vertex at the
    loop's centroid. The boundary edges are split into loops by walking them (at a
    vertex where two holes touch, its outgoing edges are taken in turn: every edge ends
    in exactly one loop). Returns the new vertices, faces and the number of holes filled.
    """
    directed = directed_edges(f)
    _, inverse, counts = np.unique(edge_keys(directed), return_inverse=True, return_counts=True)
    boundary = directed[counts[inverse.ravel()] == 1]
    if len(boundary) == 0:
        return v, f, 0
    out: dict[int, list[int]] = {}
    for a, b in boundary.tolist():
        out.setdefault(a, []).append(b)
    new_v: list[NDArray[np.float64]] = []
    new_f: list[list[int]] = []
    n_filled = 0
    for begin in list(out):
        while out.get(begin):
            loop = [begin]
            while True:
                ends = out.get(loop[-1])
                if not ends:  # an inconsistent boundary: this path is no loop
                    loop = []
                    break
                step = ends.pop()
                if step == begin:
                    break
                loop.append(step)
            for simple in _simple_cycles(loop):
                if not 3 <= len(simple) <= max_edges:
                    continue
                # The hole's faces run the loop backwards (b, a) across each edge a->b.
                if len(simple) == 3:
                    new_f.append([simple[0], simple[2], simple[1]])
                else:
                    centre = len(v) + len(new_v)
                    new_v.append(v[simple].mean(axis=0))
                    k = len(simple)
                    new_f.extend([simple[(i + 1) % k], simple[i], centre] for i in range(k))
                n_filled += 1
    if not n_filled:
        return v, f, 0
    if new_v:
        v = np.vstack([v, np.asarray(new_v)])
    return v, np.vstack([f, np.asarray(new_f, dtype=np.int64)]), n_filled


def _simple_cycles(loop: list[int]) -> list[list[int]]:
    """A closed walk (``loop[-1] -> loop[0]`` closes it) split into cycles that visit
    no vertex twice (a walk through a vertex where two holes touch is a figure eight:
    one fan around both would give the fan's edge at that vertex four faces)."""
    cycles: list[list[int]] = []
    stack: list[int] = []
    where: dict[int, int] = {}
    for x in [*loop, loop[0]] if loop else []:
        if x in where:
            start = where[x]
            cycle = stack[start:]
            for y in cycle:
                del where[y]
            del stack[start:]
            cycles.append(cycle)
        where[x] = len(stack)
        stack.append(x)
    return cycles


def orient_outward(v: Vertices, f: Faces) -> tuple[Faces, int, int]:
    """Invert every vertex-connected part whose signed volume about its centroid is < 0.

    Returns the new faces, the number of parts inverted and the number of parts.
    """
    n_parts, labels = vertex_components(f, len(v))
    face_part = labels[f[:, 0]]
    tri = v[f]
    areas = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    weight = np.bincount(face_part, weights=areas, minlength=n_parts)
    centres = (
        np.stack(
            [
                np.bincount(face_part, weights=areas * c, minlength=n_parts)
                for c in tri.mean(axis=1).T
            ],
            axis=1,
        )
        / np.where(weight > 0, weight, 1.0)[:, None]  # a part with no faces: weight 0
    )
    rel = tri - centres[face_part][:, None, :]
    six_vol = np.einsum("ij,ij->i", rel[:, 0], np.cross(rel[:, 1], rel[:, 2]))
    part_vol = np.bincount(face_part, weights=six_vol, minlength=n_parts) / 6.0
    size = float(np.linalg.norm(np.ptp(v, axis=0)))
    inverted = part_vol < -1e-12 * size**3
    if not np.any(inverted):
        return f, 0, n_parts
    flip = inverted[face_part]
    f = f.copy()
    f[flip] = f[flip][:, ::-1]
    return f, int(np.count_nonzero(inverted)), n_parts


def split_nonmanifold(v: Vertices, f: Faces) -> tuple[Vertices, Faces, int]:
    """Give each sheet through a non-manifold edge or vertex its own copies of the vertices.

    Faces are grouped into sheets connected through edges with exactly two faces; a
    vertex used by several sheets is duplicated, once per sheet. Two closed boxes that
    share an edge become two closed boxes that touch. Returns the new vertices, faces
    and the number of vertices added.
    """
    n_f = len(f)
    directed = directed_edges(f)
    key = edge_keys(directed)
    order = np.argsort(key, kind="stable")
    k = key[order]
    start = np.flatnonzero(np.r_[True, k[1:] != k[:-1]])
    count = np.diff(np.r_[start, len(k)])
    if not np.any(count > 2):
        return v, f, 0
    first, second = order[start[count == 2]], order[start[count == 2] + 1]
    pairs = np.stack([first // 3, second // 3], axis=1)
    _, sheet = components_from_pairs(pairs, n_f) if len(pairs) else (n_f, np.arange(n_f))
    corner_sheet = np.repeat(sheet, 3)
    combo = f.ravel() * np.int64(n_f) + corner_sheet
    uniq, inverse = np.unique(combo, return_inverse=True)
    added = len(uniq) - len(np.unique(f))
    if added == 0:
        return v, f, 0
    return v[uniq // n_f], inverse.reshape(-1, 3).astype(np.int64), int(added)


def drop_fins(f: Faces) -> tuple[Faces, int]:
    """Remove both faces of every pair on the same three vertices with opposite winding
    (a zero-thickness fin, as quadric simplification leaves on closed meshes).

    Returns the faces kept and the number of faces removed.
    """
    s = np.sort(f, axis=1)
    _, inverse, counts = np.unique(s, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    paired = counts[inverse] == 2
    if not np.any(paired):
        return f, 0
    # Opposite winding: the cyclic order differs (an even permutation of sorted is the same).
    parity = _cyclic_parity(f)
    group_parity = np.zeros(len(counts), dtype=np.int64)
    np.add.at(group_parity, inverse[paired], parity[paired])
    fin = paired & (group_parity[inverse] == 1)  # one of each parity
    return f[~fin], int(np.count_nonzero(fin))


def _cyclic_parity(f: Faces) -> NDArray[np.int64]:
    """0 if the face's vertices are an even (cyclic) permutation of their sorted order, else 1."""
    a, b, c = f[:, 0], f[:, 1], f[:, 2]
    even = ((a < b) & (b < c)) | ((b < c) & (c < a)) | ((c < a) & (a < b))
    return (~even).astype(np.int64)


def is_closed(f: Faces) -> bool:
    """Every edge has exactly two faces, traversed in opposite directions."""
    return edge_report(f) == (0, 0, 0)


def part_volumes(v: Vertices, f: Faces) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """(F,) vertex-connected part of each face and (P,) signed volume [m^3] of each part."""
    n_parts, labels = vertex_components(f, len(v))
    face_part = labels[f[:, 0]]
    ref = v.mean(axis=0)
    tri = v[f] - ref
    six = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2]))
    return face_part, np.bincount(face_part, weights=six, minlength=n_parts) / 6.0
