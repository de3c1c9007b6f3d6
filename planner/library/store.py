"""The grasp library: generalized prototypes and plans in one SQLite file.

The paper stores generalized prototypes "in a grasp library for later access"; this is
that library, and also where batch runs keep their plans. SQLite is embedded (a file
path is all it takes), every write is one transaction (a crash never leaves half a
row), and the file is in WAL mode so readers never block on, or see half of, a write.
Only one process writes at a time (a batch's driver); readers may be many.
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from planner.exceptions import InvalidInputError
from planner.library.schema import LibraryError, migrate
from planner.prototype import GeneralizedPrototype
from planner.prototypes import GraspPrototype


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


class GraspLibrary:
    """A grasp library file. Use as a context manager or call :meth:`close`.

    Args:
        path: The SQLite file; created (with the current schema) if missing.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if self.path.is_dir():
            raise InvalidInputError(f"library path {self.path} is a directory")
        self._conn = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
        try:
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
        plan: dict[str, Any],
        *,
        seconds: float | None = None,
        run_id: str | None = None,
    ) -> bool:
        """Store a plan; returns False (and stores nothing) if this object and prototype
        already have one."""
        realized = plan.get("realized") or {}
        squeeze = plan.get("squeeze") or {}
        with self._write() as conn:
            cur = conn.execute(
                "INSERT OR IGNORE INTO plans (object_hash, object_path, prototype, status, "
                "quality, lower_bound, squeeze_friction, squeeze_frictionless, seconds, "
                "created_utc, plan_json, run_id) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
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


def _passed(section: Any) -> int | None:
    if not isinstance(section, dict) or section.get("passed") is None:
        return None
    return int(bool(section["passed"]))
