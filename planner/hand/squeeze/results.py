"""Results of the squeeze test: planned contacts, the squeeze pose, each direction, all."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

from planner.exceptions import InvalidInputError
from planner.hand.scene import ContactMode
from planner.hand.squeeze.config import Kind, SqueezeConfig


@dataclass(frozen=True)
class PlannedContact:
    """One contact of the balanced squeeze and the force planned for it.

    Attributes:
        hand_geom: Name of the hand geom.
        hand_body: Name of the hand link carrying it.
        position: (3,) contact point in the world at the planned pose [m] (the mean of
            MuJoCo's points for this geom, over the object's convex parts).
        normal: (3,) unit outward normal of the object there (into the hand).
        dist: Signed distance at the planned pose [m] (negative: penetration).
        normal_force_n: Planned normal force [N] (the hand pressing on the object).
        force_n: (3,) planned force of the hand on the object [N], world frame.
    """

    hand_geom: str
    hand_body: str
    position: tuple[float, float, float]
    normal: tuple[float, float, float]
    dist: float
    normal_force_n: float
    force_n: tuple[float, float, float]

    def to_dict(self) -> dict[str, Any]:
        return {
            "hand_geom": self.hand_geom,
            "hand_body": self.hand_body,
            "position": list(self.position),
            "normal": list(self.normal),
            "dist": self.dist,
            "normal_force_n": self.normal_force_n,
            "force_n": list(self.force_n),
        }


@dataclass(frozen=True)
class SqueezePose:
    """The servo targets of the squeeze and how they were found.

    Attributes:
        method: "balanced" (from balanced contact forces), "margin" (the uniform margin,
            by configuration or as the fallback) or "given" (`squeeze_joints`).
        targets: (9,) servo targets [rad], `JOINT_NAMES` order, within the ctrl range.
        contacts: The balanced squeeze's contacts and planned forces (empty otherwise).
        grip_n: Normal force sought per finger contact [N] (0 unless balanced).
        residual_n: Net wrench of the planned forces, `|F| + |M| / r` [N] (0 unless
            balanced).
        torques_nm: (9,) planned joint torques [N m] (zeros unless balanced).
        note: Why the fallback was taken ("" otherwise).
    """

    method: Literal["balanced", "margin", "given"]
    targets: tuple[float, ...]
    contacts: tuple[PlannedContact, ...] = ()
    grip_n: float = 0.0
    residual_n: float = 0.0
    torques_nm: tuple[float, ...] = (0.0,) * 9
    note: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {
            "method": self.method,
            "targets": list(self.targets),
            "grip_n": self.grip_n,
            "residual_n": self.residual_n,
            "torques_nm": list(self.torques_nm),
            "note": self.note,
            "contacts": [c.to_dict() for c in self.contacts],
        }


@dataclass(frozen=True)
class DirectionResult:
    """The object's motion under one disturbance.

    Attributes:
        direction: "+x", "-x", "+y", "-y", "+z" or "-z".
        kind: "force" or "torque".
        magnitude: Applied force [N] or torque [N m].
        translation_m: Displacement of the centre of mass at the end of the push [m].
        rotation_deg: Rotation angle of the object at the end of the push [deg].
        max_translation_m: Largest displacement during the push [m] (sampled every
            `SAMPLE_EVERY` steps and at the end).
        max_rotation_deg: Largest rotation angle during the push [deg]; angles are in
            [0, 180], so the maximum keeps a spinning object from passing by coming
            round again at the end.
        start_translation_m: Largest displacement during the push from the pose before
            the squeeze (the planned pose) [m], sampled as `max_translation_m`.
        start_rotation_deg: Largest rotation during the push from that pose [deg].
        passed: Both maxima of each kind under the pass thresholds (5 cm, 15 deg by
            default).
        strict_passed: Both maxima of each kind under the strict thresholds (1 cm, 5 deg
            by default).
        object_pos: (3,) the object frame's origin at the end of the push [m].
        object_wxyz: (4,) the object's orientation at the end of the push.
    """

    direction: str
    kind: Kind
    magnitude: float
    translation_m: float
    rotation_deg: float
    max_translation_m: float
    max_rotation_deg: float
    start_translation_m: float
    start_rotation_deg: float
    passed: bool
    strict_passed: bool
    object_pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    object_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)

    def to_dict(self) -> dict[str, Any]:
        return {
            "direction": self.direction,
            "kind": self.kind,
            "magnitude": self.magnitude,
            "translation_m": self.translation_m,
            "rotation_deg": self.rotation_deg,
            "max_translation_m": self.max_translation_m,
            "max_rotation_deg": self.max_rotation_deg,
            "start_translation_m": self.start_translation_m,
            "start_rotation_deg": self.start_rotation_deg,
            "passed": self.passed,
            "strict_passed": self.strict_passed,
            "object_pos": list(self.object_pos),
            "object_wxyz": list(self.object_wxyz),
        }


@dataclass(frozen=True)
class SqueezeResult:
    """Outcome of one squeeze test (one contact mode).

    Attributes:
        mode: "frictionless" or "frictional".
        passed: Every force direction passed.
        strict_passed: Every force direction passed the strict thresholds.
        torque_passed: Every torque direction passed (True if none were run).
        torque_strict_passed: Every torque direction passed strictly.
        directions: Force directions first, then torque directions.
        mass_kg: Object mass [kg].
        force_n: Disturbance force `m g` [N].
        torque_nm: Disturbance torque `m g r` [N m] (0 if torques were off).
        settle_translation_m: Centre-of-mass motion during the squeeze [m].
        settle_rotation_deg: Rotation during the squeeze [deg].
        settle_contacts: Hand-object contacts after the squeeze.
        settle_max_penetration_m: Deepest hand-object penetration after the squeeze [m].
        servo_targets: (9,) servo targets of the squeeze [rad], `JOINT_NAMES` order.
        squeeze: How the targets were found: method, planned contact forces.
        sim_time_s: Simulated time, all phases [s].
        steps: Simulation steps, all phases.
        wall_time_s: Wall-clock time, including building the scene [s].
        config: The parameters used.
    """

    mode: ContactMode
    passed: bool
    strict_passed: bool
    torque_passed: bool
    torque_strict_passed: bool
    directions: tuple[DirectionResult, ...]
    mass_kg: float
    force_n: float
    torque_nm: float
    settle_translation_m: float
    settle_rotation_deg: float
    settle_contacts: int
    settle_max_penetration_m: float
    servo_targets: tuple[float, ...]
    squeeze: SqueezePose
    sim_time_s: float
    steps: int
    wall_time_s: float
    config: SqueezeConfig = field(default_factory=SqueezeConfig)

    @property
    def forces(self) -> tuple[DirectionResult, ...]:
        return tuple(d for d in self.directions if d.kind == "force")

    def direction(self, name: str, kind: Kind = "force") -> DirectionResult:
        """The result of direction `name` ("+x", ...) of `kind`."""
        for d in self.directions:
            if d.direction == name and d.kind == kind:
                return d
        valid = [f"{d.kind} {d.direction}" for d in self.directions]
        raise InvalidInputError(f"no {kind} direction {name!r}; valid: {valid}")

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready data (the plan's `squeeze.<mode>` entry)."""
        c = self.config
        return {
            "mode": self.mode,
            "passed": self.passed,
            "strict_passed": self.strict_passed,
            "torque_passed": self.torque_passed,
            "torque_strict_passed": self.torque_strict_passed,
            "directions": [d.to_dict() for d in self.directions],
            "mass_kg": self.mass_kg,
            "force_n": self.force_n,
            "torque_nm": self.torque_nm,
            "settle": {
                "translation_m": self.settle_translation_m,
                "rotation_deg": self.settle_rotation_deg,
                "contacts": self.settle_contacts,
                "max_penetration_m": self.settle_max_penetration_m,
                "servo_targets": list(self.servo_targets),
                "squeeze": self.squeeze.to_dict(),
            },
            "sim_time_s": self.sim_time_s,
            "steps": self.steps,
            "wall_time_s": self.wall_time_s,
            "config": {
                "density": c.density,
                "mu": c.mu if self.mode == "frictional" else 0.0,
                "squeeze": c.squeeze,
                "margin_rad": c.margin_rad,
                "grip": {
                    "factor": c.grip_factor,
                    "min_n": c.grip_min_n,
                    "max_n": c.grip_max_n,
                    "cone_fraction": c.cone_fraction,
                    "torque_fraction": c.torque_fraction,
                    "contact_margin_m": c.contact_margin_m,
                    "balance_tol": c.balance_tol,
                },
                "settle_s": c.settle_s,
                "push_s": c.push_s,
                "solver": {
                    "impratio": c.impratio,
                    "noslip_iterations": c.noslip_iterations,
                    "hand_solref": None if c.hand_solref is None else list(c.hand_solref),
                    "hand_solimp": None if c.hand_solimp is None else list(c.hand_solimp),
                },
                "thresholds": {
                    "translation_m": c.max_translation_m,
                    "rotation_deg": c.max_rotation_deg,
                    "strict_translation_m": c.strict_translation_m,
                    "strict_rotation_deg": c.strict_rotation_deg,
                },
            },
        }
