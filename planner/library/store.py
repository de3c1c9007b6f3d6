"""The grasp library: generalized prototypes and plans in one SQLite file.

The paper stores generalized prototypes "in a grasp library for later access"; this is
that library, and also where batch runs keep their plans. SQLite is embedded (a file
path is all it takes), every write is one transaction (a crash never leaves half a
row), and the file is in WAL mode so readers never block on, or see half of, a write.
Writers take SQLite's write lock one transaction at a time; concurrent batches on one
library claim each object first (:mod:`.claims`); readers may be many.
"""

from __future__ import annotations

import hashlib
import json
import os
import sqlite3
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import quote

from planner.exceptions import InvalidInputError
from planner.generalized_prototype import GeneralizedPrototype
from planner.grasp_prototype import GraspPrototype
from planner.library.schema import (
    LIBRARY_TABLES,
    SCHEMA_VERSION,
    EmptyLibraryError,
    LibraryError,
    migrate,
    schema_version,
)
from planner.pipeline.model import GraspEntry, Plan


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


def content_hash(data: dict[str, Any]) -> str:
    """SHA-256 of a canonical JSON form (sorted keys, no whitespace)."""
    text = json.dumps(data, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def file_hash(path: str | Path) -> str:
    """SHA-256 of a file's bytes: how a batch recognizes an object it has done."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


@dataclass(frozen=True)
class PrototypeRecord:
    """A stored generalized prototype.

    Attributes:
        name: The prototype's name.
        content_hash: SHA-256 of the prototype's data (points, normals, model, task).
        quality: ``Q_proto``.
        n_contacts: Contacts of the prototype.
        n_facets: Distinct facets of its grasp wrench space.
        contact_model: "frictionless" or "mu=<mu>,edges=<m>".
        created_utc: When it was added.
    """

    name: str
    content_hash: str
    quality: float
    n_contacts: int
    n_facets: int
    contact_model: str
    created_utc: str


@dataclass(frozen=True)
class PlanRecord:
    """A stored plan (the plan JSON itself is :meth:`GraspLibrary.plan`).

    Attributes:
        object_hash: SHA-256 of the object file's bytes.
        object_path: The path it was planned from.
        prototype: Prototype name.
        status: "ok", "no_grasp" or "error".
        quality: Realized exact quality (None if no grasp).
        lower_bound: Realized GGP bound (None if no grasp).
        squeeze_friction: Frictional squeeze passed (None if not run).
        squeeze_frictionless: Frictionless squeeze passed (None if not run).
        seconds: Planning time [s].
        created_utc: When it was stored.
        run_id: The batch run that made it, if any.
    """

    object_hash: str
    object_path: str
    prototype: str
    status: str
    quality: float | None
    lower_bound: float | None
    squeeze_friction: bool | None
    squeeze_frictionless: bool | None
    seconds: float | None
    created_utc: str
    run_id: str | None


def _contact_model(proto: GraspPrototype) -> str:
    f = proto.friction
    return "frictionless" if f is None else f"mu={f.mu:g},edges={f.edges}"


def _bool(value: Any) -> bool | None:
    return None if value is None else bool(value)


#: How :class:`GraspLibrary` opens its file: "read" (it must exist; opened read-only,
#: nothing is ever created), "create" (created with the current schema if missing;
#: must be writable).
MODES = ("read", "create")


class GraspLibrary:
    """A grasp library file. Use as a context manager or call :meth:`close`.

    Args:
        path: The SQLite file.
        mode: "create" (default): open it for writing, creating it if missing; "read":
            open an existing library read-only and never create or change a file (an
            older schema is migrated first, if the file is writable).

    Raises:
        LibraryError: no library at ``path`` ("read"), its folder is missing, the file is
            not a grasp library (garbage bytes, another SQLite database), its schema is
            newer than this planner's, or it is read-only and ``mode`` is "create".
        InvalidInputError: ``path`` is a directory.
    """

    def __init__(self, path: str | Path, mode: str = "create") -> None:
        if mode not in MODES:
            raise InvalidInputError(f"library mode must be one of {MODES}, got {mode!r}")
        self.path = Path(path)
        self.mode = mode
        _check_path(self.path, mode)
        self._conn = _connect(self.path, read_only=mode == "read")
        try:
            version = _library_version(self._conn, self.path)
            if mode == "read" and version == 0:
                raise EmptyLibraryError(f"{self.path} is an empty database, not a grasp library")
            if mode == "read" and version < SCHEMA_VERSION:
                self._conn.close()
                _migrate_file(self.path)
                self._conn = _connect(self.path, read_only=True)
            elif mode == "create":
                _check_writable(self._conn, self.path)
                self._conn.execute("PRAGMA journal_mode=WAL")
                self._conn.execute("PRAGMA synchronous=NORMAL")
                migrate(self._conn)
        except sqlite3.DatabaseError as exc:
            self._conn.close()
            raise LibraryError(f"{self.path} is not a usable grasp library: {exc}") from None
        except BaseException:
            self._conn.close()
            raise

    def close(self) -> None:
        self._conn.close()

    def __enter__(self) -> GraspLibrary:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @contextmanager
    def transaction(self) -> Iterator[sqlite3.Connection]:
        """One write transaction (``BEGIN IMMEDIATE``): all of it lands or none."""
        with self._write() as conn:
            yield conn

    @contextmanager
    def _write(self) -> Iterator[sqlite3.Connection]:
        """One write transaction (``BEGIN IMMEDIATE``): all of it lands or none."""
        self._conn.execute("BEGIN IMMEDIATE")
        try:
            yield self._conn
        except BaseException:
            self._conn.execute("ROLLBACK")
            raise
        self._conn.execute("COMMIT")

    # ------------------------------------------------------------ prototypes
    def add_prototype(self, proto: GraspPrototype) -> PrototypeRecord:
        """Generalize ``proto`` and store it (idempotent: the same data is stored once)."""
        data = proto.to_dict()
        digest = content_hash(
            {k: data[k] for k in ("points", "normals", "torque_scale", "friction", "task")}
        )
        existing = self._conn.execute(
            "SELECT name FROM prototypes WHERE content_hash = ?", (digest,)
        ).fetchone()
        if existing is None:
            ggp = proto.generalize()
            with self._write() as conn:
                conn.execute(
                    "INSERT INTO prototypes (name, content_hash, created_utc, quality, "
                    "n_contacts, n_facets, contact_model, task, prototype_json, ggp_json) "
                    "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                    (
                        proto.name,
                        digest,
                        _now(),
                        ggp.quality,
                        ggp.n_contacts,
                        ggp.n_facets,
                        _contact_model(proto),
                        json.dumps(proto.task.to_dict()),
                        json.dumps(data),
                        json.dumps(ggp.to_dict()),
                    ),
                )
        return self.prototype_record(digest)

    def prototype_record(self, name_or_hash: str) -> PrototypeRecord:
        row = self._conn.execute(
            "SELECT name, content_hash, quality, n_contacts, n_facets, contact_model, "
            "created_utc FROM prototypes WHERE content_hash = ? OR name = ? "
            "ORDER BY id DESC LIMIT 1",
            (name_or_hash, name_or_hash),
        ).fetchone()
        if row is None:
            raise InvalidInputError(
                f"no prototype {name_or_hash!r} in {self.path}; it has: {self.prototype_names()}"
            )
        return PrototypeRecord(*row)

    def prototype_names(self) -> list[str]:
        rows = self._conn.execute("SELECT DISTINCT name FROM prototypes ORDER BY name")
        return [r[0] for r in rows]

    def prototypes(self) -> list[PrototypeRecord]:
        return [self.prototype_record(h) for h in self._hashes()]

    def _hashes(self) -> list[str]:
        rows = self._conn.execute("SELECT content_hash FROM prototypes ORDER BY name, id")
        return [r[0] for r in rows]

    def prototype(self, name_or_hash: str) -> GraspPrototype:
        record = self.prototype_record(name_or_hash)
        row = self._conn.execute(
            "SELECT prototype_json FROM prototypes WHERE content_hash = ?", (record.content_hash,)
        ).fetchone()
        return GraspPrototype.from_dict(json.loads(row[0]))

    def generalized(self, name_or_hash: str) -> GeneralizedPrototype:
        """The stored GGP, as it was generalized (no hull is recomputed)."""
        record = self.prototype_record(name_or_hash)
        row = self._conn.execute(
            "SELECT ggp_json FROM prototypes WHERE content_hash = ?", (record.content_hash,)
        ).fetchone()
        return GeneralizedPrototype.from_dict(json.loads(row[0]))

    # ----------------------------------------------------------------- plans
    def add_plan(
        self,
        object_hash: str,
        object_path: str,
        prototype: str,
        plan: Plan | dict[str, Any],
        *,
        seconds: float | None = None,
        run_id: str | None = None,
        replace_error: bool = False,
    ) -> bool:
        """Store a plan; returns False (and stores nothing) if this object and prototype
        already have one (unless ``replace_error`` and the stored one has status "error":
        then it is replaced). A claim of ``run_id`` on the pair is released in the same
        transaction. ``plan`` is a :class:`Plan` or its JSON object (a batch's planner
        may be any function returning a dict: it is stored as it is)."""
        if isinstance(plan, Plan):
            plan = plan.to_json()
        realized = plan.get("realized") or {}
        squeeze = plan.get("squeeze") or {}
        with self._write() as conn:
            # Ids only grow (a replaced row's id is never reused): --retry-failed relies
            # on "stored before this run" being "id at most the run's first max id".
            next_id = conn.execute("SELECT COALESCE(MAX(id), 0) + 1 FROM plans").fetchone()[0]
            if replace_error:
                conn.execute(
                    "DELETE FROM plans WHERE object_hash = ? AND prototype = ? "
                    "AND status = 'error'",
                    (object_hash, prototype),
                )
            if run_id is not None:
                conn.execute(
                    "DELETE FROM claims WHERE object_hash = ? AND prototype = ? AND run_id = ?",
                    (object_hash, prototype, run_id),
                )
            cur = conn.execute(
                "INSERT OR IGNORE INTO plans (id, object_hash, object_path, prototype, status, "
                "quality, lower_bound, squeeze_friction, squeeze_frictionless, seconds, "
                "created_utc, plan_json, run_id) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    next_id,
                    object_hash,
                    object_path,
                    prototype,
                    str(plan.get("status", "error")),
                    realized.get("quality"),
                    realized.get("lower_bound"),
                    _passed(squeeze.get("friction")),
                    _passed(squeeze.get("frictionless")),
                    seconds,
                    _now(),
                    json.dumps(plan),
                    run_id,
                ),
            )
            return cur.rowcount == 1

    def plan_state(self, object_hash: str, prototype: str) -> tuple[int, str] | None:
        """(row id, status) of the pair's stored plan, or None if it has none."""
        row = self._conn.execute(
            "SELECT id, status FROM plans WHERE object_hash = ? AND prototype = ?",
            (object_hash, prototype),
        ).fetchone()
        return None if row is None else (int(row[0]), str(row[1]))

    def max_plan_id(self) -> int:
        """The largest plan row id (0 if there are none); later plans have larger ids."""
        return int(self._conn.execute("SELECT COALESCE(MAX(id), 0) FROM plans").fetchone()[0])

    def done(self, object_hash: str, prototype: str) -> bool:
        row = self._conn.execute(
            "SELECT 1 FROM plans WHERE object_hash = ? AND prototype = ?",
            (object_hash, prototype),
        ).fetchone()
        return row is not None

    def plans(self, *, status: str | None = None) -> list[PlanRecord]:
        sql = (
            "SELECT object_hash, object_path, prototype, status, quality, lower_bound, "
            "squeeze_friction, squeeze_frictionless, seconds, created_utc, run_id FROM plans"
        )
        args: tuple[Any, ...] = ()
        if status is not None:
            sql += " WHERE status = ?"
            args = (status,)
        rows = self._conn.execute(sql + " ORDER BY id", args).fetchall()
        return [
            PlanRecord(r[0], r[1], r[2], r[3], r[4], r[5], _bool(r[6]), _bool(r[7]), *r[8:])
            for r in rows
        ]

    def plan(self, object_hash: str, prototype: str | None = None) -> dict[str, Any]:
        """The stored plan JSON of an object (its best validated one if no prototype)."""
        if prototype is None:
            row = self._conn.execute(
                "SELECT plan_json FROM plans WHERE object_hash = ? ORDER BY "
                "(status = 'ok') DESC, quality DESC LIMIT 1",
                (object_hash,),
            ).fetchone()
        else:
            row = self._conn.execute(
                "SELECT plan_json FROM plans WHERE object_hash = ? AND prototype = ?",
                (object_hash, prototype),
            ).fetchone()
        if row is None:
            raise InvalidInputError(f"no plan for object {object_hash[:12]} in {self.path}")
        return dict(json.loads(row[0]))

    def typed_plan(self, object_hash: str, prototype: str | None = None) -> Plan:
        """:meth:`plan` read as a :class:`Plan` (raises ``InvalidInputError`` if the
        stored JSON is not one, e.g. a test planner's)."""
        return Plan.from_json(self.plan(object_hash, prototype))

    def grasps(self, object_hash: str, prototype: str | None = None) -> tuple[GraspEntry, ...]:
        """Every validated grasp of the stored plan (``grasp plan --grasps N``'s list,
        or the plan's own grasp), best first."""
        from planner.pipeline.grasps import entries_of

        return entries_of(self.typed_plan(object_hash, prototype))


def _check_path(path: Path, mode: str) -> None:
    """Refuse what cannot be a library file before SQLite creates anything."""
    if path.is_dir():
        raise InvalidInputError(f"library path {path} is a directory")
    if path.exists():
        return
    if mode == "read":
        raise LibraryError(f"no library at {path}")
    if not path.parent.is_dir():
        raise LibraryError(f"cannot create library {path}: folder {path.parent} does not exist")
    if not os.access(path.parent, os.W_OK | os.X_OK):
        raise LibraryError(f"cannot create library {path}: folder {path.parent} is not writable")


def _connect(path: Path, *, read_only: bool) -> sqlite3.Connection:
    try:
        if read_only:
            uri = f"file:{quote(str(path.resolve()))}?mode=ro"
            return sqlite3.connect(uri, uri=True, timeout=30.0, isolation_level=None)
        return sqlite3.connect(path, timeout=30.0, isolation_level=None)
    except sqlite3.Error as exc:
        raise LibraryError(f"cannot open library {path}: {exc}") from None


def _library_version(conn: sqlite3.Connection, path: Path) -> int:
    """The schema version of a grasp library (0: an empty database, to be created).

    Raises:
        LibraryError: an SQLite database without the library's tables.
        sqlite3.DatabaseError: not an SQLite database at all.
    """
    version = schema_version(conn)
    tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    if (version == 0 and tables) or (version > 0 and not LIBRARY_TABLES <= tables):
        shown = ", ".join(sorted(tables)) or "none"
        raise LibraryError(
            f"{path} is an SQLite database but not a grasp library (its tables: {shown})"
        )
    return version


def _check_writable(conn: sqlite3.Connection, path: Path) -> None:
    """Try a write (rolled back), so a read-only library is refused before any work."""
    try:
        conn.execute("BEGIN IMMEDIATE")
        conn.execute(f"PRAGMA user_version = {schema_version(conn)}")
        conn.execute("ROLLBACK")
    except sqlite3.OperationalError as exc:
        if conn.in_transaction:
            conn.execute("ROLLBACK")
        raise LibraryError(f"library {path} is not writable: {exc}") from None


def _migrate_file(path: Path) -> None:
    """Migrate an existing older library in place (for a read-only open)."""
    try:
        GraspLibrary(path, "create").close()
    except LibraryError as exc:
        raise LibraryError(f"{path} has an older schema and cannot be migrated: {exc}") from None


def _passed(section: Any) -> int | None:
    if not isinstance(section, dict) or section.get("passed") is None:
        return None
    return int(bool(section["passed"]))
