"""Diff two plan JSONs (or two folders of them) field by field, ignoring times and versions.

    .venv/bin/python scripts/compare_plans.py BEFORE.json AFTER.json [--rel 1e-9]
    .venv/bin/python scripts/compare_plans.py BEFORE_DIR AFTER_DIR

Prints one line per differing field (``path: before -> after``; a key only on one side
is ``<absent>``) and exits 0 when the plans are the same, 1 when they differ, 2 for bad
input. Ignored everywhere: ``timings_s``, ``versions``, ``total_s``, ``wall_time_s``,
``search_s``, ``elapsed_s``, ``seconds`` (anything measured by a clock), and
``--ignore KEY`` (repeatable). Floats are equal within ``--rel`` (relative) or ``--abs``.
Folders are compared file by file over the ``*.json`` names they share.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from planner.pipeline.compare import CLOCK_KEYS, diff  # noqa: E402


def _pairs(before: Path, after: Path) -> list[tuple[str, Path, Path]]:
    if before.is_dir() and after.is_dir():
        names = sorted(
            {p.name for p in before.glob("*.json")} & {p.name for p in after.glob("*.json")}
        )
        return [(n, before / n, after / n) for n in names]
    return [(after.name, before, after)]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("before", type=Path)
    parser.add_argument("after", type=Path)
    parser.add_argument("--rel", type=float, default=1e-9, help="relative float tolerance")
    parser.add_argument("--abs", type=float, default=1e-12, help="absolute float tolerance")
    parser.add_argument("--ignore", action="append", default=[], help="another key to ignore")
    args = parser.parse_args(argv)
    try:
        pairs = _pairs(args.before, args.after)
        docs = [(n, json.loads(a.read_text()), json.loads(b.read_text())) for n, a, b in pairs]
    except (OSError, json.JSONDecodeError) as exc:
        print(f"compare_plans: {exc}", file=sys.stderr)
        return 2
    ignore = CLOCK_KEYS | frozenset(args.ignore)
    differing = 0
    for name, a, b in docs:
        lines = list(diff(a, b, ignore=ignore, rel=args.rel, abs_tol=args.abs))
        differing += bool(lines)
        print(f"{name}: {'same' if not lines else f'{len(lines)} differing field(s)'}")
        for path, x, y in lines:
            print(f"  {path}: {json.dumps(x)[:120]} -> {json.dumps(y)[:120]}")
    return 1 if differing else 0


if __name__ == "__main__":
    sys.exit(main())
