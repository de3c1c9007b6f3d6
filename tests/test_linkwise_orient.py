"""Turning the orientation under fixed contacts (planner.hand.placement.linkwise.orient).

Oracle: a prototype's own contacts at the identity have the GGP bound Q_proto (eq. 6 is
tight on the prototype itself), and no orientation can give more (the bound is at most
the grasp's Q, which is Q_proto whatever the orientation). Turned away by a few degrees
the bound drops; the search must climb back towards Q_proto, and never leave the
allowed turn.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from planner.grasp_prototype import load_prototype
from planner.hand.placement.linkwise import orient
from planner.hand.realized import prototype_frame_wrenches


@pytest.fixture(scope="module")
def worst():
    proto = load_prototype("handle36f")
    ggp = proto.generalize()

    def value(r: np.ndarray) -> float:
        w = prototype_frame_wrenches(proto.points, proto.normals, r, proto.torque_scale,
                                     proto.friction)  # fmt: skip
        return min(float(ggp.contact_quality(i, w[i : i + 1])[0]) for i in range(len(w)))

    return proto, value


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(Rotation.from_matrix(a @ b.T).as_rotvec()))


def test_the_prototype_itself_has_its_quality_at_the_identity(worst) -> None:
    proto, value = worst
    assert value(np.eye(3)) == pytest.approx(proto.quality, rel=1e-6)


def test_a_turned_orientation_is_turned_back(worst) -> None:
    proto, value = worst
    start = Rotation.from_rotvec(np.radians(6.0) * np.array([0.6, -0.8, 0.0])).as_matrix()
    before = value(start)
    assert before < 0.8 * proto.quality  # six degrees off costs the bound
    best, r = orient.refine(value, start, seed=0)
    assert best == pytest.approx(value(r), abs=1e-12)
    assert best > before + 0.5 * (proto.quality - before)  # most of the way back
    assert best <= proto.quality + 1e-9  # never above Q: eq. 6 is a lower bound of it
    assert _angle(r, start) <= orient.MAX_TURN + 1e-9


def test_the_turn_is_bounded(worst) -> None:
    _, value = worst
    far = Rotation.from_rotvec(np.radians(35.0) * np.array([0.0, 0.0, 1.0])).as_matrix()
    _, r = orient.refine(value, far, seed=1)
    assert _angle(r, far) <= orient.MAX_TURN + 1e-9  # the identity is 35 degrees away


def test_nothing_better_keeps_the_start() -> None:
    start = np.eye(3)
    best, r = orient.refine(lambda m: -_angle(m, start), start, seed=0)
    assert best == 0.0 and np.array_equal(r, start)
