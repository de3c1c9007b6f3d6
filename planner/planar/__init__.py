"""Planar grasp synthesis: the paper's 2-D results (Pollard, Figs. 2-5 and section 10).

Modules follow the paper's concepts:

- :mod:`~planner.planar.polygon`: polygon files, validation, centre of mass, ``lam``;
- :mod:`~planner.planar.grasp_prototype`: the prototype polygon and its grasp (sec. 4);
- :mod:`~planner.planar.boundary`: the object boundary curve (sec. 9);
- :mod:`~planner.planar.regions`: contact constraint sets and independent contact
  regions, exact (secs. 7-8);
- :mod:`~planner.planar.connected`: regions joined along the curve across convex vertices;
- :mod:`~planner.planar.orientation_search`: the objective over orientations, grid and
  certified branch and bound;
- :mod:`~planner.planar.synthesis`: runtime synthesis over all orientations (sec. 10);
- :mod:`~planner.planar.baseline`: the direct-search baseline;
- :mod:`~planner.planar.plots`, :mod:`~planner.planar.figures`: the figures
  (``grasp figures``).
"""

from planner.planar.baseline import BaselineResult, direct_search
from planner.planar.boundary import BoundaryCurve, boundary_curve
from planner.planar.grasp_prototype import PlanarPrototype, load_prototype, make_prototype
from planner.planar.polygon import Polygon, load_polygon, make_polygon
from planner.planar.regions import ContactRegion, constraint_set, contact_regions
from planner.planar.synthesis import PlanarGrasp, synthesize

__all__ = [
    "BaselineResult",
    "BoundaryCurve",
    "ContactRegion",
    "PlanarGrasp",
    "PlanarPrototype",
    "Polygon",
    "boundary_curve",
    "constraint_set",
    "contact_regions",
    "direct_search",
    "load_polygon",
    "load_prototype",
    "make_polygon",
    "make_prototype",
    "synthesize",
]
