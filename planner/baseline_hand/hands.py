"""Draw a hand, approach the object with it, close its fingers and check it.

The GraspIt!/DexGraspNet recipe on the planner's own hand and checks:

1. Draw (`draw_sample`): an area-weighted surface point and its normal; the approach
   direction is the inward normal tilted by up to `jitter_deg` (uniform on the cap);
   a roll of the palm about it (uniform); a standoff (uniform); a pre-shape with every
   roll j1 uniform over its range and the flexions j2, j3 uniform in the lower
   `preshape_flex` of theirs; per finger, fingertip closing or wrapping.
2. Approach (`approach`): the hand comes from far along the approach line through
   the point, palm first, until its palm or a proximal link is `standoff` from the
   object (sphere tracing on MuJoCo's signed distance: moving the hand by d moves
   every point of it by d, so a step of the current gap never passes through). As in
   the GGP placement's approach phase, the fingers close from open, so the palm stops
   earlier only where the open hand (j2 at the lower limit, j3 = 0) would touch the
   object first; a finger whose pre-shape penetrates there is opened toward the open
   hand (in quarters, as the placement's settle does) until it clears.
3. Close (`close_hand`): each finger in turn with the GGP placement's closing
   (`planner.hand.closing.close_clear`: bisection on the signed distance to the
   settle depth, each joint's travel capped where it would hit a finger closed
   before; it reads only the `model`, `data` and `info` of the placer it is given, which
   `HandScene` provides); a finger that touches nothing stays where it was.
4. Check: MuJoCo's contacts (`read_contacts`, the placement's report margin): at most
   `max_penetration_m` of penetration and no self-collision (the GGP placement's
   limits), at least one contact, and force closure of the contacts with friction
   cones (exact Q > 0, the standard pre-simulation filter).

Everything is in the object's frame (COM at the origin); the scene is the GGP
placement's (floating palm, frictionless contacts for the geometry, no gravity).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import mujoco
import numpy as np
from numpy.typing import NDArray

from planner.baseline_hand.values import BaselineConfig, ClosedHand, HandContact, Sample
from planner.hand.closing import DIST_MAX, close_clear, geom_distance
from planner.hand.model import CONTACT_SITE_NAMES, FINGERS, JOINT_NAMES
from planner.hand.placement.approach.placer import FINGER_GEOMS, SETTLE_DEPTH
from planner.hand.realized import placement_scene, read_contacts, set_hand_pose
from planner.hand.scene import SceneInfo
from planner.mesh import ObjectMesh
from planner.mesh.distance import sample_surface
from planner.quality import grasp_quality
from planner.rotations import quat_of, rot_about
from planner.wrench import contact_wrenches

#: The approach stops when the gap is within this of the standoff [m].
APPROACH_TOL = 1e-4
#: Sphere-tracing steps of one approach, at most.
APPROACH_STEPS = 200


@dataclass(frozen=True)
class HandScene:
    """The hand and the object in one MuJoCo model (world = object frame).

    Attributes:
        model, data: The placements' scene (`planner.hand.realized.placement_scene`) and its
            scratch data.
        info: Its `SceneInfo`.
        mesh: The object (COM frame).
        ranges: (9, 2) joint limits [rad], `JOINT_NAMES` order.
        hand_geoms: Ids of the hand's collision geoms.
        base_geoms: Ids of the palm's and the proximal links' collision geoms.
    """

    model: mujoco.MjModel
    data: mujoco.MjData
    info: SceneInfo
    mesh: ObjectMesh
    ranges: NDArray[np.float64]
    hand_geoms: tuple[int, ...]
    base_geoms: tuple[int, ...]


def hand_scene(mesh: ObjectMesh) -> HandScene:
    """The GGP placement's scene for `mesh` (convex parts, report margin)."""
    model, info, data = placement_scene(mesh)
    ranges = model.jnt_range[[model.joint(n).id for n in JOINT_NAMES]].copy()
    geoms = tuple(int(model.geom(f"{f}_{g}_collision").id) for f in FINGERS for g in FINGER_GEOMS)
    geoms = (int(model.geom("palm_collision").id),) + geoms
    base = tuple(int(model.geom(f"{f}_proximal_collision").id) for f in FINGERS)
    base = (int(model.geom("palm_collision").id),) + base
    return HandScene(model, data, info, mesh, ranges, geoms, base)


def _cap_direction(axis: NDArray[np.float64], max_angle: float, rng: np.random.Generator):
    """A unit vector uniform on the spherical cap of half-angle `max_angle` about `axis`."""
    cos_t = 1.0 - rng.random() * (1.0 - np.cos(max_angle))
    phi = 2.0 * np.pi * rng.random()
    u = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    sin_t = np.sqrt(max(0.0, 1.0 - cos_t**2))
    d = cos_t * axis + sin_t * (np.cos(phi) * u + np.sin(phi) * v)
    return d / np.linalg.norm(d)


def draw_sample(
    scene: HandScene, cfg: BaselineConfig, rng: np.random.Generator, index: int
) -> Sample:
    """One random hand (module docstring, step 1); uses `rng` only."""
    mesh = scene.mesh
    points, faces = sample_surface(mesh.vertices, mesh.faces, 1, rng)
    normal = np.asarray(mesh.face_normals[faces[0]], dtype=float)
    approach = _cap_direction(-normal, np.radians(cfg.jitter_deg), rng)
    roll = float(rng.uniform(-np.pi, np.pi))
    standoff = float(rng.uniform(*cfg.standoff_m))
    lo, hi = scene.ranges[:, 0], scene.ranges[:, 1]
    span = np.where(np.arange(9) % 3 == 0, 1.0, cfg.preshape_flex) * (hi - lo)
    preshape = lo + rng.random(9) * span
    tip = tuple(bool(t) for t in rng.random(3) < cfg.tip_share)
    return Sample(index, points[0], normal, approach, roll, standoff, preshape, tip)  # type: ignore[arg-type]


def palm_rotation(approach: NDArray[np.float64], roll: float) -> NDArray[np.float64]:
    """(3, 3) palm rotation whose +z is `approach`, rolled by `roll` about it."""
    z = approach / np.linalg.norm(approach)
    x = np.cross([0.0, 1.0, 0.0] if abs(z[1]) < 0.9 else [1.0, 0.0, 0.0], z)
    x /= np.linalg.norm(x)
    rot = np.column_stack([x, np.cross(z, x), z])
    return rot_about(z, roll) @ rot


def _trace(
    scene: HandScene,
    sample: Sample,
    joints: NDArray[np.float64],
    geoms: list[int],
    gap_to: float,
) -> float | None:
    """Largest s at which `geoms` of the hand at `joints`, palm at `point - s approach`,
    come within `gap_to` of the object, coming from far (sphere tracing); None if
    they pass it."""
    model, data, info = scene.model, scene.data, scene.info
    wxyz = quat_of(palm_rotation(sample.approach, sample.roll))
    reach = 2.0 * scene.mesh.max_radius + 0.3  # beyond the object and the whole hand
    s = reach
    for _ in range(APPROACH_STEPS):
        set_hand_pose(model, data, info, joints, sample.point - s * sample.approach, wxyz)
        mujoco.mj_kinematics(model, data)
        gap = geom_distance(model, data, info, geoms)
        if gap <= gap_to + APPROACH_TOL:
            return s
        # `gap` is capped at DIST_MAX: a true gap is at least that, the step still safe.
        s -= min(gap, DIST_MAX) - gap_to
        if s < -reach:
            return None
    return None


def open_hand(scene: HandScene, preshape: NDArray[np.float64]) -> NDArray[np.float64]:
    """(9,) the pre-shape's rolls with every finger open (j2 at its lower limit, j3 = 0)."""
    q = preshape.copy()
    q[1::3] = scene.ranges[1::3, 0]
    q[2::3] = 0.0
    return q


def approach(scene: HandScene, sample: Sample) -> NDArray[np.float64] | None:
    """Palm position (3,) [m] where the palm and proximal links, coming along the
    approach line, first come within `sample.standoff` of the object, or farther if
    the open hand would touch it there; None if they miss it (module docstring,
    step 2)."""
    s_base = _trace(scene, sample, sample.preshape, list(scene.base_geoms), sample.standoff)
    if s_base is None:
        return None
    s_open = _trace(scene, sample, open_hand(scene, sample.preshape), list(scene.hand_geoms), 0.0)
    s = s_base if s_open is None else max(s_base, s_open + APPROACH_TOL)
    return sample.point - s * sample.approach


def close_hand(scene: HandScene, sample: Sample, cfg: BaselineConfig) -> ClosedHand:
    """Approach, close and check one sample (module docstring, steps 2-4)."""
    model, data, info = scene.model, scene.data, scene.info
    wxyz = quat_of(palm_rotation(sample.approach, sample.roll))
    pos = approach(scene, sample)
    if pos is None:
        return ClosedHand(sample, False, "approach missed the object", sample.preshape,
                          np.full(3, np.nan), wxyz)  # fmt: skip
    joints = sample.preshape.copy()
    done: list[int] = []
    for k, f in enumerate(FINGERS):
        _clear_finger(scene, joints, pos, wxyz, k)
        set_hand_pose(model, data, info, joints, pos, wxyz)
        mujoco.mj_kinematics(model, data)
        closed = close_clear(scene, f, "tip" if sample.tip[k] else "wrap", done, SETTLE_DEPTH)
        if closed is not None:
            joints[3 * k : 3 * k + 3] = closed
        done += [int(model.geom(f"{f}_{g}_collision").id) for g in FINGER_GEOMS[1:]]
    set_hand_pose(model, data, info, joints, pos, wxyz)
    report = read_contacts(model, data, info, CONTACT_SITE_NAMES)
    contacts = _contacts(scene)
    hand = ClosedHand(sample, True, "", joints, pos, wxyz, contacts, 0.0, report.max_penetration_m)
    if report.max_penetration_m > cfg.max_penetration_m:
        why = f"penetration {1000 * report.max_penetration_m:.1f} mm by {report.deepest_geom}"
    elif report.self_collision:
        why = f"self-collision {', '.join(report.self_pairs)}"
    elif not contacts:
        why = "no contact"
    else:
        points = np.array([c.point for c in contacts])
        normals = np.array([c.normal for c in contacts])
        w = contact_wrenches(
            points, normals, torque_scale=1.0 / scene.mesh.max_radius, friction=(cfg.mu, cfg.edges)
        )
        q = float(grasp_quality(w))
        if q > 0:
            return _replace(hand, quality=q)
        why = "no force closure (Q = 0)"
    return _replace(hand, ok=False, reason=why)


def _clear_finger(
    scene: HandScene,
    joints: NDArray[np.float64],
    pos: NDArray[np.float64],
    wxyz: NDArray[np.float64],
    k: int,
) -> None:
    """Open finger `k` of `joints` (in place) toward j2 at its lower limit and j3 = 0,
    in quarters, until none of its geoms penetrates the object (module docstring,
    step 2); left fully open if it never clears."""
    model, data, info = scene.model, scene.data, scene.info
    f = FINGERS[k]
    geoms = [int(model.geom(f"{f}_{g}_collision").id) for g in FINGER_GEOMS]
    before = joints[3 * k : 3 * k + 3].copy()
    open_q = np.array([before[0], scene.ranges[3 * k + 1, 0], 0.0])
    for alpha in (0.0, 0.25, 0.5, 0.75, 1.0):
        joints[3 * k : 3 * k + 3] = (1 - alpha) * before + alpha * open_q
        set_hand_pose(model, data, info, joints, pos, wxyz)
        mujoco.mj_kinematics(model, data)
        if geom_distance(model, data, info, geoms) > 0:
            return


def _replace(hand: ClosedHand, **changes: object) -> ClosedHand:
    return replace(hand, **changes)  # type: ignore[arg-type]


def _contacts(scene: HandScene) -> tuple[HandContact, ...]:
    """Hand-object contacts of the last collision pass (`data.contact`), object frame
    (= world: the object sits at the origin), normals out of the object."""
    model, data, info = scene.model, scene.data, scene.info
    hand = set(scene.hand_geoms)
    parts = set(info.object_geom_ids)
    out = []
    for c in data.contact[: data.ncon]:
        g1, g2 = int(c.geom1), int(c.geom2)
        if g1 in hand and g2 in parts:
            geom, normal = g1, -np.asarray(c.frame[:3], dtype=float)
        elif g2 in hand and g1 in parts:
            geom, normal = g2, np.asarray(c.frame[:3], dtype=float)
        else:
            continue
        out.append(HandContact(model.geom(geom).name, c.pos.copy(), normal, float(c.dist)))
    return tuple(out)
