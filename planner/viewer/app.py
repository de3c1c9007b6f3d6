"""The viewer application: a viser server, its GUI and the background jobs.

:class:`ViewerApp` shows one object (mesh, plan file or planar polygon). The Plan
button runs the planner in a background thread (progress in the GUI, the page keeps
answering); Squeeze runs the squeeze validation in another and plays it back. GUI
callbacks only read and draw; the heavy work never runs on viser's event loop.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from planner.grasp_prototype import GraspPrototype, available_prototypes, load_prototype
from planner.mesh import ObjectMesh
from planner.pipeline.constants import DEFAULT_COVERING_DEG
from planner.viewer import scene
from planner.viewer.guard import authority
from planner.viewer.gui import Gui, GuiCallbacks, numbers_markdown
from planner.viewer.hand import HandGeoms
from planner.viewer.inset import draw_inset
from planner.viewer.playback import FRAMES_PER_SIM_SECOND, Frame, results_markdown, run_squeeze
from planner.viewer.server import bind, check_port, start_viser
from planner.viewer.session import HandPose, PlanState, Progress, RegionCache, run_plan

Planner = Callable[[ObjectMesh, GraspPrototype, Progress], PlanState]


@dataclass(frozen=True)
class ViewerOptions:
    """Options of the viewer.

    Attributes:
        host: Address (or name) of this machine to listen on (127.0.0.1 unless asked
            otherwise).
        port: TCP port, 0..65535 (0: any free port).
        prototype: Prototype name or file for 3-D objects (a hand prototype places the
            hand; a contact-only one such as ``barrel7`` stops after the contacts).
        covering_deg: Covering radius of the orientation search [deg].
        top_k: Orientations to keep.
        friction: ``(mu, edges)`` of the search, or ``None`` for the prototype's own.
        fraction: Initial region threshold as a fraction of ``Q_proto``.
        playback_speed: Simulated seconds per wall second in the squeeze playback.
        lite: No environment map and no shadows. Measured here with software WebGL
            (headless Chromium, SwiftShader): the environment map's first render
            blocked the page for 13-15 s; without it the page answers at once.
    """

    host: str = "127.0.0.1"
    port: int = 8080
    prototype: str = "precision3"
    covering_deg: float = DEFAULT_COVERING_DEG
    top_k: int = 5
    friction: tuple[float, int] | None = None
    fraction: float = 0.25
    playback_speed: float = 4.0
    lite: bool = False

    def __post_init__(self) -> None:
        check_port(self.port)


class ViewerApp:
    """Server, scene and GUI for one object.

    Args:
        mesh: The object (object frame), or ``None`` with ``planar``.
        options: See :class:`ViewerOptions`.
        planner: Replaces :func:`run_plan` (tests use a slow one).
        state: A plan to show at once (from a plan file).
        planar: Path of a planar polygon file (planar mode).
        verbose: Print viser's banner.
    """

    def __init__(
        self,
        mesh: ObjectMesh,
        options: ViewerOptions | None = None,
        *,
        planner: Planner | None = None,
        state: PlanState | None = None,
        planar: Path | None = None,
        verbose: bool = False,
    ) -> None:
        self.options = options or ViewerOptions()
        self.mesh = mesh
        self.planar = planar
        self.planar_ctx: Any = None
        self.size = scene.extent(mesh)
        self.listener = bind(self.options.host, self.options.port)
        self.server = start_viser(self.listener, verbose=verbose)
        self.planner = planner or self._default_planner
        self.state: PlanState | None = None
        self.regions_cache: RegionCache | None = None
        self.squeeze: dict[str, Any] | None = None
        self.frames: list[Frame] = []
        self.lock = threading.RLock()
        self.plan_running = threading.Event()
        self.squeeze_running = threading.Event()
        self.gui_events: list[tuple[str, float, bool]] = []  # (what, time, plan running)
        self.plan_thread: threading.Thread | None = None
        self.hand = HandGeoms()
        self.prototype = self._load_prototype(self.options.prototype)
        self.server.scene.set_up_direction("+z")
        if self.options.lite:
            self.server.scene.configure_environment_map(None)
            self.server.scene.configure_default_lights(True, cast_shadow=False)
        cam = self.server.initial_camera
        cam.position = (2.0 * self.size, -2.5 * self.size, 1.5 * self.size)
        cam.look_at = (0.0, 0.3 * self.size, 0.0)
        cam.fov = np.radians(50.0)
        cam.near = 0.01 * self.size
        self.frames_by_name = scene.add_object(self.server, mesh)
        self._add_hand()
        protos = [] if planar else available_prototypes()
        callbacks = GuiCallbacks(
            on_threshold=self.on_threshold,
            show_grasp=self.show_grasp,
            redraw_regions=self.redraw_regions,
            start_plan=self.start_plan,
            start_squeeze=self.start_squeeze,
            notes=lambda: list(self.state.notes) if self.state is not None else [],
        )
        self.gui = Gui(
            self.server,
            callbacks,
            prototype=self.options.prototype,
            fraction=self.options.fraction,
            prototypes=protos,
            planar=planar is not None,
        )
        if state is not None:
            self._show_state(state)
            self.gui.plan_done("plan loaded from a file")

    # -- set-up -----------------------------------------------------------------------

    @property
    def url(self) -> str:
        return f"http://{authority(self.server.get_host(), self.server.get_port())}"

    def _load_prototype(self, name: str) -> GraspPrototype | None:
        if self.planar is not None:
            return None
        return load_prototype(name)

    def _add_hand(self) -> None:
        self.hand_frame = self.server.scene.add_frame("/hand", show_axes=False, visible=False)
        self.hand_nodes = []
        for s in self.hand.shapes:
            self.hand_nodes.append(
                self.server.scene.add_mesh_simple(
                    f"/hand/{s.name}",
                    s.vertices,
                    s.faces,
                    color=s.rgb,
                    opacity=None if s.opacity >= 1 else s.opacity,
                )
            )
        self.set_hand(np.zeros(9), np.zeros(3), np.array([1.0, 0, 0, 0]))

    def set_hand(self, joints: np.ndarray, palm_pos: np.ndarray, palm_wxyz: np.ndarray) -> None:
        """Move the hand's geoms to a configuration (object frame)."""
        pos, wxyz = self.hand.poses(joints, palm_pos, palm_wxyz)
        with self.server.atomic():
            for node, p, q in zip(self.hand_nodes, pos, wxyz, strict=True):
                node.position = p
                node.wxyz = q

    def stop(self) -> None:
        self.server.stop()

    # -- plan -------------------------------------------------------------------------

    def _default_planner(
        self, mesh: ObjectMesh, prototype: GraspPrototype, progress: Progress
    ) -> PlanState:
        o = self.options
        return run_plan(
            mesh,
            prototype,
            progress,
            friction=o.friction,
            covering_deg=o.covering_deg,
            top_k=o.top_k,
        )

    def start_plan(self) -> bool:
        """Start a plan in a background thread (False if one is running)."""
        if self.plan_running.is_set():
            return False
        self.plan_running.set()
        self.gui.plan_started()
        self.plan_thread = threading.Thread(target=self._plan_worker, daemon=True, name="plan")
        self.plan_thread.start()
        return True

    def _plan_worker(self) -> None:
        start = time.perf_counter()
        stage: list[Any] = ["starting", 0.0]

        def progress(message: str, done: float) -> None:
            stage[:] = [message, done]
            self.gui.progress(message, done, time.perf_counter() - start)

        def tick() -> None:  # elapsed time while a stage runs (the search has no hook)
            while self.plan_running.is_set():
                time.sleep(0.5)
                if self.plan_running.is_set():
                    self.gui.progress(str(stage[0]), float(stage[1]), time.perf_counter() - start)

        threading.Thread(target=tick, daemon=True, name="plan-ticker").start()
        try:
            if self.planar is not None:
                from planner.viewer.planar import run_planar

                thickness = float(np.ptp(self.mesh.vertices[:, 2]))
                state, image, self.planar_ctx = run_planar(self.planar, progress, thickness)
                self.gui.set_plot(image)
            else:
                proto = self._load_prototype(self.gui.prototype_name())
                assert proto is not None
                self.prototype = proto
                self.regions_cache = None
                state = self.planner(self.mesh, proto, progress)
            self._show_state(state)
            self.gui.plan_done(f"done in {time.perf_counter() - start:.1f} s")
        except Exception as exc:  # shown in the GUI; the server keeps running
            self.gui.plan_done(f"plan failed: {type(exc).__name__}: {exc}")
        finally:
            self.plan_running.clear()

    def _show_state(self, state: PlanState) -> None:
        with self.lock:
            self.state = state
            self.squeeze = None
            g = state.grasps[0] if state.grasps else None
            if g is not None and np.isfinite(state.prototype_quality) and g.lower_bound > 0:
                frac = min(self.options.fraction, 0.8 * g.lower_bound / state.prototype_quality)
                self.gui.set_fraction(round(frac, 3))
            self.gui.set_orientations(state)
        self.show_grasp(0)

    # -- drawing ----------------------------------------------------------------------

    def grasp_index(self) -> int:
        return self.gui.grasp_index()

    def show_grasp(self, index: int) -> None:
        """Draw the contacts, prototype inset, hand and regions of grasp ``index``."""
        with self.lock:
            st = self.state
            if st is None or not st.grasps:
                return
            g = st.grasps[min(index, len(st.grasps) - 1)]
            scene.draw_contacts(self.server, g, self.size, wrenches=self.gui.wrenches_on())
            if self.prototype is not None:
                draw_inset(self.server, self.prototype, self.hand, g.rotation, self.size)
            hand = st.hands.get(index)
            self.hand_frame.visible = hand is not None
            if hand is not None:
                self.set_hand(hand.joints, hand.palm_pos, hand.palm_wxyz)
            self.redraw_regions()

    def redraw_regions(self) -> None:
        """Regions and heat map at the slider's threshold for the selected contact(s)."""
        with self.lock:
            st = self.state
            if st is not None and self.planar_ctx is not None:
                self._planar_regions(st)
                return
            if st is None or not st.grasps or self.prototype is None:
                self.gui.set_numbers(numbers_markdown(st, None, self.gui.fraction(), self.squeeze))
                return
            if self.regions_cache is None:
                self.regions_cache = RegionCache(self.mesh, self.prototype, st.friction)
            g = st.grasps[min(self.grasp_index(), len(st.grasps) - 1)]
            frac = self.gui.fraction()
            regs = self.regions_cache.regions(g.rotation, frac)
            c = len(regs.regions)
            sel = self.gui.contact_index()
            show = list(range(c)) if sel is None else [sel]
            scene.draw_regions(self.server, self.mesh, regs.regions, show, c)
            heat = None
            if sel is not None and self.gui.heatmap_on():
                heat = regs.regions[sel].face_quality / st.prototype_quality
            scene.set_heatmap(self.server, self.mesh, heat, 1.0)
            self.gui.set_numbers(numbers_markdown(st, regs, frac, self.squeeze, self.grasp_index()))

    def _planar_regions(self, st: PlanState) -> None:
        from planner.viewer.planar import region_quads

        frac = self.gui.fraction()
        quads = region_quads(self.planar_ctx, frac)
        c = st.grasps[0].points.shape[0]
        sel = self.gui.contact_index()
        scene.draw_region_meshes(self.server, quads, list(range(c)) if sel is None else [sel], c)
        self.gui.set_numbers(numbers_markdown(st, None, frac, self.squeeze))

    def on_threshold(self, from_browser: bool) -> None:
        self.gui_events.append(("threshold", time.time(), self.plan_running.is_set()))
        if from_browser or not self.plan_running.is_set():
            self.redraw_regions()

    # -- squeeze ----------------------------------------------------------------------

    def start_squeeze(self) -> str:
        """Start the squeeze validation and playback; a message says what happens."""
        st = self.state
        hand = None if st is None else st.hands.get(self.grasp_index())
        if hand is None:
            return "no hand pose for this orientation: plan first (hand placement needed)"
        if self.squeeze_running.is_set():
            return "a squeeze is already running"
        self.squeeze_running.set()
        mode = self.gui.squeeze_mode()
        threading.Thread(target=self._squeeze_and_play, args=(hand, mode), daemon=True).start()
        return f"squeezing ({mode}) ..."

    def _squeeze_and_play(self, hand: HandPose, mode: str) -> None:
        """Squeeze in ``mode``, show the results, play the frames, restore the grasp pose
        (the body of the squeeze thread)."""
        try:
            result, frames = run_squeeze(self.mesh, hand, mode)
            self.squeeze, self.frames = result, frames
            self.gui.set_squeeze(results_markdown(result))
            self.play(frames, hand)
            self.set_object_pose(np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))
            self.set_hand(hand.joints, hand.palm_pos, hand.palm_wxyz)
            self.redraw_regions()
        except Exception as exc:  # shown in the GUI; the server keeps running
            self.gui.set_squeeze(f"squeeze failed: {type(exc).__name__}: {exc}")
        finally:
            self.squeeze_running.clear()

    def play(self, frames: list[Frame], hand: HandPose) -> None:
        """Animate ``frames`` at ``options.playback_speed`` simulated seconds per second."""
        dt = 1.0 / (FRAMES_PER_SIM_SECOND * self.options.playback_speed)
        for f in frames:
            self.set_object_pose(f.object_pos, f.object_wxyz)
            self.set_hand(f.joints, hand.palm_pos, hand.palm_wxyz)
            self.gui.set_phase(f"{f.phase}  t = {f.time_s:.2f} s")
            time.sleep(dt)

    def set_object_pose(self, pos: np.ndarray, wxyz: np.ndarray) -> None:
        with self.server.atomic():
            for frame in self.frames_by_name.values():
                frame.position = pos
                frame.wxyz = wxyz
