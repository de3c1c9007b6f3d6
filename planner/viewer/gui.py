"""The viewer's controls (viser GUI) and the numbers panel.

Folders: **Plan** (prototype, Plan button, progress, status), **View** (orientation
of the top-k, contact selector, region threshold as a fraction of ``Q_proto``, heat
map), **Numbers** (``Q_proto``, bound, Q, realized Q, region areas, times),
**Squeeze** (contact model, Squeeze button, per-direction results, playback phase)
and, for planar objects, **Constraint sets** (the unrolled plot as an image).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser

from planner.regions import ContactRegions
from planner.viewer.session import PlanState

ALL = "all contacts"


@dataclass(frozen=True)
class GuiCallbacks:
    """What the controls ask of the app (the GUI knows nothing else of it).

    Attributes:
        on_threshold: ``(from_browser)``: the threshold slider moved.
        show_grasp: ``(index)``: show orientation ``index`` (also on the wrench toggle).
        redraw_regions: The contact selection or the heat-map toggle changed.
        start_plan: Start a plan in the background; False if one is running.
        start_squeeze: Start the squeeze and its playback; returns a status message.
        notes: The loaded plan's notes (shown under the status), or an empty list.
    """

    on_threshold: Callable[[bool], None]
    show_grasp: Callable[[int], None]
    redraw_regions: Callable[[], None]
    start_plan: Callable[[], bool]
    start_squeeze: Callable[[], str]
    notes: Callable[[], list[str]]


class Gui:
    """Builds the controls and routes their events to the app's callbacks."""

    def __init__(
        self,
        server: viser.ViserServer,
        callbacks: GuiCallbacks,
        *,
        prototype: str,
        fraction: float,
        prototypes: list[str],
        planar: bool,
    ) -> None:
        self.server, self.callbacks = server, callbacks
        self.default_prototype = prototype
        app = callbacks
        gui = server.gui
        with gui.add_folder("Plan"):
            self.prototype = None
            if prototypes:
                initial = prototype
                opts = prototypes if initial in prototypes else [initial, *prototypes]
                self.prototype = gui.add_dropdown("Prototype", tuple(opts), initial_value=initial)
            self.plan_button = gui.add_button("Plan")
            self.bar = gui.add_progress_bar(0.0, visible=False, animated=True)
            self.status = gui.add_markdown("Press **Plan** to run the planner.")
        with gui.add_folder("View"):
            self.orientation = gui.add_dropdown("Orientation", ("(no plan yet)",))
            self.contact = gui.add_dropdown("Contact", (ALL,))
            self.threshold = gui.add_slider("Threshold / Q_proto", 0.0, 1.0, 0.001, float(fraction))
            self.heatmap = gui.add_checkbox("Heat map (one contact)", True)
            self.wrenches = gui.add_checkbox("Wrench arrows", True)
        with gui.add_folder("Numbers"):
            self.numbers = gui.add_markdown("_no plan yet_")
        with gui.add_folder("Squeeze"):
            self.mode = gui.add_dropdown("Contact model", ("frictional", "frictionless"))
            self.squeeze_button = gui.add_button("Squeeze")
            self.squeeze_text = gui.add_markdown(
                "Plan, then **Squeeze** to validate and play it back."
            )
            self.phase = gui.add_markdown("")
        self.plot = None
        if planar:
            with gui.add_folder("Constraint sets"):
                self.plot = gui.add_image(np.full((40, 80, 3), 255, np.uint8), label="unrolled")
        self._labels: tuple[str, ...] = ()
        self.plan_button.on_click(lambda _: self._plan())
        self.threshold.on_update(lambda e: app.on_threshold(e.client is not None))
        self.orientation.on_update(lambda _: app.show_grasp(self.grasp_index()))
        self.contact.on_update(lambda _: app.redraw_regions())
        self.heatmap.on_update(lambda _: app.redraw_regions())
        self.wrenches.on_update(lambda _: app.show_grasp(self.grasp_index()))
        self.squeeze_button.on_click(lambda _: self._squeeze())

    # -- reading the controls -------------------------------------------------------------

    def prototype_name(self) -> str:
        return self.default_prototype if self.prototype is None else self.prototype.value

    def fraction(self) -> float:
        return float(self.threshold.value)

    def grasp_index(self) -> int:
        value = self.orientation.value
        return self._labels.index(value) if value in self._labels else 0

    def contact_index(self) -> int | None:
        value = self.contact.value
        return None if value == ALL else int(value.split()[1])

    def heatmap_on(self) -> bool:
        return bool(self.heatmap.value)

    def wrenches_on(self) -> bool:
        return bool(self.wrenches.value)

    def squeeze_mode(self) -> str:
        return str(self.mode.value)

    # -- writing ----------------------------------------------------------------------------

    def plan_started(self) -> None:
        self.plan_button.disabled = True
        self.bar.value, self.bar.visible = 2.0, True  # type: ignore[misc]
        self.status.content = "planning ..."

    def progress(self, message: str, done: float, elapsed: float) -> None:
        self.bar.value = float(np.clip(100.0 * done, 2.0, 100.0))  # type: ignore[misc]
        self.status.content = f"planning: {message} ({elapsed:.1f} s)"

    def plan_done(self, message: str) -> None:
        self.bar.visible = False
        self.plan_button.disabled = False
        notes = self.callbacks.notes()
        self.status.content = "\n\n".join([message, *[f"- {n}" for n in notes]])

    def set_fraction(self, value: float) -> None:
        self.threshold.value = float(np.clip(value, 0.0, 1.0))  # type: ignore[misc]

    def set_orientations(self, state: PlanState) -> None:
        labels = tuple(
            f"{k + 1}: Q={g.quality:.4f} bound={g.lower_bound:.4f}"
            + (" +hand" if k in state.hands else "")
            for k, g in enumerate(state.grasps)
        )
        self._labels = labels or ("(none)",)
        self.orientation.options = self._labels
        self.orientation.value = self._labels[0]  # type: ignore[misc]
        c = state.grasps[0].points.shape[0] if state.grasps else 0
        links = state.grasps[0].links if state.grasps else ()
        opts = [ALL] + [
            f"contact {i}" + (f" ({links[i]})" if i < len(links) and links[i] else "")
            for i in range(c)
        ]
        self.contact.options = tuple(opts)
        self.contact.value = ALL  # type: ignore[misc]

    def set_numbers(self, text: str) -> None:
        self.numbers.content = text

    def set_plot(self, image: np.ndarray) -> None:
        if self.plot is not None:
            self.plot.image = image

    def set_squeeze(self, text: str) -> None:
        self.squeeze_text.content = text

    def set_phase(self, text: str) -> None:
        self.phase.content = text

    def _plan(self) -> None:
        if not self.callbacks.start_plan():
            self.status.content = "a plan is already running"

    def _squeeze(self) -> None:
        self.squeeze_text.content = self.callbacks.start_squeeze()


def numbers_markdown(
    state: PlanState | None,
    regions: ContactRegions | None,
    fraction: float,
    squeeze: dict[str, Any] | None,
    index: int = 0,
) -> str:
    """The numbers panel: Q_proto, bound, Q, realized Q, per-contact cq and region
    areas at the threshold, and the stage times."""
    if state is None or not state.grasps:
        return f"_no plan yet_ (threshold {fraction:.3f} Q_proto)"
    g = state.grasps[min(max(index, 0), len(state.grasps) - 1)]
    qp = state.prototype_quality
    realized = "-" if state.realized_quality is None else f"{state.realized_quality:.4f}"
    lines = [
        "| | |",
        "|---|---|",
        f"| Q_proto | {qp:.4f} |",
        f"| bound Q_min | {g.lower_bound:.4f} ({g.lower_bound / qp:.1%}) |",
        f"| Q of contacts | {g.quality:.4f} |",
        f"| realized Q | {realized} |",
        f"| threshold | {fraction:.3f} Q_proto = {fraction * qp:.4f} |",
    ]
    for k, v in state.timings_s.items():
        lines.append(f"| time {k} | {v:.2f} s |")
    if squeeze is not None:
        lines.append(f"| squeeze {squeeze.get('mode')} | {squeeze.get('passed')} |")
    if regions is not None:
        lines += ["", "| contact | cq_i | region [mm²] | parts |", "|---|---|---|---|"]
        for i, r in enumerate(regions.regions):
            cq = g.contact_quality[i] if i < g.contact_quality.size else np.nan
            lines.append(f"| {i} | {cq:.4f} | {1e6 * r.area:.1f} | {r.n_components} |")
    return "\n".join(lines)
