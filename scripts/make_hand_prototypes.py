"""Author the hand prototypes (planner/data/prototypes/power7.json, power7f.json,
precision3.json).

A hand prototype is a prototype object, a palm pose and joint angles of the Salisbury
hand, and the contacts MuJoCo reports in that pose, one per named link (DESIGN.md
section 7). Here the object sits in its own frame (origin at its COM) and the pose of
the object relative to the palm is optimized: a few pose parameters are sampled
(seeded), each finger is closed onto the object by bisection
(`planner.hand.closing`), MuJoCo's contacts are read per link
(`planner.hand.realized`) and the exact quality Q (TS_ball) of those contacts is the
score; the best sample is refined by a coordinate search. Deterministic.

- `power7`: palm + middle and distal link of each finger, frictionless, on the
  elliptic barrel `objects/prototype_barrel.stl` standing on the palm with its
  long (8 cm) cross-section axis along the palm normal: bulging sides tilt the normals
  (force along the barrel axis) and the elliptic section resists torque about it.
- `power7f`: `power7`'s contacts and pose with friction mu = 0.5 (6-edge cones).
- `precision3`: three fingertips, friction mu = 0.5, on a 5 x 4 x 3 cm box held
  above the palm (`planner/data/prototypes/precision_box.stl`, written here).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from planner.hand.closing import close_finger
from planner.hand.model import FINGERS, JOINT_NAMES, contact_site_frames
from planner.hand.realized import read_contacts, set_hand_pose
from planner.hand.scene import build_scene
from planner.mesh import ObjectMesh, load_mesh
from planner.objects import box
from planner.prototypes import DATA_DIR, OBJECTS_DIR, GraspPrototype
from planner.quality import grasp_quality
from planner.wrench import Friction, contact_wrenches

POWER_LINKS = ("palm_contact",) + tuple(
    f"{f}_{s}_contact" for f in FINGERS for s in ("middle", "distal")
)
TIP_LINKS = tuple(f"{f}_tip_contact" for f in FINGERS)
PRECISION_OBJECT = "precision_box.stl"
PRECISION_BOX = (0.05, 0.04, 0.03)
#: Largest angle [deg] between a fingertip's axis and its contact force (precision3).
TIP_MAX_ANGLE_DEG = 50.0
#: Largest hand-object penetration [m] accepted in a prototype pose.
MAX_PENETRATION = 1e-3


@dataclass(frozen=True)
class Pose:
    """A scored hand pose in the object frame."""

    q: float
    joints: NDArray[np.float64]
    palm_pos: NDArray[np.float64]
    palm_wxyz: NDArray[np.float64]
    points: NDArray[np.float64]
    normals: NDArray[np.float64]


class Author:
    """Scores hand poses on one object (a floating-base scene, object at the origin)."""

    def __init__(
        self,
        mesh: ObjectMesh,
        links: tuple[str, ...],
        friction: Friction | None,
        face_tol_deg: float | None = 2.0,
    ):
        self.mesh = mesh
        self.links = links
        self.friction = friction
        self.lam = 1.0 / mesh.max_radius
        self.model, self.info = build_scene(
            (mesh.vertices, mesh.faces), base="floating", contact="frictionless", gravity=False
        )
        self.model.geom_margin[list(self.info.hand_geom_ids)] = 2e-4
        self.data = mujoco.MjData(self.model)
        #: Reject poses whose contact normals are off the touched face's normal by more
        #: than this [deg] (a link face on a mesh edge): the runtime candidates are faces.
        self.face_tol_deg: float | None = face_tol_deg
        self._centres = mesh.vertices[mesh.faces].mean(axis=1)

    def face_angles(self, points: NDArray[np.float64], normals: NDArray[np.float64]) -> NDArray:
        """(c,) angle [deg] between each normal and the nearest face through its point."""
        out = []
        for p, n in zip(points, normals, strict=True):
            plane = np.abs(np.einsum("fj,fj->f", self.mesh.face_normals, p - self._centres))
            near = np.linalg.norm(self._centres - p, axis=1) < 0.03
            ok = near & (plane < 1e-3)
            if not ok.any():
                out.append(180.0)
                continue
            cos = np.clip(self.mesh.face_normals[ok] @ n, -1.0, 1.0)
            out.append(float(np.degrees(np.arccos(cos.max()))))
        return np.array(out)

    def score(
        self,
        object_in_palm: NDArray[np.float64],
        offset: NDArray[np.float64],
        start: NDArray[np.float64],
        mode: str,
    ) -> Pose | None:
        """Place the object at rotation `object_in_palm` (object -> palm frame) and
        position `offset` (palm frame; z is set by the palm contact in `wrap` mode),
        close the fingers from `start` (9,) and score the contacts."""
        v = self.mesh.vertices @ object_in_palm.T
        t = np.array(offset, dtype=float)
        if mode == "wrap":
            t[2] = -v[:, 2].min() - 3e-4  # resting on the palm face (z = 0)
        r_palm = object_in_palm.T  # palm orientation in the object frame
        palm_pos = -r_palm @ t
        wxyz = Rotation.from_matrix(r_palm).as_quat(scalar_first=True)
        set_hand_pose(self.model, self.data, self.info, start, palm_pos, wxyz)
        for f in FINGERS:
            if close_finger(self.model, self.data, self.info, f, mode=mode) is None:
                return None
        report = read_contacts(self.model, self.data, self.info, self.links)
        if not report.complete or report.self_collision:
            return None
        if report.max_penetration_m > MAX_PENETRATION:
            return None
        pts = np.array([c.point for c in report.contacts if c is not None])
        nrm = np.array([c.normal for c in report.contacts if c is not None])
        if self.face_tol_deg is not None and self.face_angles(pts, nrm).max() > self.face_tol_deg:
            return None
        if mode == "tip":  # fingertips push along the distal link, not sideways
            z = contact_site_frames(self.model, self.data, self.links).normals
            if np.min(np.einsum("ij,ij->i", z, -nrm)) < np.cos(np.radians(TIP_MAX_ANGLE_DEG)):
                return None
        w = contact_wrenches(pts, nrm, torque_scale=self.lam, friction=self.friction)
        joints = self.data.qpos[list(self.info.hand_qpos_adr)].copy()
        return Pose(grasp_quality(w), joints, palm_pos, wxyz, pts, nrm)


def optimize(
    sample: Callable[[NDArray[np.float64]], Pose | None],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    *,
    samples: int,
    sweeps: int,
    seed: int = 0,
) -> tuple[NDArray[np.float64], Pose]:
    """Random search in the box [lo, hi], then a shrinking coordinate search."""
    rng = np.random.default_rng(seed)
    best_x, best = 0.5 * (lo + hi), sample(0.5 * (lo + hi))
    for _ in range(samples):
        x = rng.uniform(lo, hi)
        pose = sample(x)
        if pose is not None and (best is None or pose.q > best.q):
            best_x, best = x, pose
    if best is None:
        raise RuntimeError("no sampled pose closed every finger onto the object")
    step = 0.25 * (hi - lo)
    for _ in range(sweeps):
        for k in range(lo.size):
            for sign in (1.0, -1.0):
                x = best_x.copy()
                x[k] = np.clip(x[k] + sign * step[k], lo[k], hi[k])
                pose = sample(x)
                if pose is not None and pose.q > best.q:
                    best_x, best = x, pose
        step *= 0.6
    return best_x, best


def power7() -> tuple[GraspPrototype, NDArray[np.float64]]:
    path = OBJECTS_DIR / "prototype_barrel.stl"
    author = Author(load_mesh(path), POWER_LINKS, None)
    # Object -> palm: object x (8 cm) along the palm normal, y (5.6 cm) along palm x
    # (toward the fingers), the barrel axis z along palm y.
    base = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    # x: tilts about palm x, y, z [rad]; offsets x, y [m]; finger rolls f1, f2, th
    # [rad]; start of the distal flexion j3 [rad] (<= 0: it only closes).
    lo = np.array([-0.3, -0.3, -0.5, -0.015, -0.02, -0.6, -0.6, -0.6, -0.5])
    hi = np.array([0.3, 0.3, 0.5, 0.015, 0.02, 0.6, 0.6, 0.6, 0.0])

    def sample(x: NDArray[np.float64]) -> Pose | None:
        rot = Rotation.from_rotvec(x[:3]).as_matrix() @ base
        start = np.zeros(len(JOINT_NAMES))
        start[[0, 3, 6]] = x[5:8]
        start[[1, 4, 7]] = -0.5
        start[[2, 5, 8]] = x[8]
        return author.score(rot, np.array([x[3], x[4], 0.0]), start, "wrap")

    x, pose = optimize(sample, lo, hi, samples=3000, sweeps=8)
    proto = GraspPrototype(
        name="power7",
        object_path=path,
        points=pose.points,
        normals=pose.normals,
        torque_scale=author.lam,
        friction=None,
        quality=pose.q,
        links=POWER_LINKS,
        extra=_extra(pose, "palm resting under the barrel, each finger wrapping it"),
    )
    return proto, x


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


def precision3() -> tuple[GraspPrototype, NDArray[np.float64]]:
    path = DATA_DIR / PRECISION_OBJECT
    box(PRECISION_BOX, k=3).export(path)
    friction = Friction(0.5, 6)
    author = Author(load_mesh(path), TIP_LINKS, friction, face_tol_deg=None)
    # Object -> palm: the box's 4 cm side along palm x (between thumb and fingers).
    base = Rotation.from_euler("z", 90.0, degrees=True).as_matrix()
    # x: tilts [rad]; position x, y, z [m] in the palm frame; rolls j1; flexions j2.
    # Around the model's `pinch` keyframe (f1 rolled +, f2 rolled -, fingers upright).
    lo = np.array([-0.3, -0.3, -0.3, -0.01, -0.01, 0.07, 0.2, -0.8, -0.3, -0.5, -0.5, -0.5])
    hi = np.array([0.3, 0.3, 0.3, 0.01, 0.01, 0.12, 0.8, -0.2, 0.3, 0.3, 0.3, 0.3])

    def sample(x: NDArray[np.float64]) -> Pose | None:
        rot = Rotation.from_rotvec(x[:3]).as_matrix() @ base
        start = np.zeros(len(JOINT_NAMES))
        start[[0, 3, 6]] = x[6:9]
        start[[1, 4, 7]] = x[9:12]
        start[[2, 5, 8]] = -0.26
        return author.score(rot, x[3:6], start, "tip")

    x, pose = optimize(sample, lo, hi, samples=3000, sweeps=8)
    proto = GraspPrototype(
        name="precision3",
        object_path=path,
        points=pose.points,
        normals=pose.normals,
        torque_scale=author.lam,
        friction=friction,
        quality=pose.q,
        links=TIP_LINKS,
        extra=_extra(pose, "three fingertips on a 5 x 4 x 3 cm box held above the palm"),
    )
    return proto, x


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


def main() -> None:
    for make, obj in ((power7, None), (precision3, PRECISION_OBJECT)):
        proto, x = make()
        save(proto, obj)
        print(f"{proto.name}: Q_proto = {proto.quality:.6f}  params {np.round(x, 4).tolist()}")
        if proto.name == "power7":
            frictional = with_friction(proto, "power7f")
            save(frictional)
            print(f"{frictional.name}: Q_proto = {frictional.quality:.6f}")


if __name__ == "__main__":
    main()
