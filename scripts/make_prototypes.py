"""Author the built-in geometric prototypes (planner/data/prototypes/*.json).

A prototype is an example object with a high-quality grasp of it (paper section 4).
These are contact-level prototypes on the elliptic barrel (objects/prototype_barrel.stl):
contacts at face centroids chosen by random restarts plus local search on the exact
grasp quality Q (TS_ball). Deterministic: the same files every run.

- ``barrel7``: 7 frictionless contacts (the paper's contact model; 7 is the fewest that
  can be force closure in 6-D).
- ``barrel3f``: 3 contacts with friction mu = 0.5 (6-edge cones), a precision grasp.
"""

from __future__ import annotations

import numpy as np

from planner.grasp_prototype import DATA_DIR, OBJECTS_DIR, GraspPrototype
from planner.mesh import load_mesh
from planner.quality import grasp_quality
from planner.wrench import Friction, contact_wrenches


def best_contacts(
    centres: np.ndarray,
    normals: np.ndarray,
    n: int,
    lam: float,
    friction: Friction | None,
    rng: np.random.Generator,
    restarts: int,
    steps: int,
) -> tuple[float, np.ndarray]:
    def q(idx: np.ndarray) -> float:
        w = contact_wrenches(centres[idx], normals[idx], torque_scale=lam, friction=friction)
        return grasp_quality(w)

    best_q, best = 0.0, rng.choice(len(centres), n, replace=False)
    for _ in range(restarts):
        idx = rng.choice(len(centres), n, replace=False)
        value = q(idx)
        if value > best_q:
            best_q, best = value, idx
    for _ in range(steps):
        cand = best.copy()
        cand[rng.integers(n)] = rng.integers(len(centres))
        if len(set(cand.tolist())) < n:
            continue
        value = q(cand)
        if value > best_q:
            best_q, best = value, cand
    return best_q, best


def main() -> None:
    path = OBJECTS_DIR / "prototype_barrel.stl"
    mesh = load_mesh(path)
    lam = 1.0 / mesh.max_radius
    centres = mesh.vertices[mesh.faces].mean(axis=1)
    specs = [
        ("barrel7", 7, None, 3000, 4000),
        ("barrel3f", 3, Friction(0.5, 6), 400, 600),
    ]
    for name, n, friction, restarts, steps in specs:
        rng = np.random.default_rng(0)
        q, idx = best_contacts(centres, mesh.face_normals, n, lam, friction, rng, restarts, steps)
        proto = GraspPrototype(
            name=name,
            object_path=path,
            points=centres[idx],
            normals=mesh.face_normals[idx],
            torque_scale=lam,
            friction=friction,
            quality=q,
            extra={"faces": idx.tolist(), "authored_by": "scripts/make_prototypes.py"},
        )
        proto.save(DATA_DIR / f"{name}.json")
        print(f"{name}: {n} contacts, Q_proto = {q:.6f}")


if __name__ == "__main__":
    main()
