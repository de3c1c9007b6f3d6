"""Shared fixtures and generators for the tests."""

from __future__ import annotations

import os

import numpy as np
import pytest

# Every plan the suite makes is checked against docs/plan.schema.json where it is made
# (planner.pipeline.check; subprocesses inherit the variable).
os.environ["PLANNER_CHECK_PLANS"] = "1"


def random_ellipsoid_contacts(
    rng: np.random.Generator, n: int, axes=(1.0, 0.7, 0.5)
) -> tuple[np.ndarray, np.ndarray]:
    """``n`` random points on an ellipsoid (or ellipse for 2 axes) with outward normals."""
    axes_arr = np.asarray(axes, dtype=float)
    u = rng.normal(size=(n, axes_arr.size))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    points = u * axes_arr
    normals = points / axes_arr**2
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return points, normals


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture(autouse=True, scope="module")
def _no_fork_server_left_behind():
    """Each test module ends with no isolation server of its own still running (tests
    that count this process's children must not see another module's)."""
    yield
    from planner.isolate import stop_server

    stop_server()
