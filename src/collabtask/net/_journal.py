"""A node's SQLite journal: what it must still do survives SIGKILL.

Theory of operation
-------------------
A vehicle that crashes and reboots must resume the tasks it leads, is
assigned and monitors (paper Claim 2 assumes a lost vehicle's duties are
picked up; a vehicle that merely rebooted should pick them up itself), and it
must never perform a task twice.  The journal keeps, in one SQLite file in WAL
mode (stdlib :mod:`sqlite3`):

``meta(key, value)``
    node id, vehicle kind, team epoch (so a restarted node keeps the team's
    mission clock), schema version.
``snapshot(id = 1, saved_at, data)``
    the node's latest :meth:`collabtask.protocol.Node.snapshot` (opaque
    bytes), replaced in place.
``executed(task_id, at)``
    every task this vehicle performed, written and committed **before** the
    node is told (``Executing``): after a crash between the two the restarted
    node is re-assigned the task by its snapshot, and the runtime reports it
    executed instead of performing it again.
``tasks(task_id, role, assignee, lead, epoch, done)``
    a readable view of the duties in the latest snapshot (``lead``,
    ``assigned``, ``monitor``, ``done``), for operators and tests; rewritten
    with each snapshot.

Every write is one transaction; WAL with ``synchronous=NORMAL`` survives a
killed process (it can lose the last transactions only on power loss, which
the ``executed`` table guards with ``synchronous=FULL`` on its own commits).
"""

from __future__ import annotations

import sqlite3
import time
from collections.abc import Iterable
from pathlib import Path

from collabtask.protocol import GroupRecord

__all__ = ["SCHEMA_VERSION", "Journal", "JournalError", "duties"]

SCHEMA_VERSION = 1

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS snapshot (
    id INTEGER PRIMARY KEY CHECK (id = 1),
    saved_at REAL NOT NULL,
    data BLOB NOT NULL
);
CREATE TABLE IF NOT EXISTS executed (task_id TEXT PRIMARY KEY, at REAL NOT NULL);
CREATE TABLE IF NOT EXISTS tasks (
    task_id TEXT PRIMARY KEY,
    role TEXT NOT NULL,
    assignee TEXT NOT NULL,
    lead TEXT NOT NULL,
    epoch INTEGER NOT NULL,
    done INTEGER NOT NULL
);
"""


class JournalError(ValueError):
    """The journal file is unusable (not SQLite, another node's, a newer schema)."""


def duties(
    node_id: str, groups: Iterable[GroupRecord]
) -> list[tuple[str, str, str, str, int, int]]:
    """Rows of the ``tasks`` table: each executable task and this node's role in it."""
    rows = []
    for g in groups:
        for s in g.slots:
            lead = s.lead or g.lead
            if s.done:
                role = "done"
            elif s.assignee == node_id:
                role = "assigned"
            elif lead == node_id:
                role = "lead"
            else:
                role = "monitor"
            rows.append((f"{g.group}/{s.index}", role, s.assignee, lead, s.epoch, int(s.done)))
        if not g.slots:
            rows.append(
                (f"{g.group}/*", "lead" if g.lead == node_id else "monitor", "", g.lead, g.epoch, 0)
            )
    return rows


class Journal:
    """One node's journal file.  Open with :meth:`open`; single writer (its node)."""

    def __init__(self, path: Path, conn: sqlite3.Connection) -> None:
        self.path = path
        self._db = conn
        self.writes = 0

    @classmethod
    def open(cls, path: str | Path, node_id: str) -> Journal:
        """Open or create ``path`` for ``node_id``; refuse another node's journal."""
        p = Path(path)
        try:
            conn = sqlite3.connect(p, isolation_level=None, timeout=5.0)
            conn.execute("PRAGMA journal_mode=WAL")
            conn.execute("PRAGMA synchronous=NORMAL")
            conn.executescript(_SCHEMA)
            meta = dict(conn.execute("SELECT key, value FROM meta").fetchall())
        except sqlite3.DatabaseError as exc:
            raise JournalError(f"{p}: not a usable journal: {exc}") from None
        owner = meta.get("node")
        if owner is not None and owner != node_id:
            conn.close()
            raise JournalError(f"{p}: journal of node {owner!r}, not {node_id!r}")
        version = int(meta.get("schema", SCHEMA_VERSION))
        if version > SCHEMA_VERSION:
            conn.close()
            raise JournalError(
                f"{p}: schema {version} is newer than this collabtask's ({SCHEMA_VERSION})"
            )
        j = cls(p, conn)
        if owner is None:
            j.set_meta("node", node_id)
            j.set_meta("schema", str(SCHEMA_VERSION))
        return j

    # ------------------------------------------------------------------ meta

    def meta(self, key: str) -> str | None:
        row = self._db.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        return None if row is None else str(row[0])

    def set_meta(self, key: str, value: str) -> None:
        self._db.execute("INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)", (key, value))

    # ------------------------------------------------------------------ snapshot

    def load_snapshot(self) -> bytes | None:
        """The latest snapshot saved, if any."""
        row = self._db.execute("SELECT data FROM snapshot WHERE id = 1").fetchone()
        return None if row is None else bytes(row[0])

    def save_snapshot(
        self, data: bytes, groups: Iterable[GroupRecord] = (), node_id: str = ""
    ) -> None:
        """Replace the snapshot (and the ``tasks`` view) in one transaction."""
        rows = duties(node_id, groups) if node_id else []
        db = self._db
        db.execute("BEGIN IMMEDIATE")
        try:
            db.execute(
                "INSERT OR REPLACE INTO snapshot (id, saved_at, data) VALUES (1, ?, ?)",
                (time.time(), data),
            )
            if node_id:
                db.execute("DELETE FROM tasks")
                db.executemany("INSERT OR REPLACE INTO tasks VALUES (?, ?, ?, ?, ?, ?)", rows)
            db.execute("COMMIT")
        except BaseException:
            db.execute("ROLLBACK")
            raise
        self.writes += 1

    # ------------------------------------------------------------------ executions

    def mark_executed(self, task_id: str, at: float) -> bool:
        """Record that this vehicle performs ``task_id`` now; False if it already had."""
        db = self._db
        db.execute("PRAGMA synchronous=FULL")
        try:
            cur = db.execute(
                "INSERT OR IGNORE INTO executed (task_id, at) VALUES (?, ?)", (task_id, at)
            )
        finally:
            db.execute("PRAGMA synchronous=NORMAL")
        self.writes += 1
        return cur.rowcount == 1

    def executed(self) -> dict[str, float]:
        """Task id -> mission time performed, of every task this vehicle performed."""
        return {str(t): float(a) for t, a in self._db.execute("SELECT task_id, at FROM executed")}

    def tasks(self) -> list[tuple[str, str, str, str, int, int]]:
        """The ``tasks`` view rows (task id, role, assignee, lead, epoch, done)."""
        return [tuple(r) for r in self._db.execute("SELECT * FROM tasks ORDER BY task_id")]

    def close(self) -> None:
        self._db.close()
