"""Figure: the best match of a prototype on a 3-D object, with its contact regions.

Runs the contact synthesis (paper sections 10-11) of the ``barrel7`` prototype on an
object, then draws the object with the independent contact region of every contact at
a threshold (exact clipped polygons, one colour per contact) and the chosen contacts
with their normals. Writes ``docs/regions_<object>.png``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from planner.grasp_prototype import load_prototype
from planner.mesh import load_mesh
from planner.regions import contact_regions
from planner.synthesis import synthesize_contacts


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("mesh", nargs="?", default="objects/toy_plane.stl")
    parser.add_argument("--prototype", default="barrel7")
    parser.add_argument("--friction", type=float, default=0.5, help="mu of the new contacts")
    parser.add_argument("--fraction", type=float, default=0.25, help="threshold / Q_proto")
    parser.add_argument("--out", default="docs")
    args = parser.parse_args()
    mesh = load_mesh(args.mesh)
    proto = load_prototype(args.prototype)
    friction = (args.friction, 6) if args.friction > 0 else None
    result = synthesize_contacts(mesh, proto, friction=friction)
    best = result.best
    ggp = proto.generalize()
    regions = contact_regions(
        mesh,
        ggp,
        best.orientation.rotation,
        torque_scale=proto.torque_scale,
        threshold=args.fraction * ggp.quality,
        friction=friction,
    )
    fig = plt.figure(figsize=(11, 5.2))
    colours = plt.get_cmap("tab10").colors
    for k, (elev, azim) in enumerate([(30, -60), (-35, 120)]):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        tri = mesh.vertices[mesh.faces]
        light = np.array([0.4, -0.5, 0.8]) / np.linalg.norm([0.4, -0.5, 0.8])
        shade = 0.55 + 0.4 * np.clip(mesh.face_normals @ light, 0, 1)
        base = np.column_stack([shade, shade, 1.02 * shade, np.full(len(shade), 0.45)])
        ax.add_collection3d(Poly3DCollection(tri, facecolors=np.clip(base, 0, 1), edgecolor="none"))
        for i, region in enumerate(regions.regions):
            t, _ = region.triangles()
            if len(t):
                ax.add_collection3d(
                    Poly3DCollection(t, facecolor=colours[i % 10], edgecolor="none", alpha=0.9)
                )
        p, n = best.points, best.normals
        ax.quiver(*p.T, *(-0.02 * n).T, color="k", linewidth=1.2)
        ax.scatter(*p.T, color=[colours[i % 10] for i in range(len(p))], s=40, edgecolor="k")
        for i, q in enumerate(p):
            ax.text(*(q + 0.012 * n[i]), str(i), fontsize=9)
        lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
        ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), zlim=(lo[2], hi[2]))
        ax.set_box_aspect(hi - lo, zoom=0.95)
        ax.view_init(elev, azim)
        ax.set_axis_off()
    areas = ", ".join(f"{1e4 * a:.1f}" for a in regions.areas)
    fig.suptitle(
        f"{Path(args.mesh).stem}: prototype {args.prototype} (Q_proto {ggp.quality:.3f}), "
        f"contacts mu={args.friction}: bound {best.lower_bound:.3f}, Q {best.quality:.3f}\n"
        f"regions at {args.fraction:.0%} of Q_proto, areas [cm^2]: {areas}",
        fontsize=10,
    )
    fig.tight_layout()
    out = Path(args.out) / f"regions_{Path(args.mesh).stem}.png"
    fig.savefig(out, dpi=110)
    print(out)


if __name__ == "__main__":
    main()
