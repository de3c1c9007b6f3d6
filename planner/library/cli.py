"""``grasp library list | show | add | export``: look into and fill a grasp library."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from planner.exceptions import PlannerError
from planner.library.store import GraspLibrary
from planner.prototypes import load_prototype


def _list(lib: GraspLibrary, args: argparse.Namespace) -> int:
    protos = lib.prototypes()
    print(f"{lib.path}: {len(protos)} prototypes, {len(lib.plans())} plans")
    for p in protos:
        print(
            f"  prototype {p.name:<12} Q_proto {p.quality:.4f}  {p.n_contacts} contacts  "
            f"{p.n_facets} facets  {p.contact_model}  {p.content_hash[:12]}"
        )
    for r in lib.plans(status=args.status):
        q = "-" if r.quality is None else f"{r.quality:.4f}"
        sq = {True: "pass", False: "fail", None: "-"}
        print(
            f"  plan {r.object_hash[:12]} {Path(r.object_path).name:<22} {r.prototype:<12} "
            f"{r.status:<8} Q {q:<7} squeeze fr {sq[r.squeeze_friction]:<4} "
            f"frictionless {sq[r.squeeze_frictionless]}"
        )
    return 0


def _show(lib: GraspLibrary, args: argparse.Namespace) -> int:
    key = args.key
    matches = [r for r in lib.plans() if r.object_hash.startswith(key) or r.object_path == key]
    if matches:
        print(json.dumps(lib.plan(matches[0].object_hash, args.prototype), indent=2))
        return 0
    record = lib.prototype_record(key)
    print(json.dumps({**record.__dict__, "ggp": lib.generalized(key).__repr__()}, indent=2))
    return 0


def _add(lib: GraspLibrary, args: argparse.Namespace) -> int:
    for name in args.prototypes:
        r = lib.add_prototype(load_prototype(name))
        print(f"added {r.name} (Q_proto {r.quality:.4f}, {r.content_hash[:12]})")
    return 0


def _export(lib: GraspLibrary, args: argparse.Namespace) -> int:
    out = Path(args.out)
    (out / "prototypes").mkdir(parents=True, exist_ok=True)
    (out / "plans").mkdir(parents=True, exist_ok=True)
    for p in lib.prototypes():
        lib.prototype(p.content_hash).save(out / "prototypes" / f"{p.name}.json")
    for r in lib.plans():
        name = f"{Path(r.object_path).stem}-{r.object_hash[:8]}-{r.prototype}.json"
        plan = lib.plan(r.object_hash, r.prototype)
        (out / "plans" / name).write_text(json.dumps(plan, indent=2) + "\n")
    print(f"exported {len(lib.prototypes())} prototypes and {len(lib.plans())} plans to {out}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="grasp library", description=__doc__)
    parser.add_argument("--library", required=True, help="SQLite library file")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("list", help="prototypes and plans")
    p.add_argument("--status", choices=["ok", "no_grasp", "error"])
    p = sub.add_parser("show", help="a plan (object hash prefix or path) or a prototype")
    p.add_argument("key")
    p.add_argument("--prototype")
    p = sub.add_parser("add", help="generalize prototypes (names or .json files) and store them")
    p.add_argument("prototypes", nargs="+")
    p = sub.add_parser("export", help="write every prototype and plan as JSON files")
    p.add_argument("--out", required=True)
    args = parser.parse_args(argv)
    handlers = {"list": _list, "show": _show, "add": _add, "export": _export}
    try:
        with GraspLibrary(args.library) as lib:
            return handlers[args.command](lib, args)
    except PlannerError as exc:
        print(f"grasp library: {exc}", file=sys.stderr)
        return 2
