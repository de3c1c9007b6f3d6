"""``grasp figures`` writes every figure (not blank), results.json and the table."""

from __future__ import annotations

import json

import numpy as np
from matplotlib.image import imread

from planner.cli import main as cli_main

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
    for row in rows:
        assert row["quality"] >= row["lower_bound"] - 1e-12
    table = (tmp_path / "results.md").read_text()
    assert "| polygon |" in table and "Q/Q_proto" in table and "bound" in table
    assert table.count("\n| ") == len(rows) + 1


def test_figures_command_reports_bad_input_with_exit_code_2(tmp_path, capsys):
    assert cli_main(["figures", "--objects", str(tmp_path), "--out", str(tmp_path)]) == 2
    assert "prototype_pentagon.json" in capsys.readouterr().err
