"""Grasp prototypes as data (paper section 4): an example object and a good grasp of it.

A prototype file (JSON) holds the prototype object (a mesh path, relative to the
repository's ``objects/`` folder or absolute), the contact points and outward normals
in the object frame (origin at the object's centre of mass, metres), the contact model,
the task and the torque scale ``lam``. Hand prototypes (issue 6) add the hand pose and
which link makes each contact. :meth:`GraspPrototype.generalize` builds the GGP.

Built-in prototypes live in ``planner/data/prototypes/``; :func:`available_prototypes`
lists them.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from planner.exceptions import InvalidInputError
from planner.generalized_prototype import GeneralizedPrototype
from planner.jsonfile import read_json_object
from planner.quality import grasp_quality
from planner.task import BallTask, Task, task_from_dict
from planner.wrench import Friction, as_friction, contact_wrenches

DATA_DIR = Path(__file__).parent / "data" / "prototypes"
OBJECTS_DIR = Path(__file__).resolve().parents[1] / "objects"


@dataclass(frozen=True, eq=False)
class GraspPrototype:
    """A prototype grasp.

    Attributes:
        name: Short identifier.
        object_path: The prototype object's mesh file.
        points: ``(c, 3)`` contact points [m], object frame (origin at the COM).
        normals: ``(c, 3)`` outward unit normals at the contacts.
        torque_scale: ``lam`` [1/m]: 1 / the largest COM-to-surface distance.
        friction: Contact model of the prototype's contacts (``None``: frictionless).
        task: Task wrench space.
        quality: ``Q_proto`` as recorded when the prototype was authored.
        links: Which hand link makes each contact (hand prototypes), else empty.
        extra: Further fields of the file (hand pose, notes), kept as they are.
    """

    name: str
    object_path: Path
    points: NDArray[np.float64]
    normals: NDArray[np.float64]
    torque_scale: float
    friction: Friction | None = None
    task: Task = field(default_factory=BallTask)
    quality: float = 0.0
    links: tuple[str, ...] = ()
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def n_contacts(self) -> int:
        return int(self.points.shape[0])

    def wrenches(self) -> NDArray[np.float64]:
        """The prototype's contact wrenches ``(c, k, 6)``."""
        return contact_wrenches(
            self.points, self.normals, torque_scale=self.torque_scale, friction=self.friction
        )

    def generalize(self) -> GeneralizedPrototype:
        """The generalized grasp prototype ``GGP(TS, Q)`` (paper section 6)."""
        return GeneralizedPrototype.from_wrenches(self.wrenches(), self.task)

    def to_dict(self) -> dict[str, Any]:
        obj = self.object_path
        try:
            obj_text = str(obj.resolve().relative_to(OBJECTS_DIR))
        except ValueError:
            obj_text = str(obj)
        data: dict[str, Any] = {
            "name": self.name,
            "object": obj_text,
            "points": self.points.tolist(),
            "normals": self.normals.tolist(),
            "torque_scale": self.torque_scale,
            "friction": None
            if self.friction is None
            else {"mu": self.friction.mu, "edges": self.friction.edges},
            "task": self.task.to_dict(),
            "quality": self.quality,
            "links": list(self.links),
        }
        data.update(self.extra)
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, base: Path | None = None) -> GraspPrototype:
        try:
            obj = Path(data["object"])
            points = np.asarray(data["points"], dtype=float)
            normals = np.asarray(data["normals"], dtype=float)
            lam = float(data["torque_scale"])
        except (KeyError, TypeError, ValueError) as exc:
            raise InvalidInputError(f"prototype is missing or has a bad field: {exc}") from None
        if not obj.is_absolute():
            obj = (
                (OBJECTS_DIR / obj) if (OBJECTS_DIR / obj).exists() or base is None else base / obj
            )
        fr = data.get("friction")
        known = {"name", "object", "points", "normals", "torque_scale", "friction", "task"}
        known |= {"quality", "links"}
        if points.ndim != 2 or points.shape[1] != 3 or points.shape != normals.shape:
            raise InvalidInputError(
                f"prototype points {points.shape} and normals {normals.shape} must be (c, 3)"
            )
        return cls(
            name=str(data.get("name", obj.stem)),
            object_path=obj,
            points=points,
            normals=normals,
            torque_scale=lam,
            friction=None if fr is None else as_friction((fr["mu"], fr["edges"])),
            task=task_from_dict(data.get("task", {"type": "ball", "radius": 1.0})),
            quality=float(data.get("quality", 0.0)),
            links=tuple(data.get("links", ())),
            extra={k: v for k, v in data.items() if k not in known},
        )

    def save(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n")


def available_prototypes() -> list[str]:
    """Names of the built-in prototypes."""
    return sorted(p.stem for p in DATA_DIR.glob("*.json"))


def load_prototype(name_or_path: str | Path) -> GraspPrototype:
    """A built-in prototype by name, or a prototype JSON file by path.

    The contacts' quality is recomputed on loading (a few ms to a few tens of ms).

    Raises:
        InvalidInputError: Unknown name (the message lists the valid ones), a file that
            is not valid JSON or is malformed (the message names the file), or one whose
            contacts are not force closure (Q = 0).
    """
    path = Path(name_or_path)
    if path.suffix != ".json":
        path = DATA_DIR / f"{name_or_path}.json"
        if not path.exists():
            raise InvalidInputError(
                f"unknown prototype {str(name_or_path)!r}; available: {available_prototypes()}"
            )
    data = read_json_object(path, "prototype file")
    try:
        proto = GraspPrototype.from_dict(data, base=path.parent)
        quality = grasp_quality(proto.wrenches(), proto.task)
    except (InvalidInputError, KeyError, TypeError, ValueError) as exc:
        raise InvalidInputError(f"prototype file {path} is malformed: {exc}") from None
    if not quality > 0.0:
        raise InvalidInputError(
            f"prototype file {path} is not force closure (Q_proto = 0): its contacts cannot "
            "resist every wrench"
        )
    return proto
