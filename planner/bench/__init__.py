"""Benchmarks, run as ``grasp bench NAME``: each prints one JSON object.

Every benchmark measures against a baseline in the same run and reports ratios; the
machine may be shared and noisy, so absolute times are context, ratios the figure.
"""

from __future__ import annotations

import argparse
import importlib
import sys

#: benchmark name -> module with ``main(argv) -> int``.
BENCHMARKS = {
    "core": "planner.bench.core",
    "search": "planner.bench.search",
    "plan": "planner.bench.plan",
    "batch": "planner.bench.batch",
}


def main(argv: list[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(prog="grasp bench", description=__doc__)
    parser.add_argument("name", choices=sorted(BENCHMARKS), help="which benchmark")
    if not args or args[0].startswith("-"):  # ``grasp bench -h``: this parser's help
        parser.parse_args(args)
        return 2
    # Everything after the name (``--help`` included) belongs to the benchmark.
    name = parser.parse_args(args[:1]).name
    return int(importlib.import_module(BENCHMARKS[name]).main(args[1:]))
