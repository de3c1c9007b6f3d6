"""Output files of every command: checked before any work, replaced atomically.

Each command that writes a file (``grasp plan --out``, ``grasp figures --out``, the
library's exports, the benchmarks' ``--out``) goes through this module:

- :func:`check_file` (or :func:`check_folder` for an output folder) runs first, before
  any planning, so a bad target costs nothing: a target that is not a regular file (a
  FIFO, a character or block device, a socket, a folder, a symbolic link, found with
  ``os.lstat``, never followed) is refused, and so is a folder that is missing or that
  a file cannot be created in (tried by creating and removing a temporary file there:
  ``/proc``, a read-only mount, a file in place of a folder);
- :func:`write_text` / :func:`write_bytes` / :func:`write_json` write through a
  temporary file in the same folder and a rename (``os.replace``), so the target is
  either the whole new content or untouched (an interrupt or a full disk removes the
  temporary file). A replaced regular file keeps its permission bits and, when run as
  root, its owner and group; a new file gets ``0o666 & ~umask``, as ``open`` would.
  A hard-linked target becomes a new file (the other names keep the old content).

``-`` (:data:`STDOUT`) means standard output: nothing is checked or renamed.

Every refusal raises :class:`planner.exceptions.InvalidInputError` with a one-line
message naming the option (the commands exit 2 with it).
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import stat
import sys
import tempfile
from pathlib import Path
from typing import Any

from planner.exceptions import InvalidInputError

#: The target name meaning standard output.
STDOUT = "-"

_KINDS = {
    stat.S_IFIFO: "a FIFO (named pipe)",
    stat.S_IFCHR: "a character device",
    stat.S_IFBLK: "a block device",
    stat.S_IFSOCK: "a socket",
    stat.S_IFDIR: "a folder",
    stat.S_IFLNK: "a symbolic link",
}


def is_stdout(out: str | os.PathLike[str] | None) -> bool:
    """True if ``out`` is ``-`` (standard output)."""
    return out is not None and os.fspath(out) == STDOUT


def _kind(mode: int) -> str | None:
    """What a non-regular file is ("a FIFO (named pipe)", ...), or None if regular."""
    if stat.S_ISREG(mode):
        return None
    return _KINDS.get(stat.S_IFMT(mode), "not a regular file")


def _reason(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def _target_stat(path: Path, option: str) -> os.stat_result | None:
    """``os.lstat`` of an existing regular target, None if there is none; raises on
    anything that must not be replaced."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return None
    except NotADirectoryError:
        raise InvalidInputError(f"{option} {path}: {path.parent} is not a folder") from None
    except OSError as exc:
        raise InvalidInputError(f"{option} {path}: {_reason(exc)}") from None
    kind = _kind(st.st_mode)
    if kind == "a folder":
        raise InvalidInputError(f"{option} {path} is a folder; give a file name")
    if kind is not None:
        raise InvalidInputError(
            f"{option} {path} is {kind}, not a regular file; refusing to replace it"
        )
    return st


def _prefix(name: str) -> str:
    """The temporary file's name prefix: hidden, the target's name cut short enough
    that any name the folder accepts leaves room for mkstemp's letters."""
    return f".{name[:64]}."


def _probe(folder: Path, name: str, option: str, shown: Path) -> None:
    """Create and remove a temporary file named as the real write names its own."""
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=_prefix(name), suffix=".tmp")
    except OSError as exc:
        raise InvalidInputError(
            f"{option} {shown}: cannot create a file in {folder}: {_reason(exc)}"
        ) from None
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(tmp)


def check_file(out: str | os.PathLike[str], *, option: str = "--out") -> None:
    """Refuse, before any work, an output file that cannot or must not be written.

    Args:
        out: The target path, or ``-`` (standard output: always accepted).
        option: The option's name in the messages.

    Raises:
        InvalidInputError: the target is not a regular file (FIFO, device, socket,
            folder, symbolic link), its folder is missing or not a folder, or no file
            can be created in that folder.
    """
    if is_stdout(out):
        return
    text = os.fspath(out)
    if not text or text.endswith(("/", os.sep)):
        raise InvalidInputError(f"{option} {text!r} is a folder name; give a file name")
    path = Path(text)
    _target_stat(path, option)
    parent = path.parent
    try:
        st = os.stat(parent)
    except FileNotFoundError:
        raise InvalidInputError(f"{option} {path}: folder {parent} does not exist") from None
    except NotADirectoryError:
        raise InvalidInputError(f"{option} {path}: {parent} is not a folder") from None
    except OSError as exc:
        raise InvalidInputError(f"{option} {path}: {parent}: {_reason(exc)}") from None
    if not stat.S_ISDIR(st.st_mode):
        raise InvalidInputError(f"{option} {path}: {parent} is not a folder")
    try:
        longest = os.pathconf(parent, "PC_NAME_MAX")
    except (OSError, ValueError):
        longest = 255
    if len(os.fsencode(path.name)) > longest:
        raise InvalidInputError(f"{option}: file name longer than {longest} bytes")
    _probe(parent, path.name, option, path)


def check_folder(
    folder: str | os.PathLike[str], *, option: str = "--out", names: tuple[str, ...] = ()
) -> None:
    """Refuse, before any work, an output folder that cannot be made or written into.

    The folder may exist (it must be a folder, possibly through a symbolic link, that
    a file can be created in; each of ``names`` in it is checked as by
    :func:`check_file`) or not (its nearest existing ancestor must be such a folder;
    nothing is created here, see :func:`make_folder`).

    Raises:
        InvalidInputError: with a one-line reason.
    """
    path = Path(os.fspath(folder) or ".")
    probe = path
    while True:
        try:
            st = os.stat(probe)
        except FileNotFoundError:
            if probe.parent == probe:
                raise InvalidInputError(f"{option} {path}: no existing folder above it") from None
            probe = probe.parent
            continue
        except NotADirectoryError:
            # a component of ``probe`` is a file: the nearest existing one is refused below
            probe = probe.parent
            continue
        except OSError as exc:
            raise InvalidInputError(f"{option} {path}: {probe}: {_reason(exc)}") from None
        break
    if not stat.S_ISDIR(st.st_mode):
        raise InvalidInputError(
            f"{option} {path}: {probe} is {_kind(st.st_mode) or 'a file'}, not a folder"
        )
    _probe(probe, "probe", option, path)
    if probe == path:
        for name in names:
            check_file(path / name, option=option)


def make_folder(folder: str | os.PathLike[str], *, option: str = "--out") -> Path:
    """:func:`check_folder`, then create the folder (and its parents) if missing."""
    check_folder(folder, option=option)
    path = Path(os.fspath(folder) or ".")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InvalidInputError(f"{option} {path}: {_reason(exc)}") from None
    return path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_bytes(data: bytes, out: str | os.PathLike[str], *, option: str = "--out") -> Path | None:
    """Write ``data`` to ``out`` atomically (see the module docstring); ``-`` writes
    it to standard output and returns None.

    Raises:
        InvalidInputError: the target became unwritable or non-regular since it was
            checked, or the write failed (disk full, ...): the target is untouched.
    """
    if is_stdout(out):
        sys.stdout.flush()
        sys.stdout.buffer.write(data)
        sys.stdout.buffer.flush()
        return None
    path = Path(os.fspath(out))
    old = _target_stat(path, option)  # again: it may have changed during the work
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=_prefix(path.name), suffix=".tmp")
    except OSError as exc:
        raise InvalidInputError(f"{option} {path}: {_reason(exc)}") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            if old is not None:
                if os.geteuid() == 0:  # before the chmod: chown clears set-id bits
                    os.fchown(fd, old.st_uid, old.st_gid)
                os.fchmod(fd, stat.S_IMODE(old.st_mode))
            else:
                os.fchmod(fd, 0o666 & ~_umask())  # mkstemp makes 0600
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError) and exc.errno != errno.EPIPE:
            raise InvalidInputError(f"{option} {path}: {_reason(exc)}") from None
        raise
    return path


def write_text(text: str, out: str | os.PathLike[str], *, option: str = "--out") -> Path | None:
    """:func:`write_bytes` of ``text`` in UTF-8."""
    return write_bytes(text.encode("utf-8"), out, option=option)


def write_json(
    data: Any, out: str | os.PathLike[str], *, option: str = "--out", indent: int | None = 2
) -> Path | None:
    """:func:`write_text` of ``data`` as JSON (no NaN or infinity) and a newline."""
    return write_text(json.dumps(data, indent=indent, allow_nan=False) + "\n", out, option=option)
