"""The grasp library (SQLite) and batch planning: transactions, migrations, kill and
resume, failures recorded, prototype selection, Ray."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from planner.exceptions import InvalidInputError
from planner.grasp_prototype import load_prototype
from planner.library import SCHEMA_VERSION, GraspLibrary, LibraryError, run_batch
from planner.library.batch import main as batch_main
from planner.library.cli import main as library_main
from planner.library.schema import MIGRATIONS
from planner.plan import DEFAULT_PROTOTYPE

ROOT = Path(__file__).resolve().parents[1]
HELPERS = Path(__file__).resolve().parent / "helpers"
FAKE = "fake_planner:plan"


def _meshes(folder: Path, n: int, bad: int = 0) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    src = (ROOT / "objects" / "box.stl").read_bytes()
    paths = []
    for i in range(n):
        p = folder / f"{'bad' if i < bad else 'obj'}_{i:02d}.stl"
        p.write_bytes(src + f"solid {i}".encode())  # distinct content hashes
        paths.append(p)
    return paths


def _env(log: Path, sleep: float) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(HELPERS), env.get("PYTHONPATH", "")])
    env["FAKE_PLANNER_LOG"] = str(log)
    env["FAKE_PLANNER_SLEEP"] = str(sleep)
    return env


def test_new_library_has_the_current_schema(tmp_path) -> None:
    with GraspLibrary(tmp_path / "lib.sqlite") as lib:
        assert lib._conn.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
        assert lib._conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def test_old_library_is_migrated_and_keeps_its_data(tmp_path) -> None:
    path = tmp_path / "v1.sqlite"
    conn = sqlite3.connect(path, isolation_level=None)
    conn.executescript(f"BEGIN;{MIGRATIONS[0]};PRAGMA user_version = 1;COMMIT;")
    conn.execute(
        "INSERT INTO plans (object_hash, object_path, prototype, status, created_utc, "
        "plan_json) VALUES ('h', 'a.stl', 'power7', 'ok', 'now', '{\"status\": \"ok\"}')"
    )
    conn.close()
    with GraspLibrary(path) as lib:
        assert lib._conn.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
        (record,) = lib.plans()
        assert record.object_hash == "h" and record.run_id is None
        assert lib.plan("h") == {"status": "ok"}


def test_newer_or_foreign_files_are_refused(tmp_path) -> None:
    path = tmp_path / "new.sqlite"
    conn = sqlite3.connect(path)
    conn.execute(f"PRAGMA user_version = {SCHEMA_VERSION + 1}")
    conn.close()
    with pytest.raises(LibraryError, match="newer"):
        GraspLibrary(path)
    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(b"this is not a database" * 100)
    with pytest.raises(LibraryError, match="not a usable"):
        GraspLibrary(junk)


def test_a_failed_write_leaves_nothing(tmp_path) -> None:
    with GraspLibrary(tmp_path / "lib.sqlite") as lib:
        with pytest.raises(RuntimeError), lib._write() as conn:
            conn.execute(
                "INSERT INTO plans (object_hash, object_path, prototype, status, "
                "created_utc, plan_json) VALUES ('h', 'a', 'p', 'ok', 'now', '{}')"
            )
            raise RuntimeError("crash in the middle of a write")
        assert lib.plans() == []


def test_a_killed_writer_never_leaves_half_a_transaction(tmp_path) -> None:
    """SIGKILL a process in the middle of a 200-row transaction: none of it lands."""
    path = tmp_path / "lib.sqlite"
    GraspLibrary(path).close()
    code = f"""
import time
from planner.library import GraspLibrary
lib = GraspLibrary({str(path)!r})
with lib._write() as conn:
    for i in range(200):
        conn.execute("INSERT INTO plans (object_hash, object_path, prototype, status, "
                     "created_utc, plan_json) VALUES (?, 'a', 'p', 'ok', 'now', '{{}}')", (str(i),))
        if i == 100:
            print("half", flush=True)
            time.sleep(60)
"""
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stdout.readline().strip() == "half"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    with GraspLibrary(path) as lib:
        assert lib.plans() == []


def test_readers_see_all_or_nothing_of_a_write(tmp_path) -> None:
    path = tmp_path / "lib.sqlite"
    seen: set[int] = set()
    stop = threading.Event()

    def reader() -> None:
        conn = sqlite3.connect(path, timeout=30)
        while not stop.is_set():
            seen.add(conn.execute("SELECT COUNT(*) FROM plans").fetchone()[0])
        conn.close()

    with GraspLibrary(path) as lib:
        t = threading.Thread(target=reader)
        t.start()
        for batch in range(3):
            with lib._write() as conn:
                for i in range(50):
                    conn.execute(
                        "INSERT INTO plans (object_hash, object_path, prototype, status, "
                        "created_utc, plan_json) VALUES (?, 'a', 'p', 'ok', 'now', '{}')",
                        (f"{batch}-{i}",),
                    )
                    time.sleep(0.001)
        time.sleep(0.05)
        stop.set()
        t.join()
    assert seen <= {0, 50, 100, 150} and 150 in seen


def test_prototypes_are_stored_once_and_come_back_equal(tmp_path) -> None:
    proto = load_prototype("barrel7")
    with GraspLibrary(tmp_path / "lib.sqlite") as lib:
        a = lib.add_prototype(proto)
        b = lib.add_prototype(proto)
        assert a == b and len(lib.prototypes()) == 1
        stored = lib.generalized("barrel7")
        fresh = proto.generalize()
        cand = np.random.default_rng(0).normal(size=(100, 6))
        np.testing.assert_array_equal(stored.contact_qualities(cand), fresh.contact_qualities(cand))
        assert lib.prototype(a.content_hash).points.tolist() == proto.points.tolist()


def test_kill_and_resume_loses_nothing_and_repeats_nothing(tmp_path) -> None:
    meshes = _meshes(tmp_path / "meshes", 10)
    lib_path = tmp_path / "lib.sqlite"
    log = tmp_path / "calls.log"
    cmd = [
        sys.executable, "-m", "planner.cli", "batch", str(tmp_path / "meshes"),
        "--library", str(lib_path), "--prototype", "barrel7", "--workers", "2",
        "--planner", FAKE,
    ]  # fmt: skip
    env = _env(log, 0.4)
    proc = subprocess.Popen(cmd, env=env, start_new_session=True, stderr=subprocess.DEVNULL)
    deadline = time.time() + 60
    stored_before: list[str] = []
    while time.time() < deadline:
        if lib_path.exists():
            try:
                with GraspLibrary(lib_path) as lib:
                    stored_before = [r.object_path for r in lib.plans()]
            except LibraryError:
                stored_before = []
            if len(stored_before) >= 3:
                break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    with GraspLibrary(lib_path) as lib:  # what the killed run had stored, exactly
        stored_before = [r.object_path for r in lib.plans()]
    assert 3 <= len(stored_before) < 10, "the batch was killed half-way"
    calls_before = log.read_text().split()
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    assert f"planned {10 - len(stored_before)}, skipped {len(stored_before)}" in done.stdout
    with GraspLibrary(lib_path) as lib:
        rows = lib.plans()
    assert sorted(r.object_path for r in rows) == sorted(str(m) for m in meshes)  # none lost
    calls_after = log.read_text().split()[len(calls_before) :]
    for path in stored_before:  # nothing stored before the kill was planned again
        assert Path(path).name not in calls_after
    assert len(calls_after) == len(meshes) - len(stored_before)


def test_one_failure_is_recorded_and_does_not_stop_the_batch(tmp_path, monkeypatch) -> None:
    meshes = _meshes(tmp_path / "m", 4, bad=1)
    monkeypatch.syspath_prepend(str(HELPERS))
    monkeypatch.setenv("FAKE_PLANNER_SLEEP", "0")
    summary = run_batch(
        [str(m) for m in meshes], tmp_path / "lib.sqlite", prototypes=["barrel7"], planner=FAKE
    )
    assert summary.planned == 4 and summary.by_status == {"error": 1, "ok": 3}
    with GraspLibrary(tmp_path / "lib.sqlite") as lib:
        (err,) = lib.plans(status="error")
        plan = lib.plan(err.object_hash)
        assert "cannot be planned" in plan["reasons"][0]


def test_batch_on_a_local_ray_instance(tmp_path) -> None:
    """The same batch through Ray (ray.init with 2 CPUs) stores the same plans."""
    meshes = [str(ROOT / "objects" / n) for n in ("box.stl", "prototype_barrel.stl")]
    local = run_batch(
        meshes, tmp_path / "a.sqlite", prototypes=["barrel7"],
        planner="planner.library.batch:plan_contacts",
    )  # fmt: skip
    on_ray = run_batch(
        meshes, tmp_path / "b.sqlite", prototypes=["barrel7"], workers=2, ray_address="local",
        planner="planner.library.batch:plan_contacts",
    )  # fmt: skip
    assert local.planned == on_ray.planned == 2
    with GraspLibrary(tmp_path / "a.sqlite") as a, GraspLibrary(tmp_path / "b.sqlite") as b:
        for r in a.plans():
            pa, pb = a.plan(r.object_hash), b.plan(r.object_hash)
            assert pa["lower_bound"] == pytest.approx(pb["lower_bound"], abs=1e-12)


def test_library_command_line(tmp_path, capsys) -> None:
    lib = str(tmp_path / "lib.sqlite")
    assert library_main(["--library", lib, "add", "barrel7"]) == 0
    assert library_main(["--library", lib, "list"]) == 0
    assert "barrel7" in capsys.readouterr().out
    assert library_main(["--library", lib, "show", "barrel7"]) == 0
    assert json.loads(capsys.readouterr().out)["name"] == "barrel7"
    assert library_main(["--library", lib, "export", "--out", str(tmp_path / "x")]) == 0
    assert (tmp_path / "x" / "prototypes" / "barrel7.json").exists()
    assert library_main(["--library", lib, "show", "nothing"]) == 2
    assert library_main(["--library", str(tmp_path), "list"]) == 2


# ----------------------------------------------- hostile or careless input (issue 16)


def _one_line_error(capsys: pytest.CaptureFixture[str], *needles: str) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for needle in needles:
        assert needle in err, err
    return err


def test_read_commands_never_create_a_library(tmp_path, capsys) -> None:
    lib = tmp_path / "new.sqlite"
    for argv in (["list"], ["show", "abc"], ["export", "--out", str(tmp_path / "x")]):
        assert library_main(["--library", str(lib), *argv]) == 2
        _one_line_error(capsys, f"no library at {lib}")
    assert sorted(os.listdir(tmp_path)) == []  # no library, no export folder


def test_bad_batch_arguments_create_no_library(tmp_path, capsys, monkeypatch) -> None:
    meshes = _meshes(tmp_path / "m", 2)
    lib = tmp_path / "w.sqlite"
    base = [str(tmp_path / "m"), "--library", str(lib)]
    assert batch_main([*base, "--prototype", "nosuch"]) == 2
    _one_line_error(capsys, "unknown prototype 'nosuch'")
    assert batch_main([*base, "--planner", "no_such_module:plan"]) == 2
    _one_line_error(capsys, "no planner 'no_such_module:plan'")
    for workers in ("0", "-1"):
        with pytest.raises(SystemExit) as exit_:
            batch_main([*base, "--workers", workers])
        assert exit_.value.code == 2
        assert "--workers: must be at least 1" in capsys.readouterr().err
    with pytest.raises(InvalidInputError, match="workers must be at least 1"):
        run_batch([str(m) for m in meshes], lib, workers=0, planner=FAKE)
    assert not lib.exists()


def test_unusable_library_files_are_refused_in_one_line(tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.syspath_prepend(str(HELPERS))
    _meshes(tmp_path / "m", 1)
    garbage = tmp_path / "garbage.sqlite"
    garbage.write_bytes(bytes(range(256)) * 40)
    foreign = tmp_path / "foreign.sqlite"
    conn = sqlite3.connect(foreign)
    conn.execute("CREATE TABLE songs (title TEXT)")
    conn.commit()
    conn.close()
    cases = {
        garbage: "not a usable grasp library: file is not a database",
        foreign: "an SQLite database but not a grasp library (its tables: songs)",
        tmp_path / "missing" / "lib.sqlite": "folder " + str(tmp_path / "missing"),
    }
    for path, needle in cases.items():
        before = path.read_bytes() if path.exists() else None
        assert batch_main([str(tmp_path / "m"), "--library", str(path), "--planner", FAKE]) == 2
        _one_line_error(capsys, needle)
        if before is None:  # the missing folder: "no library at" for a read command
            assert library_main(["--library", str(path), "list"]) == 2
            _one_line_error(capsys, "no library at")
        else:
            assert library_main(["--library", str(path), "list"]) == 2
            _one_line_error(capsys, needle)
            assert path.read_bytes() == before  # left as it was
    assert not (tmp_path / "missing").exists()


def _without_root_powers() -> None:
    """In a child run as root: drop CAP_DAC_OVERRIDE and CAP_DAC_READ_SEARCH, so file
    modes hold for it as for any user (a 0444 file is then read-only)."""
    import ctypes

    libc = ctypes.CDLL(None, use_errno=True)
    for cap in (1, 2):
        if libc.prctl(24, cap, 0, 0, 0) != 0:  # PR_CAPBSET_DROP
            raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP)")


def test_a_read_only_library_is_refused_before_planning(tmp_path) -> None:
    """A read-only library (or folder, for a new one) is refused with exit 2 before any
    object is planned; read commands still work on it."""
    _meshes(tmp_path / "m", 3)
    lib = tmp_path / "ro.sqlite"
    GraspLibrary(lib).close()
    lib.chmod(0o444)
    log = tmp_path / "calls.log"
    env = _env(log, 0.0)
    cmd = [sys.executable, "-m", "planner.cli"]
    drop = _without_root_powers if os.geteuid() == 0 else None
    run: dict[str, Any] = dict(env=env, capture_output=True, text=True, timeout=120)
    done = subprocess.run(
        [*cmd, "batch", str(tmp_path / "m"), "--library", str(lib), "--planner", FAKE],
        preexec_fn=drop, check=False, **run,
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert done.stderr.startswith(f"grasp batch: library {lib} is not writable")
    assert done.stderr.count("\n") == 1 and not log.exists()  # nothing planned
    listed = subprocess.run(
        [*cmd, "library", "--library", str(lib), "list"], preexec_fn=drop, check=False, **run
    )
    assert listed.returncode == 0 and "0 plans" in listed.stdout, listed.stderr
    folder = tmp_path / "ro"
    folder.mkdir(mode=0o555)
    new = subprocess.run(
        [*cmd, "batch", str(tmp_path / "m"), "--library", str(folder / "n.sqlite"),
         "--planner", FAKE], preexec_fn=drop, check=False, **run,
    )  # fmt: skip
    assert new.returncode == 2 and new.stderr.count("\n") == 1, new.stderr
    assert f"folder {folder} is not writable" in new.stderr and not log.exists()
    assert list(folder.iterdir()) == []


def test_show_matches_exactly_or_by_a_unique_prefix(tmp_path, capsys) -> None:
    path = tmp_path / "lib.sqlite"
    hashes = {"abc1" + "0" * 60: "a.stl", "abc2" + "0" * 60: "b.stl", "abc": "c.stl"}
    with GraspLibrary(path) as lib:
        for h, name in hashes.items():
            lib.add_plan(h, name, "power7", {"status": "ok", "object": {"path": name}})
    show = ["--library", str(path), "show"]
    assert library_main([*show, ""]) == 2
    _one_line_error(capsys, "empty key")
    assert library_main([*show, "abc"]) == 0  # exact beats prefix
    assert json.loads(capsys.readouterr().out)["object"]["path"] == "c.stl"
    assert library_main([*show, "abc2"]) == 0  # unique prefix
    assert json.loads(capsys.readouterr().out)["object"]["path"] == "b.stl"
    assert library_main([*show, "b.stl"]) == 0  # exact path
    assert json.loads(capsys.readouterr().out)["object"]["path"] == "b.stl"
    assert library_main([*show, "ab"]) == 2
    _one_line_error(capsys, "'ab' is ambiguous", "(a.stl)", "(b.stl)", "(c.stl)")
    assert library_main([*show, "abd"]) == 2
    _one_line_error(capsys, "no plan or prototype matches 'abd'")


def test_batch_uses_grasp_plans_default_prototype_and_says_so(tmp_path, capsys) -> None:
    with pytest.raises(SystemExit) as exit_:
        batch_main(["--help"])
    assert exit_.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert f"default {DEFAULT_PROTOTYPE!r}, grasp plan's default prototype choice" in text


def test_batch_plans_with_the_default_and_exits_1_when_an_object_errored(
    tmp_path, capsys, monkeypatch
) -> None:
    _meshes(tmp_path / "m", 3, bad=1)
    log = tmp_path / "calls.log"
    monkeypatch.syspath_prepend(str(HELPERS))
    monkeypatch.setenv("FAKE_PLANNER_SLEEP", "0")
    monkeypatch.setenv("FAKE_PLANNER_LOG", str(log))
    lib = tmp_path / "lib.sqlite"
    argv = [str(tmp_path / "m"), "--library", str(lib), "--planner", FAKE, "--workers", "1"]
    assert batch_main(argv) == 1
    out = capsys.readouterr().out
    assert "planned 3, skipped 0" in out and "{'error': 1, 'ok': 2}" in out  # the summary
    assert f"bad_00.stl [{DEFAULT_PROTOTYPE}]: RuntimeError: this object cannot be planned" in out
    with GraspLibrary(lib, "read") as g:
        assert {r.prototype for r in g.plans()} == {DEFAULT_PROTOTYPE}
        assert g.prototype_names() == []  # the planner resolves the default itself
    assert batch_main(argv) == 1  # the stored error still counts; nothing is replanned
    assert "planned 0, skipped 3" in capsys.readouterr().out
    assert len(log.read_text().split()) == 3


def test_two_files_with_the_same_bytes_are_planned_once(tmp_path, monkeypatch) -> None:
    folder = tmp_path / "m"
    (a,) = _meshes(folder, 1)
    copy = folder / "copy.stl"
    copy.write_bytes(a.read_bytes())
    log = tmp_path / "calls.log"
    monkeypatch.syspath_prepend(str(HELPERS))
    monkeypatch.setenv("FAKE_PLANNER_SLEEP", "0")
    monkeypatch.setenv("FAKE_PLANNER_LOG", str(log))
    summary = run_batch([str(copy), str(a)], tmp_path / "lib.sqlite", planner=FAKE)
    assert (summary.planned, summary.skipped) == (1, 1)
    assert log.read_text().split() == ["copy.stl"]
