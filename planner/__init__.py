"""planner: whole-hand grasp synthesis from generalized prototypes (Pollard).

The public API re-exported here follows the paper's stages: contact wrenches
(section 3), task wrench spaces and grasp quality (section 5, eqs. 1-4), the
generalized grasp prototype with its contact quality measure (sections 6-8, eqs. 5-6),
and the runtime synthesis on 3-D meshes (sections 10-11).

The names are imported when first used (PEP 562), so that ``import planner.cli`` (every
``grasp`` command, ``grasp --help`` and its one-line errors) does not load scipy,
trimesh and the rest before it needs them.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from planner.exceptions import (
    InvalidInputError,
    MeshError,
    ModelError,
    PlannerError,
    PrototypeError,
)

if TYPE_CHECKING:
    from planner.generalized_prototype import GeneralizedPrototype
    from planner.grasp_prototype import GraspPrototype, available_prototypes, load_prototype
    from planner.mesh import ObjectMesh, load_mesh
    from planner.quality import HullFacets, grasp_quality, hull_facets
    from planner.synthesis import ContactSynthesis, synthesize_contacts
    from planner.task import BallTask, EllipsoidTask, PolytopeTask, Task, task_from_dict
    from planner.wrench import Friction, contact_wrenches, rotation_block

__version__ = "0.1.0"

#: Public name -> the module that defines it.
_LAZY = {
    "GeneralizedPrototype": "planner.generalized_prototype",
    "GraspPrototype": "planner.grasp_prototype",
    "available_prototypes": "planner.grasp_prototype",
    "load_prototype": "planner.grasp_prototype",
    "ObjectMesh": "planner.mesh",
    "load_mesh": "planner.mesh",
    "HullFacets": "planner.quality",
    "grasp_quality": "planner.quality",
    "hull_facets": "planner.quality",
    "ContactSynthesis": "planner.synthesis",
    "synthesize_contacts": "planner.synthesis",
    "BallTask": "planner.task",
    "EllipsoidTask": "planner.task",
    "PolytopeTask": "planner.task",
    "Task": "planner.task",
    "task_from_dict": "planner.task",
    "Friction": "planner.wrench",
    "contact_wrenches": "planner.wrench",
    "rotation_block": "planner.wrench",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'planner' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY])


__all__ = [
    "InvalidInputError",
    "MeshError",
    "ModelError",
    "PlannerError",
    "PrototypeError",
    "GeneralizedPrototype",
    "GraspPrototype",
    "available_prototypes",
    "load_prototype",
    "ObjectMesh",
    "load_mesh",
    "HullFacets",
    "grasp_quality",
    "hull_facets",
    "ContactSynthesis",
    "synthesize_contacts",
    "BallTask",
    "EllipsoidTask",
    "PolytopeTask",
    "Task",
    "task_from_dict",
    "Friction",
    "contact_wrenches",
    "rotation_block",
]
