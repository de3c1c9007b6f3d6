"""Author the hand prototypes of planner/data/prototypes/ (README there: the table).

A hand prototype is a prototype object, a palm pose and joint angles of the Salisbury
hand, and the contacts MuJoCo reports in that pose, one per named link (docs/design.md
section 7). The object sits in its own frame (origin at its COM) and the hand's pose
relative to it is optimized: a few pose parameters (the object's orientation and
position relative to the palm, the finger rolls j1, where the flexions start) are
sampled (seeded), each finger is closed onto the object by bisection
(`planner.hand.closing`), MuJoCo's contacts are read per link
(`planner.hand.realized`) and the exact quality Q (TS_ball) of those contacts is the
score; the best samples are refined by a coordinate search. Deterministic.

Constraints on every accepted pose: every named link touches, no hand self-collision,
penetration <= 1 mm, no contact normal more than 2 degrees off the touched mesh face
(the runtime candidates are faces); for the library (all but the three original
prototypes) also no unnamed hand link touching the object, and fingertips pushing
within 50 degrees of their distal link's axis.

    python scripts/make_hand_prototypes.py            # the library (SPECS)
    python scripts/make_hand_prototypes.py --only wrap55 --only wrap55f
    python scripts/make_hand_prototypes.py --only power7 --only precision3  # originals
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

sys.path.insert(0, str(Path(__file__).resolve().parent))

from hand_prototype_author import (  # noqa: E402
    POWER_LINKS,
    TIP_LINKS,
    Author,
    Pose,
    optimize,
)

from planner.grasp_prototype import DATA_DIR, OBJECTS_DIR, GraspPrototype  # noqa: E402
from planner.hand.model import (  # noqa: E402
    DISTAL_LENGTH,
    FINGERS,
    JOINT_NAMES,
    LINK_HALF_WIDTH,
    MIDDLE_LENGTH,
    PROXIMAL_LENGTH,
)
from planner.mesh import load_mesh  # noqa: E402
from planner.objects import barrel, box, cylinder, ellipsoid  # noqa: E402
from planner.quality import grasp_quality  # noqa: E402
from planner.wrench import Friction, contact_wrenches  # noqa: E402

FRICTION = Friction(0.5, 6)
PRECISION_OBJECT = "precision_box.stl"
PRECISION_BOX = (0.05, 0.04, 0.03)
#: Object -> palm for a wrap: object x (first cross-section axis) along the palm
#: normal, object y along palm x (thumb -> fingers), the object's axis z along palm y.
WRAP_BASE = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])


def _rot(axis: str, angle: float) -> NDArray[np.float64]:
    return Rotation.from_euler(axis, angle).as_matrix()


# --------------------------------------------------------------------------- objects
#: The library's prototype objects (STL in planner/data/prototypes/), in metres.
OBJECTS = {
    # Elliptic barrels, axis z: cross-section 2a x 2b at mid-height.
    "wrap35.stl": lambda: barrel(0.0175, 0.0150, 0.10, 0.6, segments=96, rings=16),
    "wrap55.stl": lambda: barrel(0.0275, 0.0225, 0.11, 0.6, segments=96, rings=16),
    "wrap80.stl": lambda: barrel(0.0400, 0.0300, 0.12, 0.6, segments=96, rings=16),
    "sphere50.stl": lambda: ellipsoid((0.025, 0.025, 0.025), subdivisions=4),
    "tripod30.stl": lambda: ellipsoid((0.017, 0.015, 0.013), subdivisions=4),
    "pinch20.stl": lambda: cylinder(radius=0.01, height=0.03, segments=128),
    # Cylinders held by three fingertips on their side: cans, bottles, cups.
    "side40.stl": lambda: cylinder(radius=0.02, height=0.09, segments=128),
    "side50.stl": lambda: cylinder(radius=0.025, height=0.08, segments=128),
    # A long straight handle (elliptic cylinder, axis z) held away from its COM.
    "handle36.stl": lambda: barrel(0.018, 0.015, 0.20, 1.0, segments=96, rings=24),
}


def object_path(name: str) -> Path:
    """Write the prototype object `name` (`OBJECTS`) to planner/data/prototypes/."""
    path = DATA_DIR / name
    OBJECTS[name]().export(path)
    return path


# --------------------------------------------------------------------------- poses
def wrap_sampler(author: Author, modes: tuple[str, str, str] = ("wrap",) * 3):
    """x = [yaw, tilt, spin (rad), ox, oy (m), rolls f1, f2, th (rad), j3 starts (rad)]:
    object -> palm rotation Rz(yaw) Rx(tilt) WRAP_BASE Rz(spin), resting on the palm at
    (ox, oy); the flexions j2 start at -0.5 rad."""

    def sample(x: NDArray[np.float64]) -> Pose | None:
        rot = _rot("z", x[0]) @ _rot("x", x[1]) @ WRAP_BASE @ _rot("z", x[2])
        start = np.zeros(len(JOINT_NAMES))
        start[[0, 3, 6]] = x[5:8]
        start[[1, 4, 7]] = -0.5
        start[[2, 5, 8]] = x[8:11]
        return author.score(rot, np.array([x[3], x[4], 0.0]), start, modes)

    return sample


WRAP_LO = np.array([-0.6, -0.3, -1.6, -0.02, -0.03, -1.2, -1.2, -1.2, -0.26, -0.26, -0.26])
WRAP_HI = np.array([0.6, 0.3, 1.6, 0.02, 0.03, 1.2, 1.2, 1.2, 0.6, 0.6, 0.6])


#: Finger bases on the palm face [m] and their flexion directions at j1 = 0 (palm frame).
FINGER_BASES = np.array([[0.04, 0.024], [0.04, -0.024], [-0.04, 0.0]])
FLEX_AT_ZERO = np.array([[-1.0, 0.0], [-1.0, 0.0], [1.0, 0.0]])


def aimed_rolls(target: NDArray[np.float64]) -> NDArray[np.float64]:
    """(3,) rolls j1 [rad] that turn each finger's flexion plane toward `target` (x, y
    in the palm frame [m])."""
    d = np.asarray(target[:2]) - FINGER_BASES
    angle = np.arctan2(d[:, 1], d[:, 0]) - np.arctan2(FLEX_AT_ZERO[:, 1], FLEX_AT_ZERO[:, 0])
    return np.angle(np.exp(1j * angle))


def tip_start(finger: int, roll: float, centre: NDArray[np.float64], reach: float):
    """Point finger `finger`'s distal link at `centre` (palm frame [m]) with its
    fingertip `reach` [m] short of it, in the finger's plane at `roll` (planar two-link
    inverse kinematics, the knuckle-out solution).

    Returns (j2, j3) [rad], the distal link's (3,) direction u, and the (2,) joint
    rates (dj2, dj3) [rad/m] that move the fingertip along u; None out of reach or
    joint limits.
    """
    flex = _rot("z", roll)[:2, :2] @ FLEX_AT_ZERO[finger]
    s_c = float((centre[:2] - FINGER_BASES[finger]) @ flex)
    d = np.array([s_c, centre[2] - PROXIMAL_LENGTH])  # from j2, (along flex, up)
    arm = reach + DISTAL_LENGTH
    k = (d @ d + arm**2 - MIDDLE_LENGTH**2) / (2.0 * arm * np.linalg.norm(d))
    if abs(k) > 1.0:
        return None
    phi = np.arctan2(d[0], d[1]) + np.arccos(k)
    u = np.array([np.sin(phi), np.cos(phi)])
    knuckle = d - arm * u
    j2 = float(np.arctan2(knuckle[0], knuckle[1]))
    j3 = float(np.angle(np.exp(1j * (phi - j2))))
    if not (-0.52 <= j2 <= 1.74 and -0.26 <= j3 <= 2.0):
        return None
    tip = knuckle + DISTAL_LENGTH * u
    # A flexion moves a point r (from its axis) at (r_z, -r_s) per radian.
    jac = np.array([[tip[1], DISTAL_LENGTH * u[1]], [-tip[0], -DISTAL_LENGTH * u[0]]])
    rates = np.linalg.solve(jac, u)
    return j2, j3, np.array([*(u[0] * flex), u[1]]), rates


def _radial_fn(author: Author):
    """radial(w): distance [m] from the object's origin to its surface along w (object
    frame; a convex object)."""
    normals = author.mesh.face_normals
    offsets = np.einsum("fj,fj->f", normals, author.mesh.vertices[author.mesh.faces[:, 0]])

    def radial(w: NDArray[np.float64]) -> float:
        cos = normals @ w
        ok = cos > 1e-9
        return float(np.min(offsets[ok] / cos[ok]))

    return radial


def _point_tip(author: Author, radial, i: int, roll: float, centre, rot, gap, back, start):
    """Set finger i's (j2, j3) in `start` to push its fingertip at `centre` along its
    distal link (`tip_start`, from `back` [m] away, to a surface `gap` [m] off the
    target); returns its closing mode, or None."""
    radius = float(np.mean(np.ptp(author.mesh.vertices, axis=0))) / 2
    sol = tip_start(i, roll, centre, radius)
    if sol is not None:  # the object's surface toward the finger
        sol = tip_start(i, roll, centre, radial(-rot.T @ sol[2]) + gap)
    if sol is None:
        return None
    j23 = np.array(sol[:2]) - back * sol[3]
    start[3 * i + 1 : 3 * i + 3] = np.clip(j23, [-0.52, -0.26], [1.74, 2.0])
    return ("curl", float(np.arctan2(sol[3][1], sol[3][0])))


def held_sampler(author: Author, base: NDArray[np.float64]):
    """Three fingertips: x = [rotation vector (3, rad), centre x, y, z (m, palm frame),
    roll offsets f1, f2, th from `aimed_rolls` (rad), then per finger the gap [m]
    between its fingertip and the object's surface when pointed at the centre
    (`tip_start`) and how far [m] it starts backed off along its distal link (it then
    pushes along it to the first touch)]: the object held off the palm."""
    radial = _radial_fn(author)

    def sample(x: NDArray[np.float64]) -> Pose | None:
        rot = Rotation.from_rotvec(x[:3]).as_matrix() @ base
        start = np.zeros(len(JOINT_NAMES))
        rolls = np.clip(aimed_rolls(x[3:5]) + x[6:9], -1.57, 1.57)
        start[[0, 3, 6]] = rolls
        closing = []
        for i in range(3):
            gap, back = x[9 + 2 * i : 11 + 2 * i]
            mode = _point_tip(author, radial, i, rolls[i], x[3:6], rot, gap, back, start)
            if mode is None:
                return author._reject(f"{FINGERS[i]} cannot point at the object")
            closing.append(mode)
        return author.score(rot, x[3:6], start, tuple(closing), rest=False)

    return sample


def pinch_sampler(author: Author):
    """f1's fingertip against the thumb's middle and distal links, f2 away: x =
    [rotation vector (3, rad) of the object from its axis along the thumb's flexion
    axis, thumb j2 (rad), where along its middle link the object
    touches (0-1), lateral offset (m), thumb roll, f1 roll offset (rad), f1 gap and
    back-off (m, as `held_sampler`), thumb j3 start, thumb j2 back-off (rad)]."""
    radial = _radial_fn(author)

    def sample(x: NDArray[np.float64]) -> Pose | None:
        j2, t, lateral, roll = x[3:7]
        rot = _rot("z", roll) @ _rot("x", -np.pi / 2) @ Rotation.from_rotvec(x[:3]).as_matrix()
        flex = _rot("z", roll)[:2, :2] @ FLEX_AT_ZERO[2]
        inward = np.array([np.cos(j2), -np.sin(j2)])  # the middle link's inner normal
        on_link = np.array([0.0, PROXIMAL_LENGTH]) + t * MIDDLE_LENGTH * np.array(
            [np.sin(j2), np.cos(j2)]
        )
        w = -rot.T @ np.array([*(inward[0] * flex), inward[1]])
        s_z = on_link + (LINK_HALF_WIDTH + radial(w) + 3e-4) * inward
        side = np.array([-flex[1], flex[0]])
        centre = np.array([*(FINGER_BASES[2] + s_z[0] * flex + lateral * side), s_z[1]])
        start = np.array(
            [0.0, -0.52, -0.26, 0.0, -0.52, -0.26, roll, max(j2 - x[11], -0.52), x[10]]
        )
        start[0] = np.clip(aimed_rolls(centre)[0] + x[7], -1.57, 1.57)
        mode = _point_tip(author, radial, 0, start[0], centre, rot, x[8], x[9], start)
        if mode is None:
            return author._reject("f1 cannot point at the object")
        return author.score(rot, centre, start, (mode, "free", "enclose"), rest=False)

    return sample


# --------------------------------------------------------------------------- specs
@dataclasses.dataclass(frozen=True)
class Spec:
    """One library prototype: what to optimize and how long."""

    name: str
    object: str
    links: tuple[str, ...]
    friction: Friction | None
    kind: str  # "wrap", "sphere", "handle", "tripod", "pinch"
    note: str
    for_objects: str
    samples: int = 3000
    sweeps: int = 8
    seed: int = 0
    #: "handle": where the palm centre sits along the object's axis, off its COM [m].
    offset: tuple[float, float] = (0.0, 0.0)
    #: "handle": largest distance [m] along the axis of a contact from the palm centre.
    spread: float = 0.0


def _wrap(
    name: str, obj: str, friction: Friction | None, size: str, use: str, samples: int = 3000
) -> Spec:
    kind = "frictionless" if friction is None else "mu = 0.5"
    return Spec(
        name, obj, POWER_LINKS, friction, "wrap",
        f"{kind} whole-hand wrap of a {size} elliptic barrel resting on the palm: palm + "
        "middle and distal link of each finger, rolls j1 free",
        use, samples=samples,
    )  # fmt: skip


def _side(name: str, obj: str, size: str, use: str) -> Spec:
    return Spec(
        name, obj, TIP_LINKS, FRICTION, "tripod",
        f"three fingertips on the side of a {size} cylinder held off the palm, mu = 0.5",
        use,
    )  # fmt: skip


SPECS = (
    _wrap("wrap35", "wrap35.stl", None, "3.5 x 3 cm", "handles, fuselages 2.5-4.5 cm"),
    _wrap("wrap35f", "wrap35.stl", FRICTION, "3.5 x 3 cm", "handles, fuselages 2.5-4.5 cm"),
    _wrap("wrap55", "wrap55.stl", None, "5.5 x 4.5 cm", "bottles, cans 4.5-6.5 cm", 6000),
    _wrap("wrap55f", "wrap55.stl", FRICTION, "5.5 x 4.5 cm", "bottles, cans 4.5-6.5 cm"),
    _wrap("wrap80", "wrap80.stl", None, "8 x 6 cm", "large bodies 6.5-9 cm", 6000),
    _wrap("wrap80f", "wrap80.stl", FRICTION, "8 x 6 cm", "large bodies 6.5-9 cm"),
    Spec(
        "sphere5f", "sphere50.stl", POWER_LINKS, FRICTION, "sphere",
        "palm + middle and distal link of each finger around a 5 cm sphere, mu = 0.5",
        "balls, knobs, round objects 4-6 cm",
    ),
    Spec(
        "tripod3f", "tripod30.stl", TIP_LINKS, FRICTION, "tripod",
        "three fingertips on a 3.4 x 3 x 2.6 cm ellipsoid held off the palm, mu = 0.5",
        "small rounded objects 2-4 cm",
    ),
    Spec(
        "pinch2f", "pinch20.stl", ("f1_tip_contact", "th_middle_contact", "th_distal_contact"),
        FRICTION, "pinch",
        "two fingers: the f1 fingertip presses a 2 cm cylinder (3 cm long, like a pen "
        "or a cap) into the thumb's middle and distal links, mu = 0.5",
        "small objects 1-2.5 cm across: pens, caps, rods",
    ),
    _side("side40f", "side40.stl", "4 cm", "handles, fuselages, bottle necks 3-4.5 cm"),
    _side("side50f", "side50.stl", "5 cm", "cans, bottles, cups 4.5-6.5 cm"),
    Spec(
        "handle36f", "handle36.stl", POWER_LINKS, FRICTION, "handle",
        "palm + middle and distal link of each finger around a 3.6 x 3 cm handle (20 cm "
        "long), the palm 5.3-5.8 cm from its COM, every contact within 3.5 cm of the palm "
        "centre along the handle, mu = 0.5",
        "long bodies 3-4.5 cm across held away from their COM: tool handles, a fuselage "
        "between nose and wings",
        offset=(0.053, 0.058), spread=0.035,
    ),
)  # fmt: skip


def _sampler(spec: Spec, author: Author, rolls: bool = True):
    if spec.kind in ("wrap", "sphere"):
        lo, hi = WRAP_LO.copy(), WRAP_HI.copy()
        if not rolls:  # the rolls j1 held at 0 (the study of what they bring)
            lo[5:8] = hi[5:8] = 0.0
        return wrap_sampler(author), lo, hi
    if spec.kind == "handle":  # a wrap, held off the COM, its contacts near the palm
        lo, hi = WRAP_LO.copy(), WRAP_HI.copy()
        lo[0], hi[0] = -0.25, 0.25  # yaw: the handle across the fingers
        lo[4], hi[4] = spec.offset
        wrap = wrap_sampler(author)

        def near_the_palm(x: NDArray[np.float64]) -> Pose | None:
            pose = wrap(x)
            if pose is None or np.abs(pose.points[:, 2] - pose.palm_pos[2]).max() > spec.spread:
                return None
            return pose

        return near_the_palm, lo, hi
    if spec.kind == "tripod":
        lo = [-np.pi] * 3 + [-0.01, -0.015, 0.04] + [-0.2] * 3 + [-0.002, 0.004] * 3
        hi = [np.pi] * 3 + [0.02, 0.015, 0.11] + [0.2] * 3 + [0.003, 0.012] * 3
        return held_sampler(author, np.eye(3)), np.array(lo), np.array(hi)
    if spec.kind == "pinch":
        lo = [-0.3] * 3 + [-0.3, 0.2, -0.008, -0.3, -0.2, -0.002, 0.004, -0.26, 0.05]
        hi = [0.3] * 3 + [0.9, 0.8, 0.008, 0.3, 0.2, 0.003, 0.012, 0.8, 0.25]
        return pinch_sampler(author), np.array(lo), np.array(hi)
    raise ValueError(f"unknown kind {spec.kind!r}")


def author_spec(
    spec: Spec, *, scale: float = 1.0, rolls: bool = True
) -> tuple[GraspPrototype, NDArray, float]:
    """Optimize one library prototype; returns it, its parameters and the seconds taken."""
    t0 = time.perf_counter()
    path = object_path(spec.object)
    mesh = load_mesh(path)
    author = Author(mesh, spec.links, spec.friction, strict=True)
    sample, lo, hi = _sampler(spec, author, rolls)
    x, pose = optimize(
        sample, lo, hi, samples=int(spec.samples * scale), sweeps=spec.sweeps, seed=spec.seed
    )
    if not pose.q > 0:
        raise RuntimeError(f"no force-closure pose found (closure gap {pose.key:.3f})")
    extra = _extra(pose, spec.note)
    extra["for_objects"] = spec.for_objects
    extra["frictionless_quality"] = _quality(pose, author.lam, None)
    extra["frictional_quality"] = _quality(pose, author.lam, FRICTION)
    proto = GraspPrototype(
        name=spec.name,
        object_path=path,
        points=pose.points,
        normals=pose.normals,
        torque_scale=author.lam,
        friction=spec.friction,
        quality=pose.q,
        links=spec.links,
        extra=extra,
    )
    return proto, x, time.perf_counter() - t0


def _quality(pose: Pose, lam: float, friction: Friction | None) -> float:
    w = contact_wrenches(pose.points, pose.normals, torque_scale=lam, friction=friction)
    return float(grasp_quality(w))


# --------------------------------------------------------------------------- originals
def power7() -> tuple[GraspPrototype, NDArray[np.float64]]:
    """The original 7-contact wrap of `objects/prototype_barrel.stl` (rolls within
    +-0.6 rad, one j3 start): Q_proto 0.0107."""
    path = OBJECTS_DIR / "prototype_barrel.stl"
    author = Author(load_mesh(path), POWER_LINKS, None)
    # x: tilts about palm x, y, z [rad]; offsets x, y [m]; finger rolls f1, f2, th
    # [rad]; start of the distal flexion j3 [rad] (<= 0: it only closes).
    lo = np.array([-0.3, -0.3, -0.5, -0.015, -0.02, -0.6, -0.6, -0.6, -0.5])
    hi = np.array([0.3, 0.3, 0.5, 0.015, 0.02, 0.6, 0.6, 0.6, 0.0])

    def sample(x: NDArray[np.float64]) -> Pose | None:
        rot = Rotation.from_rotvec(x[:3]).as_matrix() @ WRAP_BASE
        start = np.zeros(len(JOINT_NAMES))
        start[[0, 3, 6]] = x[5:8]
        start[[1, 4, 7]] = -0.5
        start[[2, 5, 8]] = x[8]
        return author.score(rot, np.array([x[3], x[4], 0.0]), start, ("wrap",) * 3)

    x, pose = optimize(sample, lo, hi, samples=3000, sweeps=8, starts=1)
    note = "palm resting under the barrel, each finger wrapping it"
    return GraspPrototype(
        "power7", path, pose.points, pose.normals, author.lam, None,
        quality=pose.q, links=POWER_LINKS, extra=_extra(pose, note),
    ), x  # fmt: skip


def precision3() -> tuple[GraspPrototype, NDArray[np.float64]]:
    """Three fingertips on a 5 x 4 x 3 cm box, around the `pinch` keyframe."""
    path = DATA_DIR / PRECISION_OBJECT
    box(PRECISION_BOX, k=3).export(path)
    author = Author(load_mesh(path), TIP_LINKS, FRICTION, face_tol_deg=None)
    # Object -> palm: the box's 4 cm side along palm x (between thumb and fingers).
    base = _rot("z", np.pi / 2)
    # x: tilts [rad]; position x, y, z [m] in the palm frame; rolls j1; flexions j2.
    lo = np.array([-0.3, -0.3, -0.3, -0.01, -0.01, 0.07, 0.2, -0.8, -0.3, -0.5, -0.5, -0.5])
    hi = np.array([0.3, 0.3, 0.3, 0.01, 0.01, 0.12, 0.8, -0.2, 0.3, 0.3, 0.3, 0.3])

    def sample(x: NDArray[np.float64]) -> Pose | None:
        rot = Rotation.from_rotvec(x[:3]).as_matrix() @ base
        start = np.zeros(len(JOINT_NAMES))
        start[[0, 3, 6]] = x[6:9]
        start[[1, 4, 7]] = x[9:12]
        start[[2, 5, 8]] = -0.26
        return author.score(rot, x[3:6], start, ("tip",) * 3, rest=False)

    x, pose = optimize(sample, lo, hi, samples=3000, sweeps=8, starts=1)
    note = "three fingertips on a 5 x 4 x 3 cm box held above the palm"
    return GraspPrototype(
        "precision3", path, pose.points, pose.normals, author.lam, FRICTION,
        quality=pose.q, links=TIP_LINKS, extra=_extra(pose, note),
    ), x  # fmt: skip


def with_friction(proto: GraspPrototype, name: str, mu: float = 0.5) -> GraspPrototype:
    """The same contacts and hand pose under Coulomb friction (6-edge cones): Q recomputed."""
    friction = Friction(mu, 6)
    w = contact_wrenches(
        proto.points, proto.normals, torque_scale=proto.torque_scale, friction=friction
    )
    extra = dict(proto.extra)
    extra["notes"] = f"{proto.name}'s contacts and hand pose with friction mu = {mu}"
    return dataclasses.replace(
        proto, name=name, friction=friction, quality=float(grasp_quality(w)), extra=extra
    )


# --------------------------------------------------------------------------- files
def _extra(pose: Pose, note: str) -> dict[str, object]:
    return {
        "hand": {
            "palm_pos": [round(float(v), 9) for v in pose.palm_pos],
            "palm_wxyz": [round(float(v), 9) for v in pose.palm_wxyz],
            "joints": [round(float(v), 9) for v in pose.joints],
            "joint_names": list(JOINT_NAMES),
            "frame": "prototype object frame (origin at its COM), metres, wxyz",
        },
        "notes": note,
        "authored_by": "scripts/make_hand_prototypes.py",
    }


def save(proto: GraspPrototype, object_text: str | None = None) -> Path:
    data = proto.to_dict()
    if object_text is not None:
        data["object"] = object_text
    path = DATA_DIR / f"{proto.name}.json"
    path.write_text(json.dumps(data, indent=2) + "\n")
    return path


ORIGINALS = ("power7", "power7f", "precision3")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    names = list(ORIGINALS) + [s.name for s in SPECS]
    parser.add_argument("--only", action="append", choices=names, help="author only these")
    parser.add_argument("--scale", type=float, default=1.0, help="scale the sample counts")
    parser.add_argument(
        "--no-rolls", action="store_true", help="study: wraps with the rolls j1 held at 0"
    )
    parser.add_argument("--dry-run", action="store_true", help="print, write no file")
    args = parser.parse_args()
    todo = args.only or [s.name for s in SPECS]  # the originals only when named
    if "power7" in todo or "power7f" in todo:
        proto, x = power7()
        save(proto)
        frictional = with_friction(proto, "power7f")
        save(frictional)
        print(f"power7: Q {proto.quality:.6f}, power7f: Q {frictional.quality:.6f}")
    if "precision3" in todo:
        proto, x = precision3()
        save(proto, PRECISION_OBJECT)
        print(f"precision3: Q {proto.quality:.6f}  params {np.round(x, 4).tolist()}")
    for spec in SPECS:
        if spec.name in todo:
            try:
                proto, x, seconds = author_spec(spec, scale=args.scale, rolls=not args.no_rolls)
            except RuntimeError as exc:
                print(f"{spec.name}: not written: {exc}", flush=True)
                continue
            if not args.dry_run:
                save(proto, spec.object)
            print(
                f"{proto.name}: Q_proto {proto.quality:.6f} (frictionless "
                f"{proto.extra['frictionless_quality']:.6f}, mu 0.5 "
                f"{proto.extra['frictional_quality']:.6f}) in {seconds:.0f} s, "
                f"params {np.round(x, 4).tolist()}",
                flush=True,
            )


if __name__ == "__main__":
    main()
