"""Search benchmark: 3-D contact synthesis (paper sections 10-11) against a direct search.

Prints one JSON object with:

- ``hand``: the whole-hand comparison (issue 14): ``power7f`` (12,474 facet slots),
  ``wrap35f``, ``precision3`` and ``barrel7``, each with its own contact model, on
  ``objects/toy_plane.stl`` at 20 degrees, in one run: search time (grid, branch and
  bound, refinement), power7f's time over the others', the certificate's
  ``gap / Q_proto`` and share of cells pruned, and its gap-versus-time curve (also
  printed as a table on standard error). ``--hand-only`` prints only this;
- ``headline``: :func:`planner.synthesis.synthesize_contacts` on ``objects/toy_plane.stl``
  with prototype ``barrel7`` (frictionless), covering radius 10 degrees: wall time per
  phase (``timings_s``; best of ``--repeats`` untraced runs, and every run's total), the
  2 s target as a boolean next to it, the exact ``Q`` found, the guaranteed bound, the
  certificate and the covering radius; peak memory of the call, measured twice: the
  ``tracemalloc`` peak (Python and numpy allocations; in a separate run, since tracing
  slows the search about 2.5x) and the ``ru_maxrss`` delta over the call (the process's
  resident high-water mark);
- ``scaling``: faces (about 1k, 10k, 100k: ``toy_plane(segments=8)`` uniformly
  subdivided) x grid covering radius (about 20, 10, 5 degrees); each cell runs in a fresh
  interpreter, so ``ru_maxrss`` is that cell's own (a ``tracemalloc`` peak too, from a
  second run, for cells predicted to take under 10 s); a cell predicted to take longer than
  ``--estimate-over`` seconds is *estimated*: its grid time is extrapolated from a
  measured, evenly strided subset of its orientations, its refinement taken from the
  measured coarser cell of the same mesh (the refinement does a fixed number of
  evaluations), and it is labelled ``"estimated": true``;
- ``baseline``: the direct search (:func:`planner.baseline.direct_search`, the exact hull
  ``Q`` at every step) on the toy plane and three more objects: its time to reach the
  exact ``Q`` of our result (median over seeds; a run that hits the cap counts as never,
  and the ratio is then a lower bound, cap / our time), and the ratio baseline time / our
  time (our time: the mean of one run before and one after the baseline's, interleaved);
  also the best ``Q`` the baseline finds within our time.

The machine may be shared: absolute times are context, ratios from the same run.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path
from typing import Any

import numpy as np

from planner import outfile
from planner.bench import positive_float, positive_int
from planner.bench.search_baseline import TARGET_RATIO, bench_ratio  # noqa: F401  (re-exported)
from planner.bench.search_hand import TIGHT_ROW_CELLS, bench_hand_prototypes, print_curves
from planner.boundary import boundary_surface
from planner.grasp_prototype import GraspPrototype, load_prototype
from planner.mesh import ObjectMesh, load_mesh
from planner.objects import as_object, densify, toy_plane
from planner.search import OrientationEvaluator
from planner.so3 import divisions_for_radius, initial_cells
from planner.synthesis import ContactSynthesis, synthesize_contacts

ROOT = Path(__file__).resolve().parents[2]
OBJECTS = ROOT / "objects"
#: Targets of issue 4.
TARGET_TIME_S = 2.0
TARGET_MEMORY_MB = 2048.0
#: Objects of the baseline comparison: the toy plane, three more (chosen before
#: measuring), and the prototype's own object (the most similar target there is).
RATIO_OBJECTS = ("toy_plane", "ellipsoid", "box", "hammer", "prototype_barrel")


def _maxrss_mb() -> float:
    """The process's resident high-water mark [MB] (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _grid_size(covering_deg: float) -> tuple[int, int]:
    """(divisions, cells) of the grid :func:`search_orientations` uses at ``covering_deg``."""
    d = divisions_for_radius(np.radians(covering_deg))
    d = 1 << int(np.ceil(np.log2(d)))
    return d, 4 * d**3


def _summary(result: ContactSynthesis) -> dict[str, Any]:
    cert = result.certificate
    best = result.best
    return {
        "quality": best.quality,
        "lower_bound": best.lower_bound,
        "prototype_quality": result.prototype_quality,
        "top_k_quality": [g.quality for g in result.grasps],
        "top_k_lower_bound": [g.lower_bound for g in result.grasps],
        "certificate": {
            "best": cert.best,
            "upper_bound": cert.upper_bound,
            "gap": cert.gap,
            "covering_radius_deg": cert.covering_radius_deg,
            "cells_evaluated": cert.cells_evaluated,
            "cells_pruned": cert.cells_pruned,
        },
    }


def traced_peak_mb(mesh: ObjectMesh, proto: GraspPrototype, covering_deg: float) -> float:
    """``tracemalloc`` peak [MB] of one :func:`synthesize_contacts` call."""
    tracemalloc.start()
    try:
        tracemalloc.reset_peak()
        synthesize_contacts(mesh, proto, covering_deg=covering_deg)
        return tracemalloc.get_traced_memory()[1] / 1e6
    finally:
        tracemalloc.stop()


def bench_headline(
    mesh: ObjectMesh,
    proto: GraspPrototype,
    covering_deg: float = 10.0,
    repeats: int = 3,
    *,
    warm_up: bool = True,
) -> dict[str, Any]:
    """Time (per phase) and memory of the search on one object."""
    if warm_up:  # imports and first-call caches out of the timed runs
        synthesize_contacts(mesh, proto, covering_deg=max(covering_deg, 30.0))
    runs: list[ContactSynthesis] = []
    rss: list[float] = []
    cpu: list[float] = []
    loads: list[float] = []
    for _ in range(repeats):
        before = _maxrss_mb()
        c0 = time.process_time()
        runs.append(synthesize_contacts(mesh, proto, covering_deg=covering_deg))
        cpu.append(time.process_time() - c0)
        rss.append(_maxrss_mb() - before)
        loads.append(os.getloadavg()[0])
    best = min(runs, key=lambda r: r.timings_s["total"])
    total = best.timings_s["total"]
    out: dict[str, Any] = {
        "object": Path(mesh.path).name if mesh.path else None,
        "faces": int(mesh.faces.shape[0]),
        "candidates": len(best.surface),
        "covering_deg_requested": covering_deg,
        "search_time_s": total,
        "meets_target_2s": bool(total <= TARGET_TIME_S),
        "timings_s": best.timings_s,
        "total_s_every_run": [r.timings_s["total"] for r in runs],
        "cpu_s_every_run": cpu,
        "load_average_every_run": loads,
        "time_note": (
            "wall times (the target is wall time); cpu_s is this process's CPU time "
            "(BLAS pinned to one thread), which other jobs on the 2 cores do not inflate"
        ),
        **_summary(best),
    }
    out["covering_radius_deg"] = out["certificate"]["covering_radius_deg"]
    out["memory"] = {
        "tracemalloc_peak_mb": traced_peak_mb(mesh, proto, covering_deg),
        "maxrss_delta_mb": max(rss),
        "maxrss_process_peak_mb": _maxrss_mb(),
        "method": (
            "tracemalloc_peak_mb: peak of traced allocations during one synthesize_contacts "
            "call (separate, traced run); maxrss_delta_mb: rise of ru_maxrss over an untraced "
            "call (the process high-water mark, so 0 when the call fits under an earlier peak)"
        ),
    }
    return out


def scaling_mesh(faces: int, base_segments: int = 8) -> ObjectMesh:
    """The toy plane ``toy_plane(base_segments)`` (about 1k faces) subdivided to ~``faces``."""
    return as_object(densify(toy_plane(segments=base_segments), faces), name=f"toy_plane~{faces}")


def run_cell(
    faces: int,
    covering_deg: float,
    *,
    prototype: str = "barrel7",
    base_segments: int = 8,
    estimate_subset: int | None = None,
    refine_s: float = 0.0,
    trace: bool = True,
) -> dict[str, Any]:
    """One cell of the scaling table, in this process.

    Args:
        faces: About how many faces.
        covering_deg: Requested covering radius [deg].
        prototype: Prototype name.
        base_segments: Resolution of the base toy plane.
        estimate_subset: ``None``: run the search. Otherwise estimate it: time the grid
            evaluation of this many evenly strided orientations of the grid and scale to
            all of it; add ``refine_s`` (measured on a coarser grid of the same mesh).
        refine_s: Refinement-plus-contacts time [s] added to an estimate.
        trace: Also measure the ``tracemalloc`` peak in a second run.
    """
    mesh = scaling_mesh(faces, base_segments)
    proto = load_prototype(prototype)
    _, cells = _grid_size(covering_deg)
    row: dict[str, Any] = {
        "faces": int(mesh.faces.shape[0]),
        "covering_deg_requested": covering_deg,
        "cells": cells,
    }
    if estimate_subset is None:
        row.update(_measured_cell(mesh, proto, covering_deg, trace))
    else:
        row.update(_estimated_cell(mesh, proto, covering_deg, estimate_subset, refine_s))
    return row


def _measured_cell(
    mesh: ObjectMesh, proto: GraspPrototype, covering_deg: float, trace: bool
) -> dict[str, Any]:
    """A scaling cell's search, run and measured."""
    before = _maxrss_mb()
    c0 = time.process_time()
    result = synthesize_contacts(mesh, proto, covering_deg=covering_deg)
    cpu = time.process_time() - c0
    after = _maxrss_mb()
    return {
        "estimated": False,
        "cpu_s": cpu,
        "candidates": len(result.surface),
        "covering_radius_deg": result.certificate.covering_radius_deg,
        "time_s": result.timings_s["total"],
        "timings_s": result.timings_s,
        "quality": result.best.quality,
        "lower_bound": result.best.lower_bound,
        "gap": result.certificate.gap,
        "maxrss_delta_mb": after - before,
        "maxrss_process_peak_mb": after,
        "tracemalloc_peak_mb": traced_peak_mb(mesh, proto, covering_deg) if trace else None,
    }


def _estimated_cell(
    mesh: ObjectMesh, proto: GraspPrototype, covering_deg: float, subset: int, refine_s: float
) -> dict[str, Any]:
    """A scaling cell estimated: the grid (all of its cells' arrays) built for real, a
    subset of it evaluated and scaled to all."""
    divisions, cells = _grid_size(covering_deg)
    before = _maxrss_mb()
    t0 = time.perf_counter()
    ggp = proto.generalize()
    surface = boundary_surface(mesh, torque_scale=proto.torque_scale)
    t_surface = time.perf_counter() - t0
    grid = initial_cells(divisions)
    rotations = grid.rotations()
    radius = float(grid.radius().max())
    ev = OrientationEvaluator(ggp, surface, 0.25 * ggp.quality, mesh.face_areas)
    n_sub = min(int(subset), cells)
    sub = rotations[:: max(1, cells // n_sub)][:n_sub]
    t0 = time.perf_counter()
    ev.evaluate(sub, radius=radius, area=False)
    t_sub = time.perf_counter() - t0
    after = _maxrss_mb()
    grid_s = t_sub * cells / sub.shape[0]
    # Arrays the full search keeps per cell beyond the grid built here: float64 lower,
    # upper, area (the batch parts and their concatenation) and the concatenated
    # rotations of the refinement's ranking.
    extra_mb = cells * (2 * 3 * 8 + 72) / 2**20
    return {
        "estimated": True,
        "estimate_method": (
            f"grid time of {sub.shape[0]} of {cells} orientations (evenly strided) scaled "
            "to all; refinement and contacts time of the measured coarser grid on this mesh; "
            "memory: ru_maxrss rise over building the whole grid and the subset evaluation, "
            "plus the per-cell arrays the full search also keeps"
        ),
        "candidates": len(surface),
        "covering_radius_deg": float(np.degrees(radius)),
        "time_s": t_surface + grid_s + refine_s,
        "timings_s": {
            "surface": t_surface,
            "grid": grid_s,
            "refine_and_contacts": refine_s,
            "grid_subset_measured": t_sub,
        },
        "maxrss_delta_mb": after - before + extra_mb,
        "maxrss_process_peak_mb": after + extra_mb,
        "tracemalloc_peak_mb": None,
    }


def _cell_in_subprocess(**kwargs: Any) -> dict[str, Any]:
    """:func:`run_cell` in a fresh interpreter (its own ``ru_maxrss``)."""
    code = (
        "import json, sys\n"
        "from planner.bench.search import run_cell\n"
        "print(json.dumps(run_cell(**json.loads(sys.argv[1]))))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code, json.dumps(kwargs)],
        capture_output=True,
        text=True,
        check=True,
        cwd=ROOT,
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


def bench_scaling(
    faces: tuple[int, ...] = (1000, 10000, 100000),
    covering_deg: tuple[float, ...] = (20.0, 10.0, 5.0),
    *,
    estimate_over_s: float = 90.0,
    estimate_subset: int = 4096,
    trace_under_s: float = 10.0,
    isolate: bool = True,
    base_segments: int = 8,
) -> dict[str, Any]:
    """The faces x covering-radius table (coarse grids first, to predict the fine ones)."""
    run = _cell_in_subprocess if isolate else run_cell
    rows: list[dict[str, Any]] = []
    measured: dict[tuple[int, float], dict[str, Any]] = {}
    for i, n in enumerate(faces):
        previous: dict[str, Any] | None = None  # the last measured cell of this mesh
        for deg in sorted(covering_deg, reverse=True):
            predicted = refine_s = None
            if previous is not None:  # same mesh, coarser grid: scale the grid time
                t = previous["timings_s"]
                refine_s = t["bnb"] + t["refine"] + t["contacts"]
                grid = t["grid"] * _grid_size(deg)[1] / previous["cells"]
                predicted = t["surface"] + grid + refine_s
            elif i and (faces[i - 1], deg) in measured:  # smaller mesh, same grid
                smaller = measured[(faces[i - 1], deg)]
                predicted = smaller["time_s"] * n / faces[i - 1]
            estimate = (
                previous is not None and predicted is not None and (predicted > estimate_over_s)
            )
            row = run(
                faces=n,
                covering_deg=deg,
                base_segments=base_segments,
                estimate_subset=estimate_subset if estimate else None,
                refine_s=refine_s or 0.0,
                trace=(predicted or 0.0) < trace_under_s,
            )
            row["predicted_time_s"] = predicted
            rows.append(row)
            if not row["estimated"]:
                previous = measured[(n, deg)] = row
    largest = max(r["faces"] for r in rows)
    at_largest = [r for r in rows if r["faces"] == largest]
    peak = max(
        max(r["maxrss_process_peak_mb"], r["tracemalloc_peak_mb"] or 0.0) for r in at_largest
    )
    return {
        "object": f"toy_plane(segments={base_segments}) uniformly subdivided (planner.objects)",
        "isolated_processes": isolate,
        "estimate_over_s": estimate_over_s,
        "rows": rows,
        "largest_faces": largest,
        "peak_memory_mb_at_largest": peak,
        "memory_under_2gb_at_largest": bool(peak < TARGET_MEMORY_MB),
        "memory_note": (
            "peak_memory_mb_at_largest is the largest of the whole process's ru_maxrss "
            "(interpreter, imports and mesh included) and the tracemalloc peak over that "
            "row's cells"
        ),
    }


def _legacy_sections(
    args: argparse.Namespace, plane: ObjectMesh, proto: GraspPrototype
) -> dict[str, Any]:
    """The barrel7 headline, the direct-search comparison and the scaling table."""
    out: dict[str, Any] = {"headline": bench_headline(plane, proto, args.covering, args.repeats)}
    ratios = []
    if not args.no_baseline:
        ratios = [
            bench_ratio(
                name,
                load_mesh(OBJECTS / f"{name}.stl"),
                proto,
                covering_deg=args.covering,
                cap_s=args.cap,
                seeds=args.seeds,
            )
            for name in RATIO_OBJECTS
        ]
        out["baseline"] = {
            "method": "planner.baseline.direct_search: random restarts + one-contact "
            "replacement local search over the boundary-surface candidates, exact hull Q "
            "every step",
            "objects": ratios,
            "min_ratio": min((r["ratio"] for r in ratios if r["ratio"] is not None), default=None),
            "objects_without_force_closure": [r["object"] for r in ratios if r["ratio"] is None],
        }
    if not args.no_scaling:
        out["scaling"] = bench_scaling(estimate_over_s=args.estimate_over)
    head = out["headline"]
    out["targets"] = {
        "search_at_most_2s": head["meets_target_2s"],
        "search_time_s": head["search_time_s"],
    }
    if ratios:
        out["targets"]["ratio_at_least_100x_all_objects"] = all(
            r["meets_target_100x"] for r in ratios
        )
        out["targets"]["min_ratio"] = out["baseline"]["min_ratio"]
    if "scaling" in out:
        out["targets"]["memory_under_2gb_at_100k"] = out["scaling"]["memory_under_2gb_at_largest"]
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="grasp bench search", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument(
        "--covering", type=positive_float, default=10.0, help="headline radius [deg]"
    )
    parser.add_argument("--repeats", type=positive_int, default=3, help="headline timed runs")
    parser.add_argument("--cap", type=positive_float, default=60.0, help="baseline time cap [s]")
    parser.add_argument("--seeds", type=positive_int, default=3, help="baseline runs per object")
    parser.add_argument(
        "--estimate-over",
        type=positive_float,
        default=90.0,
        help="estimate cells predicted over [s]",
    )
    parser.add_argument("--no-scaling", action="store_true", help="skip the scaling table")
    parser.add_argument(
        "--no-baseline", action="store_true", help="skip the direct-search comparison"
    )
    parser.add_argument(
        "--hand-only",
        action="store_true",
        help="only the whole-hand prototype comparison (power7f, wrap35f, precision3, barrel7)",
    )
    parser.add_argument(
        "--hand-repeats", type=positive_int, default=1, help="timed runs per hand prototype"
    )
    parser.add_argument(
        "--tight-cells",
        type=int,
        default=TIGHT_ROW_CELLS,
        help="precision3 again with this many pair-wise cell bounds (0: skip)",
    )
    parser.add_argument("--out", type=Path, default=None, help="also write the JSON here")
    args = parser.parse_args(argv)
    if args.out is not None:
        outfile.check_file(args.out)  # before the benchmark's minutes, not after
    proto = load_prototype("barrel7")
    start = time.perf_counter()
    result: dict[str, Any] = {
        "benchmark": "search",
        "machine": {
            "cpus": len(os.sched_getaffinity(0)),
            "load_average_at_start": os.getloadavg()[0],
            "python": platform.python_version(),
            "numpy": np.__version__,
        },
        "prototype": "barrel7 (7 frictionless contacts) for the headline, baseline and "
        "scaling; each hand prototype with its own contact model in 'hand'",
    }
    plane = load_mesh(OBJECTS / "toy_plane.stl")
    # The whole-hand comparison first: its figures are the ones issue 14 asks for.
    result["hand"] = bench_hand_prototypes(
        plane, repeats=args.hand_repeats, tight_cells=args.tight_cells
    )
    print_curves(result["hand"])
    if not args.hand_only:
        result.update(_legacy_sections(args, plane, proto))
    result["machine"]["load_average_at_end"] = os.getloadavg()[0]
    result["benchmark_wall_s"] = time.perf_counter() - start
    text = json.dumps(result, indent=2)
    print(text)
    if args.out is not None:
        outfile.write_text(text + "\n", args.out)
    return 0
