"""The plan: what ``grasp plan`` writes, as typed frozen sections (design section 8).

:class:`Plan` is the one contract between the planner and its readers (the CLI, the
viewer, ``grasp batch``, the grasp library, ``grasp bench plan``): ``Plan.to_json()``
gives the JSON object written to disk, ``Plan.from_json()`` reads one back (exactly:
see :mod:`planner.pipeline.jsonio`), and :func:`plan_schema` is its JSON Schema, kept
in ``docs/plan.schema.json``. Poses and points are in the target object's frame (origin
at its centre of mass), metres; quaternions are wxyz; qualities are in the task's
wrench units (eqs. 3-6).

Sections typed as ``dict[str, Any]`` are other modules' own records, kept as they are:
the task (``Task.to_dict``), the search certificate, a squeeze mode
(``SqueezeResult.to_dict``), the mesh repair and the convex decomposition.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from planner.pipeline import jsonio
from planner.pipeline.jsonio import optional, refined

SCHEMA_ID = "urn:planner:plan.schema.json"
STATUSES = ("ok", "no_grasp", "error")
_VEC3 = {"minItems": 3, "maxItems": 3}
_QUAT = {"minItems": 4, "maxItems": 4}
_SQUEEZE_MODE = {"required": ["passed", "directions"]}


@dataclass(frozen=True)
class ObjectInfo:
    """The target object as loaded (a closed solid; file coordinates after scaling).

    Attributes:
        path: The mesh file.
        faces: Faces of the solid planned on.
        watertight: Every edge shared by two faces.
        volume_m3: Enclosed volume [m^3].
        density_kg_m3: Density of the squeeze test [kg/m^3].
        mass_kg: Mass [kg].
        com: (3,) centre of mass in file coordinates after scaling [m].
        com_frame: What ``com`` is relative to.
        scale: Factor applied to the file's coordinates.
        extents_m: (3,) axis-aligned extents [m].
        max_radius_m: Largest distance of a vertex from the centre of mass [m].
        sha256: Digest of the validated vertices and faces.
        repairs: What the loader repaired, in words.
        warnings: Non-fatal problems, in words.
        repair: How the file was made a solid (``planner.mesh.solid``).
        decomposition: The convex decomposition of the collision model.
    """

    path: str
    faces: int | None = optional()
    watertight: bool | None = optional()
    volume_m3: float | None = optional()
    density_kg_m3: float | None = optional()
    mass_kg: float | None = optional()
    com: tuple[float, ...] | None = optional(_VEC3)
    com_frame: str | None = optional()
    scale: float | None = optional()
    extents_m: tuple[float, ...] | None = optional(_VEC3)
    max_radius_m: float | None = optional()
    sha256: str | None = optional()
    repairs: tuple[str, ...] | None = optional()
    warnings: tuple[str, ...] | None = optional()
    repair: dict[str, Any] | None = optional()
    decomposition: dict[str, Any] | None = optional()


@dataclass(frozen=True)
class ContactModel:
    """The search's contact model.

    Attributes:
        type: "frictionless" or "coulomb".
        mu: Friction coefficient (0 without friction).
        edges: Edges of the linearized friction cone (0 without friction).
    """

    type: str = refined({"enum": ["frictionless", "coulomb"]})
    mu: float = refined({"minimum": 0})
    edges: int = refined({"minimum": 0})


@dataclass(frozen=True)
class SearchContact:
    """One contact of the search's grasp, in the object frame.

    Attributes:
        link: The hand link (contact site) of the prototype contact.
        point: (3,) contact point [m].
        normal: (3,) outward unit normal.
        contact_quality: cq_i (eq. 6).
        kind: "face", "edge" or "vertex" contact.
    """

    link: str
    point: tuple[float, ...] = refined(_VEC3)
    normal: tuple[float, ...] = refined(_VEC3)
    contact_quality: float
    kind: str


@dataclass(frozen=True)
class SearchInfo:
    """How the orientation search ran.

    Attributes:
        source: "orientation search" or "the ranking's coarse search".
        covering_deg: Covering radius of the orientation grid [deg].
        top_k: Orientations handed to the placement.
        top_k_quality: Exact Q of each, best first.
        top_k_lower_bound: GGP bound of each.
        timings_s: Seconds per search phase.
    """

    source: str
    covering_deg: float
    top_k: int
    top_k_quality: tuple[float, ...]
    top_k_lower_bound: tuple[float, ...]
    timings_s: dict[str, Any]


@dataclass(frozen=True)
class HandPoseInfo:
    """The hand's configuration, in the target object's frame (null: not placed).

    Attributes:
        qpos: (9,) joint angles [rad], ``joint_names`` order (null entries: no
            attempt ran).
        joint_names: The joints, in order.
        palm_pos: (3,) palm position [m].
        palm_wxyz: (4,) palm orientation.
        frame: The frame of the pose, in words.
    """

    qpos: tuple[float | None, ...] | None
    palm_pos: tuple[float | None, ...] | None = refined(_VEC3)
    palm_wxyz: tuple[float | None, ...] | None = refined(_QUAT)
    joint_names: tuple[str, ...] | None = optional()
    frame: str | None = optional()


@dataclass(frozen=True)
class IKInfo:
    """IK residuals of the placed hand (before settling).

    Attributes:
        converged: Every contact within 1 mm and 20 degrees of its target.
        max_position_error_m: Largest contact-site distance from its target [m].
        max_normal_error_deg: Largest link-normal error [deg].
    """

    converged: bool
    max_position_error_m: float | None
    max_normal_error_deg: float | None


@dataclass(frozen=True)
class CollisionInfo:
    """MuJoCo's collision check of the placed hand.

    Attributes:
        max_penetration_m: Largest hand-object penetration [m].
        self_collision: Whether two hand geoms penetrate each other.
    """

    max_penetration_m: float | None
    self_collision: bool | None


@dataclass(frozen=True)
class RealizedContact:
    """One contact MuJoCo reports between the placed hand and the object.

    Attributes:
        link: The prototype's contact site.
        point: (3,) contact point [m].
        normal: (3,) the object's outward unit normal.
        contact_quality: cq_i at its prototype contact (eq. 6).
        margin: cq_i - t (link-wise and fingertip placements inside the regions; >= 0:
            in its region).
    """

    link: str
    point: tuple[float, ...] = refined(_VEC3)
    normal: tuple[float, ...] = refined(_VEC3)
    contact_quality: float | None
    margin: float | None


@dataclass(frozen=True)
class Realized:
    """The realized contacts of the placed hand and their quality.

    Attributes:
        quality: Exact Q of the realized contacts (eqs. 3-4).
        lower_bound: Their GGP bound min_i cq_i (eq. 6).
        n_contacts: Realized contacts.
        palm_contact: Whether the palm is one of them.
        contacts: The contacts, prototype order.
    """

    quality: float | None
    lower_bound: float | None
    n_contacts: int
    contacts: tuple[RealizedContact, ...]
    palm_contact: bool | None = optional()


@dataclass(frozen=True)
class Squeeze:
    """The squeeze test in MuJoCo, per contact mode (``SqueezeResult.to_dict``, or a
    skipped entry with ``passed`` null and ``skipped`` saying why).

    Attributes:
        frictionless: condim 1, the paper's contact model.
        friction: Elliptic cones, mu 0.6 (the protocol of DexGraspBench).
    """

    frictionless: dict[str, Any] = refined(_SQUEEZE_MODE)
    friction: dict[str, Any] = refined(_SQUEEZE_MODE)


@dataclass(frozen=True)
class PlacementInfo:
    """How the hand was placed.

    Attributes:
        success: A pose passed the checks and the required squeeze.
        method: The placement strategy that found the pose.
        in_regions: Every realized contact has cq_i >= t > 0 (the link-wise and the
            fingertip placements inside the regions only).
        threshold: The region threshold t of those placements (None for the others).
        threshold_rule: How t was chosen, in words.
        squeeze_tests: Poses squeeze-tested.
        attempts: Placement attempts.
        reasons: Why each rejected attempt was rejected.
        timings_s: Seconds per placement phase.
        orientation_wxyz: (4,) the orientation R (object -> prototype frame) at which
            ``realized``'s contact qualities and bound are evaluated: the plan's
            ``orientation_wxyz``, or near it when the placement refined it (the
            carried strategy: eq. 6 bounds Q at every orientation).
    """

    success: bool
    method: str
    in_regions: bool
    threshold: float | None
    threshold_rule: str
    squeeze_tests: int
    attempts: int
    reasons: tuple[str, ...]
    timings_s: dict[str, Any]
    orientation_wxyz: tuple[float, ...] | None = optional(_QUAT)


@dataclass(frozen=True)
class PortfolioEntry:
    """One prototype planned with (``--prototype auto`` or ``library``).

    Attributes:
        prototype: Its name.
        status: Its plan's status.
        reasons: Its plan's reasons.
        total_s: Its plan's time [s].
        timings_s: Its plan's seconds per stage.
    """

    prototype: str
    status: str
    reasons: tuple[str, ...]
    total_s: float
    timings_s: dict[str, Any]


@dataclass(frozen=True)
class RankEntry:
    """One library prototype in the ranking by the bound.

    Attributes:
        prototype: Its name.
        best_bound: Its best GGP bound over the coarse grid.
        prototype_quality: Its Q_proto.
        search_s: Seconds of its coarse search.
        used: Whether it was planned with.
        why: Why it was or was not planned with.
    """

    prototype: str
    best_bound: float
    prototype_quality: float
    search_s: float
    used: bool
    why: str


@dataclass(frozen=True)
class Selection:
    """``--prototype library``: how the prototype was chosen.

    Attributes:
        method: The ranking rule, in words.
        covering_deg: Covering radius of the shared coarse grid [deg].
        ranking: Every library prototype, best bound first.
        chosen: The prototype of the plan.
        timings_s: Seconds of the ranking.
    """

    method: str
    covering_deg: float
    ranking: tuple[RankEntry, ...]
    chosen: str | None
    timings_s: dict[str, Any]


@dataclass(frozen=True)
class BudgetInfo:
    """The time budget that ran out.

    Attributes:
        budget_s: The budget [s].
        ran_out_in: The stage it ran out in.
        elapsed_s: Seconds when it was noticed.
    """

    budget_s: float | None
    ran_out_in: str
    elapsed_s: float


@dataclass(frozen=True)
class GraspEntry:
    """One validated grasp of ``grasp plan --grasps N`` (the plan's fields of that grasp;
    the plan's top-level fields are its first grasp's).

    Attributes:
        prototype: The prototype of the grasp.
        task: Its task wrench space.
        contact_model: Its search's contact model.
        orientation_index: Index of its orientation among that prototype's top k.
        orientation_wxyz: (4,) that orientation R (object -> prototype frame).
        prototype_quality: Q_proto.
        lower_bound: The search's GGP bound there (eq. 6).
        quality: Exact Q of the search's contacts there.
        contacts: The search's contacts there.
        hand: The placed hand.
        ik: IK residuals.
        collision: Collision check.
        realized: The realized contacts.
        squeeze: The squeeze test per mode.
        placement: How the hand was placed.
        validated_by: The squeeze entries that had to pass.
    """

    prototype: str
    task: dict[str, Any]
    contact_model: ContactModel
    orientation_index: int
    orientation_wxyz: tuple[float, ...] = refined(_QUAT)
    prototype_quality: float
    lower_bound: float
    quality: float
    contacts: tuple[SearchContact, ...]
    hand: HandPoseInfo
    ik: IKInfo
    collision: CollisionInfo
    realized: Realized
    squeeze: Squeeze
    placement: PlacementInfo
    validated_by: tuple[str, ...]


GRASP_FIELDS = tuple(f.name for f in dataclasses.fields(GraspEntry))


@dataclass(frozen=True)
class Plan:
    """A grasp plan of one mesh (``grasp plan``'s JSON object).

    Attributes:
        status: "ok" (a validated grasp), "no_grasp" (``reasons`` says why) or "error"
            (a batch's plan that failed).
        reasons: Why there is no validated grasp (empty when "ok").
        object: The target object.
        prototype: The prototype planned with.
        task: The task wrench space (``Task.to_dict``).
        contact_model: The search's contact model.
        orientation_index: Index of the orientation used among the search's top k.
        orientation_wxyz: (4,) that orientation R (object -> prototype frame).
        prototype_quality: Q_proto.
        lower_bound: The search's GGP bound at that orientation (eq. 6).
        quality: Exact Q of the search's contacts there (eqs. 3-4).
        contacts: The search's contacts there.
        certificate: The orientation search's optimality certificate.
        search: How the search ran.
        hand: The placed hand.
        ik: IK residuals.
        collision: Collision check.
        realized: The realized contacts.
        squeeze: The squeeze test per mode.
        placement: How the hand was placed (absent when no placement ran).
        validated_by: The squeeze entries that must pass.
        timings_s: Seconds per stage.
        versions: Versions of the planner and its main dependencies.
        portfolio: Every prototype planned with, in order.
        selection: The library ranking (``--prototype library``).
        budget: The time budget, when it ran out.
        traceback: A batch's "error" plan: where the planner failed.
        grasps: ``--grasps N`` (N > 1): every validated grasp, each from a different
            orientation or prototype, best realized bound first, then best realized Q;
            the top-level grasp fields are the first one's.
    """

    status: str = refined({"enum": list(STATUSES)})
    reasons: tuple[str, ...]
    object: ObjectInfo
    prototype: str | None = optional()
    task: dict[str, Any] | None = optional()
    contact_model: ContactModel | None = optional()
    orientation_index: int | None = optional()
    orientation_wxyz: tuple[float, ...] | None = optional(_QUAT)
    prototype_quality: float | None = optional()
    lower_bound: float | None = optional()
    quality: float | None = optional()
    contacts: tuple[SearchContact, ...] | None = optional()
    certificate: dict[str, Any] | None = optional()
    search: SearchInfo | None = optional()
    hand: HandPoseInfo | None = optional()
    ik: IKInfo | None = optional()
    collision: CollisionInfo | None = optional()
    realized: Realized | None = optional()
    squeeze: Squeeze | None = optional()
    placement: PlacementInfo | None = optional()
    validated_by: tuple[str, ...] | None = optional()
    timings_s: dict[str, Any] | None = optional()
    versions: dict[str, Any] | None = optional()
    portfolio: tuple[PortfolioEntry, ...] | None = optional()
    selection: Selection | None = optional()
    budget: BudgetInfo | None = optional()
    traceback: str | None = optional()
    grasps: tuple[GraspEntry, ...] | None = optional()

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def grasp(self) -> GraspEntry:
        """The plan's top-level grasp as an entry (the plan must be validated)."""
        return GraspEntry(**{name: getattr(self, name) for name in GRASP_FIELDS})

    def with_grasp(self, entry: GraspEntry) -> Plan:
        """The plan with ``entry``'s fields at the top level."""
        return dataclasses.replace(self, **{n: getattr(entry, n) for n in GRASP_FIELDS})

    def to_json(self) -> dict[str, Any]:
        """The plan's JSON object (plain data, no NaN: ``json.dumps(allow_nan=False)``)."""
        return jsonio.to_json(self)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Plan:
        """The plan of a JSON object (as :meth:`to_json` writes it).

        Raises:
            InvalidInputError: not a plan (a missing or unknown key, a wrong type).
        """
        plan: Plan = jsonio.from_json(cls, data)
        return plan


def plan_schema() -> dict[str, Any]:
    """The plan's JSON Schema (draft 2020-12); ``docs/plan.schema.json`` is this."""
    return jsonio.schema_of(Plan, schema_id=SCHEMA_ID, title="grasp plan")
