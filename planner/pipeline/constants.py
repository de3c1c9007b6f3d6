"""The planner's defaults, in one place (``grasp plan``, the viewer, ``grasp batch``).

Every entry point plans through :func:`planner.pipeline.make_plan` with these, so the
viewer's plan of a mesh is ``grasp plan``'s. Read them as ``constants.NAME`` at call
time (tests and benchmarks may patch them here).
"""

from __future__ import annotations

AUTO = "auto"
#: The fingertip prototypes ``--prototype auto`` tries, in order, until one gives a
#: guaranteed grasp (validated, realized GGP bound > 0): precision3 (a box's faces),
#: then side40f and side50f (three fingertips on the side of a 4 and a 5 cm cylinder:
#: handles, bottles, cans, fuselages, where precision3's bound is below 0).
AUTO_PROTOTYPES: tuple[str, ...] = ("precision3", "side40f", "side50f")
#: Tried after ``AUTO_PROTOTYPES`` only while none of them gave a validated grasp:
#: power7f (palm and six link contacts, friction) wraps what the fingertips cannot hold.
AUTO_FALLBACK: tuple[str, ...] = ("power7f",)
#: The prototypes ``--prototype auto --grasps N`` (N > 1) plans with, in order, until N
#: validated grasps hold: the fingertip prototypes first (a search of seconds), power7f
#: (12,474 GGP facets: the longest search) last.
GRASPS_PROTOTYPES: tuple[str, ...] = (
    "precision3", "side40f", "side50f", "tripod3f", "pinch2f", "power7f",
)  # fmt: skip
#: ``grasp plan``'s prototype when none is given.
DEFAULT_PROTOTYPE = AUTO
LIBRARY = "library"
"""``--prototype library``: rank every hand prototype of the library by its best GGP
bound on the target and place the hand link-wise inside the regions
(:mod:`planner.hand.placement.linkwise`), best-ranked first: the guarantee holds on the output
(``realized.lower_bound >= placement.threshold > 0``)."""
#: Covering radius [deg] of the shared coarse grid on which ``--prototype library`` ranks
#: every library prototype by its best GGP bound over orientations (no branch and
#: bound, a short refinement of the best cells: the cheap evaluation of the paper).
RANK_COVERING_DEG = 30.0
#: Prototypes, best ranked first, that ``--prototype library`` plans with at most.
MAX_PLANNED = 3
#: Whether a fingertip prototype's plan first places each fingertip inside its region
#: at one threshold t > 0 (planner.hand.placement.tips), the approach placement only
#: when that finds no validated pose.
TIPS_FIRST = True
#: Region thresholds as fractions of the orientation's bound (planner.hand.placement.linkwise):
#: every orientation at t = 0.5 bound first, then every one at t = 0.2 bound (each
#: pose is checked against its pass's one threshold, always > 0).
REGION_FRACTIONS = (0.5, 0.2)
#: Covering radius [deg] of the plan's orientation grid. The top-k cells are refined
#: continuously after the grid, and the placement tries each of them, so a coarse grid
#: costs little: at 20 degrees every test object gets a validated grasp
#: (docs/results.md); 10 degrees took 1.5-2x the search time on the toy plane.
DEFAULT_COVERING_DEG = 20.0
#: A mesh with fewer faces gets about this many face candidates in the plan's search
#: (sub-triangle centroids; planner.synthesis.face_spacing_for), about what a mesh of
#: a few thousand faces has, so that a low-poly CAD export is searched as finely as a
#: scan. The bound is the min over the contacts of each one's best candidate, and a
#: few millimetres matter: on a 12-triangle 8 x 5 x 3 cm box precision3's best bound
#: goes from -0.009 to +0.104 (80 -> 560 candidates); on a 278-face hammer-like
#: cylinder (4 cm, with a head) side40f's from -0.107 (400) to +0.058 (2000: its
#: Q_proto); on objects/ (plan_all) the search bounds of the box-like objects move by
#: -0.005 to +0.019, their realized bounds by -0.002 to +0.045, and the bottle's
#: fingertips land inside their regions, for a few seconds more.
#: Meshes of this many faces or more keep one candidate per face.
MIN_FACE_SAMPLES = 2000
#: Distinct orientations the search hands to the placement.
DEFAULT_TOP_K = 5
#: A whole-hand prototype planned by itself (``--prototype NAME``, a palm contact) is
#: placed link-wise inside the regions first (realized bound >= t > 0), then by
#: approach-and-close if that finds nothing.
WHOLE_HAND_FIRST = True
#: Its search hands this many orientations to the placement (toy plane, handle36f: the
#: one the hand reaches is the 7th of 8, bounds 0.029-0.053).
WHOLE_HAND_TOP_K = 8
#: CPU seconds the link-wise placement of such a plan may take before the fallback
#: (toy plane, handle36f: about 12 s to the 7th orientation). CPU, not a share of the
#: wall-clock budget left: that would make the same input give another plan.
WHOLE_HAND_CPU_S = 120.0
#: ... and at most this many palm poses tried: a count, so that the same input gives
#: the same plan on a loaded machine (a CPU cap that binds does not).
WHOLE_HAND_TRIES = 40
DENSITY = 500.0
"""Object density [kg/m^3] for the plan's mass and the squeeze test."""
DEFAULT_EDGES = 8
"""Friction cone edges when ``--friction`` is given to a frictionless prototype."""
REQUIRE_CHOICES = ("frictional", "frictionless", "both")
#: The squeeze mode(s) a validated grasp must pass by default.
DEFAULT_REQUIRE = "frictional"
SQUEEZE_KEYS = {"frictionless": "frictionless", "frictional": "friction"}
"""Squeeze mode -> key in the plan's ``squeeze`` object (design section 8)."""
#: The stages of one prototype's plan, in order (the plan's ``timings_s`` keys).
STAGES = ("load", "search", "placement", "squeeze")
