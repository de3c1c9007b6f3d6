"""The prototype choice: one prototype, the auto portfolio, or the library ranked by the
bound; the whole plan of a mesh under a time budget (:func:`make_plan`).

- a prototype name or ``.json`` file: :func:`planner.pipeline.run.run_pipeline` alone;
- ``auto`` (``constants.AUTO``): each of ``AUTO_PROTOTYPES`` in turn until one gives a
  guaranteed grasp (validated, realized bound > 0), then ``AUTO_FALLBACK`` while none
  is validated; the best validated plan kept (guaranteed, inside the regions, realized
  bound), else the last one; ``portfolio`` lists every one tried; with ``--grasps N``
  (N > 1), each of ``GRASPS_PROTOTYPES`` until N grasps hold;
- ``library`` (``constants.LIBRARY``): every hand prototype of the library ranked by its
  best GGP bound on a shared coarse grid, then planned best first, link-wise inside the
  regions, at most ``MAX_PLANNED``; ``selection`` records the ranking and why each was
  or was not used.
"""

from __future__ import annotations

import dataclasses
import os
import time
from typing import Any

from planner import budget
from planner.budget import DEFAULT_BUDGET_S, BudgetExceeded, Deadline
from planner.pipeline import constants
from planner.pipeline.grasps import entries_of, merge
from planner.pipeline.inputs import (
    MeshLoader,
    check_out,
    check_size,
    parse_task,
    search_friction,
    write_json_atomic,
)
from planner.pipeline.model import (
    BudgetInfo,
    ObjectInfo,
    Plan,
    PortfolioEntry,
    RankEntry,
    Selection,
)
from planner.pipeline.run import Progress, run_pipeline
from planner.pipeline.sections import versions
from planner.pipeline.stages import PlanOptions


def make_plan(
    mesh_path: str | os.PathLike[str],
    *,
    prototype: str = constants.DEFAULT_PROTOTYPE,
    progress: Progress | None = None,
    budget_s: float = DEFAULT_BUDGET_S,
    options: PlanOptions | None = None,
) -> Plan:
    """The plan of ``mesh_path`` (see the module docstring) within ``budget_s`` [s]: when
    it runs out the plan has status "no_grasp" and its ``budget`` names the stage.

    Raises:
        InvalidInputError: bad input (nothing is planned).
    """
    deadline = Deadline.after(budget_s)
    # The stages' modules (MuJoCo, mink, SciPy: 0.3 s in a new process) are imported
    # before the clock starts: the times are the plan's.
    import planner.hand.squeeze  # noqa: F401
    import planner.synthesis  # noqa: F401

    loader = MeshLoader()
    opts = options or PlanOptions()
    try:
        with budget.active(deadline):
            if prototype == constants.LIBRARY:
                return _plan_by_the_bound(mesh_path, progress, opts, loader)
            if prototype == constants.AUTO:
                return _plan_auto(mesh_path, progress, opts, loader)
            return run_pipeline(mesh_path, prototype, opts, progress=progress, loader=loader).plan
    except BudgetExceeded as exc:
        return _budget_plan(mesh_path, prototype, exc, loader)


def plan_grasp(
    mesh_path: str | os.PathLike[str],
    *,
    prototype: str = constants.DEFAULT_PROTOTYPE,
    out: str | os.PathLike[str] | None = None,
    progress: Progress | None = None,
    budget_s: float = DEFAULT_BUDGET_S,
    **options: Any,
) -> dict[str, Any]:
    """:func:`make_plan` as its JSON object, written atomically to ``out`` if given (a
    bad ``out`` is refused before any work). ``options`` are :class:`PlanOptions`'."""
    check_out(out)
    plan = make_plan(
        mesh_path, prototype=prototype, progress=progress, budget_s=budget_s,
        options=PlanOptions(**options),
    ).to_json()  # fmt: skip
    from planner.pipeline.check import checked

    checked(plan)
    if out is not None:
        write_json_atomic(plan, out)
    return plan


def _budget_plan(mesh_path: Any, prototype: str, exc: BudgetExceeded, loader: MeshLoader) -> Plan:
    """The plan of a run whose time budget ran out (status "no_grasp": exit 3): the
    object's faces and repair if it was loaded."""
    mesh = loader.mesh_of(mesh_path)
    obj = ObjectInfo(path=str(mesh_path))
    if mesh is not None:
        repair = mesh.solid.to_dict() if mesh.solid is not None else None
        obj = ObjectInfo(path=str(mesh_path), faces=mesh.n_faces, volume_m3=mesh.volume,
                         repair=repair)  # fmt: skip
    return Plan(
        status="no_grasp",
        reasons=(str(exc),),
        budget=BudgetInfo(_finite(exc.budget_s), exc.stage, exc.elapsed_s),
        object=obj,
        prototype=prototype,
        timings_s={"total": exc.elapsed_s},
        versions=versions(),
    )


def _finite(x: float) -> float | None:
    return x if x == x and abs(x) != float("inf") else None


def _tried(plan: Plan) -> PortfolioEntry:
    timings = dict(plan.timings_s or {})
    return PortfolioEntry(
        plan.prototype or "", plan.status, plan.reasons, timings["total"], timings
    )


def _with_portfolio(
    plan: Plan,
    tried: list[PortfolioEntry],
    start: float,
    *,
    selection: Selection | None = None,
    timings: dict[str, float] | None = None,
    keep_reasons: bool = False,
) -> Plan:
    """``plan`` with the portfolio, each stage's time summed over it (and ``timings``),
    the ``selection``, and the reasons of every prototype tried when none validated
    (unless ``keep_reasons``)."""
    timings = {**(plan.timings_s or {}), **(timings or {})}
    timings["portfolio_stages"] = {
        stage: sum(t.timings_s.get(stage, 0.0) for t in tried) for stage in constants.STAGES
    }
    timings["portfolio_total"] = time.perf_counter() - start
    reasons = plan.reasons
    if plan.status != "ok" and not keep_reasons:
        reasons = tuple(f"{t.prototype}: {r}" for t in tried for r in t.reasons)
    return dataclasses.replace(
        plan, portfolio=tuple(tried), timings_s=timings, reasons=reasons,
        selection=selection or plan.selection,
    )  # fmt: skip


def guaranteed(plan: Plan) -> bool:
    """Whether ``plan`` is validated and its realized contacts' GGP bound is positive, so
    that realized Q >= realized bound > 0 holds on the output (eq. 6)."""
    r = plan.realized
    return plan.ok and r is not None and r.lower_bound is not None and r.lower_bound > 0.0


def _preference(plan: Plan) -> tuple[bool, bool, bool, float]:
    """The order of the auto portfolio's validated plans: guaranteed first, then inside
    the regions, then the realized bound."""
    r = plan.realized
    bound = r.lower_bound if r is not None and r.lower_bound is not None else float("-inf")
    in_regions = plan.placement is not None and plan.placement.in_regions
    return (plan.ok, guaranteed(plan), in_regions, bound)


def _plan_auto(
    mesh_path: Any, progress: Progress | None, options: PlanOptions, loader: MeshLoader
) -> Plan:
    """``--prototype auto``: each of ``AUTO_PROTOTYPES`` until one gives a guaranteed
    grasp (:func:`guaranteed`), those of ``AUTO_FALLBACK`` only while none is validated;
    the best validated plan (:func:`_preference`, the first of equals) is kept, else
    the last plan. When the time budget runs out after a validated plan, that plan is
    kept. With ``--grasps N`` (N > 1): each of ``GRASPS_PROTOTYPES`` until N grasps
    hold."""
    if options.grasps > 1:
        return _plan_many(mesh_path, progress, options, loader)
    start = time.perf_counter()
    tried: list[PortfolioEntry] = []
    plans: list[Plan] = []
    for name in (*constants.AUTO_PROTOTYPES, *constants.AUTO_FALLBACK):
        if name in constants.AUTO_FALLBACK and any(p.ok for p in plans):
            break
        if progress is not None:
            progress(f"[{name}]", time.perf_counter() - start)
        try:
            plans.append(run_pipeline(mesh_path, name, options, progress=progress,
                                      loader=loader).plan)  # fmt: skip
        except BudgetExceeded as exc:
            if not any(p.ok for p in plans):
                raise
            tried.append(PortfolioEntry(name, "no_grasp", (str(exc),), exc.elapsed_s, {}))
            break
        tried.append(_tried(plans[-1]))
        if guaranteed(plans[-1]):
            break
    if any(p.ok for p in plans):
        plan = max(plans, key=_preference)  # max keeps the first of equals
    else:
        plan = plans[-1]
    return _with_portfolio(plan, tried, start)


def _plan_many(
    mesh_path: Any, progress: Progress | None, options: PlanOptions, loader: MeshLoader
) -> Plan:
    """``--prototype auto --grasps N``: each of ``GRASPS_PROTOTYPES`` until N validated
    grasps hold (the grasps of the prototypes planned so far when the budget runs out)."""
    start = time.perf_counter()
    tried: list[PortfolioEntry] = []
    plans: list[Plan] = []
    for name in constants.GRASPS_PROTOTYPES:
        if progress is not None:
            progress(f"[{name}]", time.perf_counter() - start)
        try:
            plans.append(run_pipeline(mesh_path, name, options, progress=progress,
                                      loader=loader).plan)  # fmt: skip
        except BudgetExceeded:
            if not any(entries_of(p) for p in plans):
                raise
            break  # keep the grasps of the prototypes planned so far
        tried.append(_tried(plans[-1]))
        if _enough(plans, options.grasps):
            break
    return _with_portfolio(merge(plans, options.grasps), tried, start)


def _enough(plans: list[Plan], want: int) -> bool:
    """Whether the plans so far hold the validated grasps wanted."""
    if want == 1:
        return bool(plans) and plans[-1].ok
    return sum(len(entries_of(p)) for p in plans) >= want


@dataclasses.dataclass
class _Ranked:
    """A library prototype in the ranking (mutable while the plans are made)."""

    path: Any
    prototype: Any
    friction: Any
    rank: Any
    used: bool = False
    why: str = ""

    def entry(self) -> RankEntry:
        r = self.rank
        return RankEntry(r.name, r.bound, r.prototype_quality, r.search_s, self.used, self.why)


def _rank_library(mesh_path: Any, options: PlanOptions, loader: MeshLoader) -> list[_Ranked]:
    """Every library hand prototype, best GGP bound first (bad input raises first)."""
    from planner.selection import library, rank_prototypes

    files = library()
    protos = [p for _, p in files]
    mesh = loader.load(mesh_path, options.scale)
    check_size(mesh)
    chosen = parse_task(options.task)
    if chosen is not None:
        protos = [dataclasses.replace(p, task=chosen) for p in protos]
    frictions = [search_friction(p.friction, options.friction) for p in protos]
    ranked = rank_prototypes(mesh, protos, constants.RANK_COVERING_DEG, frictions)
    by_name = {
        p.name: (path, p, fr) for (path, _), p, fr in zip(files, protos, frictions, strict=True)
    }
    return [_Ranked(*by_name[r.name], r) for r in ranked]


def _plan_ranked(
    mesh_path: Any,
    r: _Ranked,
    progress: Progress | None,
    options: PlanOptions,
    loader: MeshLoader,
) -> Plan:
    """Plan with one ranked prototype, link-wise from the ranking's orientations."""  # fmt: skip
    from planner.selection import synthesis_of

    ready = synthesis_of(loader.load(mesh_path, options.scale), r.prototype, r.friction, r.rank)
    return run_pipeline(mesh_path, str(r.path), options, synthesis=ready, linkwise=True,
                        progress=progress, loader=loader).plan  # fmt: skip


def _why_skipped(r: _Ranked, enough: bool, tried: int) -> str:
    """Why a ranked prototype is not planned with ("" : it is)."""
    if not r.rank.bound > 0:
        return (f"not planned: best bound {r.rank.bound:.4f} <= 0, no region at any "
                "threshold t > 0")  # fmt: skip
    if enough:
        return "not planned: a better-ranked prototype gave a validated grasp"
    if tried >= constants.MAX_PLANNED:
        return f"not planned: only the {constants.MAX_PLANNED} best-ranked are planned with"
    return ""


def _plan_by_the_bound(
    mesh_path: Any, progress: Progress | None, options: PlanOptions, loader: MeshLoader
) -> Plan:
    """``--prototype library``: rank the library by the bound, plan best first."""
    start = time.perf_counter()
    if progress is not None:
        progress("rank", 0.0)
    ranking = _rank_library(mesh_path, options, loader)
    rank_s = time.perf_counter() - start
    tried: list[PortfolioEntry] = []
    plans: list[Plan] = []
    plan: Plan | None = None
    for r in ranking:
        r.why = _why_skipped(r, _enough(plans, options.grasps), len(tried))
        if r.why:
            continue
        if progress is not None:
            progress(f"[{r.rank.name}]", time.perf_counter() - start)
        result = _plan_ranked(mesh_path, r, progress, options, loader)
        plans.append(result)
        tried.append(_tried(result))
        r.used = True
        r.why = (
            "planned: validated grasp"
            if result.ok
            else "planned: no validated grasp (" + "; ".join(result.reasons)[:300] + ")"
        )
        if plan is None or result.ok:
            plan = result
    if options.grasps > 1 and plans:
        plan = merge(plans, options.grasps)
    keep = plan is None
    if plan is None:  # no prototype has a bound > 0: the best-ranked one's reasons
        plan = run_pipeline(mesh_path, str(ranking[0].path), options, linkwise=True,
                            progress=progress, loader=loader).plan  # fmt: skip
        listed = ", ".join(f"{r.rank.name} {r.rank.bound:.4f}" for r in ranking)
        plan = dataclasses.replace(plan, reasons=(
            f"no library prototype has a positive bound on this object: {listed}",
            *plan.reasons))  # fmt: skip
    selection = Selection(
        method="best GGP bound over orientations on a shared coarse grid (eq. 6)",
        covering_deg=constants.RANK_COVERING_DEG,
        ranking=tuple(r.entry() for r in ranking),
        chosen=plan.prototype,
        timings_s={"rank": rank_s},
    )
    return _with_portfolio(plan, tried, start, selection=selection,
                           timings={"rank": rank_s}, keep_reasons=keep)  # fmt: skip


def plan_with_prototype(
    mesh_path: str | os.PathLike[str],
    *,
    prototype: str,
    out: str | os.PathLike[str] | None = None,
    progress: Progress | None = None,
    synthesis: Any = None,
    linkwise: bool = False,
    **options: Any,
) -> dict[str, Any]:
    """One prototype's plan as its JSON object (:func:`run_pipeline`, no time budget of
    its own), written to ``out`` if given. ``options`` are :class:`PlanOptions`'."""
    check_out(out)
    result = run_pipeline(mesh_path, prototype, PlanOptions(**options), synthesis=synthesis,
                          linkwise=linkwise, progress=progress)  # fmt: skip
    from planner.pipeline.check import checked

    plan = checked(result.plan.to_json())
    if out is not None:
        write_json_atomic(plan, out)
    return plan
