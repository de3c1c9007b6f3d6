"""02: the paper's planar figures (Figs. 2-5) into a folder.

Runs ``grasp figures``: the prototype pentagon's wrench space, its contact constraint
sets on the unrolled boundary, the independent contact regions, and the best match on
ten test polygons, with ``results.json`` and a Markdown table.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from planner.planar.figures import main as figures


def main() -> None:
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="figures-"))
    code = figures(["--out", str(out)])
    print(f"grasp figures -> {out}: exit {code}; {sorted(p.name for p in out.glob('*.png'))}")
    raise SystemExit(code)


if __name__ == "__main__":
    main()
