"""Batches that survive their workers: native crashes, hangs, SIGKILL of the driver,
concurrent batches on one library, errored objects and ``--retry-failed``.

The planner is ``tests/helpers/batch_planner.py`` (through the batch's planner spec):
fast and deterministic, it crashes with SIGSEGV or hangs for chosen file names and
refuses open meshes, so each test knows which object must fail and why.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import trimesh

from planner.library import GraspLibrary, LibraryError, run_batch
from planner.plan import DEFAULT_PROTOTYPE

HELPERS = Path(__file__).resolve().parent / "helpers"
PLANNER = "batch_planner:plan"
SEGV = "worker died: signal SIGSEGV"


def _box(extents: tuple[float, float, float]) -> trimesh.Trimesh:
    return trimesh.creation.box(extents=extents)


def _spheres(radii: list[float], gap: float) -> trimesh.Trimesh:
    """Disjoint icospheres in a row, ``gap`` [m] apart: one multi-part mesh."""
    parts, x = [], 0.0
    for r in radii:
        s = trimesh.creation.icosphere(subdivisions=2, radius=r)
        s.apply_translation([x + r, 0.0, 0.0])
        parts.append(s)
        x += 2 * r + gap
    return trimesh.util.concatenate(parts)


def _open_box(extents: tuple[float, float, float], drop: int) -> trimesh.Trimesh:
    """A box with face ``drop`` deleted (a hole: not watertight)."""
    m = _box(extents)
    keep = np.ones(len(m.faces), dtype=bool)
    keep[drop] = False
    m.update_faces(keep)
    return m


def _dataset(folder: Path) -> dict[str, str]:
    """12 meshes: file name -> what must happen ("ok", "open", "segv")."""
    folder.mkdir(parents=True, exist_ok=True)
    meshes: dict[str, tuple[trimesh.Trimesh, str]] = {}
    for i in range(4):
        meshes[f"box_{i}.stl"] = (_box((0.03 + 0.01 * i, 0.04, 0.05)), "ok")
    meshes["sphere.stl"] = (trimesh.creation.icosphere(subdivisions=2, radius=0.03), "ok")
    meshes["cylinder.stl"] = (trimesh.creation.cylinder(radius=0.02, height=0.08), "ok")
    for k, radii in enumerate(([0.01, 0.015], [0.01, 0.015, 0.02], [0.012] * 4)):
        meshes[f"multi_{k}.stl"] = (_spheres(radii, 0.025), "ok")
    meshes["open_0.stl"] = (_open_box((0.04, 0.05, 0.06), 0), "open")
    meshes["open_1.stl"] = (_open_box((0.05, 0.05, 0.07), 5), "open")
    meshes["segv_box.stl"] = (_box((0.045, 0.05, 0.055)), "segv")
    for name, (mesh, _) in meshes.items():
        mesh.export(folder / name)
    return {name: kind for name, (_, kind) in meshes.items()}


def _env(log: Path, sleep: float, lenient: bool = False) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(HELPERS), env.get("PYTHONPATH", "")])
    env["BATCH_PLANNER_LOG"] = str(log)
    env["BATCH_PLANNER_SLEEP"] = str(sleep)
    env["BATCH_PLANNER_LENIENT"] = "1" if lenient else "0"
    return env


def _cmd(folder: Path, lib: Path, *extra: str) -> list[str]:
    return [
        sys.executable, "-m", "planner.cli", "batch", str(folder), "--library", str(lib),
        "--planner", PLANNER, *extra,
    ]  # fmt: skip


def _calls(log: Path) -> list[str]:
    return [line.split()[0] for line in log.read_text().splitlines()] if log.exists() else []


@pytest.fixture
def helpers_importable(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.syspath_prepend(str(HELPERS))


def test_a_worker_killed_by_sigsegv_is_recorded_and_the_others_are_planned(
    tmp_path, monkeypatch, helpers_importable
) -> None:
    folder = tmp_path / "m"
    kinds = _dataset(folder)
    _box((0.04, 0.04, 0.04)).export(folder / "child_box.stl")
    chosen = sorted(n for n in kinds if kinds[n] == "ok")[:4] + ["child_box.stl", "segv_box.stl"]
    monkeypatch.setenv("BATCH_PLANNER_LOG", str(tmp_path / "log"))
    summary = run_batch(
        [str(folder / n) for n in chosen], tmp_path / "lib.sqlite", workers=2, planner=PLANNER
    )
    assert summary.planned == 6 and summary.by_status == {"ok": 5, "error": 1}
    assert summary.failed == ((str(folder / "segv_box.stl"), DEFAULT_PROTOTYPE, SEGV),)
    with GraspLibrary(tmp_path / "lib.sqlite", "read") as lib:
        rows = lib.plans()
        assert sorted(Path(r.object_path).name for r in rows) == sorted(chosen)
        (err,) = lib.plans(status="error")
        assert lib.plan(err.object_hash)["reasons"] == [SEGV]
        (child,) = [r for r in rows if r.object_path.endswith("child_box.stl")]
        assert lib.plan(child.object_hash)["child_exitcode"] == 0  # workers may fork
    assert Counter(_calls(tmp_path / "log")) == Counter(chosen)  # each planned once


def test_a_hung_worker_is_killed_at_its_time_limit(
    tmp_path, monkeypatch, helpers_importable
) -> None:
    folder = tmp_path / "m"
    folder.mkdir()
    _box((0.04, 0.05, 0.06)).export(folder / "hang.stl")
    _box((0.05, 0.05, 0.06)).export(folder / "fine.stl")
    summary = run_batch(
        [str(folder / "hang.stl"), str(folder / "fine.stl")], tmp_path / "lib.sqlite",
        workers=1, planner=PLANNER, time_limit_s=3.0,
    )  # fmt: skip
    assert summary.by_status == {"error": 1, "ok": 1}
    ((path, _, reason),) = summary.failed
    assert path.endswith("hang.stl") and reason == "timed out after 3 s (worker killed)"


def test_errors_are_kept_until_retry_failed_replans_them_once(
    tmp_path, monkeypatch, helpers_importable
) -> None:
    folder = tmp_path / "m"
    kinds = _dataset(folder)
    meshes = [str(folder / n) for n in ("box_0.stl", "open_0.stl", "segv_box.stl")]
    lib = tmp_path / "lib.sqlite"
    log = tmp_path / "log"
    monkeypatch.setenv("BATCH_PLANNER_LOG", str(log))
    first = run_batch(meshes, lib, planner=PLANNER)
    assert first.by_status == {"ok": 1, "error": 2} and kinds["open_0.stl"] == "open"
    again = run_batch(meshes, lib, planner=PLANNER)  # errors are stored results: skipped
    assert again.planned == 0 and again.skipped == 3 and len(again.failed) == 2
    monkeypatch.setenv("BATCH_PLANNER_LENIENT", "1")
    retry = run_batch(meshes, lib, planner=PLANNER, retry_failed=True)
    assert retry.planned == 2 and retry.skipped == 1 and retry.by_status == {"ok": 2}
    assert retry.failed == ()
    with GraspLibrary(lib, "read") as g:
        rows = g.plans()
    assert len(rows) == 3 and {r.status for r in rows} == {"ok"}
    assert Counter(_calls(log)) == Counter({"box_0.stl": 1, "open_0.stl": 2, "segv_box.stl": 2})


def test_claims_of_dead_or_expired_owners_are_taken_over(tmp_path) -> None:
    from planner.library.claims import Claims, Owner

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    here = socket.gethostname()
    with GraspLibrary(tmp_path / "lib.sqlite") as lib:
        alive = Claims(lib, Owner("live", here, os.getpid()), 600.0, None)
        gone = Claims(lib, Owner("gone", here, dead.pid), 600.0, None)
        remote = Claims(lib, Owner("far", "another-host", 1), 600.0, None)
        assert gone.claim("a", "p") == "claimed"
        assert alive.claim("a", "p") == "claimed"  # its owner is dead: stale
        assert remote.claim("a", "p") == "busy" and gone.claim("a", "p") == "busy"
        assert remote.claim("b", "p") == "claimed"
        assert alive.claim("b", "p") == "busy"  # another host's claim, not expired
        with lib.transaction() as conn:
            conn.execute("UPDATE claims SET expires_unix = ? WHERE run_id = 'far'", (1.0,))
        assert alive.claim("b", "p") == "claimed"  # expired
        lib.add_plan("b", "b.stl", "p", {"status": "ok"}, run_id="live")
        assert remote.claim("b", "p") == "done"
        alive.release_all()
        assert lib._conn.execute("SELECT COUNT(*) FROM claims").fetchone()[0] == 0


def test_two_concurrent_batches_plan_each_object_once(tmp_path) -> None:
    folder = tmp_path / "m"
    kinds = _dataset(folder)
    lib, log = tmp_path / "lib.sqlite", tmp_path / "log"
    env = _env(log, 0.15, lenient=True)
    cmd = _cmd(folder, lib, "--workers", "1")
    procs = [subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, text=True) for _ in "ab"]
    outs = [p.communicate(timeout=120)[0] for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    assert Counter(_calls(log)) == Counter(list(kinds))  # every object planned exactly once
    planned = [int(o.split("planned ")[1].split(",")[0]) for o in outs]
    assert sum(planned) == len(kinds) and min(planned) > 0, outs  # both did some
    with GraspLibrary(lib, "read") as g:
        assert sorted(Path(r.object_path).name for r in g.plans()) == sorted(kinds)
        assert g._conn.execute("SELECT COUNT(*) FROM claims").fetchone()[0] == 0


def _stored(lib: Path) -> list[str]:
    try:
        with GraspLibrary(lib, "read") as g:
            return [r.object_path for r in g.plans()]
    except LibraryError:  # not created yet
        return []


def test_a_killed_batch_of_multipart_and_open_meshes_reruns_to_each_object_once(
    tmp_path,
) -> None:
    """Must-show: 12 meshes (boxes, a sphere, a cylinder, three multi-part sets of
    disjoint spheres, two open boxes, one that crashes its worker), SIGKILLed half-way
    and rerun: every object stored exactly once, the failures with their reasons, exit
    1 while some object has an error; after --retry-failed fixes them, exit 0."""
    folder = tmp_path / "m"
    kinds = _dataset(folder)
    lib, log = tmp_path / "lib.sqlite", tmp_path / "log"
    cmd = _cmd(folder, lib, "--workers", "2")
    env = _env(log, 0.25)
    proc = subprocess.Popen(cmd, env=env, start_new_session=True, stderr=subprocess.DEVNULL)
    deadline = time.time() + 90
    while time.time() < deadline and len(_stored(lib)) < 4:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    before = _stored(lib)
    assert 4 <= len(before) < len(kinds), "the batch was killed half-way"
    calls_before = len(_calls(log))

    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 1, done.stdout + done.stderr  # open and crashed objects
    assert "Traceback" not in done.stderr
    assert f"skipped {len(before)}" in done.stdout
    with GraspLibrary(lib, "read") as g:
        rows = g.plans()
        assert Counter(Path(r.object_path).name for r in rows) == Counter(list(kinds))  # once each
        assert len({r.object_hash for r in rows}) == len(kinds)
        reasons = {Path(r.object_path).name: g.plan(r.object_hash)["reasons"] for r in rows}
        status = {Path(r.object_path).name: r.status for r in rows}
    for name, kind in kinds.items():
        assert status[name] == ("ok" if kind == "ok" else "error"), name
    assert reasons["segv_box.stl"] == [SEGV]
    assert reasons["open_0.stl"][0].startswith("ValueError: mesh is open")
    for name in ("segv_box.stl", "open_0.stl", "open_1.stl"):
        assert f"{folder / name} [{DEFAULT_PROTOTYPE}]" in done.stdout  # listed
    rerun_calls = _calls(log)[calls_before:]
    assert not {Path(p).name for p in before} & set(rerun_calls)  # stored: not replanned
    assert len(rerun_calls) == len(kinds) - len(before)

    lenient = _env(log, 0.0, lenient=True)
    fixed = subprocess.run(
        [*cmd, "--retry-failed"], env=lenient, capture_output=True, text=True, timeout=120,
        check=False,
    )  # fmt: skip
    assert fixed.returncode == 0, fixed.stdout + fixed.stderr
    assert "planned 3, skipped 9" in fixed.stdout
    with GraspLibrary(lib, "read") as g:
        rows = g.plans()
    assert Counter(Path(r.object_path).name for r in rows) == Counter(list(kinds))
    assert {r.status for r in rows} == {"ok"}


def test_a_library_being_created_by_another_batch_is_a_new_library(tmp_path) -> None:
    """Two batches started together: one has created the SQLite file (non-empty, no
    tables yet) when the other checks its prototypes; that is a new library with nothing
    stored, not "an empty database" (the concurrent-batch test failed so under load)."""
    import sqlite3

    from planner.library.batch import _check_prototypes
    from planner.library.schema import EmptyLibraryError
    from planner.library.store import GraspLibrary

    lib = tmp_path / "lib.sqlite"
    conn = sqlite3.connect(lib)
    conn.execute("PRAGMA journal_mode=WAL")
    conn.execute("CREATE TABLE t (x)")
    conn.execute("DROP TABLE t")
    conn.commit()
    conn.close()
    assert lib.stat().st_size > 0
    with pytest.raises(EmptyLibraryError):  # reading it as a library is still refused
        GraspLibrary(lib, "read")
    chosen = _check_prototypes(["auto", "precision3"], lib)
    assert chosen["auto"] is None and chosen["precision3"].name == "precision3"
