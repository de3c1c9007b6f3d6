"""The whole-hand search comparison of ``grasp bench search`` (issue 14).

``power7f`` (12,474 facet slots), ``wrap35f``, ``precision3`` and ``barrel7``, each with
its own contact model, on ``objects/toy_plane.stl`` at 20 degrees, in one run: search
time (grid, branch and bound with the certificate's bounds, refinement), power7f's time over the
others', the certificate's ``gap / Q_proto`` and share of cells pruned, and its
gap-versus-time curve; and precision3 again with the pair-wise bound on every open
cell (``tight_certificate``: what the certificate costs and gives beyond the default
budget). The machine may be shared: compare the ratios, taken in the same run.
"""

from __future__ import annotations

import os
import sys
import time
from typing import Any

import numpy as np

from planner.grasp_prototype import load_prototype
from planner.mesh import ObjectMesh
from planner.synthesis import synthesize_contacts

#: The whole-hand comparison: prototypes on the toy plane at 20 degrees (issue 14).
HAND_PROTOTYPES = ("power7f", "wrap35f", "precision3", "barrel7")
HAND_COVERING_DEG = 20.0
#: Targets of the whole-hand comparison.
TARGET_POWER_S = 3.0
TARGET_POWER_RATIO = 1.5
TARGET_GAP_OVER_Q = 0.5
TARGET_PRUNED_SHARE = 0.5
#: The search's timed phases (``bnb`` includes the certificate's pair-wise bounds).
PHASES = ("grid", "bnb", "refine")
#: ``tight_certificate``: cells given the pair-wise bound (the 20-degree grid's 2048).
TIGHT_ROW_CELLS = 2048


def bench_prototype(
    mesh: ObjectMesh,
    name: str,
    covering_deg: float = HAND_COVERING_DEG,
    repeats: int = 1,
    tight_cells: int | None = None,
) -> dict[str, Any]:
    """One prototype's search on ``mesh`` with its own contact model (best of
    ``repeats``): search time (grid, branch and bound and certificate, refinement), CPU
    time, the certificate's figures and its gap-versus-time curve. ``tight_cells``:
    the certificate's budget of pair-wise bounds (``None``: the search's default)."""
    proto = load_prototype(name)
    runs, cpu = [], []
    for _ in range(repeats):
        c0 = time.process_time()
        runs.append(
            synthesize_contacts(
                mesh,
                proto,
                friction=proto.friction,
                covering_deg=covering_deg,
                tight_cells=tight_cells,
            )
        )
        cpu.append(time.process_time() - c0)
    search_s = [sum(r.timings_s[k] for k in PHASES) for r in runs]
    k = int(np.argmin(search_s))
    best = runs[k]
    cert = best.certificate
    return {
        "prototype": name,
        "facet_slots": int(proto.generalize().slots.rows.shape[0]),
        "friction": None if proto.friction is None else [proto.friction.mu, proto.friction.edges],
        "candidates": len(best.surface),
        "search_s": search_s[k],
        "search_s_every_run": search_s,
        "cpu_s_this_process": cpu[k],
        "timings_s": best.timings_s,
        "quality": best.best.quality,
        "lower_bound": best.best.lower_bound,
        "certificate": cert.summary(),
        "gap_over_q_proto": cert.gap_over_q_proto,
        "pruned_share": cert.pruned_share,
        "gap_curve": [
            {
                "seconds": t,
                "cells": n,
                "best": b,
                "upper": u,
                "gap_over_q_proto": (u - b) / cert.prototype_quality,
            }
            for t, n, b, u in cert.curve
        ],
        "load_average_after": os.getloadavg()[0],
    }


def bench_hand_prototypes(
    mesh: ObjectMesh,
    names: tuple[str, ...] = HAND_PROTOTYPES,
    repeats: int = 1,
    tight_cells: int = TIGHT_ROW_CELLS,
) -> dict[str, Any]:
    """The whole-hand comparison in one run: each prototype's search, and power7f's time
    against precision3's and barrel7's; then precision3 with ``tight_cells`` pair-wise
    bounds for its certificate (0: not run)."""
    rows = {name: bench_prototype(mesh, name, repeats=repeats) for name in names}
    tight = None
    if tight_cells > 0 and "precision3" in names:
        tight = bench_prototype(mesh, "precision3", tight_cells=tight_cells)
    power = rows.get("power7f")
    ratios = {}
    if power is not None:
        for other in ("precision3", "barrel7", "wrap35f"):
            if other in rows:
                ratios[f"power7f_over_{other}"] = power["search_s"] / rows[other]["search_s"]
    default = rows.get("precision3")
    return {
        "object": "objects/toy_plane.stl",
        "covering_deg": HAND_COVERING_DEG,
        "prototypes": rows,
        "tight_certificate": None
        if tight is None
        else {
            "prototype": "precision3",
            "tight_cells": tight_cells,
            "search_s": tight["search_s"],
            "timings_s": tight["timings_s"],
            "certificate": tight["certificate"],
            "gap_over_q_proto": tight["gap_over_q_proto"],
            "pruned_share": tight["pruned_share"],
            "gap_curve": tight["gap_curve"],
        },
        "search_time_ratios": ratios,
        "targets": {
            "power7f_at_most_3s": None
            if power is None
            else bool(power["search_s"] <= TARGET_POWER_S),
            "power7f_at_most_1_5x_precision3": (
                None
                if "power7f_over_precision3" not in ratios
                else bool(ratios["power7f_over_precision3"] <= TARGET_POWER_RATIO)
            ),
            "precision3_gap_at_most_half_q_proto": (
                None if default is None else bool(default["gap_over_q_proto"] <= TARGET_GAP_OVER_Q)
            ),
            "precision3_at_least_half_the_cells_pruned": (
                None if default is None else bool(default["pruned_share"] >= TARGET_PRUNED_SHARE)
            ),
        },
        "note": "search_s is grid + branch and bound (with the certificate's pair-wise "
        "bounds) + refinement (wall time); the machine is shared: compare the ratios, "
        "taken in the same run, and the load average",
    }


def print_curves(hand: dict[str, Any], stream: Any = sys.stderr) -> None:
    """The gap-versus-time curve of each prototype, as a small table."""
    rows = dict(hand["prototypes"])
    if hand.get("tight_certificate") is not None:
        rows["precision3, every open cell given the pair-wise bound"] = hand["tight_certificate"]
    for name, row in rows.items():
        print(
            f"gap vs time, {name} (Q_proto {row['certificate']['prototype_quality']:.4f}):",
            file=stream,
        )
        for p in row["gap_curve"]:
            print(
                f"  {p['seconds']:8.2f} s  {p['cells']:6d} cells  best {p['best']:+.4f}  "
                f"upper {p['upper']:+.4f}  gap/Q_proto {p['gap_over_q_proto']:.2f}",
                file=stream,
            )
