"""Ship the convex decompositions of the bundled objects with the package.

Writes `planner/data/coacd/<key>.npz` for every non-convex mesh in `objects/` (the
parts `planner.hand.decompose.convex_decomposition` makes with its default parameters,
keyed by the mesh as `grasp plan` loads it), so a fresh machine's first plan of a
bundled object reads them instead of running CoACD. Stale entries (no bundled object
has that key any more) are removed. The CoACD runs have no time limit (the shipped
parts are CoACD's, never a timed-out component's hull); a component that still falls
back to its hull (CoACD crashed) is printed. Run it after editing an object, changing
the decomposition's parameters or upgrading CoACD:

    .venv/bin/python scripts/make_coacd_cache.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from planner.hand.decompose import BUNDLED_CACHE, convex_decomposition
from planner.mesh import load_mesh

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    BUNDLED_CACHE.mkdir(parents=True, exist_ok=True)
    keep = set()
    for path in sorted((ROOT / "objects").glob("*.stl")):
        mesh = load_mesh(path)
        t = time.perf_counter()
        parts = convex_decomposition(
            mesh.vertices,
            mesh.faces,
            cache_dir=BUNDLED_CACHE,
            part_timeout_s=None,
            total_timeout_s=None,
        )
        if parts.convex_input:
            print(f"{path.name}: convex, nothing to ship")
            continue
        keep.add(f"{parts.key}.npz")
        how = "kept" if parts.from_cache else f"made in {time.perf_counter() - t:.1f} s"
        methods = ", ".join(c.method for c in parts.components)
        print(f"{path.name}: {len(parts.parts)} parts ({methods}), {how}")
        for c in parts.components:
            if c.method == "hull_fallback":
                print(f"  hull fallback: {c.reason}")
    for stale in BUNDLED_CACHE.glob("*.npz"):
        if stale.name not in keep:
            stale.unlink()
            print(f"removed stale {stale.name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
