"""Squeeze validation: a held wrap, a frictionless slip, a free object, determinism."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh

from planner.exceptions import InvalidInputError
from planner.hand import build_scene, keyframe, load_hand_model
from planner.hand.squeeze import (
    CLOSING_DIRECTION,
    GRAVITY,
    SqueezeConfig,
    rotation_angle_deg,
    squeeze_scene,
    squeeze_test,
)

RADIUS = 0.025  # the power_wrap keyframe's cylinder [m]
ABOUT_X = np.array([np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0])  # cylinder axis z -> -y
PUSH_S = 2.0


def free_flight(steps: int, dt: float) -> float:
    """Distance [m] a body covers from rest under acceleration g in `steps` semi-implicit
    Euler steps: sum_k (k g dt) dt = (1/2) g T^2 (1 + 1/steps), T = steps dt."""
    return 0.5 * GRAVITY * (steps * dt) ** 2 * (1 + 1 / steps)


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("squeeze_cache")


@pytest.fixture(scope="module")
def cylinder() -> trimesh.Trimesh:
    return trimesh.creation.cylinder(radius=RADIUS, height=0.11, sections=48)


@pytest.fixture(scope="module")
def wrap_scene(cylinder, cache: Path):  # noqa: ANN201
    """The cylinder lying across the palm, in the power_wrap keyframe's place, with
    friction and no gravity (squeeze_scene does not change the model it is given)."""
    return build_scene(
        cylinder,
        object_pos=(0, 0, RADIUS),
        object_wxyz=ABOUT_X,
        contact="frictional",
        gravity=False,
        cache_dir=cache,
    )


@pytest.fixture(scope="module")
def wrap() -> np.ndarray:
    return keyframe(load_hand_model(), "power_wrap")


def test_power_wrap_holds_with_friction(wrap_scene, wrap) -> None:
    model, info = wrap_scene
    result = squeeze_scene(model, info, wrap, torque_radius=0.06)
    mass = 500.0 * np.pi * RADIUS**2 * 0.11 * (48 / (2 * np.pi)) * np.sin(2 * np.pi / 48)
    assert result.mass_kg == pytest.approx(mass, rel=1e-6)  # a 48-gon prism
    assert result.force_n == pytest.approx(mass * GRAVITY)
    assert result.torque_nm == pytest.approx(mass * GRAVITY * 0.06)
    print(f"\nfrictional wrap: {result.wall_time_s:.2f} s wall, {result.steps} steps")
    for d in result.directions:
        print(
            f"  {d.kind:6} {d.direction}: {d.translation_m * 1e3:7.3f} mm {d.rotation_deg:6.3f} deg"
        )
    assert result.passed and result.strict_passed
    assert len(result.directions) == 12 and len(result.forces) == 6
    for d in result.forces:
        assert d.translation_m < 0.005 and d.rotation_deg < 2.0
    assert result.settle_contacts >= 7  # palm and the two outer links of each finger
    assert result.settle_translation_m < 0.003
    assert 0 < result.settle_max_penetration_m < 0.003
    assert result.sim_time_s == pytest.approx(0.5 + 12 * PUSH_S)


def test_frictionless_cylinder_slips_along_its_axis(cylinder, wrap, cache: Path) -> None:
    """No frictionless grasp of a surface of revolution resists force along its axis."""
    # The same grasp through the object-frame API: the palm pose in the cylinder's
    # frame, so the world axes are the cylinder's and its axis is z.
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, ABOUT_X)
    palm_pos = -rot.reshape(3, 3).T @ np.array([0.0, 0.0, RADIUS])
    palm_wxyz = ABOUT_X * [1, -1, -1, -1]
    result = squeeze_test(
        cylinder,
        wrap,
        palm_pos,
        palm_wxyz,
        mode="frictionless",
        config=SqueezeConfig(torques=False),
        cache_dir=cache,
    )
    assert result.mode == "frictionless" and not result.passed
    free = free_flight(round(PUSH_S / 0.002), 0.002)
    for d in result.forces:
        if d.direction in ("+z", "-z"):  # along the axis: nothing but the squeeze acts
            assert not d.passed
            assert d.translation_m == pytest.approx(free, rel=0.01)
        else:  # across the axis the fingers and the palm hold it
            assert d.passed and d.translation_m < 0.005, d
    assert result.torque_nm == 0.0 and len(result.directions) == 6


def test_untouched_object_drifts_as_a_free_body(cache: Path) -> None:
    """A sphere 0.2 m above the open hand: (1/2) g t^2 along the push, except -z (palm)."""
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.01)
    model, info = build_scene(
        sphere, object_pos=(0, 0, 0.2), contact="frictional", gravity=False, cache_dir=cache
    )
    open_hand = keyframe(model, "open")
    result = squeeze_scene(model, info, open_hand, torque_radius=0.01)
    assert not result.passed and not result.torque_passed
    assert result.settle_contacts == 0 and result.settle_translation_m == 0.0
    free = free_flight(round(PUSH_S / model.opt.timestep), model.opt.timestep)
    for d in result.forces:
        assert not d.passed
        if d.direction == "-z":  # stopped by the palm: 0.2 m minus the radius, about
            assert d.translation_m == pytest.approx(0.19, abs=0.003)
            # the max is at the impact, where the soft contact lets it sink in a little
            assert 0.19 < d.max_translation_m < 0.21
        else:
            assert d.translation_m == pytest.approx(free, rel=1e-6)
            assert d.max_translation_m == d.translation_m  # monotone: the end is the max
            assert d.rotation_deg < 1e-6  # a force through the centre of mass
    for d in result.directions:
        if d.kind == "torque":  # spins freely: angle (1/2) (tau / I) t^2, many turns
            assert d.translation_m < 1e-9 and d.max_rotation_deg > 150
            assert d.rotation_deg <= d.max_rotation_deg


def test_same_inputs_same_numbers(wrap_scene, wrap) -> None:
    config = SqueezeConfig(push_s=0.2, settle_s=0.1)
    model, info = wrap_scene
    first = squeeze_scene(model, info, wrap, config=config, torque_radius=0.06)
    second = squeeze_scene(model, info, wrap, config=config, torque_radius=0.06)
    a, b = first.to_dict(), second.to_dict()
    a.pop("wall_time_s")
    b.pop("wall_time_s")
    assert a == b  # bit for bit


def test_explicit_squeeze_targets(wrap_scene, wrap) -> None:
    """`squeeze_joints` replaces the squeeze pose (here the uniform margin's targets
    `q + margin * c`, given by hand: the same numbers, bit for bit)."""
    config = SqueezeConfig(push_s=0.2, settle_s=0.1, torques=False, squeeze="margin")
    model, info = wrap_scene
    margin = squeeze_scene(model, info, wrap, config=config)
    explicit = squeeze_scene(
        model, info, wrap, config=config, squeeze_joints=wrap + 0.1 * CLOSING_DIRECTION
    )
    assert margin.squeeze.method == "margin" and explicit.squeeze.method == "given"
    a, b = margin.to_dict(), explicit.to_dict()
    for d in (a, b):
        d.pop("wall_time_s")
        d["settle"].pop("squeeze")
    assert a == b
    np.testing.assert_allclose(margin.servo_targets, wrap + 0.1 * CLOSING_DIRECTION)
    np.testing.assert_allclose(explicit.squeeze.targets, margin.servo_targets)
    loose = squeeze_scene(model, info, wrap, config=config, squeeze_joints=wrap)
    assert loose.settle_max_penetration_m < margin.settle_max_penetration_m  # no squeeze
    balanced = squeeze_scene(
        model, info, wrap, config=dataclasses.replace(config, squeeze="balanced")
    )
    assert balanced.squeeze.method == "balanced"  # the default: its own targets
    assert balanced.servo_targets != margin.servo_targets
    with pytest.raises(InvalidInputError, match="squeeze_joints"):
        squeeze_scene(model, info, wrap, config=config, squeeze_joints=wrap[:3])


def test_rotation_angle() -> None:
    half = np.radians(30) / 2
    assert rotation_angle_deg([1, 0, 0, 0], [np.cos(half), 0, np.sin(half), 0]) == (
        pytest.approx(30.0)
    )
    assert rotation_angle_deg([1, 0, 0, 0], [-1, 0, 0, 0]) == pytest.approx(0.0)


def test_bad_input(cylinder, wrap, cache: Path) -> None:
    with pytest.raises(InvalidInputError):
        SqueezeConfig(push_s=0.0)
    with pytest.raises(InvalidInputError):
        SqueezeConfig(mu=-1.0)
    model, info = build_scene(cylinder, object_pos=(0, 0, RADIUS), gravity=True, cache_dir=cache)
    with pytest.raises(InvalidInputError, match="gravity"):
        squeeze_scene(model, info, wrap, torque_radius=0.06)
    with pytest.raises(InvalidInputError, match="joints"):
        squeeze_scene(model, info, wrap[:3], torque_radius=0.06)
