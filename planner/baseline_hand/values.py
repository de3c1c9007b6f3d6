"""Values of the sampling hand planner: its configuration, one sample, one closed
hand, one validated grasp, and the run's result (all frozen)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from planner.exceptions import InvalidInputError


@dataclass(frozen=True)
class BaselineConfig:
    """How the sampling planner draws and filters its hands.

    Attributes:
        standoff_m: (lo, hi) range [m] of the gap left between the hand and the object
            after the approach stopped at first contact (uniform).
        jitter_deg: Largest angle [deg] between the approach direction and the inward
            surface normal of the sample (uniform on the spherical cap).
        preshape_flex: Pre-shape flexions j2, j3 are uniform in the lower
            `preshape_flex` share of their ranges (j1 uniform over its whole range).
        tip_share: Probability that a finger closes its fingertip (j3 only, j2 kept)
            rather than wrapping (j2 until a link touches, then j3).
        batch: Samples closed per batch (split over the cores); the batch's hands that
            pass the checks are squeeze-tested best Q first.
        max_penetration_m: Largest hand-object penetration accepted [m] (the GGP
            placement's `max_penetration`).
        mu, edges: Friction cone of the force-closure filter (the squeeze's mu).
    """

    standoff_m: tuple[float, float] = (0.0, 0.02)
    jitter_deg: float = 15.0
    preshape_flex: float = 0.5
    tip_share: float = 0.5
    batch: int = 8
    max_penetration_m: float = 1e-3
    mu: float = 0.6
    edges: int = 8

    def __post_init__(self) -> None:
        lo, hi = self.standoff_m
        if not (np.isfinite(lo) and np.isfinite(hi) and 0 <= lo <= hi):
            raise InvalidInputError(f"standoff_m must be 0 <= lo <= hi, got {self.standoff_m}")
        if not 0 <= self.jitter_deg < 90:
            raise InvalidInputError(f"jitter_deg must be in [0, 90), got {self.jitter_deg}")
        if not 0 <= self.preshape_flex <= 1 or not 0 <= self.tip_share <= 1:
            raise InvalidInputError("preshape_flex and tip_share must be in [0, 1]")
        if self.batch < 1 or self.edges < 3:
            raise InvalidInputError(f"need batch >= 1, edges >= 3; got {self.batch}, {self.edges}")
        if not self.max_penetration_m >= 0 or not self.mu > 0:
            raise InvalidInputError("need max_penetration_m >= 0 and mu > 0")


@dataclass(frozen=True)
class Sample:
    """One random hand draw (object frame, COM at the origin).

    Attributes:
        index: Its number in the run (0, 1, ...).
        point: (3,) surface point [m] the approach aims at.
        normal: (3,) the object's outward unit normal there.
        approach: (3,) unit approach direction (the palm's +z), near `-normal`.
        roll: Rotation [rad] of the palm about the approach axis.
        standoff: Gap [m] left after the approach's first contact.
        preshape: (9,) joint angles [rad] of the open hand (`JOINT_NAMES` order).
        tip: (3,) per finger (f1, f2, th): close the fingertip (True) or wrap (False).
    """

    index: int
    point: NDArray[np.float64]
    normal: NDArray[np.float64]
    approach: NDArray[np.float64]
    roll: float
    standoff: float
    preshape: NDArray[np.float64]
    tip: tuple[bool, bool, bool]


@dataclass(frozen=True)
class HandContact:
    """One hand-object contact of a closed hand, as MuJoCo reports it (object frame).

    Attributes:
        geom: The hand's collision geom (e.g. `f1_tip_collision`).
        point: (3,) contact point [m].
        normal: (3,) the object's outward unit normal there.
        dist: Signed distance [m] (negative: penetration).
    """

    geom: str
    point: NDArray[np.float64]
    normal: NDArray[np.float64]
    dist: float


@dataclass(frozen=True)
class ClosedHand:
    """A sample after the approach and the closing, with its checks.

    Attributes:
        sample: The draw it came from.
        ok: It passed every check (no reason).
        reason: Why it was rejected ("" if ok): the approach missed, penetration,
            self-collision, no contact, no force closure.
        joints: (9,) joint angles [rad] after closing.
        palm_pos: (3,) palm position [m]; palm_wxyz: (4,) its orientation.
        contacts: Hand-object contacts within the report margin.
        quality: Exact Q (eqs. 3-4, unit-ball task) of the contacts with friction
            cones of `BaselineConfig.mu` (0 without force closure).
        max_penetration_m: Largest hand-object penetration [m].
    """

    sample: Sample
    ok: bool
    reason: str
    joints: NDArray[np.float64]
    palm_pos: NDArray[np.float64]
    palm_wxyz: NDArray[np.float64]
    contacts: tuple[HandContact, ...] = ()
    quality: float = 0.0
    max_penetration_m: float = 0.0


@dataclass(frozen=True)
class BaselineGrasp:
    """A validated grasp: a closed hand whose squeeze test passed.

    Attributes:
        time_s: Seconds from the start of the run (mesh loading included) to the end
            of its squeeze test.
        hand: The closed hand (pose, contacts, Q).
        squeeze: Its `planner.hand.squeeze.SqueezeResult` (frictional mode).
    """

    time_s: float
    hand: ClosedHand
    squeeze: Any


@dataclass(frozen=True)
class BaselineResult:
    """The run of `plan_baseline`.

    Attributes:
        grasps: Validated grasps, in the order found (`time_s` increasing).
        samples: Hands sampled and closed.
        squeeze_tests: Squeeze tests run (passed or not).
        rejected: Rejected samples per reason (the reason's first words).
        budget_s: The time budget [s]; seed: the random seed.
        elapsed_s: Seconds the run took; setup_s: of them, loading and the scene.
        reasons: Why the run ended without a grasp (empty if it found one).
    """

    grasps: tuple[BaselineGrasp, ...]
    samples: int
    squeeze_tests: int
    rejected: dict[str, int] = field(default_factory=dict)
    budget_s: float = 0.0
    seed: int = 0
    elapsed_s: float = 0.0
    setup_s: float = 0.0
    reasons: tuple[str, ...] = ()

    @property
    def first_time_s(self) -> float | None:
        """Time [s] to the first validated grasp (None: none in the budget)."""
        return self.grasps[0].time_s if self.grasps else None

    def per_minute(self) -> float:
        """Validated grasps per minute of the budget."""
        return 60.0 * len(self.grasps) / self.budget_s if self.budget_s > 0 else 0.0
