"""Squeeze validation of a hand pose in MuJoCo (docs/design.md section 7).

The protocol DexGraspBench and Dexonomy use, on the Salisbury hand:

1. Scene: gravity off, the palm welded to the world at the placed pose, the object a
   free body (mass and inertia from its volume and `SqueezeConfig.density`). Contact
   model "frictionless" (condim 1, the paper's assumption) or "frictional" (condim 3,
   `mu`, elliptic cones). The scene is `models/salisbury_hand/scene_squeeze.xml`
   (`SQUEEZE_XML`; a scene built otherwise runs on a copy with its solver,
   `protocol_model`), which holds the protocol's contact solver (the settings of
   DexGraspBench's and Dexonomy's MuJoCo evaluators): `impratio` 10 and 2 no-slip
   iterations, so that a contact sticks until its tangential force reaches `mu` times
   its normal force (MuJoCo's defaults, impratio 1 and no no-slip pass, make friction
   a viscous damper: a pinch creeps about 8 mm/s at half its Coulomb limit and lets go
   at 0.8 of it), and stiff hand contacts (solref 0.005 s, solimp 0.5 0.99 0.0001 on
   the hand's geoms, averaged with the object's by MuJoCo) so the fingertips do not
   sink millimetres into a light object under the squeeze.
2. Squeeze: the hand starts at the contact joints `q` and its position servos are
   driven to a squeeze pose (`squeeze_pose`; `SqueezeConfig.squeeze` "balanced", the
   default, after Dexonomy's `get_squeeze_qpos`): balanced and sized from the object's
   weight. The hand-object contacts at the planned pose are read in MuJoCo (pairs
   closer than `contact_margin_m`, one per hand geom: mean point, mean object normal,
   the link); a small QP (daqp) finds contact forces `f_i` with zero net wrench on the
   object (a constraint: internal forces only, so the squeeze does not push it
   around), each inside the friction cone shrunk to `cone_fraction * mu` (an inscribed
   octagonal pyramid; along the normal when frictionless), each finger contact's
   normal force at least the grip `clip(grip_factor * m g / mu, grip_min_n,
   grip_max_n)` (mu taken as 1 when frictionless; a soft bound) and at most
   `grip_max_n`, and the joint torques `tau = sum_i J_i^T f_i` (J_i the contact point's
   Jacobian in the hand joints) within the servos' reach (`torque_fraction` of their
   force range, and the ctrl range). Among those it takes the smallest forces, as
   close to the normals as the balance allows. Palm contacts are reactions (no joint:
   no minimum, no torque). The targets are `q + K^-1 tau` (K = kp, 2 N m/rad), so a
   blocked servo presses with `tau`; a finger without contact holds where it is. When
   there is nothing to balance (no contact within the margin, none on a finger) or no
   balanced forces press two contacts with `grip_min_n` (three fingertips whose
   normals do not meet, frictionless), the squeeze falls back to the uniform margin
   ("margin", also selectable): the servos are driven to `q + margin_rad * c`, past the
   contact pose in the closing direction `c` (+1 on the flexion joints j2, j3, which
   curl a finger toward the palm; 0 on the roll j1), so a blocked servo presses with
   `kp * margin_rad` (0.2 N m per flexion joint at the default 0.1 rad: about 2-5 N at a
   fingertip whatever the object weighs, not balanced: the object shifts 1-4 mm while
   the hand settles). The method used, the targets and the planned forces are in
   `SqueezeResult.squeeze` (`SqueezePose`, `to_dict()["settle"]["squeeze"]`). A
   caller with a squeeze pose of its own passes it as `squeeze_joints` instead (method
   "given"). The scene runs `settle_s`.
3. Disturbances: from that settled state (copied, so every direction starts from the
   same numbers) a force of `m g` (g = 9.81 m/s^2) is applied at the object's centre
   of mass along each of +-x, +-y, +-z of the world for `push_s` (`squeeze_test` puts
   the object at the world origin unrotated: these are the object frame's axes); as
   extra figures, a torque of `m g r` (r the object's largest centre-to-surface
   distance) about each axis.
4. Per direction: translation of the centre of mass and rotation angle of the object
   from the settled state to the end of the push, and their maxima during the push;
   also the maxima measured from the pose before the squeeze (the planned pose, as the
   protocol measures), so the squeeze's own motion counts: an object the squeeze
   pushed out of the hand, or turned far into another hold, fails every direction.
   A direction passes when both maximal translations are under 5 cm and both maximal
   rotations under 15 degrees (strict: 1 cm, 5 deg).
   `SqueezeResult.passed` needs every force direction to pass; the torque directions
   are reported beside it (`torque_passed`).

An object the hand does not touch drifts as a free body: translation
`(1/2) (F/m) t^2 = (1/2) g t^2` (19.6 m after 2 s) along the force. Everything is
deterministic: one compiled model, fixed step count, data copied from the settled state.

Modules: `config` (constants, `SqueezeConfig`), `protocol` (the MJCF scene's solver),
`results` (result values), `grip` (the balanced squeeze pose, a QP), `simulation` (the
settle and the pushes).
"""

from planner.hand.squeeze.config import (
    AXES,
    CLOSING_DIRECTION,
    GRAVITY,
    PUSH_THREADS,
    SAMPLE_EVERY,
    FrameCallback,
    Kind,
    SqueezeConfig,
    SqueezeMethod,
)
from planner.hand.squeeze.grip import squeeze_pose
from planner.hand.squeeze.protocol import (
    PROTOCOL_OPTIONS,
    SQUEEZE_XML,
    SqueezeProtocol,
    protocol_model,
    resolved_config,
    squeeze_protocol,
)
from planner.hand.squeeze.results import DirectionResult, PlannedContact, SqueezePose, SqueezeResult
from planner.hand.squeeze.simulation import (
    rotation_angle_deg,
    squeeze_scene,
    squeeze_test,
)

__all__ = [
    "AXES",
    "CLOSING_DIRECTION",
    "GRAVITY",
    "PROTOCOL_OPTIONS",
    "PUSH_THREADS",
    "SQUEEZE_XML",
    "SAMPLE_EVERY",
    "DirectionResult",
    "FrameCallback",
    "Kind",
    "PlannedContact",
    "SqueezeConfig",
    "SqueezeMethod",
    "SqueezePose",
    "SqueezeProtocol",
    "SqueezeResult",
    "protocol_model",
    "resolved_config",
    "rotation_angle_deg",
    "squeeze_pose",
    "squeeze_protocol",
    "squeeze_scene",
    "squeeze_test",
]
