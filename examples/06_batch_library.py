"""06: plan a folder of meshes into a grasp library, then read it back.

Runs ``grasp batch`` on two bundled objects into a new SQLite library in a temporary
folder (one worker process; a rerun would skip what is stored), then lists the stored
plans with their status and quality, as ``grasp library list`` does.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

from planner.library.batch import run_batch
from planner.library.store import GraspLibrary

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    folder = Path(tempfile.mkdtemp(prefix="batch-"))
    meshes = []
    for name in ("box.stl", "precision_box.stl"):
        source = ROOT / "objects" / name
        if not source.exists():
            source = ROOT / "planner" / "data" / "prototypes" / name
        meshes.append(str(shutil.copy(source, folder / name)))
    summary = run_batch(meshes, folder / "lib.sqlite", workers=1)
    print(f"batch: {summary.planned} planned, {summary.skipped} skipped -> {folder / 'lib.sqlite'}")
    with GraspLibrary(folder / "lib.sqlite", mode="read") as lib:
        for plan in lib.plans():
            print(f"{Path(plan.object_path).name}: {plan.status}, Q {plan.quality}")


if __name__ == "__main__":
    main()
