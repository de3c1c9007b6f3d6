"""``grasp plan MESH``: the command line of the pipeline (:mod:`planner.pipeline`).

Exit codes: 0 a validated grasp, 3 none (the plan says why in ``reasons``; also when
the time budget ``--budget`` ran out, with ``budget.ran_out_in`` naming the stage), 2 bad
input (nothing is written).
"""

from __future__ import annotations

import argparse
import json
import sys

from planner.budget import DEFAULT_BUDGET_S
from planner.exceptions import InvalidInputError, PlannerError
from planner.pipeline import constants
from planner.pipeline.portfolio import plan_grasp


def _stderr_progress(stage: str, elapsed: float) -> None:
    """One line per stage as it starts: the time since the plan began, then the stage."""
    what = stage if stage == "done" or stage.startswith("[") else f"{stage} ..."
    print(f"grasp plan: {elapsed:7.2f} s  {what}", file=sys.stderr, flush=True)


def _at_least_one(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="grasp plan",
        description="Plan a validated whole-hand grasp of a mesh; write one JSON object.",
        epilog="exit codes: 0 a validated grasp, 3 none found (the JSON says why), 2 bad input",
    )
    parser.add_argument("mesh", help="mesh file: STL, OBJ, PLY, GLB/glTF or OFF, in metres")
    parser.add_argument(
        "--prototype",
        default=constants.DEFAULT_PROTOTYPE,
        help="hand prototype name or .json file; 'auto' (default) tries "
        + ", ".join(constants.AUTO_PROTOTYPES)
        + " in turn until one gives a guaranteed grasp (realized bound > 0), then "
        + ", ".join(constants.AUTO_FALLBACK)
        + " while none is validated; 'library' ranks every hand prototype of the library by "
        "its GGP bound and places the hand link-wise inside the regions (realized bound >= t > 0); "
        "a whole-hand prototype (palm contact, e.g. handle36f: the toy plane's whole-hand "
        "grasp) is placed link-wise inside its regions first, then by approach-and-close",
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
        default=constants.DEFAULT_COVERING_DEG,
        help="search grid covering radius [deg] (default "
        f"{constants.DEFAULT_COVERING_DEG:g}; the best orientations are refined continuously "
        "after the grid)",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the hand placement")
    parser.add_argument(
        "--grasps",
        type=_at_least_one,
        default=1,
        metavar="N",
        help="up to N distinct validated grasps (each from another orientation or "
        "prototype), best realized bound first, in the plan's 'grasps' list; the plan's "
        "top-level fields are the first's; with --prototype auto, N > 1 plans with "
        f"{', '.join(constants.GRASPS_PROTOTYPES)} in turn until N hold (default 1: no list)",
    )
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
        choices=constants.REQUIRE_CHOICES,
        default=constants.DEFAULT_REQUIRE,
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
            grasps=args.grasps,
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
        from planner.viewer import main as view_main

        view_main([str(args.out)])
    return code
