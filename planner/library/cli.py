"""``grasp library list | show | add | export``: look into and fill a grasp library.

``list``, ``show`` and ``export`` open the library read-only and never create it (a
missing one is "no library at ..."); ``add`` creates it if missing. ``show KEY`` finds
a plan by its object's hash (exactly or by a unique prefix) or path, or a prototype by
its name or content hash (exactly or by a unique prefix); an empty or ambiguous key is
an error listing the candidates. Errors are one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import json
import sqlite3
import sys
from pathlib import Path

from planner.exceptions import InvalidInputError, PlannerError
from planner.grasp_prototype import load_prototype
from planner.library.store import GraspLibrary
from planner.outfile import make_folder, write_json

#: Subcommand -> the mode it opens the library in.
MODES = {"list": "read", "show": "read", "export": "read", "add": "create"}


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


def find_key(lib: GraspLibrary, key: str) -> tuple[str, str]:
    """What ``show KEY`` shows: ("plan", object hash) or ("prototype", content hash).

    Exact matches (object hash or path, prototype name or content hash) win; otherwise
    the key must be the prefix of exactly one object hash or prototype content hash.

    Raises:
        InvalidInputError: an empty key, no match, or an ambiguous prefix (the message
            lists the candidates).
    """
    if not key.strip():
        raise InvalidInputError("empty key: give an object hash (or a prefix), a path or a name")
    plans = lib.plans()
    objects = {r.object_hash: r.object_path for r in plans}
    protos = {p.content_hash: p.name for p in lib.prototypes()}
    exact = {("plan", h) for h, path in objects.items() if key in (h, path)}
    exact |= {("prototype", h) for h, name in protos.items() if key == h}
    named = [h for h, name in protos.items() if name == key]
    if named:  # the newest prototype of that name, as the library resolves names
        exact.add(("prototype", lib.prototype_record(key).content_hash))
    found = exact or {("plan", h) for h in objects if h.startswith(key)} | {
        ("prototype", h) for h in protos if h.startswith(key)
    }
    if len(found) == 1:
        return next(iter(found))
    if not found:
        raise InvalidInputError(f"no plan or prototype matches {key!r} in {lib.path}")
    listed = ", ".join(
        f"{kind} {h[:16]} ({objects[h] if kind == 'plan' else protos[h]})"
        for kind, h in sorted(found)
    )
    raise InvalidInputError(f"{key!r} is ambiguous in {lib.path}: {listed}")


def _show(lib: GraspLibrary, args: argparse.Namespace) -> int:
    kind, digest = find_key(lib, args.key)
    if kind == "plan":
        print(json.dumps(lib.plan(digest, args.prototype), indent=2))
        return 0
    record = lib.prototype_record(digest)
    print(json.dumps({**record.__dict__, "ggp": lib.generalized(digest).__repr__()}, indent=2))
    return 0


def _add(lib: GraspLibrary, args: argparse.Namespace) -> int:
    for name in args.prototypes:
        r = lib.add_prototype(load_prototype(name))
        print(f"added {r.name} (Q_proto {r.quality:.4f}, {r.content_hash[:12]})")
    return 0


def _export(lib: GraspLibrary, args: argparse.Namespace) -> int:
    out = Path(args.out)
    make_folder(out / "prototypes")
    make_folder(out / "plans")
    for p in lib.prototypes():
        data = lib.prototype(p.content_hash).to_dict()
        write_json(data, out / "prototypes" / f"{p.name}.json")
    for r in lib.plans():
        name = f"{Path(r.object_path).stem}-{r.object_hash[:8]}-{r.prototype}.json"
        write_json(lib.plan(r.object_hash, r.prototype), out / "plans" / name)
    print(f"exported {len(lib.prototypes())} prototypes and {len(lib.plans())} plans to {out}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="grasp library", description=__doc__.split("\n\n")[0])
    parser.add_argument("--library", required=True, help="SQLite library file")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("list", help="prototypes and plans")
    p.add_argument("--status", choices=["ok", "no_grasp", "error"])
    p = sub.add_parser(
        "show", help="a plan (object hash, unique hash prefix or path) or a prototype"
    )
    p.add_argument("key")
    p.add_argument("--prototype")
    p = sub.add_parser("add", help="generalize prototypes (names or .json files) and store them")
    p.add_argument("prototypes", nargs="+")
    p = sub.add_parser("export", help="write every prototype and plan as JSON files")
    p.add_argument("--out", required=True)
    args = parser.parse_args(argv)
    handlers = {"list": _list, "show": _show, "add": _add, "export": _export}
    try:
        with GraspLibrary(args.library, MODES[args.command]) as lib:
            return handlers[args.command](lib, args)
    except PlannerError as exc:
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"grasp library: {message}", file=sys.stderr)
    except sqlite3.Error as exc:
        print(f"grasp library: library {args.library}: {exc}", file=sys.stderr)
    except BrokenPipeError:
        raise  # grasp's own exit (quiet, 141): the reader of a pipe went away
    except OSError as exc:
        print(f"grasp library: {exc.filename or args.library}: {exc.strerror}", file=sys.stderr)
    return 2
