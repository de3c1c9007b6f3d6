"""The squeeze protocol's scene, in MJCF: `models/salisbury_hand/scene_squeeze.xml`.

The file holds the protocol's solver (`PROTOCOL_OPTIONS` of MuJoCo's `mjOption`:
timestep, integrator, solver and its iterations, elliptic cones, `impratio` 10, 2
no-slip iterations, no gravity) and the hand's contact parameters (default class
`hand_contact`: solref 0.005 1, solimp 0.5 0.99 0.0001), after the evaluators
of DexGraspBench and Dexonomy. `squeeze_test` builds its scene from that file;
`protocol_model` gives the same solver to a scene built otherwise. `SqueezeConfig`'s
`impratio`, `noslip_iterations`, `hand_solref` and `hand_solimp` override the file's
values when they are not None.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache

import mujoco
import numpy as np

from planner.exceptions import InvalidInputError, ModelError
from planner.hand.model import MODEL_DIR
from planner.hand.scene import HAND_CONTACT_CLASS
from planner.hand.squeeze.config import SqueezeConfig

SQUEEZE_XML = MODEL_DIR / "scene_squeeze.xml"
"""The squeeze protocol's scene: the hand with the protocol's solver."""
PROTOCOL_OPTIONS = (
    "timestep",
    "integrator",
    "solver",
    "iterations",
    "tolerance",
    "ls_iterations",
    "cone",
    "impratio",
    "noslip_iterations",
)
"""The `mjOption` fields of `SQUEEZE_XML` that `protocol_model` copies onto a scene."""


@dataclass(frozen=True)
class SqueezeProtocol:
    """The protocol's solver as `SQUEEZE_XML` defines it.

    Attributes:
        options: `PROTOCOL_OPTIONS` name -> value (MuJoCo's units and enums).
        hand_solref: (timeconst [s], dampratio) of the hand's collision geoms.
        hand_solimp: (dmin, dmax, width [m], midpoint, power) of the hand's collision geoms.
    """

    options: dict[str, float | int]
    hand_solref: tuple[float, float]
    hand_solimp: tuple[float, float, float, float, float]


@cache
def squeeze_protocol() -> SqueezeProtocol:
    """Read `SQUEEZE_XML` (once)."""
    spec = mujoco.MjSpec.from_file(str(SQUEEZE_XML))
    hand = spec.find_default(HAND_CONTACT_CLASS)
    if hand is None:
        raise ModelError(f"{SQUEEZE_XML} has no default class {HAND_CONTACT_CLASS!r}")
    model = spec.compile()
    options = {name: _scalar(getattr(model.opt, name)) for name in PROTOCOL_OPTIONS}
    ref = tuple(float(v) for v in hand.geom.solref)
    imp = tuple(float(v) for v in hand.geom.solimp)
    return SqueezeProtocol(options, ref, imp)  # type: ignore[arg-type]


def _scalar(value: object) -> float | int:
    return int(value) if isinstance(value, (int, np.integer)) else float(value)  # type: ignore[arg-type]


def resolved_config(config: SqueezeConfig | None = None) -> SqueezeConfig:
    """`config` (default `SqueezeConfig()`) with every solver field left None taken
    from `SQUEEZE_XML`: the values the squeeze runs with."""
    cfg = SqueezeConfig() if config is None else config
    proto = squeeze_protocol()
    return dataclasses.replace(
        cfg,
        impratio=float(proto.options["impratio"]) if cfg.impratio is None else cfg.impratio,
        noslip_iterations=(
            int(proto.options["noslip_iterations"])
            if cfg.noslip_iterations is None
            else cfg.noslip_iterations
        ),
        hand_solref=proto.hand_solref[:2] if cfg.hand_solref is None else cfg.hand_solref,
        hand_solimp=proto.hand_solimp[:3] if cfg.hand_solimp is None else cfg.hand_solimp,
    )


def protocol_model(
    model: mujoco.MjModel, hand_geoms: Sequence[int], config: SqueezeConfig | None = None
) -> mujoco.MjModel:
    """A copy of a scene with the protocol's contact solver (`model` is left as it is).

    Copies `PROTOCOL_OPTIONS` from `SQUEEZE_XML` and, on the geoms `hand_geoms` (a
    scene's `SceneInfo.hand_geom_ids`), solref and the first three solimp numbers of
    its class `hand_contact`; the config's solver fields override them
    (`resolved_config`). MuJoCo averages a contact's solref and solimp over its two
    geoms (equal `solmix`), so hand-object contacts get the mean of these and the
    object's parameters, as in the protocol.
    """
    cfg = resolved_config(config)
    hand = np.asarray(hand_geoms, dtype=int)
    if hand.ndim != 1 or np.any(hand < 0) or np.any(hand >= model.ngeom):
        raise InvalidInputError(f"hand_geoms must be geom ids of the model, got {hand_geoms}")
    out = copy.deepcopy(model)
    for name, value in squeeze_protocol().options.items():
        setattr(out.opt, name, value)
    out.opt.impratio = cfg.impratio
    out.opt.noslip_iterations = int(cfg.noslip_iterations)  # type: ignore[arg-type]
    out.geom_solref[hand] = np.asarray(cfg.hand_solref, dtype=float)
    out.geom_solimp[hand, :3] = np.asarray(cfg.hand_solimp, dtype=float)
    return out
