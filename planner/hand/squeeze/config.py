"""The squeeze protocol's constants and its configuration (`SqueezeConfig`)."""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import mujoco
import numpy as np
from numpy.typing import NDArray

from planner.exceptions import InvalidInputError

GRAVITY = 9.81
"""Magnitude of g [m/s^2] used for the disturbance force `m g`."""
CLOSING_DIRECTION: NDArray[np.float64] = np.tile([0.0, 1.0, 1.0], 3)
"""(9,) closing direction of the squeeze in joint space (`JOINT_NAMES` order)."""
AXES: tuple[tuple[str, tuple[float, float, float]], ...] = (
    ("+x", (1.0, 0.0, 0.0)),
    ("-x", (-1.0, 0.0, 0.0)),
    ("+y", (0.0, 1.0, 0.0)),
    ("-y", (0.0, -1.0, 0.0)),
    ("+z", (0.0, 0.0, 1.0)),
    ("-z", (0.0, 0.0, -1.0)),
)

SAMPLE_EVERY = 5
"""The object's pose is read every this many steps of a push (for the maxima)."""
#: Threads that run the push directions (independent, from the settled state).
PUSH_THREADS = min(2, os.cpu_count() or 1)

Kind = Literal["force", "torque"]
SqueezeMethod = Literal["balanced", "margin"]
FrameCallback = Callable[[str, float, mujoco.MjModel, mujoco.MjData], None]
"""`(phase, time_s, model, data)`: "squeeze", "push +x" ... (forces), "twist +x" ...
(torques); `time_s` is the simulated time within the phase."""


@dataclass(frozen=True)
class SqueezeConfig:
    """Parameters of the squeeze test.

    Attributes:
        density: Object density [kg/m^3] (mass = density * volume).
        mu: Sliding friction coefficient of the frictional mode.
        squeeze: "balanced" (default): servo targets from balanced contact forces sized
            from the object's weight (see the module docstring), the uniform margin if
            that fails; "margin": always the uniform margin.
        margin_rad: How far past the contact joints the flexion servos are driven by the
            uniform margin [rad].
        grip_factor: The balanced squeeze presses each finger contact with
            `grip_factor * m g / mu` (mu = 1 when frictionless), ...
        grip_min_n: ... at least this [N] ...
        grip_max_n: ... and at most this [N] (also the cap of every finger contact's
            planned normal force).
        cone_fraction: Planned contact forces stay inside the friction cone of
            `cone_fraction * mu` (0: along the normals).
        torque_fraction: Fraction of the servos' force range the planned torques may use.
        contact_margin_m: Hand-object pairs closer than this [m] at the planned pose are
            the balanced squeeze's contacts.
        balance_tol: Largest net wrench `|F| + |M| / r` of the planned forces (r the
            contacts' mean distance from the centre of mass), as a fraction of the grip,
            that counts as balanced (a check of the solver: the QP balances exactly).
        settle_s: Squeeze time before the disturbances [s].
        push_s: Duration of each disturbance [s].
        torques: Also apply the six torques (extra figures).
        torque_radius: Lever [m] of the torque `m g r`; None uses the object's largest
            distance from its centre of mass to its surface.
        max_translation_m, max_rotation_deg: Pass thresholds [m], [deg].
        strict_translation_m, strict_rotation_deg: Strict thresholds [m], [deg].
        impratio: MuJoCo's ratio of frictional to normal constraint impedance (elliptic
            cones); None: the protocol scene's (`scene_squeeze.xml`: 10; MuJoCo's
            default 1 lets frictional contacts creep).
        noslip_iterations: Iterations of MuJoCo's no-slip post-solver; None: the
            protocol scene's (2).
        hand_solref, hand_solimp: solref (timeconst [s], dampratio) and the first three
            solimp numbers of the hand's collision geoms; None: the protocol scene's
            (class `hand_contact`: 0.005 1 and 0.5 0.99 0.0001).

    The solver fields left None are filled from the scene file by
    `planner.hand.squeeze.protocol.resolved_config` (`SqueezeResult.config` holds the
    values run).
    """

    density: float = 500.0
    mu: float = 0.6
    squeeze: SqueezeMethod = "balanced"
    margin_rad: float = 0.1
    grip_factor: float = 1.0
    grip_min_n: float = 1.0
    grip_max_n: float = 15.0
    cone_fraction: float = 0.6
    torque_fraction: float = 0.9
    contact_margin_m: float = 0.0005
    balance_tol: float = 0.05
    settle_s: float = 0.5
    push_s: float = 2.0
    torques: bool = True
    torque_radius: float | None = None
    max_translation_m: float = 0.05
    max_rotation_deg: float = 15.0
    strict_translation_m: float = 0.01
    strict_rotation_deg: float = 5.0
    impratio: float | None = None
    noslip_iterations: int | None = None
    hand_solref: tuple[float, float] | None = None
    hand_solimp: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        positive = {
            "density": self.density,
            "settle_s": self.settle_s,
            "push_s": self.push_s,
            "max_translation_m": self.max_translation_m,
            "max_rotation_deg": self.max_rotation_deg,
            "strict_translation_m": self.strict_translation_m,
            "strict_rotation_deg": self.strict_rotation_deg,
            "grip_factor": self.grip_factor,
            "grip_min_n": self.grip_min_n,
            "grip_max_n": self.grip_max_n,
            "torque_fraction": self.torque_fraction,
            "balance_tol": self.balance_tol,
        }
        for name, value in positive.items():
            if not (np.isfinite(value) and value > 0):
                raise InvalidInputError(f"SqueezeConfig.{name} must be > 0, got {value}")
        if not (np.isfinite(self.mu) and self.mu >= 0):
            raise InvalidInputError(f"SqueezeConfig.mu must be >= 0, got {self.mu}")
        if self.squeeze not in ("balanced", "margin"):
            raise InvalidInputError(
                f"SqueezeConfig.squeeze must be 'balanced' or 'margin', got {self.squeeze!r}"
            )
        if self.grip_max_n < self.grip_min_n:
            raise InvalidInputError(
                f"SqueezeConfig.grip_max_n ({self.grip_max_n}) must be >= grip_min_n "
                f"({self.grip_min_n})"
            )
        if not (np.isfinite(self.cone_fraction) and 0 <= self.cone_fraction <= 1):
            raise InvalidInputError(
                f"SqueezeConfig.cone_fraction must be in [0, 1], got {self.cone_fraction}"
            )
        if not self.torque_fraction <= 1:
            raise InvalidInputError(
                f"SqueezeConfig.torque_fraction must be in (0, 1], got {self.torque_fraction}"
            )
        if not (np.isfinite(self.contact_margin_m) and self.contact_margin_m >= 0):
            raise InvalidInputError(
                f"SqueezeConfig.contact_margin_m must be >= 0, got {self.contact_margin_m}"
            )
        if not np.isfinite(self.margin_rad):
            raise InvalidInputError(
                f"SqueezeConfig.margin_rad must be finite, got {self.margin_rad}"
            )
        if self.torque_radius is not None and not self.torque_radius > 0:
            raise InvalidInputError(
                f"SqueezeConfig.torque_radius must be > 0, got {self.torque_radius}"
            )
        if self.impratio is not None and not (np.isfinite(self.impratio) and self.impratio > 0):
            raise InvalidInputError(f"SqueezeConfig.impratio must be > 0, got {self.impratio}")
        slip = self.noslip_iterations
        if slip is not None and (int(slip) != slip or slip < 0):
            raise InvalidInputError(
                f"SqueezeConfig.noslip_iterations must be an integer >= 0, "
                f"got {self.noslip_iterations}"
            )
        if self.hand_solref is not None:
            ref = np.asarray(self.hand_solref, dtype=float)
            if ref.shape != (2,) or not np.all(np.isfinite(ref)) or not np.all(ref > 0):
                raise InvalidInputError(
                    f"SqueezeConfig.hand_solref must be 2 numbers > 0, got {self.hand_solref}"
                )
        if self.hand_solimp is not None:
            imp = np.asarray(self.hand_solimp, dtype=float)
            if (
                imp.shape != (3,)
                or not np.all(np.isfinite(imp))
                or not (0 < imp[0] <= imp[1] < 1 and imp[2] > 0)
            ):
                raise InvalidInputError(
                    "SqueezeConfig.hand_solimp must be (dmin, dmax, width) with "
                    f"0 < dmin <= dmax < 1 and width > 0, got {self.hand_solimp}"
                )
