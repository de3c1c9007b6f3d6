"""Claims: how concurrent batches on one library share the work, planning each object once.

Before a batch's driver hands an (object, prototype) pair to a worker, it claims the
pair in one ``BEGIN IMMEDIATE`` transaction: the pair is skipped if a plan is stored
("done") or another live batch holds a claim ("busy"); otherwise the claim row (run
id, owner host and pid, time, expiry) is written. Storing the plan releases the claim
in the same transaction. A claim is stale, and taken over, when its owner is a
process of this host that no longer exists, or when it has expired: it expires a
task's time limit plus :data:`LEASE_MARGIN_S` after it was taken, by which time its
owner has stopped that task whatever happened. A SIGKILLed batch therefore leaves
claims that the next batch takes over at once (same host) or after the lease (another
host sharing the file).
"""

from __future__ import annotations

import os
import socket
import time
from dataclasses import dataclass

from planner.library.store import GraspLibrary

LEASE_MARGIN_S = 60.0
"""Seconds a claim outlives its task's time limit before another batch may take it."""


@dataclass(frozen=True)
class Owner:
    """The batch that holds claims.

    Attributes:
        run_id: The batch run.
        host: ``socket.gethostname()`` of its driver.
        pid: Its driver's process id.
    """

    run_id: str
    host: str
    pid: int

    @staticmethod
    def this_process(run_id: str) -> Owner:
        return Owner(run_id, socket.gethostname(), os.getpid())


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _stale(owner: Owner, host: str, pid: int, expires_unix: float) -> bool:
    if time.time() > expires_unix:
        return True
    return host == owner.host and not _alive(pid)


class Claims:
    """One batch's claims on a library.

    Args:
        lib: The library (opened for writing).
        owner: This batch.
        lease_s: A claim's lifetime [s]: the task's time limit (the margin is added).
        retry_below_id: Plans with status "error" and a row id at most this are not
            "done" (``--retry-failed``: replan the errors stored before this run);
            ``None`` keeps every stored plan.
    """

    def __init__(
        self, lib: GraspLibrary, owner: Owner, lease_s: float, retry_below_id: int | None
    ) -> None:
        self.lib, self.owner, self.lease_s = lib, owner, lease_s
        self.retry_below_id = retry_below_id

    def claim(self, object_hash: str, prototype: str) -> str:
        """Claim a pair: "claimed", "done" (a plan is stored) or "busy" (another batch)."""
        with self.lib.transaction() as conn:
            row = conn.execute(
                "SELECT id, status FROM plans WHERE object_hash = ? AND prototype = ?",
                (object_hash, prototype),
            ).fetchone()
            if row is not None and not self._retry(row[0], row[1]):
                return "done"
            held = conn.execute(
                "SELECT run_id, owner_host, owner_pid, expires_unix FROM claims "
                "WHERE object_hash = ? AND prototype = ?",
                (object_hash, prototype),
            ).fetchone()
            if held is not None and held[0] != self.owner.run_id:
                if not _stale(self.owner, held[1], int(held[2]), float(held[3])):
                    return "busy"
            conn.execute(
                "INSERT OR REPLACE INTO claims (object_hash, prototype, run_id, owner_host, "
                "owner_pid, claimed_utc, expires_unix) VALUES (?, ?, ?, ?, ?, ?, ?)",
                (
                    object_hash,
                    prototype,
                    self.owner.run_id,
                    self.owner.host,
                    self.owner.pid,
                    time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                    time.time() + self.lease_s + LEASE_MARGIN_S,
                ),
            )
        return "claimed"

    def retrying(self, object_hash: str, prototype: str) -> bool:
        """Whether the pair has an error plan this batch replaces."""
        state = self.lib.plan_state(object_hash, prototype)
        return state is not None and self._retry(*state)

    def release_all(self) -> None:
        """Drop this batch's remaining claims (tasks it did not finish)."""
        with self.lib.transaction() as conn:
            conn.execute("DELETE FROM claims WHERE run_id = ?", (self.owner.run_id,))

    def _retry(self, row_id: int, status: str) -> bool:
        return (
            self.retry_below_id is not None and status == "error" and row_id <= self.retry_below_id
        )
