"""Benchmarks, run as ``grasp bench NAME``: each prints one JSON object.

Every benchmark measures against a baseline in the same run and reports ratios; the
machine may be shared and noisy, so absolute times are context, ratios the figure.
"""

from __future__ import annotations

import argparse
import importlib

#: benchmark name -> module with ``main(argv) -> int``.
BENCHMARKS = {
    "core": "planner.bench.core",
    "search": "planner.bench.search",
    "plan": "planner.bench.plan",
    "batch": "planner.bench.batch",
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="grasp bench", description=__doc__)
    parser.add_argument("name", choices=sorted(BENCHMARKS), help="which benchmark")
    args, rest = parser.parse_known_args(argv)
    return int(importlib.import_module(BENCHMARKS[args.name]).main(rest))
