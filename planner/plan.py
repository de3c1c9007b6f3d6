"""``grasp plan``: one mesh in, one validated whole-hand grasp out (design sections 1, 8).

The pipeline, one function per arrow, plain data between them:

    load/validate mesh -> synthesize_contacts (orientation search, contacts)
      -> place_hand (palm, then each finger; IK, collisions, realized contacts)
      -> squeeze validation in MuJoCo, frictionless and frictional
      -> one JSON object (the plan)

:func:`plan_grasp` returns the plan as a dict (and writes it if ``out`` is given);
:func:`main` is the command line. Exit codes: 0 a validated grasp, 3 none (the plan
says why in ``reasons``; also when the time budget ``--budget`` ran out, with
``budget.ran_out_in`` naming the stage), 2 bad input (nothing is written).

The mesh is loaded as a closed solid (:func:`planner.mesh.load_solid`): open,
non-manifold or mis-wound meshes are repaired, meshes over ``FACE_BUDGET`` faces
simplified, and the plan's ``object.repair`` records what was done, the face counts and
the Hausdorff distance; the mass and centre of mass are the solid's.

Validated means: the hand was placed (IK converged, no collision, as
``place_hand`` decides) and the squeeze test passed in the required mode(s),
``require`` = "frictional" by default: the protocol of DexGraspBench and Dexonomy
(``mu = 0.6``, elliptic cones). The other mode is run and reported too for the pose
returned, except the frictionless test of contacts with no frictionless force closure
(realized frictionless Q = 0, e.g. three fingertips), which cannot hold and is
reported as skipped. The frictionless mode (condim 1) is the paper's own contact
model, but measured here it is
far stricter than the bound suggests: the power7 prototype's own pose on its own
barrel (``Q_proto = 0.008``) is squeezed out of the hand without friction even with no
squeeze margin, while it holds to 2 mm / 2 deg with friction. ``require`` may be
"frictionless" or "both".

Size limits (bad input, exit 2), from the hand's dimensions (``planner.hand.model``):

- too large: the object's smallest width (of its convex hull, over the hull's facet
  normals) exceeds the hand's open span, the x distance between the thumb's and a finger's
  fingertip with the flexion joints j2 at their lower limit (fingers spread outward) and
  j3 straight; about 0.19 m for this model. No pair of opposing links can reach around.
- too small: the object's largest side is under the fingertip radius (9 mm): every
  link is bigger than the whole object.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import os
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from planner import budget
from planner.budget import DEFAULT_BUDGET_S, BudgetExceeded, Deadline
from planner.exceptions import InvalidInputError, PlannerError
from planner.task import BallTask, Task, task_from_dict
from planner.wrench import Friction

Progress = Callable[[str, float], None]
"""``progress(stage, elapsed_s)``: called when a stage starts (and with "done")."""

AUTO = "auto"
#: The prototypes ``--prototype auto`` (the default) tries, in order: the first that
#: gives a validated grasp wins. precision3 (fingertips, friction) holds objects of a
#: few centimetres to the toy plane's fuselage; power7f (palm and six link contacts,
#: friction) wraps what the fingertips cannot hold.
AUTO_PROTOTYPES: tuple[str, ...] = ("precision3", "power7f")
DEFAULT_PROTOTYPE = AUTO
LIBRARY = "library"
"""``--prototype library``: rank every hand prototype of the library by its best GGP
bound on the target and place the hand link-wise inside the regions
(:mod:`planner.hand.linkwise`), best-ranked first: the guarantee holds on the output
(``realized.lower_bound >= placement.threshold > 0``)."""
#: Covering radius [deg] of the shared coarse grid on which ``--prototype library`` ranks
#: every library prototype by its best GGP bound over orientations (no branch and
#: bound, a short refinement of the best cells: the cheap evaluation of the paper).
RANK_COVERING_DEG = 30.0
#: Prototypes, best ranked first, that ``--prototype library`` plans with at most.
MAX_PLANNED = 3
#: Region thresholds as fractions of the orientation's bound (planner.hand.linkwise):
#: every orientation at t = 0.5 bound first, then every one at t = 0.2 bound (each
#: pose is checked against its pass's one threshold, always > 0).
REGION_FRACTIONS = (0.5, 0.2)
#: Covering radius [deg] of the plan's orientation grid. The top-k cells are refined
#: continuously after the grid, and the placement tries each of them, so a coarse grid
#: costs little: at 20 degrees every test object gets a validated grasp
#: (docs/results.md); 10 degrees took 1.5-2x the search time on the toy plane.
DEFAULT_COVERING_DEG = 20.0
DENSITY = 500.0
"""Object density [kg/m^3] for the plan's mass and the squeeze test."""
DEFAULT_EDGES = 8
"""Friction cone edges when ``--friction`` is given to a frictionless prototype."""
REQUIRE_CHOICES = ("frictional", "frictionless", "both")
SQUEEZE_KEYS = {"frictionless": "frictionless", "frictional": "friction"}
"""Squeeze mode -> key in the plan's ``squeeze`` object (design section 8)."""


@dataclasses.dataclass(frozen=True)
class SizeLimits:
    """Object sizes the hand can possibly grasp (see the module docstring).

    Attributes:
        max_width_m: Largest allowed smallest width (oriented bounding box) [m].
        min_size_m: Smallest allowed largest side [m].
    """

    max_width_m: float
    min_size_m: float


@functools.lru_cache(maxsize=1)
def size_limits() -> SizeLimits:
    """The limits computed from the hand model (forward kinematics of the open span)."""
    from planner.hand.model import (
        FINGERS,
        JOINT_NAMES,
        LINK_HALF_WIDTH,
        forward_kinematics,
        joint_ranges,
        load_hand_model,
    )

    model = load_hand_model()
    ranges = joint_ranges(model)
    q = np.zeros(len(JOINT_NAMES))
    for i, name in enumerate(JOINT_NAMES):
        if name.endswith("_j2"):
            q[i] = ranges[i, 0]
    tips = forward_kinematics(model, q, names=tuple(f"{f}_tip_contact" for f in FINGERS))
    x = tips.positions[:, 0]
    # The tip sites sit at the ends of the fingertip spheres: the span is between them.
    span = float(x.max() - x.min())
    return SizeLimits(max_width_m=span, min_size_m=LINK_HALF_WIDTH)


def parse_task(task: str | Task | None) -> Task | None:
    """``None``/"prototype": the prototype's own task; "ball": the unit ball; "ball:R":
    a ball of radius R; a ``.json`` path: a task dict (``Task.to_dict`` format)."""
    if task is None or isinstance(task, Task):
        return task
    text = str(task).strip()
    if text == "prototype":
        return None
    if text == "ball":
        return BallTask()
    if text.startswith("ball:"):
        try:
            radius = float(text[5:])
        except ValueError:
            raise InvalidInputError(f"bad task {text!r}: ball:R needs a number R") from None
        if not (np.isfinite(radius) and radius > 0):
            raise InvalidInputError(f"bad task {text!r}: the radius must be > 0")
        return BallTask(radius)
    path = Path(text)
    if path.suffix == ".json":
        try:
            data = json.loads(path.read_text())
        except FileNotFoundError:
            raise InvalidInputError(f"task file not found: {path}") from None
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise InvalidInputError(f"task file {path} is not valid JSON: {exc}") from None
        except OSError as exc:
            raise InvalidInputError(f"task file {path}: {exc.strerror or exc}") from None
        if not isinstance(data, dict):
            raise InvalidInputError(f"task file {path} must hold a JSON object")
        return task_from_dict(data)
    raise InvalidInputError(
        f"unknown task {text!r}; valid: 'prototype', 'ball', 'ball:R', or a task .json file"
    )


def search_friction(proto_friction: Friction | None, friction: float | None) -> Friction | None:
    """Contact model of the search: the prototype's unless ``friction`` (mu) is given."""
    if friction is None:
        return proto_friction
    mu = float(friction)
    if not (np.isfinite(mu) and mu >= 0):
        raise InvalidInputError(f"friction must be a finite mu >= 0, got {friction}")
    if mu == 0:
        return None
    edges = proto_friction.edges if proto_friction is not None else DEFAULT_EDGES
    return Friction(mu, edges)


def _jsonable(value: Any) -> Any:
    """Plain JSON data from numpy arrays, dataclasses, tuples; NaN/inf become None."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        number = float(value)
        return number if np.isfinite(number) else None
    if isinstance(value, Path):
        return str(value)
    return value


def write_json_atomic(data: dict[str, Any], out: str | os.PathLike[str]) -> Path | None:
    """Write ``data`` (made JSON-ready: NaN and infinity become null) to ``out``
    atomically, keeping a replaced file's mode (:func:`planner.outfile.write_json`):
    ``out`` is either the whole plan or untouched; ``-`` is standard output."""
    from planner import outfile

    return outfile.write_json(_jsonable(data), out)


def _check_out(out: str | os.PathLike[str] | None) -> None:
    """Refuse a bad ``--out`` before any work (:func:`planner.outfile.check_file`)."""
    if out is None:
        return
    from planner import outfile

    outfile.check_file(out)


def smallest_width(vertices: np.ndarray) -> float:
    """Smallest width [m] of the convex hull over its facet normals, in bounded memory
    (:func:`planner.mesh.width.smallest_width`: hill climbing to each facet's antipodal
    vertex, never a vertices x facets array)."""
    from planner.mesh.width import smallest_width as hull_width

    return hull_width(vertices)


def _load_object(mesh_path: str | os.PathLike[str], scale: float | None) -> Any:
    """:func:`planner.mesh.load_solid`, once per file version: the portfolio's prototypes
    share the (immutable) solid instead of repairing a large mesh again."""
    from planner.mesh import load_solid

    try:
        st = os.stat(mesh_path)
        key = (os.path.realpath(mesh_path), st.st_mtime_ns, st.st_size, scale)
    except OSError:
        return load_solid(mesh_path, scale=scale)  # load_solid says what is wrong
    if _LOADED and _LOADED[0][0] == key:
        return _LOADED[0][1]
    mesh = load_solid(mesh_path, scale=scale)
    _LOADED[:] = [(key, mesh)]
    return mesh


_LOADED: list[tuple[Any, Any]] = []  # the last (file key, solid) loaded


def _loaded_object(mesh_path: Any) -> dict[str, Any]:
    """What a plan that ran out of time knows of its object: the path, and the solid's
    faces and repair if it was loaded."""
    section: dict[str, Any] = {"path": str(mesh_path)}
    if _LOADED and _LOADED[0][0][0] == os.path.realpath(mesh_path):
        mesh = _LOADED[0][1]
        section.update(
            {
                "faces": mesh.n_faces,
                "volume_m3": mesh.volume,
                "repair": mesh.solid.to_dict() if mesh.solid is not None else None,
            }
        )
    return section


def check_size(mesh: Any) -> None:
    """Raise :class:`InvalidInputError` if the object is far too large or small."""
    limits = size_limits()
    largest = float(np.max(mesh.extents))
    if largest < limits.min_size_m:
        raise InvalidInputError(
            f"object too small for the hand: largest side {largest * 1e3:.1f} mm < "
            f"{limits.min_size_m * 1e3:.0f} mm (the fingertip radius); use --scale?"
        )
    width = smallest_width(mesh.vertices)
    if width > limits.max_width_m:
        raise InvalidInputError(
            f"object too large for the hand: smallest width {width:.3f} m > "
            f"{limits.max_width_m:.3f} m (the hand's open span); use --scale?"
        )


def _empty_hand_sections() -> dict[str, Any]:
    return {
        "hand": {"qpos": None, "palm_pos": None, "palm_wxyz": None},
        "ik": {"converged": False, "max_position_error_m": None, "max_normal_error_deg": None},
        "collision": {"max_penetration_m": None, "self_collision": None},
        "realized": {"quality": None, "lower_bound": None, "n_contacts": 0, "contacts": []},
    }


def placement_sections(placement: Any) -> dict[str, Any]:
    """The plan's ``hand``, ``ik``, ``collision`` and ``realized`` from a
    ``planner.hand.placement.Placement`` (poses in the target object's frame)."""
    from planner.hand.model import JOINT_NAMES

    contacts = [
        {
            "link": c.link,
            "point": _jsonable(c.point),
            "normal": _jsonable(c.normal),
            "contact_quality": _jsonable(getattr(c, "contact_quality", None)),
            "margin": _jsonable(getattr(c, "margin", None)),
        }
        for c in placement.contacts
        if c is not None  # a prototype contact its link does not realize
    ]
    return {
        "hand": {
            "qpos": _jsonable(np.asarray(placement.joints, dtype=float)),
            "joint_names": list(JOINT_NAMES),
            "palm_pos": _jsonable(placement.palm_pos),
            "palm_wxyz": _jsonable(placement.palm_wxyz),
            "frame": "target object frame (origin at its centre of mass), metres, wxyz",
        },
        "ik": _jsonable(placement.ik),
        "collision": _jsonable(placement.collision),
        "realized": {
            "quality": _jsonable(placement.quality),
            "lower_bound": _jsonable(placement.lower_bound),
            "n_contacts": len(contacts),
            "palm_contact": any(c["link"] == "palm_contact" for c in contacts),
            "contacts": contacts,
        },
    }


def _grasp_fields(proto: Any, synthesis: Any, index: int) -> dict[str, Any]:
    """The plan's search fields for orientation ``index`` of the synthesis."""
    grasp = synthesis.grasps[index]
    return {
        "orientation_index": index,
        "orientation_wxyz": _jsonable(grasp.orientation.quaternion),
        "prototype_quality": synthesis.prototype_quality,
        "lower_bound": grasp.lower_bound,
        "quality": grasp.quality,
        "contacts": [
            {
                "link": proto.links[i] if i < len(proto.links) else f"contact_{i}",
                "point": _jsonable(grasp.points[i]),
                "normal": _jsonable(grasp.normals[i]),
                "contact_quality": float(grasp.orientation.contact_quality[i]),
                "kind": grasp.kinds[i],
            }
            for i in range(grasp.points.shape[0])
        ],
    }


def frictionless_quality(placement: Any, prototype: Any) -> float:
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


def _skipped_squeeze(reason: str) -> dict[str, Any]:
    entry: dict[str, Any] = {
        "passed": None,
        "strict_passed": None,
        "directions": [],
        "skipped": reason,
    }
    return {key: dict(entry) for key in SQUEEZE_KEYS.values()}


def plan_grasp(
    mesh_path: str | os.PathLike[str],
    *,
    prototype: str = DEFAULT_PROTOTYPE,
    out: str | os.PathLike[str] | None = None,
    progress: Progress | None = None,
    budget_s: float = DEFAULT_BUDGET_S,
    **options: Any,
) -> dict[str, Any]:
    """Plan a grasp of the mesh file ``mesh_path`` (see the module docstring).

    ``budget_s`` [s] bounds the whole plan (:mod:`planner.budget`): when it runs out the
    plan stops with status "no_grasp" (exit 3), its ``budget`` section naming the stage.

    ``prototype`` "auto" (the default) plans with each of ``AUTO_PROTOTYPES`` in turn
    and keeps the first validated plan (else the last one); the plan's ``portfolio``
    lists every prototype tried with its status, reasons and time. Other names or a
    ``.json`` path plan with that prototype alone. ``options`` are those of
    :func:`plan_with_prototype`; ``out`` is written once, atomically, at the end.
    """
    _check_out(out)
    deadline = Deadline.after(budget_s)
    # The stages' modules (MuJoCo, mink, SciPy: 0.3 s in a new process) are imported
    # before the clock starts, as `plan_with_prototype` does: the times are the plan's.
    import planner.hand.squeeze  # noqa: F401
    import planner.synthesis  # noqa: F401

    try:
        with budget.active(deadline):
            plan = _plan_portfolio(mesh_path, prototype, progress, options)
    except BudgetExceeded as exc:
        plan = _budget_plan(mesh_path, prototype, exc)
    if out is not None:
        write_json_atomic(plan, out)
    return plan


def _budget_plan(mesh_path: Any, prototype: str, exc: BudgetExceeded) -> dict[str, Any]:
    """The plan of a run whose time budget ran out (status "no_grasp": exit 3)."""
    return _jsonable(
        {
            "status": "no_grasp",
            "reasons": [str(exc)],
            "budget": {
                "budget_s": exc.budget_s,
                "ran_out_in": exc.stage,
                "elapsed_s": exc.elapsed_s,
            },  # fmt: skip
            "object": _loaded_object(mesh_path),
            "prototype": prototype,
            "timings_s": {"total": exc.elapsed_s},
            "versions": _versions(),
        }
    )


def _plan_portfolio(
    mesh_path: str | os.PathLike[str],
    prototype: str,
    progress: Progress | None,
    options: dict[str, Any],
) -> dict[str, Any]:
    """``plan_grasp``'s prototype choice (one prototype, or the auto portfolio)."""
    if prototype == LIBRARY:
        plan = _plan_by_the_bound(mesh_path, progress, options)
    elif prototype != AUTO:
        plan = plan_with_prototype(mesh_path, prototype=prototype, progress=progress, **options)
    else:
        start = time.perf_counter()
        tried: list[dict[str, Any]] = []
        plan = {}
        for name in AUTO_PROTOTYPES:
            if progress is not None:
                progress(f"[{name}]", time.perf_counter() - start)
            plan = plan_with_prototype(mesh_path, prototype=name, progress=progress, **options)
            tried.append(
                {
                    "prototype": name,
                    "status": plan["status"],
                    "reasons": list(plan["reasons"]),
                    "total_s": plan["timings_s"]["total"],
                    "timings_s": dict(plan["timings_s"]),
                }
            )
            if plan["status"] == "ok":
                break
        plan["portfolio"] = tried
        # Each stage over every prototype tried (the plan's own timings are its last).
        plan["timings_s"]["portfolio_stages"] = {
            stage: sum(t["timings_s"].get(stage, 0.0) for t in tried)
            for stage in ("load", "search", "placement", "squeeze")
        }
        if plan["status"] != "ok":
            plan["reasons"] = [f"{t['prototype']}: {r}" for t in tried for r in t["reasons"]]
        plan["timings_s"]["portfolio_total"] = time.perf_counter() - start
    return plan


def _plan_by_the_bound(
    mesh_path: str | os.PathLike[str], progress: Progress | None, options: dict[str, Any]
) -> dict[str, Any]:
    """``--prototype auto``: rank the library by the bound, plan best first (see
    :func:`plan_grasp`). Bad input raises before any search."""
    from planner.selection import library, rank_prototypes, synthesis_of

    start = time.perf_counter()
    if progress is not None:
        progress("rank", 0.0)
    files = library()
    paths = {p.name: path for path, p in files}
    protos = [p for _, p in files]
    mesh = _load_object(mesh_path, options.get("scale"))
    check_size(mesh)
    chosen = parse_task(options.get("task"))
    if chosen is not None:
        protos = [dataclasses.replace(p, task=chosen) for p in protos]
    frictions = [search_friction(p.friction, options.get("friction")) for p in protos]
    ranked = rank_prototypes(mesh, protos, RANK_COVERING_DEG, frictions)
    rank_s = time.perf_counter() - start
    entries = [
        {
            "prototype": r.name,
            "best_bound": r.bound,
            "prototype_quality": r.prototype_quality,
            "search_s": r.search_s,
            "used": False,
            "why": "",
        }
        for r in ranked
    ]
    tried: list[dict[str, Any]] = []
    plan: dict[str, Any] = {}
    for entry in entries:
        if not entry["best_bound"] > 0:
            entry["why"] = (
                f"not planned: best bound {entry['best_bound']:.4f} <= 0, no region at any "
                "threshold t > 0"
            )
            continue
        if plan.get("status") == "ok":
            entry["why"] = "not planned: a better-ranked prototype gave a validated grasp"
            continue
        if len(tried) >= MAX_PLANNED:
            entry["why"] = f"not planned: only the {MAX_PLANNED} best-ranked are planned with"
            continue
        name = entry["prototype"]
        if progress is not None:
            progress(f"[{name}]", time.perf_counter() - start)
        k = [p.name for p in protos].index(name)
        rank = next(r for r in ranked if r.name == name)
        ready = synthesis_of(mesh, protos[k], frictions[k], rank)
        result = plan_with_prototype(
            mesh_path,
            prototype=str(paths[name]),
            progress=progress,
            synthesis=ready,
            linkwise=True,
            **options,
        )
        tried.append(
            {
                "prototype": name,
                "status": result["status"],
                "reasons": list(result["reasons"]),
                "total_s": result["timings_s"]["total"],
                "timings_s": dict(result["timings_s"]),
            }
        )
        entry["used"] = True
        entry["why"] = (
            "planned: validated grasp"
            if result["status"] == "ok"
            else "planned: no validated grasp (" + "; ".join(result["reasons"])[:300] + ")"
        )
        if not plan or result["status"] == "ok":
            plan = result
    if not plan:  # no prototype has a bound > 0: the best-ranked one's reasons
        plan = plan_with_prototype(
            mesh_path,
            prototype=str(paths[entries[0]["prototype"]]),
            progress=progress,
            linkwise=True,
            **options,
        )
        plan["reasons"].insert(
            0,
            "no library prototype has a positive bound on this object: "
            + ", ".join(f"{e['prototype']} {e['best_bound']:.4f}" for e in entries),
        )
    elif plan["status"] != "ok":
        plan["reasons"] = [f"{t['prototype']}: {r}" for t in tried for r in t["reasons"]]
    plan["selection"] = {
        "method": "best GGP bound over orientations on a shared coarse grid (eq. 6)",
        "covering_deg": RANK_COVERING_DEG,
        "ranking": entries,
        "chosen": plan.get("prototype"),
        "timings_s": {"rank": rank_s},
    }
    plan["portfolio"] = tried
    plan["timings_s"]["rank"] = rank_s
    plan["timings_s"]["portfolio_stages"] = {
        stage: sum(t["timings_s"].get(stage, 0.0) for t in tried)
        for stage in ("load", "search", "placement", "squeeze")
    }
    plan["timings_s"]["portfolio_total"] = time.perf_counter() - start
    return plan


def plan_with_prototype(
    mesh_path: str | os.PathLike[str],
    *,
    prototype: str,
    task: str | Task | None = None,
    friction: float | None = None,
    scale: float | None = None,
    out: str | os.PathLike[str] | None = None,
    progress: Progress | None = None,
    covering_deg: float = DEFAULT_COVERING_DEG,
    top_k: int = 5,
    seed: int = 0,
    squeeze_config: Any = None,
    require: str = "frictional",
    synthesis: Any = None,
    linkwise: bool = False,
) -> dict[str, Any]:
    """Plan a grasp of the mesh file ``mesh_path`` with one prototype (see the module
    docstring and :func:`plan_grasp`).

    Args:
        mesh_path: Mesh file (STL, OBJ, PLY, GLB/glTF, OFF), metres unless ``scale``.
        prototype: A built-in hand prototype name or a prototype ``.json`` path ("auto"
            is :func:`plan_grasp`'s).
        task: The task wrench space (:func:`parse_task`); None keeps the prototype's.
        friction: mu of the search's contact model; None: the prototype's own model.
        scale: Factor applied to the file's coordinates (0.001 for millimetres).
        out: Write the plan there (atomically); None writes nothing (``plan_grasp``
            passes None and writes the plan itself).
        progress: Called as ``progress(stage, elapsed_s)`` when each stage starts.
        covering_deg: Covering radius of the orientation search grid [deg].
        top_k: Distinct orientations the search hands to the placement.
        seed: Seed of the placement's random generator.
        squeeze_config: A :class:`planner.hand.squeeze.SqueezeConfig` (default: the
            protocol's, with ``DENSITY``).
        require: Squeeze mode(s) that must pass: "frictional", "frictionless", "both".
        synthesis: A ready :class:`planner.synthesis.ContactSynthesis` of this mesh and
            prototype (``--prototype library``: the ranking's orientations); None searches.
        linkwise: Place the hand link-wise inside the regions
            (:mod:`planner.hand.linkwise`, one threshold ``t > 0``) instead of the
            approach-and-close placement (:mod:`planner.hand.placement`).

    Returns:
        The plan (JSON-ready dict; keys of design section 8 and more).

    Raises:
        InvalidInputError: bad input (missing or broken mesh, unknown prototype or
            task, object far too large or small, bad option): nothing is written.
    """
    from planner.hand.decompose import decomposition_record
    from planner.hand.squeeze import SqueezeConfig, squeeze_test
    from planner.prototypes import load_prototype
    from planner.synthesis import synthesize_contacts

    start = time.perf_counter()
    timings: dict[str, float] = {}

    def stage(name: str) -> float:
        now = time.perf_counter()
        if progress is not None:
            progress(name, now - start)
        return now

    t = stage("load")
    _check_out(out)
    if not (np.isfinite(covering_deg) and covering_deg > 0) or top_k < 1:
        raise InvalidInputError(
            f"need covering_deg > 0 and top_k >= 1; got {covering_deg}, {top_k}"
        )
    if require not in REQUIRE_CHOICES:
        raise InvalidInputError(f"require must be one of {REQUIRE_CHOICES}, got {require!r}")
    proto = load_prototype(prototype)
    chosen_task = parse_task(task)
    if chosen_task is not None:
        proto = dataclasses.replace(proto, task=chosen_task)
    fr = search_friction(proto.friction, friction)
    mesh = _load_object(mesh_path, scale)  # a closed solid, simplified above budget
    budget.check("load")
    if mesh.volume is None or not mesh.volume > 0:
        raise InvalidInputError(
            f"{mesh_path}: the mesh is not closed (no volume): mass and squeeze need a solid"
        )
    check_size(mesh)
    cfg = squeeze_config if squeeze_config is not None else SqueezeConfig(density=DENSITY)
    timings["load"] = time.perf_counter() - t

    plan: dict[str, Any] = {
        "status": "no_grasp",
        "reasons": [],
        "object": {
            "path": str(mesh_path),
            "faces": mesh.n_faces,
            "watertight": mesh.watertight,
            "volume_m3": mesh.volume,
            "density_kg_m3": cfg.density,
            "mass_kg": cfg.density * mesh.volume,
            "com": _jsonable(mesh.com_in_file),
            "com_frame": "file coordinates after scaling [m]; the plan's frame has it at 0",
            "scale": mesh.scale,
            "extents_m": _jsonable(mesh.extents),
            "max_radius_m": mesh.max_radius,
            "sha256": mesh.sha256,
            "repairs": list(mesh.repairs),
            "warnings": list(mesh.warnings),
            "repair": mesh.solid.to_dict() if mesh.solid is not None else None,
        },
        "prototype": proto.name,
        "task": proto.task.to_dict(),
        "contact_model": {
            "type": "frictionless" if fr is None else "coulomb",
            "mu": 0.0 if fr is None else fr.mu,
            "edges": 0 if fr is None else fr.edges,
        },
    }
    reasons: list[str] = plan["reasons"]

    t = stage("search")
    searched = synthesis is None
    if synthesis is None:
        synthesis = synthesize_contacts(
            mesh, proto, friction=fr, covering_deg=covering_deg, top_k=top_k
        )
    timings["search"] = time.perf_counter() - t
    budget.check("search")
    cert = synthesis.certificate
    plan.update(_grasp_fields(proto, synthesis, 0))
    plan.update(
        {
            "certificate": _jsonable(cert),
            "search": {
                "source": "orientation search" if searched else "the ranking's coarse search",
                "covering_deg": covering_deg if searched else RANK_COVERING_DEG,
                "top_k": len(synthesis.grasps),
                "top_k_quality": [g.quality for g in synthesis.grasps],
                "top_k_lower_bound": [g.lower_bound for g in synthesis.grasps],
                "timings_s": dict(synthesis.timings_s),
            },
        }
    )
    plan.update(_empty_hand_sections())
    plan["squeeze"] = _skipped_squeeze("no hand placement")

    placement = None
    squeezed: list[dict[str, Any]] = []  # squeeze results of each pose that was tested
    squeeze_s = 0.0  # seconds in the squeeze tests (run inside the placement)
    vetoes: list[str] = []  # why each squeezed pose was rejected
    t = stage("placement")
    if not any(g.quality > 0 for g in synthesis.grasps):
        hint = (
            " (frictionless contacts cannot hold a surface of revolution or a prism touched "
            "only on its sides: try --friction 0.5)"
            if fr is None
            else ""
        )
        reasons.append(
            f"no force closure: every orientation the search kept has Q = 0 for prototype "
            f"{proto.name!r} and this contact model (best bound "
            f"{synthesis.best.lower_bound:.4f}){hint}"
        )
    elif not proto.links:
        reasons.append(
            f"prototype {proto.name!r} has no hand links (a contact-only prototype): "
            "nothing to place; use a hand prototype such as power7 or precision3"
        )
    else:
        if linkwise:
            from planner.hand.linkwise import place_hand as place_linkwise
        else:
            from planner.hand.placement import place_hand
        required = ("frictionless", "frictional") if require == "both" else (require,)
        solid = (mesh.vertices, mesh.faces)

        def validate(placed: Any) -> str | None:
            """Squeeze-test a placement that passed the checks: the required modes
            first; the other mode only for a pose that passed them (for the report)."""
            nonlocal squeeze_s
            budget.check("squeeze")
            t_sq = time.perf_counter()
            hand = placement_sections(placed)["hand"]
            results: dict[str, Any] = {}
            veto = None
            order = [
                *required,
                *(m for m in ("frictionless", "frictional") if m not in required),
            ]
            for mode in order:
                if veto is not None:
                    break
                if mode == "frictionless" and mode not in required:
                    q0 = frictionless_quality(placed, proto)
                    if not q0 > 0:
                        results[mode] = None  # cannot hold: no closure without friction
                        continue
                results[mode] = squeeze_test(
                    solid,
                    hand["qpos"],
                    hand["palm_pos"],
                    hand["palm_wxyz"],
                    mode=mode,
                    config=cfg,
                )
                if mode in required and not results[mode].passed:
                    failed = [d.direction for d in results[mode].forces if not d.passed]
                    veto = f"{mode} squeeze failed: the object moved under forces {failed}"
                    vetoes.append(veto)
            squeezed.append(results)
            squeeze_s += time.perf_counter() - t_sq
            return veto

        if linkwise:
            placement = place_linkwise(
                mesh, proto, synthesis, friction=fr, validate=validate, fraction=REGION_FRACTIONS
            )
        else:
            placement = place_hand(
                mesh,
                proto,
                synthesis,
                friction=fr,
                rng=np.random.default_rng(seed),
                validate=validate,
            )
        index = int(getattr(placement, "orientation_index", 0))
        if 0 < index < len(synthesis.grasps):
            plan.update(_grasp_fields(proto, synthesis, index))
        plan.update(placement_sections(placement))
        attempts = [str(r) for r in placement.reasons]
        plan["placement"] = {
            "success": bool(placement.success),
            "method": getattr(placement, "method", "ik"),
            # True only for the link-wise placement's verdict: every contact MuJoCo
            # reports has cq_i >= t > 0 (the approach placement's regions are not
            # held to one positive threshold, so they guarantee nothing)
            "in_regions": bool(linkwise and getattr(placement, "in_regions", False)),
            "threshold": _jsonable(getattr(placement, "threshold", None)) if linkwise else None,
            "threshold_rule": (
                "t = f x the orientation's search bound, f in "
                f"{list(REGION_FRACTIONS)} (first pass first); a contact is in its region "
                "when its cq >= t > 0"
                if linkwise
                else "none: the approach-and-close placement (--prototype library places "
                "link-wise inside regions at one threshold t > 0)"
            ),
            "squeeze_tests": len(squeezed),
            "attempts": int(getattr(placement, "attempts", len(attempts))),
            "reasons": attempts,
            "timings_s": _jsonable(getattr(placement, "timings_s", {})),
        }
        if not plan["placement"]["success"] and vetoes:
            reasons.append(
                f"{vetoes[-1]} (no pose of the {len(vetoes)} that passed the placement "
                "checks held; see placement.reasons)"
            )
        elif not plan["placement"]["success"]:
            shown = "; ".join(attempts[:2])
            more = f" (+{len(attempts) - 2} more in placement.reasons)" if len(attempts) > 2 else ""
            reasons.append(
                f"hand placement failed: {shown}{more}" if shown else "hand placement failed"
            )
    timings["placement"] = time.perf_counter() - t - squeeze_s
    plan["object"]["decomposition"] = decomposition_record(mesh.vertices, mesh.faces)

    t = stage("squeeze")
    required = ("frictionless", "frictional") if require == "both" else (require,)
    plan["validated_by"] = [f"squeeze.{SQUEEZE_KEYS[m]}" for m in required]
    # The squeeze ran inside the placement (each pose that passed the checks, until
    # one held); the pose returned is the last tested.
    if squeezed:
        for mode in ("frictionless", "frictional"):
            if mode in squeezed[-1] and squeezed[-1][mode] is None:
                plan["squeeze"][SQUEEZE_KEYS[mode]] = _skipped_squeeze(
                    "not run: the realized contacts have no force closure without friction "
                    "(realized frictionless Q = 0), so no frictionless grasp can hold"
                )[SQUEEZE_KEYS[mode]]
            elif mode in squeezed[-1]:
                plan["squeeze"][SQUEEZE_KEYS[mode]] = squeezed[-1][mode].to_dict()
            else:
                plan["squeeze"][SQUEEZE_KEYS[mode]] = _skipped_squeeze(
                    "not run: the pose failed the required mode first"
                )[SQUEEZE_KEYS[mode]]
        if placement is not None and placement.success:
            plan["status"] = "ok"
    timings["squeeze"] = time.perf_counter() - t + squeeze_s
    timings["total"] = time.perf_counter() - start
    plan["timings_s"] = timings
    plan["versions"] = _versions()
    stage("done")
    plan = _jsonable(plan)
    if out is not None:
        write_json_atomic(plan, out)
    return plan


def _versions() -> dict[str, str]:
    import mujoco

    from planner import __version__

    return {
        "planner": __version__,
        "mujoco": mujoco.__version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
    }


def _stderr_progress(stage: str, elapsed: float) -> None:
    """One line per stage as it starts: the time since the plan began, then the stage."""
    what = stage if stage == "done" or stage.startswith("[") else f"{stage} ..."
    print(f"grasp plan: {elapsed:7.2f} s  {what}", file=sys.stderr, flush=True)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="grasp plan",
        description="Plan a validated whole-hand grasp of a mesh; write one JSON object.",
        epilog="exit codes: 0 a validated grasp, 3 none found (the JSON says why), 2 bad input",
    )
    parser.add_argument("mesh", help="mesh file: STL, OBJ, PLY, GLB/glTF or OFF, in metres")
    parser.add_argument(
        "--prototype",
        default=DEFAULT_PROTOTYPE,
        help="hand prototype name or .json file; 'auto' (default) tries "
        + ", ".join(AUTO_PROTOTYPES)
        + " in turn; 'library' ranks every hand prototype of the library by its GGP bound "
        "and places the hand link-wise inside the regions (realized bound >= t > 0)",
    )
    parser.add_argument(
        "--task", default=None, help="'ball', 'ball:R' or a task .json (default: the prototype's)"
    )
    parser.add_argument(
        "--friction",
        type=float,
        default=None,
        metavar="MU",
        help="mu of the search's contact model (default: the prototype's)",
    )
    parser.add_argument(
        "--scale", type=float, default=None, help="factor on the file's coordinates"
    )
    parser.add_argument(
        "--out",
        default=None,
        help="write the plan here, atomically, keeping a replaced file's mode; '-' or "
        "none: standard output. Refused before planning if not a regular file or not writable",
    )
    parser.add_argument(
        "--covering-deg",
        type=float,
        default=DEFAULT_COVERING_DEG,
        help=f"search grid covering radius [deg] (default {DEFAULT_COVERING_DEG:g}; the best "
        "orientations are refined continuously after the grid)",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the hand placement")
    parser.add_argument(
        "--budget",
        type=float,
        default=DEFAULT_BUDGET_S,
        metavar="S",
        help=f"time budget of the whole plan [s] (default {DEFAULT_BUDGET_S:g}); when it runs "
        "out the plan stops with exit 3 and names the stage",
    )
    parser.add_argument(
        "--require",
        choices=REQUIRE_CHOICES,
        default="frictional",
        help="squeeze mode(s) a validated grasp must pass (default: frictional)",
    )
    parser.add_argument("--view", action="store_true", help="show the plan in the viewer")
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.out == "-":  # standard output, as with no --out
        args.out = None
    try:
        if args.view and args.out is None:
            raise InvalidInputError("--view needs --out FILE; then run: grasp view FILE")
        plan = plan_grasp(
            args.mesh,
            prototype=args.prototype,
            task=args.task,
            friction=args.friction,
            scale=args.scale,
            out=args.out,
            progress=None if args.quiet else _stderr_progress,
            covering_deg=args.covering_deg,
            seed=args.seed,
            require=args.require,
            budget_s=args.budget,
        )
    except PlannerError as exc:
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"grasp plan: error: {message}", file=sys.stderr)
        return 2
    if args.out is None:
        print(json.dumps(plan, indent=2, allow_nan=False))
    status = plan["status"]
    print(
        f"grasp plan: {status}"
        + (f" -> {args.out}" if args.out else "")
        + ("" if status == "ok" else f" ({'; '.join(plan['reasons'])})"),
        file=sys.stderr,
    )
    code = 0 if status == "ok" else 3
    if args.view:
        try:
            from planner.viewer import main as view_main
        except ImportError:
            print(f"grasp plan: the viewer is a separate command: grasp view {args.out}",
                  file=sys.stderr)  # fmt: skip
        else:
            view_main([str(args.out)])
    return code
