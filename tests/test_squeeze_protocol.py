"""The squeeze protocol's solver lives in MJCF (`models/salisbury_hand/scene_squeeze.xml`):
the model the squeeze runs on has the documented options, and a scene built from the
bare hand runs the same squeeze once `protocol_model` gives it that solver."""

from __future__ import annotations

import re
from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh

import planner.hand.squeeze as squeeze
from planner.hand import build_scene, keyframe, load_hand_model
from planner.hand.squeeze import (
    SQUEEZE_XML,
    SqueezeConfig,
    protocol_model,
    resolved_config,
    squeeze_scene,
    squeeze_test,
)

RADIUS = 0.025
ABOUT_X = np.array([np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0])
QUICK = SqueezeConfig(settle_s=0.1, push_s=0.1, torques=False)


def documented() -> dict[str, float]:
    """The protocol's numbers as the package docstring states them (independent of the
    XML file): impratio, no-slip iterations, the hand's solref and solimp."""
    doc = " ".join(squeeze.__doc__.split())
    imp = re.search(r"`impratio` (\S+) and (\d+) no-slip iterations", doc)
    ref = re.search(r"solref (\S+) s, solimp (\S+) (\S+) (\S+) on the hand", doc)
    assert imp and ref, "the squeeze docstring no longer states the protocol"
    return {
        "impratio": float(imp[1]),
        "noslip_iterations": int(imp[2]),
        "solref": float(ref[1]),
        "solimp": [float(ref[2]), float(ref[3]), float(ref[4])],
    }


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("protocol_cache")


@pytest.fixture(scope="module")
def cylinder() -> trimesh.Trimesh:
    return trimesh.creation.cylinder(radius=RADIUS, height=0.11, sections=48)


def check_protocol(model: mujoco.MjModel, hand_geoms: list[int], object_geoms: list[int]) -> None:
    doc = documented()
    assert model.opt.impratio == doc["impratio"]
    assert model.opt.noslip_iterations == doc["noslip_iterations"]
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert model.opt.timestep == 0.002
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert model.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON
    np.testing.assert_array_equal(model.opt.gravity, 0.0)
    np.testing.assert_allclose(
        model.geom_solref[hand_geoms], [[doc["solref"], 1.0]] * len(hand_geoms)
    )
    np.testing.assert_allclose(model.geom_solimp[hand_geoms, :3], [doc["solimp"]] * len(hand_geoms))
    # The object keeps MuJoCo's defaults (the contact averages the two).
    np.testing.assert_allclose(model.geom_solref[object_geoms], [[0.02, 1.0]] * len(object_geoms))
    np.testing.assert_allclose(
        model.geom_solimp[object_geoms], [[0.9, 0.95, 0.001, 0.5, 2.0]] * len(object_geoms)
    )


def test_the_squeeze_scene_file_has_the_documented_protocol(cylinder, cache: Path) -> None:
    model, info = build_scene(cylinder, hand_xml=SQUEEZE_XML, gravity=False, cache_dir=cache)
    check_protocol(model, list(info.hand_geom_ids), list(info.object_geom_ids))
    visual = [g for g in range(model.ngeom) if model.geom(g).name.endswith("_visual")]
    np.testing.assert_allclose(model.geom_solref[visual], [[0.02, 1.0]] * len(visual))
    bare, bare_info = build_scene(cylinder, gravity=False, cache_dir=cache)  # HAND_XML
    hand = list(bare_info.hand_geom_ids)
    np.testing.assert_allclose(bare.geom_solref[hand], [[0.02, 1.0]] * len(hand))
    assert bare.opt.impratio == 1.0 and bare.opt.noslip_iterations == 0
    cfg = resolved_config()
    doc = documented()
    assert (cfg.impratio, cfg.noslip_iterations) == (doc["impratio"], doc["noslip_iterations"])


def test_squeeze_test_runs_on_the_protocol_scene(cylinder, cache: Path) -> None:
    """The model `squeeze_test` simulates (seen through its frame callback)."""
    seen: list[mujoco.MjModel] = []

    def on_frame(phase, t, model, data) -> None:  # noqa: ANN001
        if not seen:
            seen.append(model)

    wrap = keyframe(load_hand_model(), "power_wrap")
    palm_wxyz = (ABOUT_X * [1, -1, -1, -1]).tolist()  # the cylinder at the origin
    result = squeeze_test(
        cylinder, wrap, (0.0, 0.0, -RADIUS), palm_wxyz, config=QUICK, cache_dir=cache,
        on_frame=on_frame, frame_every=1000,
    )  # fmt: skip
    model = seen[0]
    hand = [g for g in range(model.ngeom) if model.geom(g).name.endswith("_collision")]
    parts = [g for g in range(model.ngeom) if model.geom(g).name.startswith("object_part_")]
    check_protocol(model, hand, parts)
    solver = result.to_dict()["config"]["solver"]
    assert solver["impratio"] == documented()["impratio"]
    assert solver["hand_solref"] == [documented()["solref"], 1.0]


@pytest.mark.parametrize("mode", ["frictional", "frictionless"])
def test_bare_hand_scene_squeezes_like_the_protocol_scene(cylinder, cache: Path, mode) -> None:
    wrap = keyframe(load_hand_model(), "power_wrap")
    runs = []
    for xml in (None, SQUEEZE_XML):
        kwargs = {} if xml is None else {"hand_xml": xml}
        model, info = build_scene(
            cylinder, object_pos=(0, 0, RADIUS), object_wxyz=ABOUT_X, contact=mode,
            gravity=False, cache_dir=cache, **kwargs,
        )  # fmt: skip
        check_protocol(
            protocol_model(model, info.hand_geom_ids),
            list(info.hand_geom_ids),
            list(info.object_geom_ids),
        )
        out = squeeze_scene(model, info, wrap, config=QUICK).to_dict()
        out.pop("wall_time_s")
        runs.append(out)
    assert runs[0] == runs[1]


def test_config_overrides_the_scene_file(cache: Path) -> None:
    scene = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><geom name="a" size="0.01"/><geom name="b" size="0.01"/>'
        "</worldbody></mujoco>"
    )
    cfg = SqueezeConfig(impratio=3.0, noslip_iterations=0, hand_solref=(0.01, 0.5))
    model = protocol_model(scene, [0], cfg)
    assert model.opt.impratio == 3.0 and model.opt.noslip_iterations == 0
    np.testing.assert_allclose(model.geom_solref, [[0.01, 0.5], [0.02, 1.0]])
    np.testing.assert_allclose(model.geom_solimp[0, :3], documented()["solimp"])
    assert scene.opt.impratio == 1.0  # the scene itself is left alone
