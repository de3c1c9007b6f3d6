"""Every ``grasp`` subcommand exits cleanly on hostile or careless input (issue 16).

Each command runs as a user runs it, in a new process (``python -m planner.cli``):

- a table of bad inputs for every subcommand (plan, view, figures, library, batch,
  bench): exit 2, one line on standard error (argparse's usage lines allowed where it
  reports), never a traceback, nothing written;
- ``--out`` targets that must not be replaced (a FIFO, a character device made in the
  test's folder with the major/minor numbers of ``/dev/null``, a symbolic link) are
  refused before planning and left exactly as they were; ``--out -`` is standard output;
- Ctrl-C (SIGINT to the process group, as a terminal sends it) during a plan: exit 130,
  one line, no traceback, the ``--out`` file untouched;
- a reader that goes away (``grasp library list | head``): exit 141, nothing on stderr.

Cases that need another branch's fix (see ``NEEDS``) are ordinary cases: they fail
until that branch is merged, and say so in their failure message.
"""

from __future__ import annotations

import concurrent.futures
import errno
import json
import os
import signal
import stat
import subprocess
import sys
import types
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import trimesh

from planner import cli, outfile
from planner.exceptions import InvalidInputError, MeshError

ROOT = Path(__file__).resolve().parents[1]
PRECISION_BOX = ROOT / "planner" / "data" / "prototypes" / "precision_box.stl"
TIMEOUT_S = 120.0


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env.setdefault("MUJOCO_GL", "egl")
    env.setdefault("PYOPENGL_PLATFORM", "egl")
    return env


def _grasp(*argv: str) -> list[str]:
    return [sys.executable, "-m", "planner.cli", *argv]


@dataclass(frozen=True)
class Case:
    """One bad input.

    Attributes:
        name: The test id.
        argv: ``grasp`` arguments; ``{in}`` is the shared inputs folder.
        message: A fragment the error line must contain.
        usage: The command prints usage lines before the error (argparse, ``grasp``).
        code: The exit code expected.
    """

    name: str
    argv: tuple[str, ...]
    message: str
    usage: bool = False
    code: int = 2


def _c(name: str, argv: str, message: str, usage: bool = False) -> Case:
    return Case(name, tuple(argv.split()), message, usage)


CASES = (
    _c("plan-missing-mesh", "plan {in}/nothere.stl --quiet", "no such file"),
    _c("plan-garbage-mesh", "plan {in}/garbage.stl --quiet", "garbage.stl"),
    _c("plan-folder-as-mesh", "plan {in}/a_dir --quiet", "a_dir"),
    _c("plan-unknown-prototype", "plan {in}/box.stl --prototype nosuch --quiet", "nosuch"),
    _c(
        "plan-garbage-prototype",
        "plan {in}/box.stl --prototype {in}/garbage.json --quiet",
        "not valid JSON",
    ),
    _c("plan-nan-scale", "plan {in}/box.stl --scale nan --quiet", "scale"),
    _c("plan-nan-task", "plan {in}/box.stl --task ball:nan --quiet", "ball:nan"),
    _c("plan-garbage-task", "plan {in}/box.stl --task {in}/garbage.json --quiet", "not valid JSON"),
    _c("plan-out-folder", "plan {in}/box.stl --out {in}/a_dir --quiet", "is a folder"),
    _c(
        "plan-out-missing-folder",
        "plan {in}/box.stl --out nofolder/x.json --quiet",
        "does not exist",
    ),
    _c(
        "plan-out-file-as-folder",
        "plan {in}/box.stl --out {in}/afile/x.json --quiet",
        "not a folder",
    ),
    _c("plan-out-trailing-slash", "plan {in}/box.stl --out newdir/ --quiet", "folder name"),
    _c("plan-view-without-out", "plan {in}/box.stl --view --quiet", "--view needs --out"),
    _c("view-missing-file", "view {in}/nothere.json", "nothere.json"),
    _c("view-garbage-plan", "view {in}/garbage.json", "grasp view:"),
    _c("view-folder", "view {in}/a_dir", "a_dir"),
    _c("view-port-out-of-range", "view {in}/box.stl --port 99999", "port"),
    _c("figures-nan-fraction", "figures --fraction nan --out figs", "--fraction"),
    _c("figures-small-resolution", "figures --resolution 0 --out figs", "--resolution"),
    _c("figures-empty-objects", "figures --objects {in}/emptydir --out figs", "emptydir"),
    _c("figures-out-file-as-folder", "figures --out {in}/afile/figs", "not a folder"),
    _c("library-garbage-file", "library --library {in}/garbage.sqlite list", "garbage.sqlite"),
    _c("library-missing-folder", "library --library nofolder/x.sqlite list", "nofolder"),
    _c("batch-missing-mesh", "batch {in}/nothere.stl --library w.sqlite", "nothere.stl"),
    _c(
        "batch-garbage-library",
        "batch {in}/box.stl --library {in}/garbage.sqlite",
        "garbage.sqlite",
    ),
    _c(
        "batch-library-missing-folder", "batch {in}/box.stl --library nofolder/w.sqlite", "nofolder"
    ),
    _c(
        "batch-unknown-prototype",
        "batch {in}/box.stl --library w.sqlite --prototype nosuch",
        "nosuch",
    ),
    _c("bench-unknown", "bench nosuch", "nosuch", usage=True),
    _c("bench-core-negative", "bench core --grasps -1", "--grasps", usage=True),
    _c("bench-search-out-fifo", "bench search --out {in}/fifo", "FIFO"),
    _c("grasp-unknown-command", "nosuch", "unknown command", usage=True),
)

#: Cases fixed on another branch: they fail here until it is merged.
NEEDS = {
    "view-port-out-of-range": "the viewer branch (--port/--host validation, issue 16 item 4)",
    "library-missing-folder": "the library branch (issue 16 item 5)",
    "batch-library-missing-folder": "the library branch (issue 16 item 5)",
    "batch-unknown-prototype": "the library branch (no library file on bad input, item 6)",
}


def _box(path: Path, extents: tuple[float, float, float] = (0.06, 0.05, 0.04)) -> Path:
    trimesh.creation.box(extents=extents).export(path)
    return path


def _make_inputs(folder: Path) -> None:
    """The shared bad inputs: garbage, empty, folders, FIFO, device, symlink."""
    folder.mkdir()
    rng = np.random.default_rng(16)
    _box(folder / "box.stl")
    (folder / "garbage.stl").write_bytes(rng.bytes(2000))
    (folder / "garbage.json").write_bytes(rng.bytes(2000))
    (folder / "garbage.sqlite").write_bytes(rng.bytes(2000))
    (folder / "empty.stl").write_bytes(b"")
    (folder / "afile").write_text("a regular file where a folder is expected\n")
    (folder / "target.json").write_text('{"kept": true}\n')
    (folder / "a_dir").mkdir()
    (folder / "emptydir").mkdir()
    os.mkfifo(folder / "fifo")
    os.mknod(folder / "device", stat.S_IFCHR | 0o666, os.makedev(1, 3))  # as /dev/null
    os.symlink("target.json", folder / "link.json")


def _snapshot(folder: Path) -> dict[str, tuple[object, ...]]:
    """Every path under ``folder`` with its type, mode, size, mtime, device and link."""
    shot = {}
    for path in sorted(folder.rglob("*")):
        st = os.lstat(path)
        link = os.readlink(path) if stat.S_ISLNK(st.st_mode) else None
        shot[str(path.relative_to(folder))] = (
            stat.S_IFMT(st.st_mode),
            stat.S_IMODE(st.st_mode),
            st.st_size,
            st.st_mtime_ns,
            st.st_rdev,
            link,
        )
    return shot


@dataclass(frozen=True)
class Ran:
    code: int | None
    stderr: str
    left: list[str]  # what the case left in its own working folder


def _run_case(case: Case, inputs: Path, work: Path) -> Ran:
    work.mkdir()
    argv = [a.replace("{in}", str(inputs)) for a in case.argv]
    try:
        done = subprocess.run(
            _grasp(*argv),
            check=False,
            cwd=work,
            env={**_env(), "PLANNER_WORKERS": "1"},
            capture_output=True,
            text=True,
            timeout=60.0,
            stdin=subprocess.DEVNULL,
        )
    except subprocess.TimeoutExpired as exc:  # subprocess.run killed it
        err = exc.stderr.decode() if isinstance(exc.stderr, bytes) else exc.stderr or ""
        return Ran(None, f"(still running after 60 s, killed)\n{err}", [])
    return Ran(done.returncode, done.stderr, sorted(p.name for p in work.iterdir()))


@pytest.fixture(scope="module")
def table(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Ran], dict, dict]:
    """Every case run, two at a time; the inputs' snapshots before and after."""
    base = tmp_path_factory.mktemp("hygiene")
    inputs = base / "in"
    _make_inputs(inputs)
    before = _snapshot(inputs)
    with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
        futures = {c.name: pool.submit(_run_case, c, inputs, base / c.name) for c in CASES}
        results = {name: f.result() for name, f in futures.items()}
    return results, before, _snapshot(inputs)


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_bad_input_exits_2_with_one_line_and_writes_nothing(
    case: Case, table: tuple[dict[str, Ran], dict, dict]
) -> None:
    ran = table[0][case.name]
    where = f" (needs {NEEDS[case.name]})" if case.name in NEEDS else ""
    assert "Traceback" not in ran.stderr, f"{case.name}{where}:\n{ran.stderr}"
    assert ran.code == case.code, f"{case.name}{where}: exit {ran.code}\n{ran.stderr}"
    lines = [line for line in ran.stderr.splitlines() if line.strip()]
    said = [line for line in lines if line.startswith("grasp") and case.message in line]
    assert said, f"{case.name}: no line 'grasp...{case.message}...':\n{ran.stderr}"
    if not case.usage:
        assert len(lines) == 1, f"{case.name}: more than one line:\n{ran.stderr}"
    assert ran.left == [], f"{case.name}{where} wrote {ran.left}"


def test_bad_inputs_are_left_as_they_were(table: tuple[dict[str, Ran], dict, dict]) -> None:
    """No case replaced, removed or added anything among the shared inputs (the FIFO,
    the device node and the symlink given as --out included)."""
    _, before, after = table
    changed = sorted(k for k in before.keys() | after.keys() if before.get(k) != after.get(k))
    assert changed == []


def _lstat(path: Path) -> tuple[object, ...]:
    st = os.lstat(path)
    link = os.readlink(path) if stat.S_ISLNK(st.st_mode) else None
    return stat.S_IFMT(st.st_mode), stat.S_IMODE(st.st_mode), st.st_rdev, st.st_mtime_ns, link


@pytest.mark.parametrize("kind", ["fifo", "device", "symlink"])
def test_out_that_is_not_a_regular_file_is_refused_before_planning(
    kind: str, tmp_path: Path
) -> None:
    """``--out`` a FIFO, a character device (the numbers of /dev/null, made here) or a
    symbolic link: exit 2 before the first stage (no progress line), left as it was."""
    mesh = _box(tmp_path / "box.stl")
    target = tmp_path / "out.json"
    pointee = tmp_path / "pointee.json"
    pointee.write_text("old\n")
    if kind == "fifo":
        os.mkfifo(target, 0o640)
    elif kind == "device":
        os.mknod(target, stat.S_IFCHR | 0o640, os.makedev(1, 3))
    else:
        os.symlink(pointee.name, target)
    before = (_lstat(target), _lstat(pointee), sorted(os.listdir(tmp_path)))
    done = subprocess.run(
        _grasp("plan", str(mesh), "--out", str(target)),  # not --quiet: no stage starts
        check=False,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
    )
    assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr
    lines = done.stderr.strip().splitlines()
    word = {"fifo": "FIFO", "device": "character device", "symlink": "symbolic link"}[kind]
    assert len(lines) == 1 and word in lines[0] and "refusing" in lines[0], done.stderr
    assert (_lstat(target), _lstat(pointee), sorted(os.listdir(tmp_path))) == before
    assert pointee.read_text() == "old\n"


def test_out_dash_writes_the_plan_to_stdout(tmp_path: Path) -> None:
    """``--out -`` is standard output: the plan's JSON there, no file named ``-``."""
    done = subprocess.run(
        _grasp("plan", str(PRECISION_BOX), "--prototype", "precision3", "--out", "-", "--quiet"),
        check=False,
        cwd=tmp_path,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
    )
    assert done.returncode in (0, 3), done.stderr
    plan = json.loads(done.stdout)
    assert plan["status"] in ("ok", "no_grasp") and plan["prototype"] == "precision3"
    assert os.listdir(tmp_path) == [] and "Traceback" not in done.stderr


#: Runs its arguments with SIGINT at its default, as a terminal starts a command (a
#: shell without job control starts background jobs, `cmd &`, with SIGINT ignored, and
#: an ignored signal stays ignored through exec).
SIGINT_DEFAULT = (
    "import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_DFL); "
    "os.execv(sys.argv[1], sys.argv[1:])"
)


def test_ctrl_c_during_a_plan_exits_130_and_leaves_out_untouched(tmp_path: Path) -> None:
    """SIGINT to the whole process group (as Ctrl-C in a terminal; the search's forked
    workers get it too) once the search has started: exit 130, one line, no traceback;
    the existing --out file keeps its content and mode, no temporary file is left."""
    mesh = _box(tmp_path / "box.stl")
    out = tmp_path / "plan.json"
    out.write_text("old\n")
    out.chmod(0o640)
    before = (_lstat(out), sorted(os.listdir(tmp_path)))
    proc = subprocess.Popen(
        [sys.executable, "-c", SIGINT_DEFAULT, *_grasp("plan", str(mesh), "--out", str(out))],
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group, which only it and its children are in
    )
    seen = []
    try:
        assert proc.stderr is not None
        for line in proc.stderr:
            seen.append(line)
            if "search" in line:
                os.killpg(proc.pid, signal.SIGINT)
                break
        rest = proc.stderr.read()
        code = proc.wait(timeout=TIMEOUT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    err = "".join(seen) + rest
    assert any("search" in line for line in seen), err
    assert code == 130 and "Traceback" not in err, err
    after_search = err.split("search ...", 1)[1].strip().splitlines()
    assert after_search == ["grasp plan: interrupted"], err
    assert (_lstat(out), sorted(os.listdir(tmp_path))) == before
    assert out.read_text() == "old\n"


@pytest.mark.parametrize("argv", [("--help",), ("library", "--library", "{lib}", "list")])
def test_broken_pipe_is_quiet(argv: tuple[str, ...], tmp_path: Path) -> None:
    """The reader of ``grasp ... | reader`` exits before grasp writes (as ``head`` does
    when it has its lines): grasp exits 141 (128 + SIGPIPE) with nothing on stderr."""
    from planner.library.store import GraspLibrary

    lib = tmp_path / "lib.sqlite"
    GraspLibrary(lib).close()
    read_end, write_end = os.pipe()
    reader = subprocess.Popen([sys.executable, "-c", "pass"], stdin=read_end)
    os.close(read_end)
    assert reader.wait(timeout=TIMEOUT_S) == 0  # no reader is left: a write gets EPIPE
    try:
        done = subprocess.run(
            _grasp(*(a.replace("{lib}", str(lib)) for a in argv)),
            check=False,
            stdout=write_end,
            stderr=subprocess.PIPE,
            env=_env(),
            timeout=TIMEOUT_S,
        )
    finally:
        os.close(write_end)
    assert (done.returncode, done.stderr.decode()) == (cli.EXIT_BROKEN_PIPE, "")


def _fake_command(monkeypatch: pytest.MonkeyPatch, exc: BaseException) -> None:
    """Make ``grasp plan`` a stand-in module whose ``main`` raises ``exc``."""

    def main(argv: list[str]) -> int:
        raise exc

    module = types.ModuleType("fake_grasp_command")
    module.main = main  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, module.__name__, module)
    monkeypatch.setitem(cli.COMMANDS, "plan", (module.__name__, "a stand-in"))


@pytest.mark.parametrize(
    ("exc", "code", "line"),
    [
        (KeyboardInterrupt(), 130, "grasp plan: interrupted"),
        (MeshError("bad mesh\nsecond line"), 2, "grasp plan: error: bad mesh"),
        (PermissionError(13, "Permission denied"), 2, "grasp plan: error: [Errno 13] Perm"),
    ],
)
def test_main_turns_interrupts_and_bad_input_into_one_line(
    exc: BaseException,
    code: int,
    line: str,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    """Whatever a subcommand raises for Ctrl-C or bad input becomes its exit code and
    one line; other exceptions (bugs) keep their traceback."""
    _fake_command(monkeypatch, exc)
    assert cli.main(["plan"]) == code
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(line), err
    _fake_command(monkeypatch, ZeroDivisionError())
    with pytest.raises(ZeroDivisionError):
        cli.main(["plan"])


def test_outfile_keeps_mode_and_owner_and_leaves_nothing_on_failure(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A replaced file keeps 0o640 and (as root) its owner; a new file gets the umask's
    mode; a failed write leaves the old content and no temporary file."""
    out = tmp_path / "plan.json"
    out.write_text("old\n")
    out.chmod(0o640)
    if os.geteuid() == 0:
        os.chown(out, 1234, 2345)
    outfile.write_json({"a": 1}, out)
    st = os.stat(out)
    assert stat.S_IMODE(st.st_mode) == 0o640 and json.loads(out.read_text()) == {"a": 1}
    if os.geteuid() == 0:
        assert (st.st_uid, st.st_gid) == (1234, 2345)
    with pytest.raises(ValueError):
        outfile.write_json({"nan": float("nan")}, out)  # refused before any file is made
    for exc in (KeyboardInterrupt(), OSError(28, "No space left on device")):

        def fail(fd: int, exc: BaseException = exc) -> None:
            raise exc

        monkeypatch.setattr(outfile.os, "fsync", fail)  # Ctrl-C / disk full mid-write
        with pytest.raises(
            KeyboardInterrupt if isinstance(exc, KeyboardInterrupt) else InvalidInputError
        ):
            outfile.write_json({"b": 2}, out)
    monkeypatch.undo()
    assert json.loads(out.read_text()) == {"a": 1} and os.listdir(tmp_path) == ["plan.json"]
    fresh = tmp_path / "new.json"
    outfile.write_text("x\n", fresh)
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(os.stat(fresh).st_mode) == 0o666 & ~mask


def test_outfile_checks_refuse_bad_targets_with_one_line(tmp_path: Path) -> None:
    """check_file / check_folder refuse each bad target with its reason; they accept a
    new file in a writable folder, ``-``, and a folder still to be made."""
    (tmp_path / "afile").write_text("x")
    (tmp_path / "folder").mkdir()
    os.mkfifo(tmp_path / "fifo")
    os.symlink("afile", tmp_path / "link")
    bad = {
        "fifo": "FIFO",
        "link": "symbolic link",
        "folder": "is a folder",
        "afile/x.json": "not a folder",
        "missing/x.json": "does not exist",
        "folder/": "folder name",
    }
    for name, reason in bad.items():
        with pytest.raises(InvalidInputError, match=reason) as info:
            outfile.check_file(str(tmp_path / name) + ("/" if name.endswith("/") else ""))
        assert "\n" not in str(info.value)
    outfile.check_file(tmp_path / "new.json")
    outfile.check_file("-")
    outfile.check_folder(tmp_path / "a" / "b")
    with pytest.raises(InvalidInputError, match="not a folder"):
        outfile.check_folder(tmp_path / "afile" / "sub")
    with pytest.raises(InvalidInputError, match="FIFO"):
        outfile.check_folder(tmp_path, names=("fifo",))
    assert sorted(os.listdir(tmp_path)) == ["afile", "fifo", "folder", "link"]  # probes gone
    long_name = tmp_path / ("a" * 250 + ".json")  # the longest the folder takes: written
    outfile.check_file(long_name)
    outfile.write_text("x\n", long_name)
    assert long_name.read_text() == "x\n"
    with pytest.raises(InvalidInputError, match="File name too long"):
        outfile.check_file(tmp_path / ("b" * 300))


def test_outfile_refuses_a_folder_no_file_can_be_made_in(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A folder that refuses new files (a read-only mount, ``/proc``; root ignores mode
    bits, so the refusal is simulated): refused by the probe, with the system's reason."""

    def read_only(**kwargs: object) -> tuple[int, str]:
        raise OSError(errno.EROFS, os.strerror(errno.EROFS))

    monkeypatch.setattr(outfile.tempfile, "mkstemp", read_only)
    with pytest.raises(InvalidInputError, match=r"cannot create a file in .*: Read-only file"):
        outfile.check_file(tmp_path / "plan.json")
    with pytest.raises(InvalidInputError, match="Read-only file system"):
        outfile.check_folder(tmp_path / "figs")
    assert os.listdir(tmp_path) == []
