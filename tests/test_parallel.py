"""Forked workers (:mod:`planner.parallel`) and the search on two cores.

The orientation search splits its grid sweeps and its refinements between this process
and a forked child; the answers must not depend on that. Checked here: ``fork_map``
against the plain loop (order, shares, a failure in either process, the fallbacks), and
whole searches, screened and dense, with one worker and with two, bit for bit.
"""

from __future__ import annotations

import os
import threading
from pathlib import Path

import numpy as np
import pytest

from planner.grasp_prototype import load_prototype
from planner.mesh import load_mesh
from planner.parallel import ENV, ChildError, available_workers, fork_map
from planner.synthesis import synthesize_contacts


def _pid_and_square(x: int) -> tuple[int, int]:
    return os.getpid(), x * x


@pytest.mark.parametrize("n", [1, 2, 5, 16])
def test_fork_map_is_the_loop_in_order(n, monkeypatch):
    monkeypatch.delenv(ENV, raising=False)
    out = fork_map(_pid_and_square, list(range(n)), workers=2)
    assert [sq for _, sq in out] == [x * x for x in range(n)]
    pids = [pid for pid, _ in out]
    here = os.getpid()
    # Contiguous shares: the first runs here, the second in one child.
    cut = round(n / 2) if n > 1 else n
    assert pids[:cut] == [here] * cut
    assert len(set(pids[cut:])) == (n > 1) and here not in pids[cut:]


def test_large_results_come_back_whole():
    out = fork_map(lambda k: np.full(300_000, float(k)), [1, 2, 3, 4], workers=2)
    assert [float(a.sum()) for a in out] == [300_000.0 * k for k in (1, 2, 3, 4)]


def _fail_on(bad: int):
    def fn(x: int) -> int:
        if x == bad:
            raise ValueError(f"item {x} is bad")
        return x

    return fn


def test_a_child_failure_is_raised_here_with_its_traceback():
    with pytest.raises(ChildError, match="item 3 is bad"):
        fork_map(_fail_on(3), [0, 1, 2, 3], workers=2)


def _children() -> set[int]:
    """This process's child processes (zombies included), from /proc."""
    pids: set[int] = set()
    for task in Path(f"/proc/{os.getpid()}/task").iterdir():
        pids |= {int(p) for p in (task / "children").read_text().split()}
    return pids


def test_a_failure_here_is_the_original_exception_and_the_child_is_reaped():
    before = _children()  # other modules' helpers (a resource tracker) may be running
    with pytest.raises(ValueError, match="item 0 is bad"):
        fork_map(_fail_on(0), [0, 1, 2, 3], workers=2)
    assert _children() <= before  # no child left behind, not even a zombie


def test_one_worker_when_asked_or_when_other_threads_run(monkeypatch):
    monkeypatch.setenv(ENV, "1")
    assert available_workers() == 1
    assert {pid for pid, _ in fork_map(_pid_and_square, [1, 2, 3])} == {os.getpid()}
    monkeypatch.setenv(ENV, "2")
    assert available_workers() == 2
    stop = threading.Event()
    thread = threading.Thread(target=stop.wait)
    thread.start()
    try:  # a forked child would inherit locks the other thread holds
        assert available_workers() == 1
        assert {pid for pid, _ in fork_map(_pid_and_square, [1, 2, 3])} == {os.getpid()}
    finally:
        stop.set()
        thread.join()
    assert available_workers(2) == 2


def _search(mesh, name, friction, covering_deg):
    proto = load_prototype(name)
    return synthesize_contacts(mesh, proto, friction=friction, covering_deg=covering_deg)


@pytest.mark.parametrize(
    ("obj", "name", "friction", "deg"),
    [
        ("toy_plane", "precision3", (0.5, 6), 30.0),  # screened levels
        ("box", "barrel7", None, 20.0),  # dense levels (frictionless candidates)
        ("rounded_box", "precision3", (0.5, 6), 30.0),  # ties at the floor, resolve rounds
    ],
)
def test_search_on_two_cores_is_the_search_on_one(obj, name, friction, deg, monkeypatch):
    mesh = load_mesh(f"objects/{obj}.stl")
    monkeypatch.setenv(ENV, "1")
    one = _search(mesh, name, friction, deg)
    monkeypatch.setenv(ENV, "2")
    assert available_workers() == 2  # the run below really forks
    two = _search(mesh, name, friction, deg)
    assert len(one.grasps) == len(two.grasps)
    for a, b in zip(one.grasps, two.grasps, strict=True):
        assert np.array_equal(a.orientation.rotation, b.orientation.rotation)
        assert np.array_equal(a.orientation.rows, b.orientation.rows)
        assert a.orientation.objective == b.orientation.objective
        assert a.orientation.area == b.orientation.area
        assert (a.quality, a.lower_bound) == (b.quality, b.lower_bound)
    assert one.certificate == two.certificate
