"""Search benchmark: 3-D contact synthesis against a direct search (`grasp bench search`).

Prints one JSON object: the toy-plane search time per phase (target 2 s), its quality,
bound and certificate, peak memory, a faces x grid-resolution scaling table, and the
ratio to a direct hull-quality search reaching the same ``Q``. See
:mod:`planner.bench.search`.

    .venv/bin/python scripts/benchmark_search.py [--cap SECONDS] [--seeds N] [--out FILE]
"""

from __future__ import annotations

import sys

from planner.bench.search import main as run


def main() -> None:
    raise SystemExit(run(sys.argv[1:]))


if __name__ == "__main__":
    main()
