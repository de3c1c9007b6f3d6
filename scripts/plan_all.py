"""Plan every test object: docs/results.md (a table) and docs/results.json (every plan).

For each ``objects/*.stl`` and each prototype (default: ``auto``, the portfolio of
``grasp plan``; or names, each with its own contact model) this runs
:func:`planner.plan.plan_grasp` (search, hand placement, squeeze validation) and
records the numbers.

    .venv/bin/python scripts/plan_all.py [--prototypes power7 precision3] [--covering-deg 10 20]

``--covering-deg`` takes one value, or one per prototype (the frictional precision3
search is 5-10x slower than power7's at the same radius).

The objects are ``objects/*.stl`` and each prototype's own object (``--objects`` to
choose others).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from planner.exceptions import PlannerError  # noqa: E402
from planner.plan import DEFAULT_COVERING_DEG, plan_grasp, write_json_atomic  # noqa: E402


def squeeze_cell(entry: dict[str, Any]) -> str:
    """ "pass (strict)", "pass", "FAIL +y -y" or "-" (not run) for one squeeze mode."""
    if entry.get("skipped") or not entry.get("directions"):
        return "-"
    if entry["passed"]:
        return "pass (strict)" if entry.get("strict_passed") else "pass"
    failed = [
        d["direction"] for d in entry["directions"] if d["kind"] == "force" and not d["passed"]
    ]
    return "FAIL " + " ".join(failed)


def number(value: Any, digits: int = 4) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def table(rows: list[dict[str, Any]]) -> list[str]:
    lines = [
        "| object | chosen prototype | contact model | Q_proto | bound | Q "
        "| realized contacts | palm contact | realized bound | realized Q | in regions (t) "
        "| placement | max penetration [mm] | squeeze frictionless "
        "| squeeze mu 0.6 | status | time [s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['object']} | {r['prototype']} | | | | | | | | | | | | | | "
                         f"error: {r['error']} | |")  # fmt: skip
            continue
        p = r["plan"]
        cm = p["contact_model"]
        model = "frictionless" if cm["type"] == "frictionless" else f"mu {cm['mu']:g}"
        lines.append(
            f"| {r['object']} | {p['prototype']} | {model} | {number(p['prototype_quality'])} "
            f"| {number(p.get('lower_bound'))} | {number(p.get('quality'))} "
            f"| {p['realized']['n_contacts']} "
            f"| {'yes' if p['realized'].get('palm_contact') else 'no'} "
            f"| {number(p['realized']['lower_bound'])} "
            f"| {number(p['realized']['quality'])} | {regions_cell(p)} "
            f"| {placement_cell(p)} | {penetration_cell(p)} "
            f"| {squeeze_cell(p['squeeze']['frictionless'])} "
            f"| {squeeze_cell(p['squeeze']['friction'])} | {p['status']} "
            f"| {p['timings_s']['total']:.1f} |"
        )
    return lines


def placement_cell(plan: dict[str, Any]) -> str:
    """How the hand was placed ("approach" or "ik"), "-" if it was not."""
    pl = plan.get("placement")
    if not pl or not pl.get("success"):
        return "-"
    return pl.get("method", "ik") + ("" if pl.get("in_regions", True) else " (outside regions)")


def regions_cell(plan: dict[str, Any]) -> str:
    """ "yes (t 0.0370)" when every realized contact has cq_i >= t > 0, else "no"."""
    pl = plan.get("placement") or {}
    if pl.get("in_regions") and pl.get("threshold"):
        return f"yes (t {pl['threshold']:.4f})"
    return "no"


def penetration_cell(plan: dict[str, Any]) -> str:
    pen = (plan.get("collision") or {}).get("max_penetration_m")
    return "-" if pen is None else f"{1000 * pen:.2f}"


def reasons(rows: list[dict[str, Any]]) -> list[str]:
    out = []
    for r in rows:
        if "plan" in r and r["plan"]["status"] != "ok":
            out.append(f"- {r['object']} / {r['prototype']}: " + "; ".join(r["plan"]["reasons"]))
    return out


def default_objects(prototypes: list[str]) -> list[Path]:
    """``objects/*.stl``, then each prototype's own object if it is not among them (a
    sanity row: the prototype grasp itself is one answer there)."""
    from planner.grasp_prototype import load_prototype
    from planner.plan import AUTO, AUTO_PROTOTYPES

    paths = sorted((ROOT / "objects").glob("*.stl"))
    # The default's own sanity row is its first prototype's object (precision_box).
    names = [n for p in prototypes for n in (AUTO_PROTOTYPES[:1] if p == AUTO else (p,))]
    for name in names:
        own = load_prototype(name).object_path.resolve()
        if own.exists() and own not in [p.resolve() for p in paths]:
            paths.append(own)
    return paths


def _git(*args: str) -> str:
    out = subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, check=False)
    return out.stdout.strip()


def _commit() -> str:
    """The checkout's commit (``+`` if it has uncommitted changes), or ``unknown``."""
    try:
        head = _git("rev-parse", "--short", "HEAD")
        dirty = _git("status", "--porcelain", "--untracked-files=no")
    except OSError:
        return "unknown"
    return (head + ("+" if dirty else "")) or "unknown"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--prototypes",
        nargs="+",
        default=["auto"],
        help="prototype names; 'auto' (default) is grasp plan's default portfolio",
    )
    parser.add_argument("--covering-deg", type=float, nargs="+", default=[DEFAULT_COVERING_DEG])
    parser.add_argument("--objects", nargs="*", default=None, help="default: objects/*.stl")
    parser.add_argument("--out", default=str(ROOT / "docs"), help="folder of the results")
    parser.add_argument(
        "--plans",
        default=None,
        help="read each object's plan from PLANS/<name>.json (made by grasp plan, e.g. "
        "with --prototype library) instead of planning; the times are the plans' own",
    )
    args = parser.parse_args()
    paths = [Path(p) for p in args.objects] if args.objects else default_objects(args.prototypes)
    if len(args.covering_deg) not in (1, len(args.prototypes)):
        parser.error("--covering-deg takes one value or one per prototype")
    covering = dict(zip(args.prototypes, args.covering_deg * len(args.prototypes), strict=False))
    rows: list[dict[str, Any]] = []
    commit = _commit()
    load_start = os.getloadavg()[0]
    start = time.perf_counter()
    for path in paths:
        for proto in args.prototypes:
            print(f"plan_all: {path.name} / {proto}", file=sys.stderr, flush=True)
            try:
                if args.plans is not None:
                    file = Path(args.plans) / f"{path.stem}.json"
                    if not file.exists():
                        raise PlannerError(f"no plan {file} (the run failed or timed out)")
                    plan = json.loads(file.read_text())
                else:
                    plan = plan_grasp(path, prototype=proto, covering_deg=covering[proto])
                # The time of the whole plan (every prototype of a portfolio).
                plan["timings_s"]["total"] = plan["timings_s"].get(
                    "portfolio_total", plan["timings_s"]["total"]
                )
            except PlannerError as exc:
                rows.append({"object": path.stem, "prototype": proto, "error": str(exc)})
                continue
            plan["object"]["path"] = str(path.relative_to(ROOT)) if path.is_relative_to(
                ROOT) else str(path)  # fmt: skip
            rows.append({"object": path.stem, "prototype": proto, "plan": plan})
    total = time.perf_counter() - start
    ok = sum(1 for r in rows if "plan" in r and r["plan"]["status"] == "ok")
    planned = sum(r["plan"]["timings_s"]["total"] for r in rows if "plan" in r)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(
        {
            "covering_deg": covering,
            "prototypes": args.prototypes,
            "validated": ok,
            "plans": len(rows),
            "total_s": total,
            "commit": commit,
            "load_average": [load_start, os.getloadavg()[0]],
            "python": platform.python_version(),
            "results": rows,
        },
        out / "results.json",
    )
    text = [
        "# Grasp plans of the test objects",
        "",
        "`scripts/plan_all.py` (search covering radius "
        + ", ".join(f"{k} {v:g} deg" for k, v in covering.items())
        + "): "
        + (
            f"{ok} validated grasps of {len(rows)} plans read from `{args.plans}` "
            f"(their wall times sum to {planned:.0f} s), tabulated at commit {commit}. "
            if args.plans
            else f"{ok} validated grasps of {len(rows)} plans in {total:.0f} s, commit "
            f"{commit} ({platform.machine()}, {os.cpu_count()} CPUs, load average "
            f"{load_start:.1f} at the start and {os.getloadavg()[0]:.1f} at the end, Python "
            f"{platform.python_version()}). "
        )
        + "Squeeze "
        "(`planner.hand.squeeze`): gravity off, palm fixed, density 500 kg/m^3, the "
        "fingers driven to a balanced squeeze pose (contact forces from a small QP: zero "
        "net wrench, inside the friction cones), then forces `m g` along +-x, +-y, +-z for "
        "2 s each; pass = under 5 cm and 15 deg in every direction (from the settled and "
        "from the planned pose), strict = 1 cm and 5 deg. A validated grasp passes the "
        "frictional squeeze (mu 0.6). Q_proto, bound and Q are in the prototype's task "
        "wrench space; bound and Q are the search's contacts, realized bound and realized "
        "Q those MuJoCo reports for the placed hand (realized Q >= realized bound is the "
        "GGP theorem). Realized contacts: the prototype links MuJoCo reports touching "
        "(palm contact: the palm is one). In regions (t): every realized contact has "
        "cq_i >= t > 0, one threshold t = a fraction of the orientation's bound (the "
        "default's fingertip placement `tips` and the link-wise placement of `--prototype "
        "library`), so realized Q >= realized bound >= t > 0 holds on the output; `no` "
        "for the approach placement, which holds no contact to a positive threshold. "
        "Placement: `tips` (fingertips inside the regions), `sampled` or `closed` "
        "(link-wise), `approach` (palm placed, fingers closed onto the object) or `ik`; `outside "
        "regions` = some realized contact is below its region threshold."
        + (
            " Chosen prototype: the one whose grasp is reported (when none validated, the "
            "best-ranked planned)."
            if args.plans
            else ""
        ),
        "",
        *table(rows),
        "",
        "Why a plan found no grasp:",
        "",
        *(reasons(rows) or ["- (every plan found one)"]),
        "",
    ]
    (out / "results.md").write_text("\n".join(text))
    print(f"plan_all: {ok}/{len(rows)} validated, {total:.0f} s -> {out}", file=sys.stderr)


if __name__ == "__main__":
    main()
