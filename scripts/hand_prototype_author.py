"""Scoring and optimizing hand poses on a prototype object (used by
`scripts/make_hand_prototypes.py`).

`Author.score` places the object relative to the palm, closes the fingers onto it by
bisection (`planner.hand.closing.close_finger`), reads MuJoCo's contacts per named link
(`planner.hand.realized.read_contacts`) and returns the exact quality Q (TS_ball) of
those contacts, or None when the pose breaks a constraint. `optimize` is a seeded
random search followed by a shrinking coordinate search from the best samples.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from planner.hand.closing import close_finger, geom_distance, reaches
from planner.hand.model import FINGERS, JOINT_NAMES, contact_site_frames
from planner.hand.realized import SURFACE_BY_SITE, read_contacts, set_hand_pose
from planner.hand.scene import SceneInfo, build_scene
from planner.mesh import ObjectMesh
from planner.quality import grasp_quality
from planner.wrench import Friction, contact_wrenches

POWER_LINKS = ("palm_contact",) + tuple(
    f"{f}_{s}_contact" for f in FINGERS for s in ("middle", "distal")
)
TIP_LINKS = tuple(f"{f}_tip_contact" for f in FINGERS)
#: Largest angle [deg] between a fingertip's axis and its contact force.
TIP_MAX_ANGLE_DEG = 50.0
#: Largest hand-object penetration [m] accepted in a prototype pose.
MAX_PENETRATION = 1e-3
#: Reporting margin [m] of the hand geoms (as in the runtime's `set_report_margin`).
REPORT_MARGIN = 2e-4
#: Length [rad] of a "curl" in the (j2, j3) plane.
CURL_SPAN = 2.3
#: Gap [m] between the palm face and the object when it rests on the palm (negative:
#: the object sinks this deep into the palm, so that MuJoCo reports the contact).
REST_DEPTH = 3e-4


def curl_finger(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    info: SceneInfo,
    finger: str,
    q_from: NDArray[np.float64],
    q_to: NDArray[np.float64],
    *,
    depth: float = 3e-4,
    steps: int = 32,
    links: tuple[str, ...] = ("proximal", "middle", "distal", "tip"),
) -> NDArray[np.float64] | None:
    """Move one finger along the joint-space segment q_from -> q_to (3,) to the first
    touch of any of its `links` (collision geoms `<finger>_<link>_collision`) at
    penetration `depth` [m]: stepped (`steps`), then bisected. Unlike `close_along`,
    the finger may pass a small object (the end need not penetrate). Returns its
    joints, or None (finger left at `q_from`)."""
    adr = [info.hand_qpos_adr[JOINT_NAMES.index(f"{finger}_j{k}")] for k in (1, 2, 3)]
    rng = model.jnt_range[[model.joint(f"{finger}_j{k}").id for k in (1, 2, 3)]]
    geoms = [int(model.geom(f"{finger}_{g}_collision").id) for g in links]

    def deep(s: float) -> bool:
        data.qpos[adr] = np.clip(q_from + s * (q_to - q_from), rng[:, 0], rng[:, 1])
        mujoco.mj_kinematics(model, data)
        return reaches(model, data, info, geoms, depth)

    if deep(0.0):
        data.qpos[adr] = q_from
        return None
    grid = np.linspace(0.0, 1.0, steps + 1)
    hit = next((k for k in range(1, steps + 1) if deep(float(grid[k]))), None)
    if hit is None:
        data.qpos[adr] = q_from
        return None
    lo, hi = float(grid[hit - 1]), float(grid[hit])
    for _ in range(16):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if deep(mid) else (mid, hi)
    deep(hi)
    return data.qpos[adr].copy()


@dataclass(frozen=True)
class Pose:
    """A scored hand pose in the object frame.

    Attributes:
        q: Exact quality of the contacts (the Author's contact model).
        joints: (9,) hand joint angles [rad], `JOINT_NAMES` order.
        palm_pos: (3,) palm position [m], object frame.
        palm_wxyz: (4,) palm orientation, object frame.
        points: (c, 3) realized contact points [m], object frame, `links` order.
        normals: (c, 3) the object's outward unit normals there.
        key: What the optimizer maximizes: `q` when > 0, else `closure_gap` (<= 0).
    """

    q: float
    joints: NDArray[np.float64]
    palm_pos: NDArray[np.float64]
    palm_wxyz: NDArray[np.float64]
    points: NDArray[np.float64]
    normals: NDArray[np.float64]
    key: float = 0.0


def closure_gap(w: NDArray[np.float64]) -> float:
    """How far frictionless wrenches (c, 1, 6) are from force closure, in [-2, 0): for
    c = 7 their null combination v (W^T v = 0, |v|_inf = 1, sum v > 0) has closure iff
    every v_i > 0; the gap is min_i v_i - 1 (so a smaller violation scores higher);
    -2 for other shapes or rank < 6. A guide for the search where Q = 0 is flat."""
    m = w.reshape(w.shape[0], -1)
    if m.shape != (7, 6):
        return -2.0
    _, sv, vt = np.linalg.svd(m.T)
    if sv[-1] < 1e-9 * sv[0]:
        return -2.0
    v = vt[-1] / np.abs(vt[-1]).max()
    v = v if v.sum() > 0 else -v
    return float(min(v.min(), 0.0) - 1.0)


class Author:
    """Scores hand poses on one object (a floating-base scene, object at the origin).

    Args:
        mesh: The prototype object (its frame: origin at the COM).
        links: The prototype's contact sites, one per contact.
        friction: Contact model of the score (None: frictionless).
        face_tol_deg: Reject poses whose contact normals are off the touched face's
            normal by more than this [deg] (None: no check).
        strict: Also reject poses where a hand link that is not named touches the
            object, and fingertip contacts pushing more than `TIP_MAX_ANGLE_DEG` off
            the distal link's axis.
    """

    def __init__(
        self,
        mesh: ObjectMesh,
        links: tuple[str, ...],
        friction: Friction | None,
        face_tol_deg: float | None = 2.0,
        strict: bool = False,
    ):
        self.mesh = mesh
        self.links = links
        self.friction = friction
        self.lam = 1.0 / mesh.max_radius
        self.model, self.info = build_scene(
            (mesh.vertices, mesh.faces), base="floating", contact="frictionless", gravity=False
        )
        self.model.geom_margin[list(self.info.hand_geom_ids)] = REPORT_MARGIN
        self.data = mujoco.MjData(self.model)
        self.face_tol_deg = face_tol_deg
        self.strict = strict
        self._centres = mesh.vertices[mesh.faces].mean(axis=1)
        bodies = {SURFACE_BY_SITE[n].body for n in links}
        self._named_geoms = {
            self.model.geom(g).name
            for g in self.info.hand_geom_ids
            if self.model.body(self.model.geom_bodyid[g]).name in bodies
        }
        self.last_reason = ""
        self._tips = [i for i, n in enumerate(links) if n.endswith("_tip_contact")]

    def _reject(self, reason: str) -> None:
        """Record why the last pose was rejected (`last_reason`); returns None."""
        self.last_reason = reason
        return None

    def _enclose(self, finger: str, q0: NDArray[np.float64]) -> NDArray[np.float64] | None:
        """A wrap that may pass a small object: j2 flexes to the first touch, which must
        be the middle link's, then j3 to the distal link's (`curl_finger` both)."""
        m, d, info = self.model, self.data, self.info
        step = CURL_SPAN * np.array([0.0, 1.0, 0.0])
        q1 = curl_finger(m, d, info, finger, q0, q0 + step)
        if q1 is None:
            return None
        middle = [int(m.geom(f"{finger}_middle_collision").id)]
        if geom_distance(m, d, info, middle) > 6e-4:
            return None
        step = CURL_SPAN * np.array([0.0, 0.0, 1.0])
        return curl_finger(m, d, info, finger, q1, q1 + step, links=("distal", "tip"))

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

    def place(
        self,
        object_in_palm: NDArray[np.float64],
        offset: NDArray[np.float64],
        start: NDArray[np.float64],
        rest: bool,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Set the hand at `start` (9,) with the object at rotation `object_in_palm`
        (object -> palm) and position `offset` (palm frame [m]; with `rest`, z puts the
        object on the palm face). Returns the palm pose (pos, wxyz) in the object frame."""
        t = np.array(offset, dtype=float)
        if rest:
            v = self.mesh.vertices @ object_in_palm.T
            t[2] = -v[:, 2].min() - REST_DEPTH
        r_palm = object_in_palm.T  # palm orientation in the object frame
        palm_pos = -r_palm @ t
        wxyz = Rotation.from_matrix(r_palm).as_quat(scalar_first=True)
        set_hand_pose(self.model, self.data, self.info, start, palm_pos, wxyz)
        return palm_pos, wxyz

    def score(
        self,
        object_in_palm: NDArray[np.float64],
        offset: NDArray[np.float64],
        start: NDArray[np.float64],
        modes: tuple[str, ...],
        rest: bool = True,
    ) -> Pose | None:
        """Place the object (`place`), close each finger in its mode and score the
        contacts; None if infeasible.

        Modes: "wrap" and "tip" (`close_finger`), "enclose" (a wrap that may pass a
        small object, `_enclose`), ("curl", psi): (j2, j3) move from
        the start along the direction (cos psi, sin psi) to the first touch
        (`curl_finger`; psi = -pi/4 pushes a flexed fingertip along its axis), "free":
        the finger stays at its start angles."""
        palm_pos, wxyz = self.place(object_in_palm, offset, start, rest)
        for i, (f, mode) in enumerate(zip(FINGERS, modes, strict=True)):
            if mode == "free":
                continue
            if isinstance(mode, tuple):  # ("curl", psi): j2, j3 move along (cos, sin) psi
                q0 = start[3 * i : 3 * i + 3]
                q1 = q0 + CURL_SPAN * np.array([0.0, np.cos(mode[1]), np.sin(mode[1])])
                if curl_finger(self.model, self.data, self.info, f, q0, q1) is None:
                    return self._reject(f"{f} does not close")
            elif mode == "enclose":
                if self._enclose(f, start[3 * i : 3 * i + 3]) is None:
                    return self._reject(f"{f} does not close")
            elif close_finger(self.model, self.data, self.info, f, mode=mode) is None:
                return self._reject(f"{f} does not close")
        report = read_contacts(self.model, self.data, self.info, self.links)
        if not report.complete:
            return self._reject(f"no contact on {report.missing(self.links)}")
        if report.self_collision:
            return self._reject(f"self-collision {report.self_pairs}")
        if report.max_penetration_m > MAX_PENETRATION:
            return self._reject(f"penetration of {report.deepest_geom}")
        unnamed = [g for g in report.penetration if g not in self._named_geoms]
        if self.strict and unnamed:
            return self._reject(f"unnamed links touch {unnamed}")
        pts = np.array([c.point for c in report.contacts if c is not None])
        nrm = np.array([c.normal for c in report.contacts if c is not None])
        if self.face_tol_deg is not None and self.face_angles(pts, nrm).max() > self.face_tol_deg:
            return self._reject("a contact normal is off its face")
        tips = self._tips if self.strict else list(range(len(self.links)))
        if all(m == "tip" for m in modes) or (self.strict and tips):  # noqa: SIM102
            names = tuple(self.links[i] for i in tips)
            z = contact_site_frames(self.model, self.data, names).normals
            if np.min(np.einsum("ij,ij->i", z, -nrm[tips])) < np.cos(np.radians(TIP_MAX_ANGLE_DEG)):
                return self._reject("a fingertip pushes sideways")
        w = contact_wrenches(pts, nrm, torque_scale=self.lam, friction=self.friction)
        joints = self.data.qpos[list(self.info.hand_qpos_adr)].copy()
        q = grasp_quality(w)
        key = q if q > 0 else closure_gap(w)
        return Pose(q, joints, palm_pos, wxyz, pts, nrm, key)


def _coordinate_search(
    sample: Callable[[NDArray[np.float64]], Pose | None],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    x0: NDArray[np.float64],
    pose0: Pose,
    sweeps: int,
) -> tuple[NDArray[np.float64], Pose]:
    best_x, best = x0, pose0
    step = 0.25 * (hi - lo)
    for _ in range(sweeps):
        for k in range(lo.size):
            for sign in (1.0, -1.0):
                x = best_x.copy()
                x[k] = np.clip(x[k] + sign * step[k], lo[k], hi[k])
                pose = sample(x)
                if pose is not None and pose.key > best.key:
                    best_x, best = x, pose
        step *= 0.6
    return best_x, best


def _local_search(
    sample: Callable[[NDArray[np.float64]], Pose | None],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    x0: NDArray[np.float64],
    pose0: Pose,
    iterations: int,
    rng: np.random.Generator,
) -> tuple[NDArray[np.float64], Pose]:
    """A (1+1) evolution strategy from x0: Gaussian steps (a fraction of the box per
    coordinate), kept when better; the step grows after a success and shrinks after a
    failure (the 1/5 rule)."""
    best_x, best = x0, pose0
    sigma = 0.03
    for _ in range(iterations):
        x = np.clip(best_x + sigma * (hi - lo) * rng.normal(size=lo.size), lo, hi)
        pose = sample(x)
        if pose is not None and pose.key > best.key:
            best_x, best, sigma = x, pose, min(sigma * 1.5, 0.2)
        else:
            sigma = max(sigma * 0.9, 2e-3)
    return best_x, best


def optimize(
    sample: Callable[[NDArray[np.float64]], Pose | None],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    *,
    samples: int,
    sweeps: int,
    seed: int = 0,
    starts: int = 4,
    local: int = 400,
) -> tuple[NDArray[np.float64], Pose]:
    """Random search in the box [lo, hi] (`samples` uniform samples and the centre),
    then from each of the `starts` best samples a shrinking coordinate search and
    `local` steps of `_local_search`; the best pose found. Deterministic for a seed.
    (`starts` = 1: the original authoring, coordinate search only.)

    Raises:
        RuntimeError: No sample was feasible.
    """
    rng = np.random.default_rng(seed)
    found: list[tuple[float, int, NDArray[np.float64], Pose]] = []
    centre = 0.5 * (lo + hi)
    for i, x in enumerate([centre] + [rng.uniform(lo, hi) for _ in range(samples)]):
        pose = sample(x)
        if pose is not None:
            found.append((pose.key, i, x, pose))
    if not found:
        raise RuntimeError("no sampled pose closed every finger onto the object")
    if starts == 1:  # the original authoring: the first best sample only
        best = max(found, key=lambda t: (t[0], -t[1]))
        return _coordinate_search(sample, lo, hi, best[2], best[3], sweeps)
    found.sort(key=lambda t: (-t[0], t[1]))
    results = []
    for _, _, x0, pose0 in found[:starts]:
        x, pose = _coordinate_search(sample, lo, hi, x0, pose0, sweeps)
        results.append(_local_search(sample, lo, hi, x, pose, local, rng))
    return max(results, key=lambda r: r[1].key)
