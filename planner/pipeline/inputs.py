"""The plan's inputs: the task, the contact model, the object and its size limits, the
output file (design sections 1, 8).

Size limits (bad input, exit 2), from the hand's dimensions (``planner.hand.model``):

- too large: the object's smallest width (of its convex hull, over the hull's facet
  normals) exceeds the hand's open span, the x distance between the thumb's and a finger's
  fingertip with the flexion joints j2 at their lower limit (fingers spread outward) and
  j3 straight; about 0.19 m for this model. No pair of opposing links can reach around.
- too small: the object's largest side is under the fingertip radius (9 mm): every
  link is bigger than the whole object.
"""

from __future__ import annotations

import dataclasses
import functools
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from planner.exceptions import InvalidInputError
from planner.jsonfile import read_json_object
from planner.pipeline import constants
from planner.pipeline.jsonio import jsonable
from planner.task import BallTask, Task, task_from_dict
from planner.wrench import Friction

if TYPE_CHECKING:
    from planner.mesh import ObjectMesh


@dataclasses.dataclass(frozen=True)
class SizeLimits:
    """Object sizes the hand can possibly grasp (see the module docstring).

    Attributes:
        max_width_m: Largest allowed smallest width (oriented bounding box) [m].
        min_size_m: Smallest allowed largest side [m].
    """

    max_width_m: float
    min_size_m: float


@functools.lru_cache(maxsize=1)
def size_limits() -> SizeLimits:
    """The limits computed from the hand model (forward kinematics of the open span)."""
    from planner.hand.model import (
        FINGERS,
        JOINT_NAMES,
        LINK_HALF_WIDTH,
        forward_kinematics,
        joint_ranges,
        load_hand_model,
    )

    model = load_hand_model()
    ranges = joint_ranges(model)
    q = np.zeros(len(JOINT_NAMES))
    for i, name in enumerate(JOINT_NAMES):
        if name.endswith("_j2"):
            q[i] = ranges[i, 0]
    tips = forward_kinematics(model, q, names=tuple(f"{f}_tip_contact" for f in FINGERS))
    x = tips.positions[:, 0]
    # The tip sites sit at the ends of the fingertip spheres: the span is between them.
    span = float(x.max() - x.min())
    return SizeLimits(max_width_m=span, min_size_m=LINK_HALF_WIDTH)


def parse_task(task: str | Task | None) -> Task | None:
    """``None``/"prototype": the prototype's own task; "ball": the unit ball; "ball:R":
    a ball of radius R; a ``.json`` path: a task dict (``Task.to_dict`` format)."""
    if task is None or isinstance(task, Task):
        return task
    text = str(task).strip()
    if text == "prototype":
        return None
    if text == "ball":
        return BallTask()
    if text.startswith("ball:"):
        try:
            radius = float(text[5:])
        except ValueError:
            raise InvalidInputError(f"bad task {text!r}: ball:R needs a number R") from None
        if not (np.isfinite(radius) and radius > 0):
            raise InvalidInputError(f"bad task {text!r}: the radius must be > 0")
        return BallTask(radius)
    path = Path(text)
    if path.suffix == ".json":
        return task_from_dict(read_json_object(path, "task file"))
    raise InvalidInputError(
        f"unknown task {text!r}; valid: 'prototype', 'ball', 'ball:R', or a task .json file"
    )


def search_friction(proto_friction: Friction | None, friction: float | None) -> Friction | None:
    """Contact model of the search: the prototype's unless ``friction`` (mu) is given."""
    if friction is None:
        return proto_friction
    mu = float(friction)
    if not (np.isfinite(mu) and mu >= 0):
        raise InvalidInputError(f"friction must be a finite mu >= 0, got {friction}")
    if mu == 0:
        return None
    edges = proto_friction.edges if proto_friction is not None else constants.DEFAULT_EDGES
    return Friction(mu, edges)


def write_json_atomic(data: dict[str, Any], out: str | os.PathLike[str]) -> Path | None:
    """Write ``data`` (made JSON-ready: NaN and infinity become null) to ``out``
    atomically, keeping a replaced file's mode (:func:`planner.outfile.write_json`):
    ``out`` is either the whole plan or untouched; ``-`` is standard output."""
    from planner import outfile

    return outfile.write_json(jsonable(data), out)


def check_out(out: str | os.PathLike[str] | None) -> None:
    """Refuse a bad ``--out`` before any work (:func:`planner.outfile.check_file`)."""
    if out is None:
        return
    from planner import outfile

    outfile.check_file(out)


def smallest_width(vertices: np.ndarray) -> float:
    """Smallest width [m] of the convex hull over its facet normals, in bounded memory
    (:func:`planner.mesh.width.smallest_width`: hill climbing to each facet's antipodal
    vertex, never a vertices x facets array)."""
    from planner.mesh.width import smallest_width as hull_width

    return hull_width(vertices)


def check_size(mesh: ObjectMesh) -> None:
    """Raise :class:`InvalidInputError` if the object is far too large or small."""
    limits = size_limits()
    largest = float(np.max(mesh.extents))
    if largest < limits.min_size_m:
        raise InvalidInputError(
            f"object too small for the hand: largest side {largest * 1e3:.1f} mm < "
            f"{limits.min_size_m * 1e3:.0f} mm (the fingertip radius); use --scale?"
        )
    width = smallest_width(mesh.vertices)
    if width > limits.max_width_m:
        raise InvalidInputError(
            f"object too large for the hand: smallest width {width:.3f} m > "
            f"{limits.max_width_m:.3f} m (the hand's open span); use --scale?"
        )


class MeshLoader:
    """Loads each mesh file once per plan: the portfolio's prototypes share the
    (immutable) solid instead of repairing a large mesh again, and a plan whose time
    budget ran out still reports what was loaded (:attr:`loaded`)."""

    def __init__(self) -> None:
        self.loaded: tuple[Any, ObjectMesh] | None = None  # (file key, solid)
        self.held: ObjectMesh | None = None

    @classmethod
    def holding(cls, mesh: ObjectMesh) -> MeshLoader:
        """A loader that gives ``mesh`` for any path (a mesh with no file)."""
        loader = cls()
        loader.held = mesh
        return loader

    def load(self, mesh_path: str | os.PathLike[str], scale: float | None) -> ObjectMesh:
        """:func:`planner.mesh.load_solid` of the file, or the solid already loaded."""
        from planner.mesh import load_solid

        if self.held is not None:
            return self.held
        try:
            st = os.stat(mesh_path)
            key = (os.path.realpath(mesh_path), st.st_mtime_ns, st.st_size, scale)
        except OSError:
            return load_solid(mesh_path, scale=scale)  # load_solid says what is wrong
        if self.loaded is not None and self.loaded[0] == key:
            return self.loaded[1]
        mesh = load_solid(mesh_path, scale=scale)
        self.loaded = (key, mesh)
        return mesh

    def mesh_of(self, mesh_path: str | os.PathLike[str]) -> ObjectMesh | None:
        """The solid loaded from ``mesh_path``, if any."""
        if self.held is not None:
            return self.held
        if self.loaded is not None and self.loaded[0][0] == os.path.realpath(mesh_path):
            return self.loaded[1]
        return None
