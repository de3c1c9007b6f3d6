"""The one reader of hand-object contacts (`planner.hand.contacts.contact_arrays`) and
its merging rule, on scenes with analytic answers: a box pressed face-down into the
palm touches it at the four corners of its bottom face, along the palm's normal."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh

from planner.hand import build_scene, keyframe
from planner.hand.contacts import contact_arrays, hand_object_contacts, merged_normal
from planner.hand.realized import read_contacts
from planner.hand.squeeze.grip import _touches

BOX = (0.04, 0.03, 0.02)  # object box extents [m]; the palm face is 0.104 x 0.09 at z = 0
PRESS = 0.002  # how far the box is pushed into the palm [m]


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("contacts_cache")


def _box_on_palm(cache: Path, contact: str, height: float, yaw: float = 0.0):
    box = trimesh.creation.box(extents=BOX)
    wxyz = (np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2))
    model, info = build_scene(
        box,
        object_pos=(0.0, 0.0, height),
        object_wxyz=wxyz,
        contact=contact,  # type: ignore[arg-type]
        gravity=False,
        cache_dir=cache,
    )
    data = mujoco.MjData(model)
    data.qpos[list(info.hand_qpos_adr)] = keyframe(model, "open")
    return model, info, data


@pytest.mark.parametrize("contact, mu", [("frictional", 0.6), ("frictionless", 0.0)])
@pytest.mark.parametrize("yaw", [0.0, 0.4])
def test_box_pressed_into_the_palm_touches_at_its_four_corners(
    cache: Path, contact: str, mu: float, yaw: float
) -> None:
    model, info, data = _box_on_palm(cache, contact, BOX[2] / 2 - PRESS, yaw)
    arr = contact_arrays(model, data, info)
    assert len(arr) == 4
    assert {model.geom(int(g)).name for g in arr.hand_geom} == {"palm_collision"}
    np.testing.assert_array_equal(arr.object_part, 0)
    np.testing.assert_allclose(arr.normal, [[0.0, 0.0, -1.0]] * 4, atol=1e-9)  # out of the box
    np.testing.assert_allclose(arr.dist, -PRESS, atol=1e-9)
    np.testing.assert_allclose(arr.mu, mu)
    c, s = np.cos(yaw), np.sin(yaw)
    hx, hy = BOX[0] / 2, BOX[1] / 2
    corners = [(c * x - s * y, s * x + c * y) for x in (-hx, hx) for y in (-hy, hy)]
    for x, y in corners:  # each corner is one contact
        assert np.min(np.hypot(arr.position[:, 0] - x, arr.position[:, 1] - y)) < 1e-9
    np.testing.assert_allclose(arr.position[:, 2], -PRESS / 2, atol=1e-9)  # midway
    # The other readers see the same contacts.
    listed = hand_object_contacts(model, data, info)
    assert len(listed) == 4 and all(h.hand_body == "palm" for h in listed)
    touches = _touches(model, data, info, 0.0)
    assert len(touches) == 1
    np.testing.assert_allclose(touches[0].normal, [0, 0, -1], atol=1e-9)
    np.testing.assert_allclose(touches[0].position[:2], 0.0, atol=1e-9)  # mean of corners
    report = read_contacts(model, data, info, ("palm_contact",))
    realized = report.contacts[0]
    assert realized is not None and realized.n_points == 4
    # In the object's frame the palm's normal turns by -yaw about z: still -z.
    np.testing.assert_allclose(realized.normal, [0, 0, -1], atol=1e-9)
    np.testing.assert_allclose(realized.point, [0, 0, -BOX[2] / 2 + PRESS / 2], atol=1e-9)
    assert report.max_penetration_m == pytest.approx(PRESS, abs=1e-9)


def test_margin_reports_a_gap_and_leaves_the_model_alone(cache: Path) -> None:
    gap = 0.001
    model, info, data = _box_on_palm(cache, "frictional", BOX[2] / 2 + gap)
    before = model.geom_margin.copy()
    assert len(contact_arrays(model, data, info)) == 0
    assert len(contact_arrays(model, data, info, margin=gap / 2)) == 0
    near = contact_arrays(model, data, info, margin=2 * gap)
    assert len(near) == 4
    np.testing.assert_allclose(near.dist, gap, atol=1e-9)
    np.testing.assert_array_equal(model.geom_margin, before)


def test_merged_normal_is_the_mean_or_the_deepest_when_they_cancel() -> None:
    a = np.radians(30.0)
    two = np.array([[np.sin(a), 0, np.cos(a)], [-np.sin(a), 0, np.cos(a)]])
    np.testing.assert_allclose(merged_normal(two, np.array([0.0, 0.0])), [0, 0, 1], atol=1e-15)
    opposite = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]])
    np.testing.assert_array_equal(merged_normal(opposite, np.array([-1e-3, -2e-3])), [0, 0, -1])
    np.testing.assert_array_equal(merged_normal(opposite, np.array([-3e-3, -2e-3])), [0, 0, 1])
