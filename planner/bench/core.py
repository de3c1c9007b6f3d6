"""Core benchmark: exact hull quality versus the GGP bound, and eq. 6 throughput.

Prints one JSON object with, for a 7-contact frictionless prototype in 6-D and a
7-contact prototype with 8-edge friction cones:

- the per-grasp time of the full hull quality ``Q`` (qhull, one grasp at a time) and
  of the GGP bound ``Q_min`` (eq. 6, batched), and their ratio;
- contact-quality evaluations per second (one candidate wrench at one contact) against
  a plain numpy matmul of the same shape in the same run, and their ratio.

Targets (issue 2): bound >= 100x faster than Q frictionless, >= 1000x with friction;
evaluation throughput >= 50% of the matmul's rate.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from planner.bench import positive_int
from planner.bench.timing import best_time
from planner.generalized_prototype import GeneralizedPrototype
from planner.quality import grasp_quality
from planner.wrench import contact_wrenches


def _ellipsoid_contacts(rng: np.random.Generator, n: int, axes: np.ndarray):
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    p = u * axes
    nrm = p / axes**2
    return p, nrm / np.linalg.norm(nrm, axis=1, keepdims=True)


def seven_contact_prototype(friction, seed: int = 0, tries: int = 4000):
    """The best of ``tries`` random 7-contact grasps of an ellipsoid (deterministic)."""
    rng = np.random.default_rng(seed)
    axes = np.array([0.05, 0.035, 0.025])
    lam = 1.0 / axes.max()
    best = None
    for _ in range(tries):
        p, n = _ellipsoid_contacts(rng, 7, axes)
        w = contact_wrenches(p, n, torque_scale=lam, friction=friction)
        q = grasp_quality(w)
        if q > 0 and (best is None or q > best[0]):
            best = (q, p, n)
    if best is None:
        raise RuntimeError("no force-closure 7-contact grasp found")
    return best[1], best[2], lam


def bench_bound(friction, n_grasps: int, n_hull: int, seed: int) -> dict[str, Any]:
    p, n, lam = seven_contact_prototype(
        friction, seed=seed, tries=4000 if friction is None else 300
    )
    ggp = GeneralizedPrototype.from_wrenches(
        contact_wrenches(p, n, torque_scale=lam, friction=friction)
    )
    rng = np.random.default_rng(seed + 1)
    grasps = np.stack(
        [
            contact_wrenches(
                p + 0.002 * rng.normal(size=p.shape),
                n + 0.05 * rng.normal(size=n.shape),
                torque_scale=lam,
                friction=friction,
            )
            for _ in range(n_grasps)
        ]
    )
    hull = grasps[:n_hull]
    # Interleave the two timings (best of 3 rounds each) so load changes hit both alike.
    t_hull = t_bound = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        exact = np.array([grasp_quality(w) for w in hull])
        t_hull = min(t_hull, (time.perf_counter() - t0) / n_hull)
        t_bound = min(t_bound, best_time(lambda: ggp.lower_bounds(grasps), repeats=1) / n_grasps)
    bounds = ggp.lower_bounds(hull)
    ok = bounds <= 0
    ok |= exact >= bounds - 1e-9
    return {
        "q_proto": ggp.quality,
        "facets": ggp.n_facets,
        "hull_q_per_grasp_s": t_hull,
        "bound_per_grasp_s": t_bound,
        "speedup": t_hull / t_bound,
        "grasps_bound": n_grasps,
        "grasps_hull": n_hull,
        "bound_sound_on_all": bool(np.all(ok)),
        "mean_bound_over_q": float(np.mean(bounds[exact > 0] / exact[exact > 0])),
    }


def bench_throughput(friction, rows: int, seed: int) -> dict[str, Any]:
    p, n, lam = seven_contact_prototype(
        friction, seed=seed, tries=4000 if friction is None else 300
    )
    ggp = GeneralizedPrototype.from_wrenches(
        contact_wrenches(p, n, torque_scale=lam, friction=friction)
    )
    rng = np.random.default_rng(seed + 2)
    cand = rng.normal(size=(rows, 6))
    rows_t = ggp.slots.rows
    cols = np.ascontiguousarray(rows_t.T)
    cand_t = np.ascontiguousarray(cand.T)
    t_eval = best_time(lambda: ggp.contact_qualities(cand))
    # The baseline is the faster of the two layouts of the same product.
    t_matmul = min(best_time(lambda: cand @ cols), best_time(lambda: rows_t @ cand_t))
    evals = rows * ggp.n_contacts
    return {
        "candidates": rows,
        "contacts": ggp.n_contacts,
        "matmul_shape": [rows, 6, int(cols.shape[1])],
        "evaluations_per_s": evals / t_eval,
        "matmul_equivalent_evaluations_per_s": evals / t_matmul,
        "ratio_to_matmul": t_matmul / t_eval,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="grasp bench core", description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--grasps", type=positive_int, default=20000, help="grasps in the batched bound"
    )
    parser.add_argument(
        "--rows", type=positive_int, default=200000, help="candidates in the throughput test"
    )
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    friction = (0.5, 8)
    # One BLAS thread for everything, baselines included: thin products gain nothing from
    # threads, and on a shared machine threads make timings erratic.
    limiter = threadpool_limits(1, user_api="blas")
    result: dict[str, Any] = {
        "benchmark": "core",
        "machine": {
            "cpus": _cpus(),
            "python": platform.python_version(),
            "numpy": np.__version__,
            "blas_threads": 1,
            "load_average_1min": os.getloadavg()[0],
        },
        "frictionless_7": bench_bound(None, args.grasps, 300, args.seed),
        "friction_7x8": bench_bound(friction, args.grasps, 30, args.seed),
        "throughput_frictionless": bench_throughput(None, args.rows, args.seed),
        "throughput_friction": bench_throughput(friction, max(1, args.rows // 8), args.seed),
    }
    result["targets"] = {
        "bound_100x_frictionless": result["frictionless_7"]["speedup"] >= 100,
        "bound_1000x_friction": result["friction_7x8"]["speedup"] >= 1000,
        "throughput_half_of_matmul": min(
            result["throughput_frictionless"]["ratio_to_matmul"],
            result["throughput_friction"]["ratio_to_matmul"],
        )
        >= 0.5,
    }
    limiter.unregister()
    print(json.dumps(result, indent=2))
    return 0


def _cpus() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
