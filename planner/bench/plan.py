"""Plan benchmark (``grasp bench plan``): validated grasps per second over the object set.

Runs :func:`planner.plan.plan_grasp` on every ``objects/*.stl`` (or ``--objects``) with
one prototype and prints one JSON object:

- ``validated_per_s``: plans with status "ok" divided by the total wall time;
  ``plans_per_s`` counts every finished plan (ok or no_grasp);
- ``stage_s`` / ``stage_share``: time summed over the objects per stage (load, search,
  placement, squeeze) and each stage's share of the total, so the bottleneck is read
  off one run; the machine may be shared, shares are the figure, seconds the context;
- ``squeeze_steps_per_s``: simulation steps of the squeeze tests per second of their
  wall time, next to ``reference_steps_per_s``, the rate of the same hand model with
  no object measured in the same run (the ratio is the cost of the object's contacts);
- ``targets``: each of issue 6's targets against its value from this run: the share of
  objects validated (at least 0.9) and, when the toy plane is among the objects, its
  whole plan time (at most 5 s: the median of its plan and ``--toy-plane-repeats`` more),
  with ``met``;
- ``toy_plane``: those runs (each a new ``grasp plan`` process, as a user runs it), and
  as many of the same plan on one core (``PLANNER_WORKERS=1``, interleaved): the
  speed-up of the second core, and whether every run gave the same grasp;
- ``objects``: per object the status, qualities, squeeze verdicts and stage times.

``--grasps N`` runs :func:`run_grasps` instead: over the same objects, in one run, the
single-grasp plans and the ``--grasps N`` plans, each with its validated grasps per
second (distinct, each squeeze-passed) and their ratio.

``--large`` runs issue 16's large-mesh check instead (:func:`run_large`): an icosphere
of 1,310,720 faces and a noisy, open, scan-like mug of over 300,000 faces, each a
``grasp plan`` process; each must exit 0 or 3 with a peak memory (the child's
``ru_maxrss``) of at most 2 GB and a wall time of at most 60 s.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from planner.exceptions import PlannerError

ROOT = Path(__file__).resolve().parents[2]
STAGES = ("load", "search", "placement", "squeeze")
#: Issue 6's targets: the share of objects with a validated grasp, and the toy plane's
#: whole plan (every prototype the portfolio tried) in seconds on the project machine.
MIN_VALIDATED_SHARE = 0.9
TOY_PLANE_TARGET_S = 5.0
#: Issue 16's targets for one large mesh: its ``grasp plan`` process.
LARGE_MAX_RSS_BYTES = 2 * 1024**3
LARGE_MAX_WALL_S = 60.0


def reference_steps_per_s(steps: int = 2000) -> float:
    """mj_step rate of the bare hand holding its power_wrap pose (no object)."""
    from planner.hand.model import keyframe, load_hand_model

    model = load_hand_model()
    data = mujoco.MjData(model)
    data.qpos[:] = keyframe(model, "power_wrap")
    data.ctrl[:] = data.qpos[:9]
    start = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    return steps / (time.perf_counter() - start)


def _stages(timings: dict[str, Any]) -> dict[str, float]:
    """Stage seconds of a plan, over every prototype its portfolio tried."""
    return dict(timings.get("portfolio_stages") or timings)


def _summary(name: str, plan: dict[str, Any]) -> dict[str, Any]:
    squeeze = plan.get("squeeze", {})
    steps = sum(int(m.get("steps", 0)) for m in squeeze.values())
    wall = sum(float(m.get("wall_time_s", 0.0)) for m in squeeze.values())
    return {
        "object": name,
        "status": plan["status"],
        "reasons": plan["reasons"],
        "prototype_quality": plan.get("prototype_quality"),
        "lower_bound": plan.get("lower_bound"),
        "quality": plan.get("quality"),
        "realized_quality": plan.get("realized", {}).get("quality"),
        "squeeze_passed": {k: m.get("passed") for k, m in squeeze.items()},
        "squeeze_steps": steps,
        "squeeze_wall_s": wall,
        "timings_s": plan["timings_s"],
    }


def _total(timings: dict[str, Any]) -> float:
    return float(timings.get("portfolio_total", timings["total"]))


def _fresh_plan(
    path: Path, prototype: str, covering_deg: float, friction: float | None, workers: str | None
) -> dict[str, Any]:
    """``grasp plan`` in a new process, as a user runs it (``workers``: PLANNER_WORKERS)."""
    from planner.parallel import ENV

    env = dict(os.environ)
    env.pop(ENV, None)
    if workers is not None:
        env[ENV] = workers
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "plan.json"
        cmd = [sys.executable, "-m", "planner.cli", "plan", str(path), "--out", str(out)]
        cmd += ["--prototype", prototype, "--covering-deg", str(covering_deg), "--quiet"]
        if friction is not None:
            cmd += ["--friction", str(friction)]
        done = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
        if done.returncode not in (0, 3) or not out.is_file():
            raise PlannerError(f"grasp plan failed ({done.returncode}): {done.stderr[-500:]}")
        plan: dict[str, Any] = json.loads(out.read_text())
    return plan


def toy_plane_runs(
    path: Path,
    prototype: str,
    covering_deg: float,
    friction: float | None,
    first: dict[str, Any],
    repeats: int,
) -> dict[str, Any]:
    """The toy plane's whole plan ``repeats`` more times, each in a new process as a user
    runs ``grasp plan`` (the machine is noisy: the target is read off the median of
    these and ``first``, the plan of the object loop), interleaved with the same plan
    on one core (``PLANNER_WORKERS=1``), the baseline of the same run: their ratio is
    what the second core buys."""
    from planner.parallel import ENV, available_workers

    runs = [first]
    single: list[dict[str, Any]] = []
    before = os.environ.get(ENV)
    for _ in range(repeats):
        for out, workers in ((single, "1"), (runs, before)):
            plan = _fresh_plan(path, prototype, covering_deg, friction, workers)
            out.append(_summary(path.stem, plan))
    times = [_total(r["timings_s"]) for r in runs]
    one = [_total(r["timings_s"]) for r in single]
    median = float(np.median(times))
    return {
        "workers": available_workers(),
        "runs_s": times,
        "runs": "the plan of the object loop, then each in a new process (grasp plan)",
        "median_s": median,
        "stages_median_s": {
            s: float(np.median([_stages(r["timings_s"]).get(s, 0.0) for r in runs])) for s in STAGES
        },
        "one_core_runs_s": one,
        "one_core_median_s": float(np.median(one)) if one else None,
        "speedup_vs_one_core": (float(np.median(one)) / median) if one else None,
        "all_ok": all(r["status"] == "ok" for r in runs + single),
        "same_grasp_on_one_core": all(
            r["quality"] == runs[0]["quality"]
            and r["realized_quality"] == runs[0]["realized_quality"]
            for r in runs + single
        ),
    }


def run(
    paths: list[Path],
    prototype: str,
    covering_deg: float,
    friction: float | None = None,
    repeats: int = 3,
) -> dict[str, Any]:
    """Plan every object; the benchmark's JSON object."""
    from planner.plan import plan_grasp

    reference = reference_steps_per_s()
    rows: list[dict[str, Any]] = []
    errors: dict[str, str] = {}
    start = time.perf_counter()
    for path in paths:
        try:
            plan = plan_grasp(
                path, prototype=prototype, covering_deg=covering_deg, friction=friction
            )
        except PlannerError as exc:
            errors[path.name] = str(exc)
            continue
        rows.append(_summary(path.stem, plan))
    total = time.perf_counter() - start
    stage_s = {s: float(sum(_stages(r["timings_s"]).get(s, 0.0) for r in rows)) for s in STAGES}
    ok = sum(r["status"] == "ok" for r in rows)
    targets: dict[str, dict[str, Any]] = {}
    if rows:
        share = ok / len(rows)
        targets["validated_share"] = {"value": share, "target": MIN_VALIDATED_SHARE,
                                      "met": share >= MIN_VALIDATED_SHARE}  # fmt: skip
    plane = [r for r in rows if r["object"] == "toy_plane"]
    toy: dict[str, Any] | None = None
    if plane:
        path = next(p for p in paths if p.stem == "toy_plane")
        toy = toy_plane_runs(path, prototype, covering_deg, friction, plane[0], repeats)
        targets["toy_plane_total_s"] = {"value": toy["median_s"], "target": TOY_PLANE_TARGET_S,
                                        "runs_s": toy["runs_s"],
                                        "met": toy["all_ok"]
                                        and toy["median_s"] <= TOY_PLANE_TARGET_S}  # fmt: skip
    steps = sum(r["squeeze_steps"] for r in rows)
    squeeze_wall = sum(r["squeeze_wall_s"] for r in rows)
    rate = steps / squeeze_wall if squeeze_wall > 0 else None
    return {
        "benchmark": "plan",
        "prototype": prototype,
        "covering_deg": covering_deg,
        "friction": friction,
        "objects_planned": len(rows),
        "validated": ok,
        "total_s": total,
        "validated_per_s": ok / total if total > 0 else 0.0,
        "plans_per_s": len(rows) / total if total > 0 else 0.0,
        "mean_plan_s": total / len(rows) if rows else None,
        "stage_s": stage_s,
        "stage_share": {s: (v / total if total > 0 else 0.0) for s, v in stage_s.items()},
        "squeeze_steps": steps,
        "squeeze_steps_per_s": rate,
        "reference_steps_per_s": reference,
        "squeeze_rate_vs_reference": (rate / reference) if rate else None,
        "targets": targets,
        "toy_plane": toy,
        "errors": errors,
        "objects": rows,
        "machine_load_1min": float(np.round(_load(), 2)),
    }


def _validated_grasps(plan: dict[str, Any]) -> int:
    """Distinct validated grasps of a plan JSON (its ``grasps`` list, else itself)."""
    grasps = plan.get("grasps")
    if grasps is None:
        return int(plan["status"] == "ok")
    keys = {
        (g["prototype"], g["orientation_index"])
        for g in grasps
        if g["placement"]["success"]
        and all(g["squeeze"][key.split(".")[-1]]["passed"] is True for key in g["validated_by"])
    }
    return len(keys)


def _grasps_pass(
    paths: list[Path], prototype: str, covering_deg: float, friction: float | None, n: int
) -> dict[str, Any]:
    """Every object planned with ``--grasps n``: validated grasps per second."""
    from planner.plan import plan_grasp

    rows, errors = [], {}
    start = time.perf_counter()
    for path in paths:
        t0 = time.perf_counter()
        try:
            plan = plan_grasp(path, prototype=prototype, covering_deg=covering_deg,
                              friction=friction, grasps=n)  # fmt: skip
        except PlannerError as exc:
            errors[path.name] = str(exc)
            continue
        protos = sorted({g["prototype"] for g in plan.get("grasps") or ()})
        rows.append({"object": path.stem, "status": plan["status"],
                     "validated_grasps": _validated_grasps(plan), "prototypes": protos,
                     "wall_s": time.perf_counter() - t0})  # fmt: skip
    total = time.perf_counter() - start
    validated = sum(r["validated_grasps"] for r in rows)
    return {
        "grasps": n,
        "total_s": total,
        "validated_grasps": validated,
        "validated_grasps_per_s": validated / total if total > 0 else 0.0,
        "errors": errors,
        "objects": rows,
    }


def run_grasps(
    paths: list[Path], prototype: str, covering_deg: float, friction: float | None, n: int
) -> dict[str, Any]:
    """The single-grasp pass and the ``--grasps n`` pass over ``paths`` in one run."""
    load_before = _load()
    single = _grasps_pass(paths, prototype, covering_deg, friction, 1)
    many = _grasps_pass(paths, prototype, covering_deg, friction, n)
    rate1, rate_n = single["validated_grasps_per_s"], many["validated_grasps_per_s"]
    return {
        "benchmark": f"plan --grasps {n}",
        "prototype": prototype,
        "covering_deg": covering_deg,
        "friction": friction,
        "objects": [p.name for p in paths],
        "single": single,
        "many": many,
        "ratio_grasps_per_s_many_vs_single": rate_n / rate1 if rate1 > 0 else None,
        "target": {"value": rate_n, "target_grasps_per_s": 1.0, "met": rate_n >= 1.0},
        "machine": {"cpus": os.cpu_count(), "platform": sys.platform},
        "machine_load_1min": {
            "before": float(np.round(load_before, 2)),
            "after": float(np.round(_load(), 2)),
        },
    }


def scan_like_mesh(min_faces: int = 300_000, seed: int = 0) -> Any:
    """A noisy, open, scan-like mesh of at least ``min_faces`` faces [m]: the test mug
    subdivided, every vertex moved by 0.15 mm (s.d.) of noise, and the faces within
    12 mm of a point on its body's side deleted (a hole as a scanner's occlusion leaves)."""
    import trimesh

    from planner.mesh import load_mesh

    mug = load_mesh(ROOT / "objects" / "mug.stl")  # merged: one connected surface
    v, f = np.asarray(mug.vertices), np.asarray(mug.faces)
    while len(f) < min_faces:
        v, f = trimesh.remesh.subdivide(v, f)
    rng = np.random.default_rng(seed)
    v = v + rng.normal(scale=1.5e-4, size=v.shape)
    centres = v[f].mean(axis=1)
    side = centres[np.argmin(centres[:, 0])]  # on the body, opposite the handle
    keep = np.linalg.norm(centres - side, axis=1) > 0.012
    return trimesh.Trimesh(v, f[keep], process=False)


def large_meshes(folder: Path) -> list[Path]:
    """Write the two large meshes as binary PLY files in ``folder``; their paths."""
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=8, radius=0.04)  # 1,310,720 faces
    paths = [folder / "icosphere_1310720.ply", folder / "scan_mug.ply"]
    sphere.export(str(paths[0]))
    scan = scan_like_mesh()
    paths[1] = folder / f"scan_mug_{len(scan.faces)}.ply"
    scan.export(str(paths[1]))
    return paths


def _child_run(cmd: list[str]) -> tuple[int, float, int, str, float]:
    """Run ``cmd``; its exit code, wall time [s], peak memory (ru_maxrss, bytes), stderr
    and CPU time [s] (user + system: on a loaded machine the wall is mostly waiting)."""
    start = time.perf_counter()
    with tempfile.TemporaryFile(mode="w+") as err:
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err)
        _, status, usage = os.wait4(proc.pid, 0)
        proc.returncode = os.waitstatus_to_exitcode(status)
        wall = time.perf_counter() - start
        err.seek(0)
        text = err.read()
    cpu = float(usage.ru_utime + usage.ru_stime)
    return proc.returncode, wall, int(usage.ru_maxrss) * 1024, text, cpu


def run_large(budget_s: float | None = None) -> dict[str, Any]:
    """Issue 16's large-mesh check (module docstring): one ``grasp plan`` per mesh."""
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for path in large_meshes(Path(tmp)):
            out = Path(tmp) / f"{path.stem}.json"
            cmd = [sys.executable, "-m", "planner.cli", "plan", str(path), "--out", str(out)]
            cmd += ["--quiet"] + ([] if budget_s is None else ["--budget", str(budget_s)])
            code, wall, rss, err, cpu = _child_run(cmd)
            plan = json.loads(out.read_text()) if out.is_file() else {}
            obj = plan.get("object", {})
            rows.append(
                {
                    "mesh": path.name,
                    "exit_code": code,
                    "status": plan.get("status"),
                    "reasons": plan.get("reasons"),
                    "budget": plan.get("budget"),
                    "repair": obj.get("repair"),
                    "timings_s": plan.get("timings_s"),
                    "wall_s": wall,
                    "cpu_s": cpu,
                    "peak_rss_bytes": rss,
                    "stderr_tail": err.strip().splitlines()[-3:],
                    "targets": {
                        "exit_code": {"value": code, "target": "0 or 3", "met": code in (0, 3)},
                        "peak_rss_bytes": {
                            "value": rss,
                            "target": LARGE_MAX_RSS_BYTES,
                            "met": rss <= LARGE_MAX_RSS_BYTES,
                        },  # fmt: skip
                        "wall_s": {
                            "value": wall,
                            "target": LARGE_MAX_WALL_S,
                            "met": wall <= LARGE_MAX_WALL_S,
                        },  # fmt: skip
                    },
                }
            )
    return {
        "benchmark": "plan --large",
        "meshes": rows,
        "all_met": all(t["met"] for r in rows for t in r["targets"].values()),
        "machine_load_1min": float(np.round(_load(), 2)),
    }


def _load() -> float:
    try:
        return float(Path("/proc/loadavg").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return float("nan")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="grasp bench plan", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--prototype", default="auto", help="hand prototype (default: auto, as grasp plan)"
    )
    parser.add_argument(
        "--objects", nargs="*", default=None, help="mesh files (default: objects/*.stl)"
    )
    parser.add_argument(
        "--covering-deg", type=float, default=20.0, help="search grid [deg] (default: grasp plan's)"
    )
    parser.add_argument("--friction", type=float, default=None, help="mu of the search")
    parser.add_argument(
        "--toy-plane-repeats",
        type=int,
        default=3,
        help="extra toy plane plans, each also on one core (the target reads the median)",
    )
    parser.add_argument(
        "--large",
        action="store_true",
        help="issue 16's large meshes instead (1.3M-face icosphere, 300k-face open scan): "
        "exit 0 or 3, peak memory <= 2 GB, wall <= 60 s each",
    )
    parser.add_argument(
        "--grasps",
        type=int,
        default=None,
        metavar="N",
        help="validated grasps per second with --grasps N against one grasp per object, "
        "both over the objects in this run",
    )
    args = parser.parse_args(argv)
    if args.large:
        result = run_large()
        print(json.dumps(result, indent=2, allow_nan=False, default=str))
        return 0
    paths = (
        [Path(p) for p in args.objects]
        if args.objects
        else sorted((ROOT / "objects").glob("*.stl"))
    )
    if not paths:
        print("grasp bench plan: no objects", file=sys.stderr)
        return 2
    if args.grasps is not None:
        result = run_grasps(paths, args.prototype, args.covering_deg, args.friction, args.grasps)
    else:
        result = run(paths, args.prototype, args.covering_deg, args.friction,
                     args.toy_plane_repeats)  # fmt: skip
    print(json.dumps(result, indent=2, allow_nan=False, default=str))
    return 0
