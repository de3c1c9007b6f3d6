"""The stages of one prototype's plan, with typed results: load -> synthesize -> place
-> validate (design sections 1, 7, 8).

- :func:`load_stage` -> :class:`Loaded`: the options checked, the prototype, the task,
  the contact model, the object as a closed solid (size-checked), the squeeze setup.
- :func:`synthesize_stage` -> :class:`Synthesized`: the orientation search and contacts
  (:func:`planner.synthesis.synthesize_contacts`), or a ready synthesis.
- :func:`place_stage` -> :class:`Placed`: the hand placement (approach-and-close, or
  link-wise inside the regions). The placement asks a :class:`Validator` about every
  pose that passes its checks and goes on while the validator vetoes; each answer is a
  :class:`PoseCheck`, kept in order in ``Placed.checks``.
- :func:`validate_stage` -> :class:`Validation`: the verdict and the plan's ``squeeze``
  section from the checks (the pose returned is the last one checked).

The default validator is :class:`SqueezeValidator` (:mod:`planner.pipeline.validate`).
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from planner import budget
from planner.exceptions import InvalidInputError
from planner.pipeline import constants
from planner.pipeline.inputs import MeshLoader, check_size, parse_task, search_friction
from planner.task import Task
from planner.wrench import Friction

if TYPE_CHECKING:
    from planner.grasp_prototype import GraspPrototype
    from planner.hand.squeeze import SqueezeConfig, SqueezeResult
    from planner.mesh import ObjectMesh
    from planner.synthesis import ContactSynthesis


@dataclass(frozen=True)
class PlanOptions:
    """The options of one prototype's plan (``grasp plan``'s, the viewer's, a batch's).

    Attributes:
        task: The task wrench space (:func:`planner.pipeline.inputs.parse_task`); None
            keeps the prototype's.
        friction: mu of the search's contact model; None: the prototype's own model.
        scale: Factor applied to the file's coordinates (0.001 for millimetres).
        covering_deg: Covering radius of the orientation search grid [deg].
        top_k: Distinct orientations the search hands to the placement.
        seed: Seed of the placement's random generator.
        squeeze_config: A :class:`planner.hand.squeeze.SqueezeConfig` (None: the
            protocol's, with ``DENSITY``).
        require: Squeeze mode(s) that must pass: "frictional", "frictionless", "both".
        grasps: Validated grasps wanted, at most (each from a different orientation or
            prototype); the search keeps at least this many orientations.
    """

    task: str | Task | None = None
    friction: float | None = None
    scale: float | None = None
    covering_deg: float = constants.DEFAULT_COVERING_DEG
    top_k: int = constants.DEFAULT_TOP_K
    seed: int = 0
    squeeze_config: SqueezeConfig | None = None
    require: str = constants.DEFAULT_REQUIRE
    grasps: int = 1

    def check(self) -> None:
        """Raise :class:`InvalidInputError` for a bad option."""
        if not (np.isfinite(self.covering_deg) and self.covering_deg > 0) or self.top_k < 1:
            raise InvalidInputError(
                f"need covering_deg > 0 and top_k >= 1; got {self.covering_deg}, {self.top_k}"
            )
        if not (isinstance(self.grasps, int) and self.grasps >= 1):
            raise InvalidInputError(f"grasps must be an integer >= 1, got {self.grasps!r}")
        if self.require not in constants.REQUIRE_CHOICES:
            raise InvalidInputError(
                f"require must be one of {constants.REQUIRE_CHOICES}, got {self.require!r}"
            )

    @property
    def required(self) -> tuple[str, ...]:
        """The squeeze modes that must pass, in the order they are run."""
        return ("frictionless", "frictional") if self.require == "both" else (self.require,)


@dataclass(frozen=True, eq=False)
class Loaded:
    """The load stage's result.

    Attributes:
        mesh_path: The mesh file, as given.
        mesh: The object, a closed solid (object frame: origin at its centre of mass).
        prototype: The hand prototype, with the chosen task.
        friction: The search's contact model (None: frictionless).
        squeeze_config: The squeeze test's settings.
        required: The squeeze modes that must pass, in order.
    """

    mesh_path: str
    mesh: ObjectMesh
    prototype: GraspPrototype
    friction: Friction | None
    squeeze_config: SqueezeConfig
    required: tuple[str, ...]


@dataclass(frozen=True, eq=False)
class Synthesized:
    """The synthesis stage's result.

    Attributes:
        synthesis: The top-k orientations and their contacts, best first.
        searched: Whether this plan ran the search (False: a ready synthesis, e.g. the
            library ranking's coarse one).
        covering_deg: The grid's covering radius [deg].
    """

    synthesis: ContactSynthesis
    searched: bool
    covering_deg: float


class PlacedHand(Protocol):
    """What the pipeline reads of a placement (``planner.hand.placement.Placement``
    and ``planner.hand.placement.linkwise.Placement`` both are one; poses in the object frame)."""

    success: bool
    reasons: tuple[str, ...]
    joints: Any
    palm_pos: Any
    palm_wxyz: Any
    orientation_index: int
    rotation: Any
    ik: Any
    collision: Any
    contacts: tuple[Any, ...]
    quality: float
    lower_bound: float
    attempts: int
    timings_s: dict[str, float]
    method: str


@dataclass(frozen=True, eq=False)
class PoseCheck:
    """A validator's answer for one pose.

    Attributes:
        results: Squeeze result per mode run ("frictionless", "frictional"); None: not
            run because the contacts have no frictionless force closure.
        veto: Why the pose is rejected, or None: accepted.
        seconds: Time spent [s].
    """

    results: dict[str, SqueezeResult | None]
    veto: str | None
    seconds: float


class Validator(Protocol):
    """Judges a placed hand pose that passed the placement's checks."""

    def check(self, loaded: Loaded, placed: PlacedHand) -> PoseCheck:
        """The pose's check; a veto makes the placement try another pose."""
        ...


@dataclass(frozen=True, eq=False)
class Placed:
    """The placement stage's result.

    Attributes:
        placement: The placement (None: none ran, ``reasons`` says why).
        linkwise: Whether it was the link-wise placement inside the regions.
        checks: The validator's answer for each pose it was asked about, in order.
        reasons: Why no placement ran (no force closure, no hand links).
        tips: Whether the pose is the fingertip placement's inside the regions
            (:mod:`planner.hand.placement.tips`; one threshold t > 0, like link-wise).
    """

    placement: PlacedHand | None
    linkwise: bool
    checks: tuple[PoseCheck, ...]
    reasons: tuple[str, ...] = ()
    tips: bool = False

    @property
    def held_to_regions(self) -> bool:
        """The placement checks every realized contact against one threshold t > 0."""
        return self.linkwise or self.tips


@dataclass(frozen=True, eq=False)
class Validation:
    """The validation stage's result.

    Attributes:
        validated: A placed pose passed every required mode.
        required: The modes that had to pass.
        squeeze: The plan's ``squeeze`` entries by key ("frictionless", "friction").
        seconds: Time in the validator's checks [s].
    """

    validated: bool
    required: tuple[str, ...]
    squeeze: dict[str, dict[str, Any]]
    seconds: float


def load_stage(
    mesh_path: str | os.PathLike[str],
    prototype: str | GraspPrototype,
    options: PlanOptions,
    loader: MeshLoader,
) -> Loaded:
    """Check the options, load the prototype and the object (bad input raises
    :class:`InvalidInputError`)."""
    from planner.grasp_prototype import load_prototype
    from planner.hand.squeeze import SqueezeConfig

    options.check()
    proto = load_prototype(prototype) if isinstance(prototype, str) else prototype
    chosen_task = parse_task(options.task)
    if chosen_task is not None:
        proto = dataclasses.replace(proto, task=chosen_task)
    fr = search_friction(proto.friction, options.friction)
    mesh = loader.load(mesh_path, options.scale)  # a closed solid, simplified above budget
    budget.check("load")
    if mesh.volume is None or not mesh.volume > 0:
        raise InvalidInputError(
            f"{mesh_path}: the mesh is not closed (no volume): mass and squeeze need a solid"
        )
    check_size(mesh)
    cfg = options.squeeze_config or SqueezeConfig(density=constants.DENSITY)
    return Loaded(str(mesh_path), mesh, proto, fr, cfg, options.required)


def synthesize_stage(
    loaded: Loaded, options: PlanOptions, synthesis: ContactSynthesis | None = None
) -> Synthesized:
    """The orientation search (paper Secs. 10-11), unless ``synthesis`` is given; a mesh
    of fewer than ``constants.MIN_FACE_SAMPLES`` faces gets about that many face
    candidates (:func:`planner.synthesis.face_spacing_for`)."""
    from planner.synthesis import face_spacing_for, synthesize_contacts

    if synthesis is not None:
        return Synthesized(synthesis, False, constants.RANK_COVERING_DEG)
    found = synthesize_contacts(
        loaded.mesh,
        loaded.prototype,
        friction=loaded.friction,
        covering_deg=options.covering_deg,
        top_k=max(options.top_k, options.grasps, _whole_hand_top_k(loaded)),
        face_spacing=face_spacing_for(loaded.mesh, constants.MIN_FACE_SAMPLES),
    )
    return Synthesized(found, True, options.covering_deg)


def _why_not_placed(loaded: Loaded, synthesized: Synthesized) -> tuple[str, ...]:
    """Why no placement can run (empty: it can)."""
    proto, syn = loaded.prototype, synthesized.synthesis
    if not any(g.quality > 0 for g in syn.grasps):
        hint = (
            " (frictionless contacts cannot hold a surface of revolution or a prism touched "
            "only on its sides: try --friction 0.5)"
            if loaded.friction is None
            else ""
        )
        return (
            f"no force closure: every orientation the search kept has Q = 0 for prototype "
            f"{proto.name!r} and this contact model (best bound "
            f"{syn.best.lower_bound:.4f}){hint}",
        )
    if not proto.links:
        return (
            f"prototype {proto.name!r} has no hand links (a contact-only prototype): "
            "nothing to place; use a hand prototype such as power7 or precision3",
        )
    return ()


class _Asked:
    """The placement's ``validate`` callback: asks the validator, keeps each answer."""

    def __init__(self, validator: Validator, loaded: Loaded) -> None:
        self.validator, self.loaded = validator, loaded
        self.checks: list[PoseCheck] = []

    def __call__(self, placed: PlacedHand) -> str | None:
        check = self.validator.check(self.loaded, placed)
        self.checks.append(check)
        return check.veto


def place_stage(
    loaded: Loaded,
    synthesized: Synthesized,
    validator: Validator,
    *,
    linkwise: bool = False,
    seed: int = 0,
    fractions: Sequence[float] | None = None,
    effort: Mapping[str, int] | None = None,
) -> Placed:
    """Place the hand (``linkwise`` inside the regions at the thresholds ``fractions``
    of each orientation's bound; else, for a fingertip prototype, the fingertips inside
    the regions first, then approach-and-close if they found nothing), asking
    ``validator``;
    ``effort`` overrides the approach placement's attempt counts (``approach_poses``,
    ``attempts_per_orientation``, ``max_attempts``; None: its defaults)."""
    why = _why_not_placed(loaded, synthesized)
    if why:
        return Placed(None, linkwise, (), why)
    asked = _Asked(validator, loaded)
    mesh, proto, syn, fr = loaded.mesh, loaded.prototype, synthesized.synthesis, loaded.friction
    from planner.hand.placement import method as placement_method

    frac = tuple(fractions if fractions is not None else constants.REGION_FRACTIONS)
    if linkwise:
        placement = placement_method("linkwise")(
            mesh, proto, syn, friction=fr, validate=asked, fraction=frac
        )
        return Placed(placement, linkwise, tuple(asked.checks))
    # The guaranteed placement first: link-wise for a whole-hand prototype (as a library
    # plan), the fingertips inside the regions for a fingertip one; approach-and-close
    # when it finds nothing.
    if _whole_hand(loaded):
        first: PlacedHand | None = placement_method("linkwise")(
            mesh, proto, syn, friction=fr, validate=asked, fraction=frac,
            max_orientations=len(syn.grasps), max_tries=constants.WHOLE_HAND_TRIES,
            time_cap_s=constants.WHOLE_HAND_CPU_S,
        )  # fmt: skip
        if first.success:
            return Placed(first, True, tuple(asked.checks))
        asked = _Asked(validator, loaded)  # the plan's squeeze is the fallback's pose's
    else:
        first = _tips_first(loaded, syn, asked)
        if first is not None and first.success:
            return Placed(first, False, tuple(asked.checks), tips=True)
    placement = placement_method("approach")(
        mesh, proto, syn, friction=fr, rng=np.random.default_rng(seed), validate=asked,
        **dict(effort or {}),
    )  # fmt: skip
    if first is not None:  # say why the guaranteed placement found nothing
        placement = dataclasses.replace(
            placement, reasons=tuple(f"inside the regions: {r}" for r in first.reasons)
            + tuple(placement.reasons),
        )  # fmt: skip
    return Placed(placement, False, tuple(asked.checks))


def _whole_hand(loaded: Loaded) -> bool:
    """A whole-hand prototype (a palm contact and its recorded hand pose) planned by
    itself, when ``constants.WHOLE_HAND_FIRST``: placed link-wise inside the regions
    first."""
    proto = loaded.prototype
    return (
        constants.WHOLE_HAND_FIRST
        and "palm_contact" in tuple(proto.links or ())
        and isinstance(proto.extra.get("hand"), dict)
    )


def _whole_hand_top_k(loaded: Loaded) -> int:
    """Orientations the search hands to a whole-hand placement (more than the default:
    which of several near-equal orientations the hand reaches shows only in MuJoCo)."""
    return constants.WHOLE_HAND_TOP_K if _whole_hand(loaded) else 1


def _tips_first(loaded: Loaded, syn: ContactSynthesis, asked: _Asked) -> PlacedHand | None:
    """The fingertip placement inside the regions (:mod:`planner.hand.placement.tips`)
    for a fingertip prototype when ``constants.TIPS_FIRST``; None when it does not apply."""
    proto = loaded.prototype
    links = tuple(proto.links)
    fingers = [n.split("_")[0] for n in links]
    tips_only = all(n.endswith("_tip_contact") for n in links) and len(set(fingers)) == len(links)
    # planner.hand.placement.tips.is_fingertip_prototype, without importing the method
    # (nor mink) for the other prototypes
    if not (constants.TIPS_FIRST and links and tips_only):
        return None
    from planner.hand.placement import method as placement_method

    place = placement_method("tips")
    return place(loaded.mesh, proto, syn, friction=loaded.friction, validate=asked)


def _skipped(reason: str) -> dict[str, Any]:
    return {"passed": None, "strict_passed": None, "directions": [], "skipped": reason}


def validate_stage(loaded: Loaded, placed: Placed) -> Validation:
    """The verdict and the ``squeeze`` entries of the pose returned (the last checked)."""
    squeeze = {key: _skipped("no hand placement") for key in constants.SQUEEZE_KEYS.values()}
    seconds = sum(c.seconds for c in placed.checks)
    if placed.checks:
        last = placed.checks[-1].results
        for mode, key in constants.SQUEEZE_KEYS.items():
            if mode in last and last[mode] is None:
                squeeze[key] = _skipped(
                    "not run: the realized contacts have no force closure without friction "
                    "(realized frictionless Q = 0), so no frictionless grasp can hold"
                )
            elif mode in last:
                squeeze[key] = last[mode].to_dict()  # type: ignore[union-attr]
            else:
                squeeze[key] = _skipped("not run: the pose failed the required mode first")
    validated = bool(placed.checks) and placed.placement is not None and placed.placement.success
    return Validation(validated, loaded.required, squeeze, seconds)
