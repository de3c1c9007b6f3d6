"""Planar benchmark: GGP synthesis (paper section 10) against a direct search.

For every test polygon in ``objects/planar`` this runs, in one process, the GGP
synthesis (three variants: region size with contacts at region centres, region size
with contacts at the best points, max-min contact quality) and the direct-search
baseline (random restarts plus compass search over orientation and contact positions,
the exact hull ``Q`` at every step; :mod:`planner.planar.baseline`). It reports the
time the baseline needs to reach each GGP result's exact ``Q`` (median over seeds; a
run that hits the time cap first counts as never) and the ratio baseline time / GGP
time (median of repeated runs; a lower bound, cap / GGP time, where the median
baseline run never got there), as one JSON object.

    .venv/bin/python scripts/benchmark_planar.py [--cap SECONDS] [--seeds N] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

from planner.planar.baseline import direct_search
from planner.planar.grasp_prototype import load_prototype
from planner.planar.polygon import load_polygon
from planner.planar.synthesis import synthesize

ROOT = Path(__file__).resolve().parents[1]
OBJECTS = ROOT / "objects" / "planar"
VARIANTS = (("region_size", "centre"), ("region_size", "best"), ("contact_quality", "best"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cap", type=float, default=10.0, help="baseline time cap per polygon [s]")
    parser.add_argument("--seeds", type=int, default=3, help="baseline runs per polygon")
    parser.add_argument("--repeats", type=int, default=5, help="GGP runs per polygon (median)")
    parser.add_argument("--out", type=Path, default=None, help="also write the JSON here")
    parser.add_argument(
        "--prototype", default="prototype_pentagon.json", help="prototype file in objects/planar"
    )
    args = parser.parse_args()
    proto = load_prototype(OBJECTS / args.prototype)
    targets = [load_polygon(p) for p in sorted(OBJECTS.glob("*.json")) if "prototype" not in p.name]
    synthesize(proto, targets[0], resolution=360)  # warm-up (imports, caches)
    rows = []
    ratios: dict[str, list[float]] = {f"{o}/{p}": [] for o, p in VARIANTS}
    not_reached: dict[str, int] = dict.fromkeys(ratios, 0)
    for target in targets:
        ggp = {}
        ggp_time: dict[str, float] = {}
        for objective, placement in VARIANTS:
            key = f"{objective}/{placement}"
            times = []
            for _ in range(args.repeats):  # deterministic: time it as a median of repeats
                g = synthesize(proto, target, objective=objective, placement=placement)
                times.append(g.time_s)
            ggp[key], ggp_time[key] = g, float(np.median(times))
        goal = max(g.quality for g in ggp.values())
        runs = [
            direct_search(
                proto.curve_of(target),
                proto.ggp.n_contacts,
                np.random.default_rng(seed),
                target=goal,
                time_cap_s=args.cap,
            )
            for seed in range(args.seeds)
        ]
        row: dict[str, object] = {
            "polygon": target.name,
            "baseline_best_quality": [b.quality for b in runs],
            "baseline_time_s": [b.time_s for b in runs],
            "baseline_evaluations": [b.evaluations for b in runs],
            "baseline_restarts": [b.restarts for b in runs],
        }
        for key, g in ggp.items():
            # median over seeds; a run that never reached the quality counts as infinite
            times = [b.time_to(g.quality) for b in runs]
            median = float(np.median([np.inf if t is None else t for t in times]))
            reached = median if np.isfinite(median) else None
            if reached is None:
                not_reached[key] += 1
                ratio = args.cap / ggp_time[key]  # a lower bound: the cap was hit first
            else:
                ratio = reached / ggp_time[key]
            ratios[key].append(ratio)
            row[key] = {
                "ggp_quality": g.quality,
                "ggp_bound": g.lower_bound,
                "ggp_time_s": ggp_time[key],
                "baseline_times_to_ggp_quality_s": times,
                "baseline_median_time_to_ggp_quality_s": reached,
                "ratio": ratio,
                "ratio_is_lower_bound": reached is None,
            }
        rows.append(row)
    summary = {
        key: {
            "median_ratio": float(np.median(r)),
            "geometric_mean_ratio": float(np.exp(np.mean(np.log(r)))),
            "min_ratio": float(np.min(r)),
            "polygons_baseline_never_reached": not_reached[key],
            "polygons": len(r),
        }
        for key, r in ratios.items()
    }
    result = {
        "benchmark": "planar GGP synthesis vs direct search",
        "prototype": args.prototype,
        "q_proto": proto.quality,
        "baseline_cap_s": args.cap,
        "baseline_seeds": args.seeds,
        "ggp_repeats": args.repeats,
        "machine": {
            "platform": platform.platform(),
            "cpus": os.cpu_count(),
            "processor": platform.processor(),
        },
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "summary": summary,
        "rows": rows,
    }
    text = json.dumps(result, indent=1)
    if args.out is not None:
        args.out.write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
