"""End-to-end benchmark (``grasp bench baseline``): the GGP planner against a sampling
hand planner, time to the first validated grasp.

On every ``objects/*.stl`` (or ``--objects``), in one run, interleaved per object so
that the machine's load falls on both alike:

- the GGP planner: :func:`planner.plan.plan_grasp` with the defaults of ``grasp plan``
  (the function the CLI calls), ``--budget`` seconds; it returns once one grasp is
  validated, so its time to first is the call's wall time (loading included);
- the baseline: :func:`planner.baseline_hand.plan_baseline` (random approach along
  the surface normals, random pre-shapes, the same closing, collision limits and
  squeeze test), once per seed, each with the same budget; it keeps sampling until
  the budget is spent, every validated grasp stamped from the call's start.

Printed (and written to ``--out``, atomically, after every object, so a long run
leaves its figures so far; ``complete`` says whether every object ran), as JSON:

- per object: each planner's time to first validated grasp [s] (``null``: none in
  the budget), validated grasps per minute of the budget, and the baseline's median
  over its seeds and share of seeds with a grasp;
- ``summary``: per planner the median over objects of the time to first (a run
  without a grasp counts as infinitely late; a median that is one is ``null``), the
  median of the grasps per minute and the share of objects (baseline: of runs) with a
  validated grasp; ``ratio_time_to_first`` = baseline median / GGP median, and
  ``ratio_censored_at_budget`` with every run without a grasp counted at the budget
  (a lower bound of the ratio when only the baseline's median is censored);
- ``targets``: issue 14's target: the GGP's first validated grasp at least 10x sooner
  (median) with a success share at least as high, and ``met``;
- ``machine``: CPUs, versions, ``uptime`` and ``os.getloadavg()`` at the start, per
  object and at the end (the machine may be shared: the ratio is the figure).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from planner import outfile
from planner.bench import positive_float, positive_int
from planner.exceptions import InvalidInputError

ROOT = Path(__file__).resolve().parents[2]
OBJECTS = ROOT / "objects"
#: Issue 14's target: the GGP's median time to first validated grasp this many times
#: shorter than the baseline's.
TARGET_RATIO = 10.0


def _uptime() -> str | None:
    """The ``uptime`` command's line (None where there is none)."""
    exe = shutil.which("uptime")
    if exe is None:
        return None
    try:
        done = subprocess.run([exe], capture_output=True, text=True, timeout=5, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() or None


def _load() -> list[float]:
    return [round(v, 2) for v in os.getloadavg()]


def object_paths(names: list[str] | None) -> list[Path]:
    """``objects/*.stl`` (sorted), or the given names (a stem of ``objects/`` or a path)."""
    if not names:
        return sorted(OBJECTS.glob("*.stl"))
    out = []
    for name in names:
        path = Path(name)
        if not path.is_file():
            path = OBJECTS / f"{name}.stl"
        if not path.is_file():
            valid = ", ".join(p.stem for p in sorted(OBJECTS.glob("*.stl")))
            raise InvalidInputError(f"unknown object {name!r}; valid names: {valid} or a file")
        out.append(path)
    return out


def _median(values: list[float]) -> float:
    """Median with ``inf`` for runs without a grasp (``nan`` for no values)."""
    return float(np.median(values)) if values else float("nan")


def _finite(value: float) -> float | None:
    return value if np.isfinite(value) else None


def run_ggp(path: Path, budget_s: float) -> dict[str, Any]:
    """``grasp plan``'s default path on one object (``plan_grasp`` with its defaults)."""
    from planner.plan import plan_grasp

    start = time.perf_counter()
    plan = plan_grasp(str(path), budget_s=budget_s)
    wall = time.perf_counter() - start
    ok = plan.get("status") == "ok"
    grasps = plan.get("grasps")
    count = len(grasps) if isinstance(grasps, list) and ok else int(ok)
    return {
        "status": plan.get("status"),
        "prototype": plan.get("prototype"),
        "time_to_first_s": wall if ok else None,
        "validated": count,
        "per_min": 60.0 * count / budget_s,
        "wall_s": wall,
        "timings_s": plan.get("timings_s", {}),
        "reasons": [str(r)[:300] for r in plan.get("reasons", [])][:3],
    }


def run_baseline(path: Path, budget_s: float, seed: int) -> dict[str, Any]:
    """One seed of the baseline on one object."""
    from planner.baseline_hand import plan_baseline

    res = plan_baseline(path, budget_s=budget_s, seed=seed)
    return {
        "seed": seed,
        "time_to_first_s": res.first_time_s,
        "validated": len(res.grasps),
        "per_min": res.per_minute(),
        "grasp_times_s": [round(g.time_s, 3) for g in res.grasps],
        "samples": res.samples,
        "squeeze_tests": res.squeeze_tests,
        "rejected": dict(res.rejected),
        "setup_s": res.setup_s,
        "elapsed_s": res.elapsed_s,
        "reasons": list(res.reasons),
    }


def bench_object(path: Path, budget_s: float, seeds: list[int]) -> dict[str, Any]:
    """Both planners on one object, the GGP first, then each seed of the baseline."""
    load = _load()
    ggp = run_ggp(path, budget_s)
    runs = [run_baseline(path, budget_s, s) for s in seeds]
    firsts = [r["time_to_first_s"] if r["time_to_first_s"] is not None else np.inf for r in runs]
    return {
        "object": path.stem,
        "load_average_at_start": load,
        "ggp": ggp,
        "baseline": {
            "runs": runs,
            "median_time_to_first_s": _finite(_median(firsts)),
            "median_per_min": _median([r["per_min"] for r in runs]),
            "success_share": float(np.mean([r["validated"] > 0 for r in runs])),
        },
    }


def summarize(objects: list[dict[str, Any]], budget_s: float) -> dict[str, Any]:
    """The medians over objects, the success shares, the ratio and the target."""

    def first(value: float | None, censor: float) -> float:
        return censor if value is None else float(value)

    g_first = [first(o["ggp"]["time_to_first_s"], np.inf) for o in objects]
    b_first = [
        _median([first(r["time_to_first_s"], np.inf) for r in o["baseline"]["runs"]])
        for o in objects
    ]
    g_med, b_med = _median(g_first), _median(b_first)
    g_cens = _median([min(v, budget_s) for v in g_first])
    b_cens = _median(
        [_median([first(r["time_to_first_s"], budget_s) for r in o["baseline"]["runs"]])
         for o in objects]
    )  # fmt: skip
    runs = [r for o in objects for r in o["baseline"]["runs"]]
    g_share = float(np.mean([o["ggp"]["status"] == "ok" for o in objects])) if objects else 0.0
    b_share = float(np.mean([r["validated"] > 0 for r in runs])) if runs else 0.0
    ratio = b_med / g_med if np.isfinite(b_med) and np.isfinite(g_med) and g_med > 0 else None
    ratio_cens = b_cens / g_cens if g_cens > 0 else None
    return {
        "ggp": {
            "median_time_to_first_s": _finite(g_med),
            "median_per_min": _median([o["ggp"]["per_min"] for o in objects]),
            "success_share": g_share,
        },
        "baseline": {
            "median_time_to_first_s": _finite(b_med),
            "median_per_min": _median([o["baseline"]["median_per_min"] for o in objects]),
            "success_share": b_share,
            "objects_with_a_grasp_share": float(
                np.mean([o["baseline"]["success_share"] > 0 for o in objects])
            )
            if objects
            else 0.0,
        },
        "ratio_time_to_first": ratio,
        "ratio_censored_at_budget": ratio_cens,
        "ggp_sooner_on_objects": sum(1 for g, b in zip(g_first, b_first, strict=True) if g < b),
        "objects": len(objects),
    }


def _targets(summary: dict[str, Any]) -> dict[str, Any]:
    ratio = summary["ratio_time_to_first"]
    if ratio is None and summary["baseline"]["median_time_to_first_s"] is None:
        ratio = summary["ratio_censored_at_budget"]  # a lower bound
    sooner = ratio is not None and ratio >= TARGET_RATIO
    share = summary["ggp"]["success_share"] >= summary["baseline"]["success_share"]
    return {
        "ggp_first_grasp_10x_sooner": sooner,
        "ratio": ratio,
        "ggp_success_share_at_least_baselines": share,
        "met": bool(sooner and share),
    }


def _machine() -> dict[str, Any]:
    import mujoco

    return {
        "cpus": len(os.sched_getaffinity(0)),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "mujoco": mujoco.__version__,
        "uptime_at_start": _uptime(),
        "load_average_at_start": _load(),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="grasp bench baseline", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("--objects", nargs="+", default=None, help="names in objects/ or files")
    parser.add_argument(
        "--budget", type=positive_float, default=60.0, help="seconds per planner run (60)"
    )
    parser.add_argument("--seeds", type=positive_int, default=3, help="baseline seeds 0..N-1 (3)")
    parser.add_argument("--out", default=None, help="also write the JSON here (atomically)")
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    args = parser.parse_args(argv)
    if args.out is not None:
        outfile.check_file(args.out)  # before the benchmark's minutes, not after
    paths = object_paths(args.objects)
    # Imports out of the timed runs (MuJoCo, mink, SciPy: both planners use them).
    import planner.baseline_hand  # noqa: F401
    import planner.hand.squeeze  # noqa: F401
    import planner.plan  # noqa: F401
    import planner.synthesis  # noqa: F401

    start = time.perf_counter()
    seeds = list(range(args.seeds))
    result: dict[str, Any] = {
        "benchmark": "baseline",
        "complete": False,
        "budget_s": args.budget,
        "seeds": seeds,
        "ggp": "planner.plan.plan_grasp with grasp plan's defaults (prototype auto)",
        "baseline": "planner.baseline_hand.plan_baseline (BaselineConfig defaults)",
        "machine": _machine(),
        "objects": [],
    }
    for path in paths:
        entry = bench_object(path, args.budget, seeds)
        result["objects"].append(entry)
        result["summary"] = summarize(result["objects"], args.budget)
        result["targets"] = _targets(result["summary"])
        if not args.quiet:
            b = entry["baseline"]
            print(
                f"grasp bench baseline: {path.stem}: ggp {entry['ggp']['time_to_first_s']} s, "
                f"baseline median {b['median_time_to_first_s']} s "
                f"({b['success_share']:.2f} of seeds), load {_load()}",
                file=sys.stderr,
                flush=True,
            )
        if args.out is not None and path != paths[-1]:
            _write(result, args.out, start)
    result["complete"] = True
    text = _write(result, args.out, start)
    print(text)
    return 0


def _write(result: dict[str, Any], out: str | None, start: float) -> str:
    """The JSON text, with the load and wall time so far; written to ``out`` if given."""
    from planner.pipeline.jsonio import jsonable as _jsonable

    result["machine"]["uptime_at_end"] = _uptime()
    result["machine"]["load_average_at_end"] = _load()
    result["benchmark_wall_s"] = time.perf_counter() - start
    text = json.dumps(_jsonable(result), indent=2, allow_nan=False)
    if out is not None:
        outfile.write_text(text + "\n", out)
    return text
