"""CoACD cannot crash or hang the planner: child processes, time limits, per-component
decomposition and hull fallbacks (issue 16)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import trimesh

from planner.hand import coacd_parts
from planner.hand import decompose as decompose_module
from planner.hand.coacd_parts import split_components
from planner.hand.decompose import convex_decomposition
from planner.isolate import run_isolated, stop_server

DATA = Path(__file__).resolve().parent / "data"
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(autouse=True, scope="module")
def _no_child_process_left():
    """CoACD's fork server is a child of this process: stop it after this module (a
    later test may count this process's children)."""
    yield
    stop_server()


# --- functions run in the child processes (module level: pickled by name) -----------


def _add(a: int, b: int) -> int:
    return a + b


def _segfault() -> None:
    os.kill(os.getpid(), signal.SIGSEGV)


def _hang_writing_pid(path: str) -> None:
    Path(path).write_text(str(os.getpid()))
    time.sleep(600)


def _raise() -> None:
    raise RuntimeError("manifold preprocessing failed\nsecond line")


def _coacd_segfaults(v, f, params):
    os.kill(os.getpid(), signal.SIGSEGV)


def _coacd_hangs(v, f, params):
    time.sleep(600)


def _coacd_raises(v, f, params):
    raise RuntimeError("manifold preprocessing failed")


def _coacd_returns_nothing(v, f, params):
    return []


def _l_arms(v, f, params):
    """Two boxes covering an L-prism with arms along x and y (2 units thick), scaled to
    the vertices it was given; segfaults unless the mesh is remeshed ("off" crashes)."""
    if params["preprocess_mode"] == "off" and params.get("seed") == 7:
        os.kill(os.getpid(), signal.SIGSEGV)
    lo, hi = v.min(axis=0), v.max(axis=0)
    arm = (hi[0] - lo[0]) / 3.0
    boxes = []
    for ext in ((hi[0] - lo[0], arm, hi[2] - lo[2]), (arm, hi[1] - lo[1], hi[2] - lo[2])):
        box = trimesh.creation.box(extents=ext)
        box.apply_translation(lo + np.array(ext) / 2.0)
        boxes.append((np.asarray(box.vertices), np.asarray(box.faces)))
    return boxes


# --- meshes -------------------------------------------------------------------------


def _l_prism(offset=(0.0, 0.0, 0.0)) -> trimesh.Trimesh:
    """An L-shaped prism 6 x 6 x 2 cm with 2 cm thick arms: volume 40 cm^3, its hull
    56 cm^3 (the outline's hull cuts the inner corner: 28 cm^2 against 20 cm^2)."""
    outline = np.array([[0, 0], [6, 0], [6, 2], [2, 2], [2, 6], [0, 6]], dtype=float) * 0.01
    triangles = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 5]])
    prism = trimesh.creation.extrude_triangulation(outline, triangles, height=0.02)
    prism.apply_translation(offset)
    return prism


def _six_spheres() -> tuple[trimesh.Trimesh, list[trimesh.Trimesh]]:
    """Six disjoint icospheres, radii 1 to 2.5 cm, 2.5 cm apart (surface to surface)."""
    spheres, x = [], 0.0
    for r in np.linspace(0.01, 0.025, 6):
        s = trimesh.creation.icosphere(2, radius=r)
        s.apply_translation((x + r, 0.0, 0.0))
        spheres.append(s)
        x += 2 * r + 0.025
    return trimesh.util.concatenate(spheres), spheres


def _no_coacd(monkeypatch: pytest.MonkeyPatch) -> None:
    def must_not_run(*args: object, **kwargs: object) -> None:
        raise AssertionError("CoACD was run on a mesh of convex components")

    monkeypatch.setattr(coacd_parts, "run_isolated", must_not_run)


# --- planner.isolate ----------------------------------------------------------------


def test_isolated_child_returns_errors_and_segfaults_as_values() -> None:
    ok = run_isolated(_add, 2, 3, timeout_s=30)
    assert ok.ok and ok.value == 5 and ok.kind == "ok" and ok.exitcode == 0
    err = run_isolated(_raise, timeout_s=30)
    assert not err.ok and err.kind == "error" and err.value is None
    assert err.reason == "RuntimeError: manifold preprocessing failed second line"
    crash = run_isolated(_segfault, timeout_s=30)
    assert not crash.ok and crash.kind == "crash"
    assert crash.exitcode == -signal.SIGSEGV and "SIGSEGV" in crash.reason
    assert run_isolated(_add, 1, 1, timeout_s=30).value == 2  # this process lives on


def test_isolated_hang_hits_the_time_limit_and_the_child_is_killed(tmp_path: Path) -> None:
    pid_file = tmp_path / "pid"
    out = run_isolated(_hang_writing_pid, str(pid_file), timeout_s=2.0)
    assert not out.ok and out.kind == "timeout" and out.exitcode is None
    assert "time limit of 2 s" in out.reason
    assert out.seconds >= 2.0
    if pid_file.exists() and pid_file.read_text():  # it reached the function in time
        assert int(pid_file.read_text()) == out.pid
    with pytest.raises(ProcessLookupError):  # killed and reaped
        os.kill(out.pid, 0)


def test_isolated_refuses_what_cannot_be_pickled_by_name() -> None:
    with pytest.raises(ValueError, match="module-level"):
        run_isolated(lambda: 1, timeout_s=1)
    with pytest.raises(ValueError, match="timeout_s"):
        run_isolated(_add, 1, 2, timeout_s=0)


# --- the decomposition --------------------------------------------------------------


L_VOLUME, L_HULL = 40e-6, 56e-6


def _decompose_l(monkeypatch: pytest.MonkeyPatch, hook, **kwargs):
    monkeypatch.setattr(coacd_parts, "_coacd_child", hook)
    mesh = _l_prism()
    return convex_decomposition(mesh.vertices, mesh.faces, use_cache=False, **kwargs)


def test_coacd_segfault_falls_back_to_the_hull_with_its_spill(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    result = _decompose_l(monkeypatch, _coacd_segfaults)
    (record,) = result.components
    assert record.method == "hull_fallback" and len(result.parts) == 1
    assert record.reason.count("SIGSEGV") == 2  # "off", then the remeshed retry ("on")
    assert "'off'" in record.reason and "'on'" in record.reason
    assert record.volume_m3 == pytest.approx(L_VOLUME)
    assert record.hull_volume_m3 == pytest.approx(L_HULL)
    assert record.spill_m3 == pytest.approx(L_HULL - L_VOLUME)
    assert record.spill_fraction == pytest.approx(0.4)
    summary = result.to_dict()
    assert summary["n_fallbacks"] == 1
    assert summary["fallback_spill_m3"] == pytest.approx(16e-6)


def test_coacd_hang_is_cut_by_the_time_limit(monkeypatch: pytest.MonkeyPatch) -> None:
    result = _decompose_l(monkeypatch, _coacd_hangs, part_timeout_s=0.5)
    (record,) = result.components
    assert record.method == "hull_fallback"
    assert "time limit of 0.5 s" in record.reason
    assert "'on'" not in record.reason  # no slower remeshed retry after a timeout
    assert record.seconds >= 0.5


def test_the_overall_time_limit_covers_all_components(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(coacd_parts, "_coacd_child", _coacd_hangs)
    two = trimesh.util.concatenate([_l_prism(), _l_prism((0.1, 0.0, 0.0))])
    result = convex_decomposition(
        two.vertices, two.faces, use_cache=False, part_timeout_s=30, total_timeout_s=0.5
    )
    first, second = result.components
    assert first.method == second.method == "hull_fallback"
    assert "rest of the decomposition's overall time limit" in first.reason
    assert "overall time limit was spent" in second.reason


@pytest.mark.parametrize(
    ("hook", "reason"),
    [
        (_coacd_raises, "RuntimeError: manifold preprocessing failed"),
        (_coacd_returns_nothing, "returned no convex part"),
    ],
)
def test_coacd_errors_fall_back_to_the_hull(monkeypatch, hook, reason) -> None:
    (record,) = _decompose_l(monkeypatch, hook).components
    assert record.method == "hull_fallback" and reason in record.reason


def test_a_crash_without_remeshing_is_retried_with_remeshing(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    result = _decompose_l(monkeypatch, _l_arms, seed=7)
    (record,) = result.components
    assert record.method == "coacd" and record.parts == 2 and len(result.parts) == 2
    assert record.reason.startswith("CoACD with preprocess_mode 'on' (after")
    assert "SIGSEGV" in record.reason
    volumes = sorted(trimesh.Trimesh(v, f).volume for v, f in result.parts)
    assert volumes == pytest.approx([24e-6, 24e-6])  # two 6 x 2 x 2 cm arms


def test_six_spheres_decompose_per_component_without_coacd(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Issue 16's hang (past 2 minutes on one CoACD call): each sphere is convex."""
    _no_coacd(monkeypatch)
    mesh, spheres = _six_spheres()
    result = convex_decomposition(mesh.vertices, mesh.faces, use_cache=False)
    assert not result.convex_input and len(result.parts) == len(result.components) == 6
    for (v, f), record, sphere in zip(result.parts, result.components, spheres, strict=True):
        assert record.method == "convex" and record.parts == 1
        assert record.faces == len(sphere.faces)
        assert np.all(v >= sphere.bounds[0] - 1e-12) and np.all(v <= sphere.bounds[1] + 1e-12)
        assert trimesh.Trimesh(v, f).volume == pytest.approx(sphere.volume)
        assert record.spill_m3 == pytest.approx(0.0, abs=1e-15)


def test_each_component_gets_its_own_coacd_child(monkeypatch: pytest.MonkeyPatch) -> None:
    """Spheres and an L-prism in one mesh: only the L-prism reaches CoACD (the hook
    builds its parts from the vertices it is given: they must be the L-prism's)."""
    monkeypatch.setattr(coacd_parts, "_coacd_child", _l_arms)
    _, spheres = _six_spheres()
    prism = _l_prism((0.0, 0.1, 0.0))
    mesh = trimesh.util.concatenate([spheres[0], prism, *spheres[1:]])
    result = convex_decomposition(mesh.vertices, mesh.faces, use_cache=False)
    methods = [c.method for c in result.components]
    assert methods == ["convex", "coacd", "convex", "convex", "convex", "convex", "convex"]
    assert len(result.parts) == 8
    arms = result.parts[1:3]
    for v, _ in arms:
        assert np.all(v >= prism.bounds[0] - 1e-12) and np.all(v <= prism.bounds[1] + 1e-12)
    assert sum(trimesh.Trimesh(v, f).volume for v, f in arms) == pytest.approx(48e-6)


def test_components_are_joined_by_edges_and_an_inward_shell_is_a_cavity() -> None:
    a = trimesh.creation.box(extents=(0.02, 0.02, 0.02))
    b = a.copy()
    b.apply_translation((0.02, 0.02, 0.0))  # touches `a` along one edge
    touching = trimesh.util.concatenate([a, b])
    touching.merge_vertices()
    assert [len(c) for c in split_components(np.asarray(touching.faces))] == [24]
    outer = trimesh.creation.box(extents=(0.04, 0.04, 0.04))
    inner = trimesh.creation.box(extents=(0.02, 0.02, 0.02))
    inner.invert()  # a hollow box: the cavity's faces point into it
    hollow = trimesh.util.concatenate([outer, inner])
    result = convex_decomposition(hollow.vertices, hollow.faces, use_cache=False)
    assert [c.method for c in result.components] == ["convex", "skipped"]
    assert "cavity" in result.components[1].reason and len(result.parts) == 1
    assert result.volume == pytest.approx(0.04**3 - 0.02**3)


def test_a_small_non_convex_component_is_its_hull(monkeypatch: pytest.MonkeyPatch) -> None:
    """An L-prism at 1/10 scale beside a 10 cm cube: its hull spills 16 mm^3, 0.0016% of
    the object's volume, under the 1% tolerance: no CoACD."""
    _no_coacd(monkeypatch)
    small = _l_prism()
    small.apply_scale(0.1)
    cube = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    cube.apply_translation((0.2, 0.0, 0.0))
    mesh = trimesh.util.concatenate([small, cube])
    result = convex_decomposition(mesh.vertices, mesh.faces, use_cache=False)
    assert [c.method for c in result.components] == ["hull", "convex"]
    assert result.components[0].spill_m3 == pytest.approx(16e-9)


def test_fallbacks_are_cached_with_their_records(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.setattr(coacd_parts, "_coacd_child", _coacd_segfaults)
    mesh = _l_prism()
    first = convex_decomposition(mesh.vertices, mesh.faces, cache_dir=tmp_path)
    assert not first.from_cache and first.components[0].method == "hull_fallback"
    _no_coacd(monkeypatch)
    again = convex_decomposition(mesh.vertices, mesh.faces, cache_dir=tmp_path)
    assert again.from_cache and again.components == first.components
    found = decompose_module.cached_decomposition(mesh.vertices, mesh.faces, cache_dir=tmp_path)
    assert found is not None and found.components == first.components


def test_the_plan_record_reads_the_cache_and_never_runs_coacd(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    _no_coacd(monkeypatch)
    mesh = _l_prism()
    assert decompose_module.decomposition_record(mesh.vertices, mesh.faces)["computed"] is False
    box = trimesh.creation.box(extents=(0.01, 0.02, 0.03))
    record = decompose_module.decomposition_record(box.vertices, box.faces)
    assert record["computed"] and record["convex_input"]
    assert record["components"][0]["method"] == "convex"


def test_dev_meshes_that_crashed_coacd_decompose_in_a_new_process() -> None:
    """rand_594 and rand_768 (several disjoint solids) killed `grasp plan` with SIGSEGV:
    run in a new interpreter so a crash fails this test instead of killing the suite."""
    code = (
        "import sys\n"
        "from planner.mesh import load_mesh\n"
        "from planner.hand.decompose import convex_decomposition\n"
        "for path in sys.argv[1:]:\n"
        "    m = load_mesh(path)\n"
        "    r = convex_decomposition(m.vertices, m.faces, use_cache=False)\n"
        "    print(len(r.parts), ','.join(c.method for c in r.components))\n"
    )
    paths = [str(DATA / "rand_594.obj"), str(DATA / "rand_768.obj")]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run(
        [sys.executable, "-c", code, *paths], capture_output=True, text=True, env=env, check=False
    )
    assert done.returncode == 0, done.stderr[-2000:]
    lines = done.stdout.split()
    assert lines[0::2] == ["10", "9"]  # one convex part per disjoint solid
    assert set(",".join(lines[1::2]).split(",")) == {"convex"}


def _state(pid: int) -> str:
    """A process's state letter ("Z": a zombie), or "" when it is gone."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return ""


def test_a_child_exits_when_its_caller_is_killed(tmp_path: Path) -> None:
    """A batch worker killed with SIGKILL leaves no CoACD child running."""
    pid_file = tmp_path / "pid"
    code = (
        "import sys\n"
        "from planner.isolate import run_isolated\n"
        "from test_decompose_isolation import _hang_writing_pid\n"
        "run_isolated(_hang_writing_pid, sys.argv[1], timeout_s=None)\n"
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(ROOT / "tests")])}
    caller = subprocess.Popen([sys.executable, "-c", code, str(pid_file)], env=env)
    try:
        for _ in range(1200):  # the caller imports the planner first: up to 60 s
            if pid_file.exists() and pid_file.read_text():
                break
            assert caller.poll() is None, "the caller died before its child started"
            time.sleep(0.05)
        child = int(pid_file.read_text())
        assert _state(child) not in ("", "Z")
    finally:
        caller.kill()
        caller.wait()
    for _ in range(200):  # the child sees the end of its caller's pipe at once
        if _state(child) in ("", "Z"):
            break
        time.sleep(0.05)
    assert _state(child) in ("", "Z")


def _print_to_stdout() -> int:
    print("native chatter", flush=True)
    os.write(1, b"more chatter\n")
    return 1


def test_a_child_never_writes_to_the_callers_stdout() -> None:
    """`grasp plan --out -` writes the plan's JSON to stdout: a child's prints (CoACD's
    log lines) go to stderr instead."""
    code = (
        "from planner.isolate import run_isolated\n"
        "from test_decompose_isolation import _print_to_stdout\n"
        "print(run_isolated(_print_to_stdout, timeout_s=None).value)\n"
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(ROOT / "tests")])}
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=False
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout == "1\n"
    assert "native chatter" in done.stderr and "more chatter" in done.stderr


def test_coacds_real_segfault_on_a_multi_part_mesh_is_a_value() -> None:
    """The whole rand_768 mesh (9 disjoint solids) with the planner's CoACD parameters
    (preprocessing off) segfaults CoACD 1.0.14: in a child it is a value and this
    process goes on. (The planner itself never sends it whole: it is 9 components.)"""
    from importlib.metadata import version

    from planner.mesh import load_mesh

    mesh = load_mesh(DATA / "rand_768.obj")
    params = {
        "threshold": 0.05,
        "resolution": 1000,
        "mcts_iterations": 150,
        "max_convex_hull": -1,
        "preprocess_mode": "off",
        "seed": 0,
    }
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces, np.int64)
    out = run_isolated(coacd_parts._coacd_child, v, f, params, timeout_s=300)
    if version("coacd") == "1.0.14":
        assert out.kind == "crash" and out.exitcode == -signal.SIGSEGV, out
        assert out.reason == "the child process was killed by SIGSEGV"
    else:  # a later CoACD may return parts; it must still be a value
        assert out.kind in ("ok", "crash", "error"), out
    assert run_isolated(_add, 2, 2, timeout_s=30).value == 4


def test_small_hulls_share_one_spill_budget(monkeypatch: pytest.MonkeyPatch) -> None:
    """Eight half-size L-prisms (volume 5 cm^3, hull spill 2 cm^3 each) beside a 10 cm
    cube (1000 cm^3): 1% of the 1040 cm^3 object is 10.4 cm^3, room for five hulls;
    the other three go to CoACD, although each alone would be within 1%."""
    monkeypatch.setattr(coacd_parts, "_coacd_child", _l_arms)
    cube = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    pieces = [cube]
    for i in range(8):
        small = _l_prism()
        small.apply_scale(0.5)
        small.apply_translation((0.1 + 0.04 * i, 0.0, 0.0))
        pieces.append(small)
    mesh = trimesh.util.concatenate(pieces)
    result = convex_decomposition(mesh.vertices, mesh.faces, use_cache=False)
    methods = [c.method for c in result.components]
    assert methods[0] == "convex" and methods.count("hull") == 5 and methods.count("coacd") == 3
    hull_spill = sum(c.spill_m3 for c in result.components if c.method == "hull")
    assert hull_spill == pytest.approx(10e-6) and hull_spill <= 0.01 * result.volume


def test_stop_server_leaves_no_child_and_the_next_call_starts_again() -> None:
    first = run_isolated(os.getppid, timeout_s=30)  # the child's parent: the fork server
    assert first.ok and first.value != os.getpid()
    stop_server()
    with pytest.raises(ProcessLookupError):
        os.kill(first.value, 0)
    again = run_isolated(os.getppid, timeout_s=30)
    assert again.ok and again.value not in (first.value, os.getpid())
