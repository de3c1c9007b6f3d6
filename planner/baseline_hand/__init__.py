"""A sampling whole-hand planner in the style of GraspIt!'s and DexGraspNet's: the
honest end-to-end baseline of `grasp bench baseline` (it does not use the GGP).

It samples palm poses approaching the object along surface normals (area-weighted
surface points, a standoff, a random roll about the approach axis), random finger
pre-shapes, closes the fingers, checks collisions and squeeze-tests, with the GGP
planner's own hand model, closing (`planner.hand.closing` through
`planner.hand.closing.close_clear`), scene and convex parts (`planner.hand.scene`,
`planner.hand.decompose`), collision limits (1 mm penetration, no self-collision) and
squeeze test (`planner.hand.squeeze.squeeze_test`, frictional).

- `hands`: one sample drawn, approached, closed and checked.
- `planner`: the loop with its time budget and seed (`plan_baseline`).
- `values`: the frozen values (config, sample, closed hand, grasp, result).
"""

from planner.baseline_hand.hands import HandScene, close_hand, draw_sample, hand_scene
from planner.baseline_hand.planner import plan_baseline
from planner.baseline_hand.values import (
    BaselineConfig,
    BaselineGrasp,
    BaselineResult,
    ClosedHand,
    HandContact,
    Sample,
)

__all__ = [
    "BaselineConfig",
    "BaselineGrasp",
    "BaselineResult",
    "ClosedHand",
    "HandContact",
    "HandScene",
    "Sample",
    "close_hand",
    "draw_sample",
    "hand_scene",
    "plan_baseline",
]
