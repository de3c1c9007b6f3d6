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


def test_plan_a_mesh_writes_a_plan_whose_quality_the_hull_confirms() -> None:
    """The plan file the example names holds a validated grasp; its realized Q is
    recomputed from its realized contacts with qhull (scipy), independently."""
    import json

    from planner.grasp_prototype import load_prototype
    from planner.wrench import Friction, contact_wrenches, rotation_block

    out = run(ROOT / "examples" / "04_plan_a_mesh.py")
    path = Path(re.search(r"-> (\S+plan\.json)", out).group(1))
    plan = json.loads(path.read_text())
    assert plan["status"] == "ok" and "frictional squeeze passed: True" in out
    proto = load_prototype(plan["prototype"])
    contacts = plan["realized"]["contacts"]
    points = np.array([c["point"] for c in contacts])
    normals = np.array([c["normal"] for c in contacts])
    w, x, y, z = plan["orientation_wxyz"]
    rot = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    cm = plan["contact_model"]
    fr = Friction(cm["mu"], cm["edges"]) if cm["type"] == "coulomb" else None
    wrenches = contact_wrenches(points, normals, torque_scale=proto.torque_scale, friction=fr)
    flat = (wrenches @ rotation_block(rot).T).reshape(-1, 6)
    oracle = float(np.min(-ConvexHull(flat).equations[:, -1]))  # TS_ball: distance to hull
    assert oracle == pytest.approx(plan["realized"]["quality"], rel=1e-6)


def test_viewer_answers_while_it_runs() -> None:
    """The address the example prints serves the viewer's page while it runs."""
    import urllib.request

    proc = subprocess.Popen(
        [sys.executable, str(ROOT / "examples" / "05_viewer.py"), "20"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
    )  # fmt: skip
    try:
        url = None
        for line in proc.stdout:  # type: ignore[union-attr]
            found = re.search(r"viewer at (http://\S+)", line)
            if found:
                url = found.group(1)
                break
        assert url is not None
        with urllib.request.urlopen(url, timeout=10) as response:
            assert response.status == 200 and b"<html" in response.read().lower()
        rest, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 0 and "viewer stopped" in rest and "Traceback" not in err


def test_batch_library_stores_both_objects_once() -> None:
    """The library file the example names holds one plan per object (read with sqlite3
    directly, not through the library's own code)."""
    import sqlite3

    out = run(ROOT / "examples" / "06_batch_library.py")
    path = re.search(r"-> (\S+lib\.sqlite)", out).group(1)
    with sqlite3.connect(path) as db:
        rows = db.execute("select object_path, status from plans").fetchall()
    assert sorted(Path(p).name for p, _ in rows) == ["box.stl", "precision_box.stl"]
    assert all(status == "ok" for _, status in rows)
    assert "2 planned, 0 skipped" in out
