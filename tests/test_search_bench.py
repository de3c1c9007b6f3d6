"""``grasp bench search``'s whole-hand comparison on a small object: the certificate's
figures and its gap-versus-time curve are those of the search (not recomputed here
from the same formula: read from the search's own certificate and checked against an
independent recomputation of the best value)."""

from __future__ import annotations

import numpy as np

from planner.bench.search_hand import bench_prototype
from planner.grasp_prototype import load_prototype
from planner.mesh import load_mesh
from planner.search import contact_values64
from planner.synthesis import synthesize_contacts


def test_hand_bench_row_and_curve_on_the_box() -> None:
    mesh = load_mesh("objects/box.stl")
    row = bench_prototype(mesh, "barrel7", covering_deg=40.0)
    curve = row["gap_curve"]
    assert len(curve) >= 2  # the grid, then the refined answer
    assert all(b["seconds"] >= a["seconds"] for a, b in zip(curve, curve[1:], strict=False))
    assert all(b["cells"] >= a["cells"] for a, b in zip(curve, curve[1:], strict=False))
    cert = row["certificate"]
    assert curve[-1]["best"] == cert["best"] and curve[-1]["upper"] == cert["upper_bound"]
    assert all(p["upper"] >= p["best"] for p in curve)
    # The certificate's best is the max-min cq of the best orientation, recomputed.
    proto = load_prototype("barrel7")
    res = synthesize_contacts(mesh, proto, covering_deg=40.0)
    rot = res.best.orientation.rotation
    best = contact_values64(proto.generalize(), res.surface, rot).max(axis=0).min()
    assert np.isclose(best, cert["best"], atol=1e-12)
    assert 0.0 <= row["pruned_share"] <= 1.0 and row["search_s"] > 0
