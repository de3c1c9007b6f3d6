"""The grasp library (SQLite) and batch planning (worker processes or Ray).

- :mod:`.schema`: tables and versioned migrations.
- :mod:`.store`: :class:`GraspLibrary`: generalized prototypes and plans.
- :mod:`.claims`: how concurrent batches on one library share the work.
- :mod:`.workers`: crash-proof local workers (a worker's death costs one object).
- :mod:`.batch`: :func:`run_batch`, resumable, one failure never stops it.
- :mod:`.cli`: ``grasp library list | show | add | export``.
"""

from planner.library.batch import BatchSummary, find_meshes, run_batch
from planner.library.schema import SCHEMA_VERSION, LibraryError
from planner.library.store import GraspLibrary, PlanRecord, PrototypeRecord, file_hash

__all__ = [
    "SCHEMA_VERSION",
    "BatchSummary",
    "GraspLibrary",
    "LibraryError",
    "PlanRecord",
    "PrototypeRecord",
    "file_hash",
    "find_meshes",
    "run_batch",
]
