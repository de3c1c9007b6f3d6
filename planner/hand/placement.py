"""Link-wise placement of the hand on a target object (paper Sec. 11; DESIGN.md section 7).

Input: the target mesh, a hand prototype (contacts with `links` and `extra["hand"]`),
and the `ContactSynthesis` of the target (top-k orientations R, each the target's
orientation relative to the prototype frame: a target point p sits at R p there).

Frames: everything is computed and returned in the TARGET OBJECT's frame (origin at
its COM). The prototype's hand pose (prototype frame) is carried over by R^T: a palm
at (pos, rot) in the prototype frame starts at (R^T pos, R^T rot) on the target.

Per orientation, per attempt:

1. Regions: cq_i of every candidate row (`OrientationEvaluator.contact_values`, exact)
   and the threshold t = min(f Q_proto, objective(R) - f Q_proto), f =
   `threshold_fraction`; at a good orientation t = f Q_proto, at a poor one the
   regions are what is still within f Q_proto of the orientation's max-min value.
2. Targets: per contact, the region row nearest to where its link is (the start pose),
   rows already tried excluded; rigid fit (Kabsch) of the start hand to the targets;
   then the palm: its face turned onto the palm target's tangent plane (normal
   aligned) and moved onto it (the contact point slides on the palm face).
3. Each finger chain alone (mink IK, palm and other fingers frozen), toward targets
   re-picked near the fitted links; then the whole hand polished (palm free, every
   contact, collision avoidance between the fingers).
4. Settle: each finger backed off and closed again onto the object by bisection on
   MuJoCo's signed distance (`planner.hand.closing`), so the links really touch.
5. Check in MuJoCo with the object's convex parts: hand-object penetration at most
   `max_penetration`, no self-collision, every prototype link touching, each realized
   contact in its region (cq_i >= t), and force closure (Q > 0).

Each rejected attempt records why; the next attempt re-targets the failing contacts
(nearest region row to where the link ended, drawn among the nearest few with `rng`),
then the next orientation. The realized contacts are what MuJoCo reports, mapped to
the prototype contacts by link; their exact Q and GGP bound use the prototype's lam
and the contact model of the synthesis (or `friction`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from planner.exceptions import InvalidInputError
from planner.hand.closing import close_along, close_finger, geom_distance
from planner.hand.ik import ContactTarget, HandIK, IKResult, is_tip
from planner.hand.model import FINGERS, JOINT_NAMES, forward_kinematics
from planner.hand.realized import (
    SURFACE_BY_SITE,
    ContactReport,
    read_contacts,
    realized_quality,
    set_hand_pose,
    set_report_margin,
)
from planner.hand.scene import build_scene
from planner.hand.targets import MAX_NORMAL_ANGLE, Regions, align, kabsch, nearest_row
from planner.mesh import ObjectMesh
from planner.prototypes import GraspPrototype
from planner.search import OrientationEvaluator
from planner.synthesis import ContactSynthesis
from planner.wrench import FrictionLike, as_friction

#: Penetration [m] the settled links are closed to (so MuJoCo reports the contact).
SETTLE_DEPTH = 3e-4
#: Hand geoms report contacts up to this gap [m].
REPORT_MARGIN = 5e-4
#: A fingertip sphere may touch with normals this far [rad] from its axis.
TIP_NORMAL_ANGLE = np.radians(100.0)
FINGER_GEOMS = ("proximal", "middle", "distal", "tip")
#: A region keeps at least this share of the candidate rows (capped by min_region_rows).
MIN_REGION_SHARE = 0.02
#: Palm-region rows tried per attempt for a collision-free palm placement.
PALM_CANDIDATES = 40
#: Reject an attempt whose IK leaves a contact site farther than this from its target [m].
MAX_IK_ERROR = 0.006


@dataclass(frozen=True)
class IKSummary:
    """IK residuals of the placed hand (before settling).

    Attributes:
        converged: Every contact within 1 mm and 20 degrees of its target.
        max_position_error_m: Largest distance of a contact site from its target [m].
        max_normal_error_deg: Largest angle between a link normal and -(object normal) [deg].
    """

    converged: bool
    max_position_error_m: float
    max_normal_error_deg: float


@dataclass(frozen=True)
class CollisionSummary:
    """MuJoCo collision check of the placed hand against the object's convex parts.

    Attributes:
        max_penetration_m: Largest hand-object penetration [m] (0: none).
        self_collision: Whether two hand geoms penetrate each other.
    """

    max_penetration_m: float
    self_collision: bool


@dataclass(frozen=True)
class PlacedContact:
    """One realized contact, as MuJoCo reports it, in the target object's frame.

    Attributes:
        link: The prototype's contact site (e.g. `f1_distal_contact`).
        point: (3,) contact point [m].
        normal: (3,) the object's outward unit normal there.
        contact_quality: cq_i of this contact at its prototype contact (eq. 6).
    """

    link: str
    point: NDArray[np.float64]
    normal: NDArray[np.float64]
    contact_quality: float


@dataclass(frozen=True)
class Placement:
    """The result of `place_hand`; every pose is in the TARGET OBJECT's frame.

    Attributes:
        success: A pose passed every check.
        reasons: One str per rejected attempt ("orientation k attempt j: why; why").
        joints: (9,) hand joint angles [rad], `JOINT_NAMES` order (NaN if no attempt ran).
        palm_pos: (3,) palm position [m], object frame (origin at the object's COM).
        palm_wxyz: (4,) palm orientation (unit quaternion, w first), object frame.
        orientation_index: Index into `synthesis.grasps` of the orientation used (-1: none).
        rotation: (3, 3) that orientation R (object -> prototype frame).
        ik: IK residuals.
        collision: Penetration and self-collision.
        contacts: Realized contacts, one per prototype contact realized (prototype order).
        quality: Exact Q (eqs. 3-4) of the realized contacts (0 without closure or contacts).
        lower_bound: GGP bound min_i cq_i (eq. 6) of the realized contacts (-inf if none).
        thresholds: (c,) region threshold t_i of each contact at that orientation
            (quality units, eq. 6; see `planner.hand.targets.Regions`).
        attempts: Attempts made.
        timings_s: Seconds: `setup` (scene, GGP, IK model), `attempts`, `total`.
    """

    success: bool
    reasons: tuple[str, ...]
    joints: NDArray[np.float64]
    palm_pos: NDArray[np.float64]
    palm_wxyz: NDArray[np.float64]
    orientation_index: int
    rotation: NDArray[np.float64]
    ik: IKSummary
    collision: CollisionSummary
    contacts: tuple[PlacedContact, ...]
    quality: float
    lower_bound: float
    thresholds: NDArray[np.float64]
    attempts: int
    timings_s: dict[str, float] = field(default_factory=dict)


def _quat(mat: NDArray[np.float64]) -> NDArray[np.float64]:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(mat).ravel())
    return q


def _mat(wxyz: NDArray[np.float64]) -> NDArray[np.float64]:
    m = np.zeros(9)
    mujoco.mju_quat2Mat(m, np.asarray(wxyz, dtype=float) / np.linalg.norm(wxyz))
    return m.reshape(3, 3)


@dataclass
class _Attempt:
    """Mutable scratch of one attempt (internal)."""

    joints: NDArray[np.float64]
    palm_pos: NDArray[np.float64]
    palm_rot: NDArray[np.float64]
    rows: list[int]
    ik: IKResult | None = None
    report: ContactReport | None = None


class _Placer:
    """The state shared by the attempts of one `place_hand` call."""

    def __init__(
        self,
        mesh: ObjectMesh,
        prototype: GraspPrototype,
        synthesis: ContactSynthesis,
        friction: FrictionLike,
        threshold_fraction: float,
        max_penetration: float,
        cache_dir: str | Path | None,
    ) -> None:
        hand = prototype.extra.get("hand")
        if not prototype.links or not isinstance(hand, dict):
            raise InvalidInputError(
                f"prototype {prototype.name!r} is not a hand prototype: it needs `links` and "
                "extra['hand'] = {palm_pos, palm_wxyz, joints}"
            )
        if len(prototype.links) != prototype.n_contacts:
            raise InvalidInputError("a hand prototype needs one link per contact")
        for link in prototype.links:
            if link not in SURFACE_BY_SITE:
                raise InvalidInputError(
                    f"unknown link {link!r}; valid names: {sorted(SURFACE_BY_SITE)}"
                )
        try:
            self.proto_joints = np.asarray(hand["joints"], dtype=float).reshape(len(JOINT_NAMES))
            self.proto_palm_pos = np.asarray(hand["palm_pos"], dtype=float).reshape(3)
            self.proto_palm_rot = _mat(np.asarray(hand["palm_wxyz"], dtype=float).reshape(4))
        except (KeyError, ValueError) as exc:
            raise InvalidInputError(f"bad extra['hand'] in prototype: {exc}") from None
        if not synthesis.grasps:
            raise InvalidInputError("the synthesis has no orientations")
        self.mesh = mesh
        self.prototype = prototype
        self.links = tuple(prototype.links)
        self.synthesis = synthesis
        self.surface = synthesis.surface
        self.friction = as_friction(friction) if friction is not None else self.surface.friction
        self.threshold_fraction = threshold_fraction
        self.max_penetration = max_penetration
        self.ggp = prototype.generalize()
        self.lam = prototype.torque_scale
        self.evaluator = OrientationEvaluator(self.ggp, self.surface, 0.0, mesh.face_areas)
        self.model, self.info = build_scene(
            (mesh.vertices, mesh.faces),
            base="floating",
            contact="frictionless",
            gravity=False,
            cache_dir=cache_dir,
        )
        set_report_margin(self.model, self.info, REPORT_MARGIN)
        self.data = mujoco.MjData(self.model)
        self.ik = HandIK()
        self.palm_index = self.links.index("palm_contact") if "palm_contact" in self.links else -1
        self.finger_contacts = {
            f: [i for i, n in enumerate(self.links) if n.startswith(f"{f}_")] for f in FINGERS
        }

    # -- geometry -------------------------------------------------------------------
    def site_frames(
        self, joints: NDArray[np.float64], palm_pos: NDArray[np.float64], palm_rot: NDArray
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(c, 3) positions and (c, 3) expected object normals (-site z) of the links."""
        fr = forward_kinematics(self.model, joints, palm_pos, _quat(palm_rot), names=self.links)
        return fr.positions, fr.object_normals

    def pick_rows(
        self,
        regions: Regions,
        points: NDArray[np.float64],
        normals: NDArray[np.float64],
        which: list[int],
        rows: list[int],
        tried: list[set[int]],
        rng: np.random.Generator | None,
        pool: int,
    ) -> list[str]:
        """Re-pick the rows of contacts `which` near the links; returns contacts with none."""
        empty = []
        for i in which:
            angle = TIP_NORMAL_ANGLE if is_tip(self.links[i]) else MAX_NORMAL_ANGLE
            row = nearest_row(
                self.surface,
                regions,
                i,
                points[i],
                normals[i],
                exclude=tried[i],
                rng=rng,
                pool=pool,
                max_angle=angle,
            )
            if row is None:
                empty.append(self.links[i])
            else:
                rows[i] = row
        return empty

    def targets(self, rows: list[int], which: list[int]) -> list[ContactTarget]:
        s = self.surface
        return [
            ContactTarget(
                self.links[i],
                s.points[rows[i]] - SETTLE_DEPTH * s.normals[rows[i]],
                s.normals[rows[i]],
            )
            for i in which
        ]

    def fit(self, att: _Attempt) -> None:
        """Fit the start hand rigidly (Kabsch) to the current targets."""
        pts, _ = self.site_frames(att.joints, att.palm_pos, att.palm_rot)
        rot, t = kabsch(pts, self.surface.points[att.rows], np.ones(len(self.links)))
        att.palm_rot = rot @ att.palm_rot
        att.palm_pos = rot @ att.palm_pos + t

    def put_palm(self, att: _Attempt, row: int) -> None:
        """Turn the palm face onto the tangent plane of candidate `row` and move it there.

        The palm contact slides on the palm face: the in-face offset of the row from the
        palm is kept (clipped to the face), and the face is put `SETTLE_DEPTH` inside.
        """
        p0, n0 = self.surface.points[row], self.surface.normals[row]
        att.palm_rot = align(att.palm_rot[:, 2], -n0) @ att.palm_rot
        local = att.palm_rot.T @ (p0 - att.palm_pos)
        half = np.asarray(SURFACE_BY_SITE["palm_contact"].half_lengths)
        local[:2] = np.clip(local[:2], -half, half)
        local[2] = 0.0
        att.palm_pos = p0 - SETTLE_DEPTH * n0 - att.palm_rot @ local

    def palm_clear(self, att: _Attempt) -> float:
        """Penetration [m] of the palm and proximal links with the fingers opened."""
        opened = att.joints.copy()
        lo = self.model.jnt_range[[self.model.joint(n).id for n in JOINT_NAMES], 0]
        opened[[1, 4, 7]] = lo[[1, 4, 7]]
        opened[[2, 5, 8]] = 0.0
        set_hand_pose(self.model, self.data, self.info, opened, att.palm_pos, _quat(att.palm_rot))
        rep = read_contacts(self.model, self.data, self.info, self.links)
        base = ("palm_collision",) + tuple(f"{f}_proximal_collision" for f in FINGERS)
        return max((rep.penetration.get(g, 0.0) for g in base), default=0.0)

    def settle(self, att: _Attempt) -> None:
        """Back each finger off until it is clear of the object, then close it onto it.

        The IK pose is blended toward the open finger (j2 at its lower limit, j3 = 0)
        in quarters until none of the finger's geoms penetrates; from there the finger
        closes by bisection (`close_finger`: j2 then j3 for a wrap, j3 for a tip). If it
        cannot close, the IK pose is kept if it did not penetrate, else the backed-off one.
        """
        set_hand_pose(
            self.model, self.data, self.info, att.joints, att.palm_pos, _quat(att.palm_rot)
        )
        for f in FINGERS:
            names = [self.links[i] for i in self.finger_contacts[f]]
            if not names:
                continue
            mode = "tip" if all(n.endswith("_tip_contact") for n in names) else "wrap"
            k = [self.info.hand_qpos_adr[JOINT_NAMES.index(f"{f}_j{j}")] for j in (1, 2, 3)]
            before = self.data.qpos[k].copy()
            lo = self.model.jnt_range[[self.model.joint(f"{f}_j{j}").id for j in (1, 2, 3)], 0]
            open_q = before.copy()
            if mode == "wrap":
                open_q[1:] = (lo[1], 0.0)
            else:
                open_q[2] = lo[2]
            geoms = [self.model.geom(f"{f}_{g}_collision").id for g in FINGER_GEOMS]
            mujoco.mj_kinematics(self.model, self.data)
            ik_dist = geom_distance(self.model, self.data, self.info, geoms)
            for alpha in (0.25, 0.5, 0.75, 1.0):
                self.data.qpos[k] = (1 - alpha) * before + alpha * open_q
                mujoco.mj_kinematics(self.model, self.data)
                if geom_distance(self.model, self.data, self.info, geoms) > 0:
                    break
            if mode == "tip":  # close along the IK's own direction, to the first touch
                cleared = self.data.qpos[k].copy()
                closed = close_along(
                    self.model, self.data, self.info, f, cleared, before, depth=SETTLE_DEPTH
                )
            else:
                closed = close_finger(
                    self.model, self.data, self.info, f, mode=mode, depth=SETTLE_DEPTH
                )
            if closed is None and ik_dist >= -self.max_penetration:
                self.data.qpos[k] = before  # keep the IK pose if it did not penetrate
        att.joints = self.data.qpos[list(self.info.hand_qpos_adr)].copy()

    # -- one attempt ----------------------------------------------------------------
    def fingers(self, att: _Attempt) -> None:
        """Each finger chain alone (palm fixed), then all fingers together, then settle."""
        q = self.ik.initial_q(att.joints, att.palm_pos, _quat(att.palm_rot))
        for f in FINGERS:
            which = self.finger_contacts[f]
            if which:
                q, _ = self.ik.solve(
                    q, self.targets(att.rows, which), finger=f, posture=self.proto_joints
                )
        moving = [i for i in range(len(self.links)) if i != self.palm_index]
        q, res = self.ik.solve(
            q,
            self.targets(att.rows, moving),
            posture=self.proto_joints,
            avoid_self_collision=True,
            move_palm=self.palm_index < 0,
        )
        att.ik = res
        att.joints, att.palm_pos, att.palm_rot = res.joints, res.palm_pos, _mat(res.palm_wxyz)
        if self.palm_index < 0 and self.palm_clear(att) > self.max_penetration:
            # The polish moved the palm into the object: back it off, reach again.
            _back_off(self, att)
            q = self.ik.initial_q(att.joints, att.palm_pos, _quat(att.palm_rot))
            for f in FINGERS:
                which = self.finger_contacts[f]
                if which:
                    q, res = self.ik.solve(
                        q, self.targets(att.rows, which), finger=f, posture=self.proto_joints
                    )
            q, res = self.ik.solve(
                q,
                self.targets(att.rows, moving),
                posture=self.proto_joints,
                avoid_self_collision=True,
                move_palm=False,
            )
            att.ik = res
            att.joints = res.joints
        self.settle(att)
        set_hand_pose(
            self.model, self.data, self.info, att.joints, att.palm_pos, _quat(att.palm_rot)
        )
        att.report = read_contacts(self.model, self.data, self.info, self.links)


def place_hand(
    mesh: ObjectMesh,
    prototype: GraspPrototype,
    synthesis: ContactSynthesis,
    *,
    friction: FrictionLike = None,
    max_attempts: int = 12,
    rng: np.random.Generator | None = None,
    attempts_per_orientation: int = 3,
    threshold_fraction: float = 0.25,
    min_region_rows: int = 40,
    max_penetration: float = 1e-3,
    cache_dir: str | Path | None = None,
) -> Placement:
    """Place the hand on `mesh` link by link (see the module docstring).

    Args:
        mesh: The target object (COM frame).
        prototype: A hand prototype (`links` and `extra["hand"]`).
        synthesis: `synthesize_contacts(mesh, prototype, ...)` of this mesh.
        friction: Contact model of the realized contacts; None uses the synthesis'.
        max_attempts: Attempts over all orientations.
        rng: Draws among the nearest region rows after the first attempt of an
            orientation, and the random anchors of every other retry (None: a
            generator seeded 0, so the result is deterministic).
        attempts_per_orientation: Attempts before moving on to the next orientation.
        threshold_fraction: f of the region threshold (module docstring).
        min_region_rows: Every region keeps at least this many candidate rows, or 2% of
            the rows if fewer (its threshold lowered to its n-th best row's cq; see
            `Regions`).
        max_penetration: Largest hand-object penetration accepted [m].
        cache_dir: CoACD cache folder (None: the default cache).

    Returns:
        A `Placement`; failures are values (success False, with reasons), not errors.

    Raises:
        InvalidInputError: Not a hand prototype, or an empty synthesis.
    """
    if max_attempts < 1 or attempts_per_orientation < 1:
        raise InvalidInputError("max_attempts and attempts_per_orientation must be >= 1")
    if not 0 < threshold_fraction <= 1:
        raise InvalidInputError(f"threshold_fraction must be in (0, 1], got {threshold_fraction}")
    t0 = time.perf_counter()
    pl = _Placer(
        mesh, prototype, synthesis, friction, threshold_fraction, max_penetration, cache_dir
    )
    t1 = time.perf_counter()
    qp = pl.ggp.quality
    gen = rng if rng is not None else np.random.default_rng(0)
    reasons: list[str] = []
    best: tuple[int, _Attempt, int, NDArray[np.float64], NDArray[np.float64]] | None = None
    n = 0
    for k, grasp in enumerate(synthesis.grasps):
        if n >= max_attempts:
            break
        rot = grasp.orientation.rotation
        values = pl.evaluator.contact_values(rot[None], exact=True)[0]
        objective = float(values.max(axis=1).min())
        threshold = min(threshold_fraction * qp, objective - threshold_fraction * qp)
        n_min = min(min_region_rows, max(1, int(MIN_REGION_SHARE * values.shape[1])))
        regions = Regions.at(values, threshold, n_min)
        thresholds = regions.thresholds
        # The prototype's hand carried to the target by R^T (prototype -> object frame).
        start_rot = rot.T @ pl.proto_palm_rot
        start_pos = rot.T @ pl.proto_palm_pos
        pts, nrm = pl.site_frames(pl.proto_joints, start_pos, start_rot)
        rows = [0] * len(pl.links)
        tried: list[set[int]] = [set() for _ in pl.links]
        palm_tried: set[int] = set()
        for j in range(attempts_per_orientation):
            if n >= max_attempts:
                break
            n += 1
            tag = f"orientation {k} attempt {j}"
            att = _Attempt(pl.proto_joints.copy(), start_pos.copy(), start_rot.copy(), rows)
            if j > 0 and j % 2 == 0:
                # Every other retry: move the hand so that the contact with the smallest
                # region lands on one of its rows drawn at random (spreads the attempts).
                a = int(np.argmin(regions.sizes()))
                anchor = int(gen.choice(np.flatnonzero(regions.members[a])))
                p0, _ = pl.site_frames(att.joints, att.palm_pos, att.palm_rot)
                shift = pl.surface.points[anchor] - p0[a]
                att.palm_pos = att.palm_pos + shift
                pts = pts + shift
            empty = pl.pick_rows(
                regions, pts, nrm, list(range(len(pl.links))), rows, tried, gen if j else None, 4
            )
            if empty:
                reasons.append(f"{tag}: no region candidate left for {', '.join(empty)}")
                break
            pl.fit(att)
            if pl.palm_index >= 0:
                ok = _palm(pl, att, regions, palm_tried)
                if not ok:
                    reasons.append(
                        f"{tag}: no collision-free palm placement in the palm region "
                        f"({len(palm_tried)} candidates tried)"
                    )
                    break
                # Finger targets re-picked near the links of the placed hand.
                p2, n2 = pl.site_frames(att.joints, att.palm_pos, att.palm_rot)
                fingers = [i for i in range(len(pl.links)) if i != pl.palm_index]
                pl.pick_rows(regions, p2, n2, fingers, att.rows, tried, gen if j else None, 4)
            elif not _back_off(pl, att):
                reasons.append(f"{tag}: the fitted palm penetrates the object")
                for i in range(len(pl.links)):
                    tried[i].add(att.rows[i])
                continue
            pl.fingers(att)
            why, bad = _check(pl, att, rot, thresholds)
            for i in bad:
                tried[i].add(att.rows[i])
            if best is None or len(why) < best[0]:
                best = (len(why), att, k, rot, thresholds)
            if not why:
                return _result(pl, att, k, rot, thresholds, True, reasons, n, t0, t1)
            reasons.append(f"{tag}: " + "; ".join(why))
            rows = list(att.rows)
            # Re-target near where the links ended up.
            pts, nrm = pl.site_frames(att.joints, att.palm_pos, att.palm_rot)
    if best is None:
        return _empty(pl, reasons, n, t0, t1)
    _, att, k, rot, thresholds = best
    return _result(pl, att, k, rot, thresholds, False, reasons, n, t0, t1)


def _back_off(pl: _Placer, att: _Attempt) -> bool:
    """Without a palm contact: move the fitted hand back along its palm normal (5 mm
    steps, up to 30 mm) until the palm and proximal links clear the object."""
    base = att.palm_pos.copy()
    for d in np.arange(0.0, 0.0301, 0.005):
        att.palm_pos = base - d * att.palm_rot[:, 2]
        if pl.palm_clear(att) <= pl.max_penetration:
            return True
    att.palm_pos = base
    return False


def _palm(pl: _Placer, att: _Attempt, regions: Regions, tried: set[int]) -> bool:
    """Put the palm on the nearest palm-region row whose placement does not penetrate."""
    i = pl.palm_index
    site, normal = pl.site_frames(att.joints, att.palm_pos, att.palm_rot)
    rot0, pos0 = att.palm_rot.copy(), att.palm_pos.copy()
    for _ in range(PALM_CANDIDATES):
        row = nearest_row(pl.surface, regions, i, site[i], normal[i], exclude=tried)
        if row is None:
            return False
        tried.add(row)
        att.palm_rot, att.palm_pos = rot0.copy(), pos0.copy()
        pl.put_palm(att, row)
        if pl.palm_clear(att) <= pl.max_penetration:
            att.rows[i] = row
            return True
    return False


def _check(
    pl: _Placer, att: _Attempt, rot: NDArray[np.float64], thresholds: NDArray[np.float64]
) -> tuple[list[str], list[int]]:
    """Why an attempt fails ([] if it passes) and the contacts to re-target."""
    assert att.report is not None and att.ik is not None
    rep = att.report
    why: list[str] = []
    bad: list[int] = []
    if att.ik.max_position_error > MAX_IK_ERROR:
        i = int(np.argmax(att.ik.position_errors))
        why.append(
            f"IK residual {1000 * att.ik.max_position_error:.1f} mm at {pl.links[i]} "
            f"(normal {att.ik.max_normal_error_deg:.0f} deg)"
        )
        bad.append(i)
    if rep.max_penetration_m > pl.max_penetration:
        why.append(f"penetration {1000 * rep.max_penetration_m:.1f} mm by {rep.deepest_geom}")
    if rep.self_collision:
        why.append(f"self-collision {', '.join(rep.self_pairs)}")
    missing = rep.missing(pl.links)
    if missing:
        why.append(f"no contact on {', '.join(missing)}")
        bad += [pl.links.index(m) for m in missing]
        return why, bad
    rq = _quality(pl, rep, rot)
    for i, cq in enumerate(rq.contact_quality):
        if cq < thresholds[i]:
            why.append(
                f"contact outside its region: {pl.links[i]} cq {cq:.4f} < {thresholds[i]:.4f}"
            )
            bad.append(i)
    if rq.quality <= 0.0:
        why.append("realized contacts not force closure (Q = 0)")
    return why, bad


def _quality(pl: _Placer, rep: ContactReport, rot: NDArray[np.float64]):  # noqa: ANN202
    pts = np.array([c.point for c in rep.contacts if c is not None])
    nrm = np.array([c.normal for c in rep.contacts if c is not None])
    return realized_quality(pl.ggp, pts, nrm, rot, torque_scale=pl.lam, friction=pl.friction)


def _result(
    pl: _Placer,
    att: _Attempt,
    k: int,
    rot: NDArray[np.float64],
    thresholds: NDArray[np.float64],
    success: bool,
    reasons: list[str],
    n: int,
    t0: float,
    t1: float,
) -> Placement:
    assert att.report is not None and att.ik is not None
    rep = att.report
    contacts: tuple[PlacedContact, ...] = ()
    quality, bound = 0.0, float("-inf")
    if rep.complete:
        rq = _quality(pl, rep, rot)
        quality, bound = rq.quality, rq.lower_bound
        contacts = tuple(
            PlacedContact(c.link, c.point, c.normal, float(cq))
            for c, cq in zip(rep.contacts, rq.contact_quality, strict=True)
            if c is not None
        )
    else:
        contacts = tuple(
            PlacedContact(c.link, c.point, c.normal, float("nan"))
            for c in rep.contacts
            if c is not None
        )
    t2 = time.perf_counter()
    return Placement(
        success=success,
        reasons=tuple(reasons),
        joints=att.joints.copy(),
        palm_pos=att.palm_pos.copy(),
        palm_wxyz=_quat(att.palm_rot),
        orientation_index=k,
        rotation=np.asarray(rot, dtype=float).copy(),
        ik=IKSummary(att.ik.converged, att.ik.max_position_error, att.ik.max_normal_error_deg),
        collision=CollisionSummary(rep.max_penetration_m, rep.self_collision),
        contacts=contacts,
        quality=quality,
        lower_bound=bound,
        thresholds=np.asarray(thresholds, dtype=float).copy(),
        attempts=n,
        timings_s={"setup": t1 - t0, "attempts": t2 - t1, "total": t2 - t0},
    )


def _empty(pl: _Placer, reasons: list[str], n: int, t0: float, t1: float) -> Placement:
    nan3 = np.full(3, np.nan)
    t2 = time.perf_counter()
    return Placement(
        success=False,
        reasons=tuple(reasons) or ("no attempt could be made",),
        joints=np.full(len(JOINT_NAMES), np.nan),
        palm_pos=nan3,
        palm_wxyz=np.full(4, np.nan),
        orientation_index=-1,
        rotation=np.full((3, 3), np.nan),
        ik=IKSummary(False, float("nan"), float("nan")),
        collision=CollisionSummary(float("nan"), False),
        contacts=(),
        quality=0.0,
        lower_bound=float("-inf"),
        thresholds=np.full(len(pl.links), np.nan),
        attempts=n,
        timings_s={"setup": t1 - t0, "attempts": t2 - t1, "total": t2 - t0},
    )
