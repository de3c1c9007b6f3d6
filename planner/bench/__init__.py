"""Benchmarks, run as ``grasp bench NAME``: each prints one JSON object.

Every benchmark measures against a baseline in the same run and reports ratios; the
machine may be shared and noisy, so absolute times are context, ratios the figure.
"""

from __future__ import annotations

import argparse
import importlib
import math
import sys

#: benchmark name -> module with ``main(argv) -> int``.
BENCHMARKS = {
    "core": "planner.bench.core",
    "search": "planner.bench.search",
    "plan": "planner.bench.plan",
    "batch": "planner.bench.batch",
    "baseline": "planner.bench.baseline",
}


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1 (else argparse's one-line error, exit 2)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid int value: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0 (else argparse's one-line error, exit 2)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid number: {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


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
