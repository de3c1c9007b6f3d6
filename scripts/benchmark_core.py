"""Core benchmark: exact hull quality versus the GGP bound (same as `grasp bench core`)."""

from planner.bench.core import main

if __name__ == "__main__":
    raise SystemExit(main())
