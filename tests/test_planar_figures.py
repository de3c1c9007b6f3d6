"""``grasp figures`` writes every figure (not blank), results.json and the table."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

from planner import contact_wrenches, grasp_quality
from planner.cli import main as cli_main
from planner.planar.grasp_prototype import load_prototype

OBJECTS = Path(__file__).resolve().parents[1] / "objects" / "planar"

FIGURES = (
    "fig2_wrench_space.png",
    "fig3_constraint_sets.png",
    "fig4_regions.png",
    "fig5_best_match.png",
    "gallery.png",
)


def test_figures_command_writes_non_blank_figures_and_results(tmp_path):
    assert cli_main(["figures", "--out", str(tmp_path), "--resolution", "360"]) == 0
    for name in FIGURES:
        img = imread(tmp_path / name)[..., :3]
        assert img.shape[0] > 300 and img.shape[1] > 300
        # not blank: many non-white pixels, several distinct colours (the contacts')
        ink = np.mean(np.any(img < 0.9, axis=-1))
        assert 0.02 < ink < 0.9, name
        colours = np.unique((img.reshape(-1, 3) * 15).round(), axis=0)
        assert len(colours) > 20, name
    data = json.loads((tmp_path / "results.json").read_text())
    rows = data["rows"]
    assert len(rows) >= 8 * 3
    # Q_proto from the prototype file's contacts through the core's hull (not the
    # prototype object the figures use); every row's ratio is its Q over that.
    spec = json.loads((OBJECTS / "prototype_pentagon.json").read_text())
    v = np.asarray(spec["vertices"])  # counter-clockwise
    cross = v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]
    centroid = ((v + np.roll(v, -1, axis=0)) * cross[:, None]).sum(axis=0) / (3 * cross.sum())
    v = v - centroid  # the prototype's frame: its centre of mass (shoelace formula)
    points, normals = [], []
    for c in spec["contacts"]:
        a, b = v[c["edge"]], v[(c["edge"] + 1) % len(v)]
        points.append(a + c["t"] * (b - a))
        normals.append(np.array([b[1] - a[1], a[0] - b[0]]) / np.linalg.norm(b - a))
    lam = load_prototype(OBJECTS / "prototype_pentagon.json").torque_scale
    q_proto = grasp_quality(contact_wrenches(np.array(points), np.array(normals), torque_scale=lam))
    assert q_proto > 0
    for row in rows:
        assert row["quality"] >= row["lower_bound"] - 1e-12  # the GGP theorem
        assert row["ratio_to_q_proto"] == pytest.approx(row["quality"] / q_proto, rel=1e-9)
    table = (tmp_path / "results.md").read_text()
    assert "| polygon |" in table and "Q/Q_proto" in table and "bound" in table
    assert table.count("\n| ") == len(rows) + 1


def test_figures_command_reports_bad_input_with_exit_code_2(tmp_path, capsys):
    assert cli_main(["figures", "--objects", str(tmp_path), "--out", str(tmp_path)]) == 2
    assert "prototype_pentagon.json" in capsys.readouterr().err
