"""Orientation search over SO(3) (paper section 10 step 3, section 11; design section 6).

The package, stage by stage:

- :mod:`~planner.search.evaluator`: the dense evaluator (every facet of every
  candidate, one float32 product per batch of orientations);
- :mod:`~planner.search.screen`: the friction screen (the same values without the
  dense product, for friction cones);
- :mod:`~planner.search.levels`: grid levels and the :class:`LevelEvaluator`
  protocol; the dense levels;
- :mod:`~planner.search.screened`: the screened levels;
- :mod:`~planner.search.bnb`: branch and bound and what it certifies;
- :mod:`~planner.search.refine`: the pool of distinct orientations and its refinement;
- :mod:`~planner.search.results`: what the search returns;
- :mod:`~planner.search.driver`: :func:`search_orientations`.
"""

from planner.search.bnb import BranchAndBound, branch_and_bound
from planner.search.driver import search_orientations
from planner.search.evaluator import BATCH_ENTRIES, SCREEN_MARGIN, OrientationEvaluator, Scores
from planner.search.levels import DenseLevels, Level, LevelEvaluator
from planner.search.results import (
    Certificate,
    OrientationCandidate,
    SearchResult,
    candidate_at,
    contact_values64,
)
from planner.search.screen import FrictionScreen
from planner.search.screened import ScreenedLevels

#: The old private names, still imported by the hand stage's tests.
_candidate = candidate_at

__all__ = [
    "BATCH_ENTRIES",
    "SCREEN_MARGIN",
    "BranchAndBound",
    "Certificate",
    "DenseLevels",
    "FrictionScreen",
    "Level",
    "LevelEvaluator",
    "OrientationCandidate",
    "OrientationEvaluator",
    "Scores",
    "ScreenedLevels",
    "SearchResult",
    "branch_and_bound",
    "candidate_at",
    "contact_values64",
    "search_orientations",
]
