"""planner: whole-hand grasp synthesis from generalized prototypes (Pollard).

The public API re-exported here follows the paper's stages: contact wrenches
(section 3), task wrench spaces and grasp quality (section 5, eqs. 1-4), the
generalized grasp prototype with its contact quality measure (sections 6-8, eqs. 5-6),
and the runtime synthesis on 3-D meshes (sections 10-11).
"""

from planner.exceptions import (
    InvalidInputError,
    MeshError,
    ModelError,
    PlannerError,
    PrototypeError,
)
from planner.generalized_prototype import GeneralizedPrototype
from planner.grasp_prototype import GraspPrototype, available_prototypes, load_prototype  # noqa: E402

# The 3-D runtime (paper sections 10-11). Imported last: these modules use the core.
from planner.mesh import ObjectMesh, load_mesh  # noqa: E402
from planner.quality import HullFacets, grasp_quality, hull_facets
from planner.synthesis import ContactSynthesis, synthesize_contacts  # noqa: E402
from planner.task import BallTask, EllipsoidTask, PolytopeTask, Task, task_from_dict
from planner.wrench import Friction, contact_wrenches, rotation_block

__version__ = "0.1.0"

__all__ = [
    "BallTask",
    "ContactSynthesis",
    "GraspPrototype",
    "ObjectMesh",
    "available_prototypes",
    "load_mesh",
    "load_prototype",
    "synthesize_contacts",
    "EllipsoidTask",
    "Friction",
    "GeneralizedPrototype",
    "HullFacets",
    "InvalidInputError",
    "MeshError",
    "ModelError",
    "PlannerError",
    "PolytopeTask",
    "PrototypeError",
    "Task",
    "contact_wrenches",
    "grasp_quality",
    "hull_facets",
    "rotation_block",
    "task_from_dict",
]
