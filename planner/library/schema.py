"""The grasp library's SQLite schema and its versioned migrations.

The schema version is SQLite's ``PRAGMA user_version``. Migration ``k`` (1-based) takes
a library from version ``k - 1`` to ``k``; all pending steps run in one transaction, so
a library is always at a version, never between two. A library newer than this code is
refused rather than guessed at.
"""

from __future__ import annotations

import sqlite3

from planner.exceptions import PlannerError

MIGRATIONS: tuple[str, ...] = (
    # 1: generalized prototypes and plans.
    """
    CREATE TABLE prototypes (
        id INTEGER PRIMARY KEY,
        name TEXT NOT NULL,
        content_hash TEXT NOT NULL UNIQUE,
        created_utc TEXT NOT NULL,
        quality REAL NOT NULL,
        n_contacts INTEGER NOT NULL,
        n_facets INTEGER NOT NULL,
        contact_model TEXT NOT NULL,
        task TEXT NOT NULL,
        prototype_json TEXT NOT NULL,
        ggp_json TEXT NOT NULL
    );
    CREATE INDEX prototypes_name ON prototypes (name);
    CREATE TABLE plans (
        id INTEGER PRIMARY KEY,
        object_hash TEXT NOT NULL,
        object_path TEXT NOT NULL,
        prototype TEXT NOT NULL,
        status TEXT NOT NULL,
        quality REAL,
        lower_bound REAL,
        squeeze_friction INTEGER,
        squeeze_frictionless INTEGER,
        seconds REAL,
        created_utc TEXT NOT NULL,
        plan_json TEXT NOT NULL,
        UNIQUE (object_hash, prototype)
    );
    CREATE INDEX plans_object ON plans (object_hash);
    CREATE INDEX plans_status ON plans (status);
    CREATE INDEX plans_quality ON plans (quality);
    """,
    # 2: batch runs, so a summary can tell runs apart.
    """
    ALTER TABLE plans ADD COLUMN run_id TEXT;
    CREATE INDEX plans_run ON plans (run_id);
    """,
    # 3: claims, so concurrent batches on one library never plan an object twice.
    """
    CREATE TABLE claims (
        object_hash TEXT NOT NULL,
        prototype TEXT NOT NULL,
        run_id TEXT NOT NULL,
        owner_host TEXT NOT NULL,
        owner_pid INTEGER NOT NULL,
        claimed_utc TEXT NOT NULL,
        expires_unix REAL NOT NULL,
        PRIMARY KEY (object_hash, prototype)
    );
    """,
)

#: Tables every grasp library has (from migration 1 on).
LIBRARY_TABLES = frozenset({"prototypes", "plans"})

SCHEMA_VERSION = len(MIGRATIONS)


class LibraryError(PlannerError):
    """The library file is unusable: missing, not a library, newer schema, read-only."""


class EmptyLibraryError(LibraryError):
    """An SQLite file with no tables yet, opened to read: a library another process is
    creating at this moment, or an empty database."""


def schema_version(conn: sqlite3.Connection) -> int:
    return int(conn.execute("PRAGMA user_version").fetchone()[0])


def migrate(conn: sqlite3.Connection) -> int:
    """Bring the library to :data:`SCHEMA_VERSION`; returns the version it was at.

    The version is read again under the write lock (``BEGIN IMMEDIATE``), so two
    processes opening a new library at once migrate it once; a failed step rolls back.
    The connection must be in autocommit mode (``isolation_level=None``).
    """
    if schema_version(conn) == SCHEMA_VERSION:
        return SCHEMA_VERSION
    conn.execute("BEGIN IMMEDIATE")
    try:
        start = schema_version(conn)
        if start > SCHEMA_VERSION:
            raise LibraryError(
                f"library schema version {start} is newer than this planner's "
                f"({SCHEMA_VERSION}); upgrade the planner"
            )
        for version in range(start + 1, SCHEMA_VERSION + 1):
            for statement in MIGRATIONS[version - 1].split(";"):
                if statement.strip():
                    conn.execute(statement)
            conn.execute(f"PRAGMA user_version = {version}")
    except BaseException:
        conn.execute("ROLLBACK")
        raise
    conn.execute("COMMIT")
    return start
