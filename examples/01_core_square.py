"""01: the generalized prototype's guarantee on a 10 cm square.

Five frictionless contacts on a square make a prototype grasp; its generalized grasp
prototype (paper eqs. 5-6) bounds the quality of any grasp whose contacts each satisfy
their own contact's constraints. Moving every contact by 4 mm keeps the bound positive,
and the exact quality of the moved grasp is at least that bound (the theorem).
"""

from __future__ import annotations

import numpy as np

import planner


def main() -> None:
    points = 0.05 * np.array([[1, 0.3], [-1, 0.3], [0.3, -1], [-0.3, -1], [0, 1]])
    normals = np.array([[1, 0], [-1, 0], [0, -1], [0, -1], [0, 1]], dtype=float)
    lam = 1 / np.linalg.norm(0.05 * np.array([1, 1]))  # 1 / max COM-to-surface distance
    w = planner.contact_wrenches(points, normals, torque_scale=lam)
    ggp = planner.GeneralizedPrototype.from_wrenches(w)
    print(f"prototype: Q = {planner.grasp_quality(w):.4f}, {ggp.quality=:.4f}")
    moved = planner.contact_wrenches(points + 0.004, normals, torque_scale=lam)
    bound = ggp.lower_bound(moved)
    quality = planner.grasp_quality(moved)
    print(f"moved by 4 mm: exact Q = {quality:.4f} >= bound {bound:.4f}")
    assert quality >= bound > 0


if __name__ == "__main__":
    main()
