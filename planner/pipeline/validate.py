"""The default validator: the squeeze test in MuJoCo (design section 8).

Validated means the squeeze test passed in the required mode(s), "frictional" by
default: the protocol of DexGraspBench and Dexonomy (``mu = 0.6``, elliptic cones). The
other mode is run and reported too for a pose that passed the required ones, except
the frictionless test of contacts with no frictionless force closure (realized
frictionless Q = 0, e.g. three fingertips), which cannot hold and is reported as
skipped. The frictionless mode (condim 1) is the paper's own contact model, but
measured here it is far stricter than the bound suggests: the power7 prototype's own
pose on its own barrel (``Q_proto = 0.008``) is squeezed out of the hand without
friction even with no squeeze margin, while it holds to 2 mm / 2 deg with friction.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np

from planner import budget
from planner.pipeline.sections import hand_section
from planner.pipeline.stages import Loaded, PlacedHand, PoseCheck

if TYPE_CHECKING:
    from planner.grasp_prototype import GraspPrototype

MODES = ("frictionless", "frictional")


def frictionless_quality(placement: Any, prototype: GraspPrototype) -> float:
    """Exact Q of a placement's realized contacts as frictionless point contacts, in the
    prototype's task and frame (0 without force closure, e.g. three fingertips)."""
    from planner.hand.realized import prototype_frame_wrenches
    from planner.quality import grasp_quality

    contacts = [c for c in placement.contacts if c is not None]
    if not contacts:
        return 0.0
    points = np.array([c.point for c in contacts], dtype=float)
    normals = np.array([c.normal for c in contacts], dtype=float)
    rotation = np.asarray(placement.rotation, dtype=float)
    w = prototype_frame_wrenches(points, normals, rotation, prototype.torque_scale)
    return float(grasp_quality(w, prototype.task))


class SqueezeValidator:
    """Squeeze-tests a pose: the required modes first, then the other mode for the
    report (not when the contacts cannot hold without friction). Stateless: one
    instance serves any number of plans."""

    def check(self, loaded: Loaded, placed: PlacedHand) -> PoseCheck:
        from planner.hand.squeeze import squeeze_test

        budget.check("squeeze")
        start = time.perf_counter()
        hand = hand_section(placed)
        solid = (loaded.mesh.vertices, loaded.mesh.faces)
        required = loaded.required
        results: dict[str, Any] = {}
        veto = None
        for mode in [*required, *(m for m in MODES if m not in required)]:
            if mode == "frictionless" and mode not in required:
                if not frictionless_quality(placed, loaded.prototype) > 0:
                    results[mode] = None  # cannot hold: no closure without friction
                    continue
            results[mode] = squeeze_test(
                solid, hand.qpos, hand.palm_pos, hand.palm_wxyz,
                mode=mode, config=loaded.squeeze_config,
            )  # fmt: skip
            if mode in required and not results[mode].passed:
                failed = [d.direction for d in results[mode].forces if not d.passed]
                veto = f"{mode} squeeze failed: the object moved under forces {failed}"
                break
        return PoseCheck(results, veto, time.perf_counter() - start)
