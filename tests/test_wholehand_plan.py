"""A whole-hand grasp of the toy plane like the paper's Fig. 6, with its guarantee.

`grasp plan objects/toy_plane.stl --prototype handle36f`: the palm and at least four
finger links touching, every realized contact inside its region (cq_i >= t > 0, t a
fraction of the search's bound), and the strict frictional squeeze passed. The plan's
realized Q and bound are recomputed independently (tests/guarantee_oracle.py, scipy
alone) from its realized contacts at the orientation the placement evaluated them at:
Q >= bound >= t > 0, the theorem of eq. 6 on what MuJoCo reported.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from guarantee_oracle import recompute

from planner.plan import main

OBJECTS = Path(__file__).resolve().parents[1] / "objects"


@pytest.fixture(scope="module")
def plan(tmp_path_factory: pytest.TempPathFactory) -> dict:
    out = tmp_path_factory.mktemp("wholehand") / "plan.json"
    # The guarantee is checked here, not the time (about 35 s on its own, `grasp bench
    # plan` measures it): a budget that the suite's other worker cannot make run out.
    args = [str(OBJECTS / "toy_plane.stl"), "--prototype", "handle36f", "--out", str(out),
            "--budget", "300", "--quiet"]  # fmt: skip
    assert main(args) == 0
    return json.loads(out.read_text())


def test_the_toy_plane_is_held_by_the_whole_hand_inside_its_regions(plan: dict) -> None:
    assert plan["status"] == "ok", plan["reasons"]
    place = plan["placement"]
    assert place["in_regions"] is True and place["method"] in ("sampled", "closed")
    t = place["threshold"]
    assert t is not None and t > 0
    realized = plan["realized"]
    links = [c["link"] for c in realized["contacts"]]
    assert realized["palm_contact"] and "palm_contact" in links
    assert len([n for n in links if n != "palm_contact"]) >= 4
    assert realized["lower_bound"] >= t
    for c in realized["contacts"]:
        assert c["margin"] == pytest.approx(c["contact_quality"] - t, abs=1e-12)
        assert c["margin"] >= 0
    friction = plan["squeeze"]["friction"]
    assert friction["passed"] and friction["strict_passed"]
    assert plan["collision"]["max_penetration_m"] <= 1e-3


def test_its_guarantee_recomputed_independently(plan: dict) -> None:
    q, cq = recompute(plan)
    realized = plan["realized"]
    t = plan["placement"]["threshold"]
    assert cq == pytest.approx([c["contact_quality"] for c in realized["contacts"]], abs=1e-7)
    assert float(cq.min()) == pytest.approx(realized["lower_bound"], abs=1e-7)
    assert q == pytest.approx(realized["quality"], abs=1e-7)
    assert q >= float(cq.min()) - 1e-12 and float(cq.min()) >= t > 0
