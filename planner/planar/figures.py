"""``grasp figures``: the planar figures (paper Figs. 2-5) and the results table.

Writes into ``--out`` (default ``docs/planar``):

- ``fig2_wrench_space.png``: a 2-D wrench space, its hull and the regions ``w'_i``;
- ``fig3_constraint_sets.png``: the prototype's contact constraint sets at 75% of
  ``Q_proto`` with its object boundary curve and numbered prototype wrenches;
- ``fig4_regions.png``: the independent contact regions at 75% on the prototype;
- ``fig5_best_match.png``: the best match on a new object at 25% and its plot;
- ``gallery.png``: the grasp found on every test polygon;
- ``results.json`` and ``results.md``: polygon, objective, best orientation, Q found,
  bound, Q/Q_proto and time for every test polygon.
"""

from __future__ import annotations

import argparse
import io
import json
import platform
import sys
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from planner import outfile  # noqa: E402
from planner.exceptions import InvalidInputError  # noqa: E402
from planner.planar import plots  # noqa: E402
from planner.planar.grasp_prototype import PlanarPrototype, load_prototype  # noqa: E402
from planner.planar.polygon import Polygon, load_polygon  # noqa: E402
from planner.planar.synthesis import DEFAULT_RESOLUTION, PlanarGrasp, synthesize  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
OBJECTS = ROOT / "objects" / "planar"
PROTOTYPE = "prototype_pentagon.json"
#: (objective, placement) rows of the results table.
VARIANTS = (("region_size", "centre"), ("region_size", "best"), ("contact_quality", "best"))
#: Paper's Fig. 2 is a hypothetical 2-D wrench space; these four wrenches play its part.
FIG2_WRENCHES = np.array([[1.0, 0.25], [0.15, 1.05], [-0.95, 0.35], [-0.3, -1.0]])
#: Every file ``grasp figures`` writes into ``--out``.
OUTPUTS = (
    "fig2_wrench_space.png",
    "fig3_constraint_sets.png",
    "fig4_regions.png",
    "fig5_best_match.png",
    "gallery.png",
    "results.json",
    "results.md",
)


def _save(fig: plt.Figure, path: Path) -> None:
    """Render ``fig`` as PNG and write it atomically (:mod:`planner.outfile`)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=130, bbox_inches="tight", facecolor="white")
    plt.close(fig)
    outfile.write_bytes(buf.getvalue(), path)


def figure2(out: Path) -> None:
    fig, (left, right) = plt.subplots(1, 2, figsize=(9, 4.4))
    plots.draw_prototype_wrench_space(left, right, FIG2_WRENCHES, 0.6)
    left.set_title("contact wrenches $w_i$ and GS (hull)")
    right.set_title("regions $w'_i$ of GGP($TS_{ball}$, 0.6 $Q_{proto}$)")
    _save(fig, out / "fig2_wrench_space.png")


def figure3(proto: PlanarPrototype, out: Path, fraction: float = 0.75) -> None:
    fig, ax = plt.subplots(figsize=(9, 5))
    plots.draw_constraint_sets(ax, proto.ggp, fraction * proto.quality)
    plots.draw_boundary_curve(ax, proto.curve, label="object boundary curve")
    plots.draw_wrench_points(ax, proto.wrenches)
    plots.style_unrolled(ax)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title(f"contact constraint sets, $TS_{{ball}}$, Q >= {fraction:.2f} $Q_{{proto}}$")
    _save(fig, out / "fig3_constraint_sets.png")


def figure4(proto: PlanarPrototype, out: Path, fraction: float = 0.75) -> None:
    fig, ax = plt.subplots(figsize=(6, 5.5))
    plots.draw_polygon(ax, proto.polygon.vertices)
    plots.draw_regions(ax, proto.ggp, proto.curve, fraction * proto.quality)
    plots.draw_contacts(ax, proto.points, proto.normals)
    ax.set_title(
        f"independent contact regions at {fraction:.0%} of Q\nQuality = {proto.quality:.3f}"
    )
    _save(fig, out / "fig4_regions.png")


def figure5(proto: PlanarPrototype, target: Polygon, grasp: PlanarGrasp, out: Path) -> None:
    fig = plt.figure(figsize=(9, 9))
    top = fig.add_subplot(2, 2, 1)
    plots.draw_polygon(top, target.vertices)
    top.set_title(f"new target '{target.name}'")
    turned = fig.add_subplot(2, 2, 2)
    plots.draw_grasp(turned, proto, grasp, target)
    turned.set_title(
        f"best match at θ = {grasp.theta:.3f} rad\nQ = {grasp.quality:.3f}, "
        f"bound = {grasp.lower_bound:.4f}"
    )
    ax = fig.add_subplot(2, 1, 2)
    assert grasp.threshold is not None
    plots.draw_constraint_sets(ax, proto.ggp, grasp.threshold)
    plots.draw_boundary_curve(
        ax, proto.curve_of(target), grasp.theta, label="target boundary curve"
    )
    plots.draw_wrench_points(ax, grasp.wrenches, marker="s")
    plots.style_unrolled(ax)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title(
        f"constraint sets at Q >= {grasp.threshold:.4f} (25% of Q_proto = {proto.quality:.3f})"
    )
    _save(fig, out / "fig5_best_match.png")


def gallery(proto: PlanarPrototype, rows: list[tuple[Polygon, PlanarGrasp]], out: Path) -> None:
    cols = 4
    fig, axes = plt.subplots(
        -(-len(rows) // cols), cols, figsize=(3.2 * cols, 3.4 * -(-len(rows) // cols))
    )
    for ax in np.ravel(axes):
        ax.axis("off")
    for ax, (target, g) in zip(np.ravel(axes), rows, strict=False):
        ax.axis("on")
        plots.draw_grasp(ax, proto, g, target)
        ax.set_title(
            f"{target.name}\nQ={g.quality:.3f} bound={g.lower_bound:.3f}", fontsize=9, pad=14
        )
    _save(fig, out / "gallery.png")


def _row(proto: PlanarPrototype, group: str, g: PlanarGrasp) -> dict[str, object]:
    return {
        "polygon": g.polygon,
        "group": group,
        "objective": g.objective,
        "placement": g.placement,
        "status": g.status,
        "theta_rad": round(g.theta, 6),
        "quality": g.quality,
        "lower_bound": g.lower_bound,
        "ratio_to_q_proto": g.quality / proto.quality,
        "threshold": g.threshold,
        "min_region_size_m": float(np.min(g.region_sizes)) if g.region_sizes is not None else None,
        "contact_kinds": list(g.kinds),
        "time_s": g.time_s,
    }


def _note(row: dict[str, object]) -> str:
    notes = []
    if row["status"] == "no_region_at_threshold":
        notes.append("no region at the threshold for some contact: max-min contact quality used")
    if float(row["lower_bound"]) <= 0:  # type: ignore[arg-type]
        notes.append("bound <= 0: no guarantee")
    return "; ".join(notes)


def markdown(
    rows: list[dict[str, object]], proto: PlanarPrototype, resolution: int | None, name: str
) -> str:
    lines = [
        f"Prototype `{name}`: Q_proto = {proto.quality:.6f} (TS_ball, lam = "
        f"{proto.torque_scale:.4f} 1/m). Region threshold 25% of Q_proto. Orientations: "
        + (
            f"{resolution}."
            if resolution
            else f"region size a grid of {DEFAULT_RESOLUTION['region_size']}, contact quality "
            f"branch and bound to cells of pi/{DEFAULT_RESOLUTION['contact_quality']}."
        ),
        "",
        "| polygon | group | objective | placement | best orientation [rad] | Q found | bound "
        "| Q/Q_proto | time [s] | note |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['polygon']} | {r['group']} | {r['objective']} | {r['placement']} "
            f"| {r['theta_rad']:.4f} | {r['quality']:.4f} | {r['lower_bound']:.4f} "
            f"| {r['ratio_to_q_proto']:.3f} | {r['time_s']:.3f} | {_note(r)} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="grasp figures", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out",
        type=Path,
        default=ROOT / "docs" / "planar",
        help="output folder (default: docs/planar)",
    )
    parser.add_argument(
        "--objects",
        type=Path,
        default=OBJECTS,
        help="folder with the prototype and the target polygons (*.json; files named "
        "prototype* are not targets)",
    )
    parser.add_argument(
        "--prototype", default=PROTOTYPE, help=f"prototype file in --objects (default {PROTOTYPE})"
    )
    parser.add_argument(
        "--resolution",
        type=int,
        default=None,
        help=f"orientation resolution (default per objective: {DEFAULT_RESOLUTION})",
    )
    parser.add_argument(
        "--fraction",
        type=float,
        default=0.25,
        help="region threshold as a fraction of Q_proto (default 0.25)",
    )
    parser.add_argument(
        "--fig5-target", default="near_scaled_080", help="target polygon (file stem) of Fig. 5"
    )
    args = parser.parse_args(argv)
    try:
        inputs = _inputs(args)
        outfile.check_folder(args.out, names=OUTPUTS)
        return _run(args, inputs)
    except InvalidInputError as exc:
        print(f"grasp figures: error: {exc}", file=sys.stderr)
        return 2


@dataclass(frozen=True)
class _Inputs:
    """Everything ``grasp figures`` reads, loaded and checked before anything is written.

    Attributes:
        proto: The planar prototype (``--objects/--prototype``).
        targets: ``(polygon, group)`` of every target polygon file, sorted by file name.
    """

    proto: PlanarPrototype
    targets: tuple[tuple[Polygon, str], ...]


def _inputs(args: argparse.Namespace) -> _Inputs:
    """Check the options and load the prototype and every target (InvalidInputError)."""
    if not (np.isfinite(args.fraction) and args.fraction > 0):
        raise InvalidInputError(f"--fraction must be a number > 0, got {args.fraction}")
    if args.resolution is not None and args.resolution < 4:
        raise InvalidInputError(f"--resolution must be an integer >= 4, got {args.resolution}")
    objects: Path = args.objects
    if not objects.is_dir():
        raise InvalidInputError(f"--objects {objects} is not a folder")
    if not any(objects.glob("*.json")):
        raise InvalidInputError(
            f"--objects {objects} holds no *.json files (needs {args.prototype} and targets)"
        )
    proto = load_prototype(objects / args.prototype)
    targets = []
    for path in sorted(objects.glob("*.json")):
        if path.name.startswith("prototype"):
            continue
        target = load_polygon(path)
        targets.append((target, str(json.loads(path.read_text()).get("group", ""))))
    if not targets:
        raise InvalidInputError(
            f"no target polygons (*.json) next to {args.prototype} in {objects}"
        )
    names = sorted(t.name for t, _ in targets)
    if args.fig5_target not in names:
        raise InvalidInputError(f"--fig5-target {args.fig5_target!r} not found; valid: {names}")
    return _Inputs(proto, tuple(targets))


def _run(args: argparse.Namespace, inputs: _Inputs) -> int:
    """Synthesize every grasp, then write the figures and the results (all computed
    before the first file is written)."""
    proto = inputs.proto
    rows: list[dict[str, object]] = []
    shown: list[tuple[Polygon, PlanarGrasp]] = []
    for target, group in inputs.targets:
        for objective, placement in VARIANTS:
            g = synthesize(
                proto,
                target,
                objective=objective,
                placement=placement,
                fraction=args.fraction,
                resolution=args.resolution,
            )
            rows.append(_row(proto, group, g))
            if (objective, placement) == VARIANTS[0]:
                shown.append((target, g))
    summary = {
        "prototype": {
            "file": args.prototype,
            "q_proto": proto.quality,
            "lam": proto.torque_scale,
            "contacts": proto.points.tolist(),
        },
        "fraction": args.fraction,
        "resolution": args.resolution,
        "machine": platform.platform(),
        "rows": rows,
    }
    out = outfile.make_folder(args.out)
    figure2(out)
    figure3(proto, out)
    figure4(proto, out)
    target, g = next((t, g) for t, g in shown if t.name == args.fig5_target)
    figure5(proto, target, g, out)
    gallery(proto, shown, out)
    outfile.write_text(json.dumps(summary, indent=1) + "\n", out / "results.json")
    outfile.write_text(markdown(rows, proto, args.resolution, args.prototype), out / "results.md")
    print(f"wrote figures, results.json and results.md to {out}")
    return 0
