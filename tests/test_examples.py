"""Every example in examples/ runs headless and prints what its docstring promises."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import ConvexHull

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("[0-9][0-9]_*.py"))


def run(path: Path, *args: str, timeout: float = 600) -> str:
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.run(
        [sys.executable, str(path), *args],
        capture_output=True, text=True, timeout=timeout, env=env, cwd=ROOT, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    return proc.stdout


def test_examples_are_numbered_and_documented() -> None:
    assert len(EXAMPLES) >= 3
    numbers = [int(p.name[:2]) for p in EXAMPLES]
    assert numbers == list(range(1, len(EXAMPLES) + 1))
    for path in EXAMPLES:
        text = path.read_text()
        assert text.startswith('"""'), path.name
        assert "def main() -> None:" in text and 'if __name__ == "__main__":' in text, path.name


def test_core_square_states_the_theorem() -> None:
    out = run(ROOT / "examples" / "01_core_square.py")
    q, bound = map(float, re.search(r"exact Q = ([\d.]+) >= bound ([\d.]+)", out).groups())
    assert q >= bound > 0
    # Oracle: for TS_ball, Q is the distance from the origin to the hull of the wrenches.
    points = 0.05 * np.array([[1, 0.3], [-1, 0.3], [0.3, -1], [-0.3, -1], [0, 1]])
    normals = np.array([[1, 0], [-1, 0], [0, -1], [0, -1], [0, 1]], dtype=float)
    lam = 1 / np.linalg.norm([0.05, 0.05])
    f = -normals
    w = np.column_stack([f, lam * (points[:, 0] * f[:, 1] - points[:, 1] * f[:, 0])])
    oracle = float(np.min(-ConvexHull(w).equations[:, -1]))
    assert f"Q = {oracle:.4f}" in out


def test_planar_figures_write_every_figure(tmp_path: Path) -> None:
    run(ROOT / "examples" / "02_planar_figures.py", str(tmp_path))
    for name in ("fig2_wrench_space", "fig3_constraint_sets", "fig4_regions", "fig5_best_match"):
        assert (tmp_path / f"{name}.png").stat().st_size > 10_000
    assert (tmp_path / "results.json").exists()


@pytest.mark.slow
def test_search_regions_finds_positive_regions() -> None:
    out = run(ROOT / "examples" / "03_search_regions.py")
    bound = float(re.search(r"bound (-?[\d.]+)", out).group(1))
    assert bound > 0
    areas = [float(a) for a in re.findall(r"region area on faces ([\d.]+) cm", out)]
    assert len(areas) == 7 and sum(areas) > 0
