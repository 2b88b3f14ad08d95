"""The SQLite schema of the job store, and opening a database file safely.

One file (default ``./placectl-jobs.sqlite3``) in WAL mode with ``synchronous=FULL``: a transaction is
on disk when COMMIT returns, so a job acknowledged to a client survives a crash of the gateway (SIGKILL)
and of the machine. Tables:

    schema_version  one row: the layout version of this file (SCHEMA_VERSION)
    jobs            one row per job: state, lease, progress summary; ``queue_pos`` is submission order
    job_blobs       the large parts of a job: demonstration, latest checkpoint, result
    job_demos       (job_id, pos) -> filename, demo: a job's further demonstrations of the same task (pos 1, 2,
                    ...; the first is job_blobs.demo), none for a job of one
    events          (job_id, seq) -> kind, time, JSON data: every job's numbered progress events

A file that cannot be written (read-only file system or file) is opened read-only: a gateway on it
serves every job and refuses every write (``store_unwritable``, exit 13).

A file written by a newer placectl (higher version) is refused rather than misread; one of version 1
gets the column version 2 added (``jobs.waiting_since``: since when a running job's learner waits for
sim workers, Unix time) when it is opened, and one of version 1 or 2 the table of version 3 (``job_demos``).
"""

from __future__ import annotations

import sqlite3
from pathlib import Path

from placectl.errors import InputError

SCHEMA_VERSION = 3
BUSY_TIMEOUT_S = 10.0

_DDL = """
CREATE TABLE schema_version (version INTEGER NOT NULL);
CREATE TABLE jobs (
    queue_pos INTEGER PRIMARY KEY AUTOINCREMENT,
    job_id TEXT NOT NULL UNIQUE,
    client TEXT NOT NULL,
    key TEXT,
    filename TEXT NOT NULL,
    demo_sha256 TEXT NOT NULL,
    demo_bytes INTEGER NOT NULL,
    options TEXT NOT NULL,
    state TEXT NOT NULL,
    created_at REAL NOT NULL,
    updated_at REAL NOT NULL,
    claimed_by TEXT,
    previous_holder TEXT,
    lease_expires_at REAL,
    claims INTEGER NOT NULL DEFAULT 0,
    iterations INTEGER NOT NULL DEFAULT 0,
    rollouts INTEGER NOT NULL DEFAULT 0,
    best_cost REAL,
    placed INTEGER,
    first_placed_rollout INTEGER,
    error TEXT,
    summary TEXT,
    checkpoint_iteration INTEGER,
    waiting_since REAL,
    next_seq INTEGER NOT NULL DEFAULT 0,
    UNIQUE (client, key)
);
CREATE INDEX jobs_by_state ON jobs (state, queue_pos);
CREATE INDEX jobs_by_client ON jobs (client, state);
CREATE TABLE job_blobs (
    job_id TEXT PRIMARY KEY REFERENCES jobs (job_id),
    demo BLOB NOT NULL,
    checkpoint BLOB,
    result BLOB
);
CREATE TABLE job_demos (
    job_id TEXT NOT NULL REFERENCES jobs (job_id),
    pos INTEGER NOT NULL,
    filename TEXT NOT NULL,
    demo BLOB NOT NULL,
    PRIMARY KEY (job_id, pos)
) WITHOUT ROWID;
CREATE TABLE events (
    job_id TEXT NOT NULL REFERENCES jobs (job_id),
    seq INTEGER NOT NULL,
    kind TEXT NOT NULL,
    at REAL NOT NULL,
    data TEXT NOT NULL,
    PRIMARY KEY (job_id, seq)
) WITHOUT ROWID;
"""


_JOB_DEMOS_DDL = _DDL[_DDL.index("CREATE TABLE job_demos") : _DDL.index("CREATE TABLE events")].rstrip().rstrip(";")
MIGRATIONS = {1: ["ALTER TABLE jobs ADD COLUMN waiting_since REAL", _JOB_DEMOS_DDL], 2: [_JOB_DEMOS_DDL]}
"""version -> the statements that bring a file of that version to SCHEMA_VERSION."""


def _refuse(path: Path, why: str) -> InputError:
    return InputError(
        f"job database {str(path)!r} {why}: give a placectl job database (--db / PLACE_GATEWAY_DB) or a new file name"
    )


def open_database(path: str | Path, *, max_bytes: int | None = None) -> sqlite3.Connection:
    """Open (creating if needed) a job database; the connection is in autocommit mode (explicit BEGIN).

    ``max_bytes``: the file may grow to about this many bytes (``PRAGMA max_page_count``; never below
    its size now); a write past it fails with SQLITE_FULL, as on a full disk. A file that cannot be
    written (a read-only file system, a read-only file) is opened read-only (:func:`is_read_only`): every
    read works, every write fails with SQLITE_READONLY."""
    path = Path(path)
    if path.is_dir():
        raise _refuse(path, "is a directory")
    if not path.parent.is_dir():
        raise _refuse(path, f"cannot be created: directory {str(path.parent)!r} does not exist")
    try:
        conn = sqlite3.connect(str(path), timeout=BUSY_TIMEOUT_S, isolation_level=None)
    except sqlite3.Error as exc:
        if path.is_file():
            return _open_read_only(path)
        raise _refuse(path, f"cannot be opened ({exc})") from None
    try:
        conn.row_factory = sqlite3.Row
        if conn.execute("PRAGMA journal_mode=WAL").fetchone()[0].lower() != "wal":
            raise _refuse(path, "cannot use write-ahead logging (on a network file system?)")
        conn.execute("PRAGMA synchronous=FULL")
        conn.execute("PRAGMA foreign_keys=ON")
        _create_or_check(conn, path)
        if max_bytes is not None:
            page_bytes = conn.execute("PRAGMA page_size").fetchone()[0]
            conn.execute(f"PRAGMA max_page_count = {max(1, int(max_bytes) // page_bytes)}")
    except sqlite3.DatabaseError as exc:
        conn.close()
        if _unwritable(exc) and path.is_file():
            return _open_read_only(path)
        raise _refuse(path, f"is not a usable SQLite database ({exc})") from None
    except BaseException:
        conn.close()
        raise
    return conn


def _unwritable(exc: sqlite3.Error) -> bool:
    return getattr(exc, "sqlite_errorcode", 0) & 0xFF in (sqlite3.SQLITE_READONLY, sqlite3.SQLITE_CANTOPEN)


UNWRITABLE = {
    sqlite3.SQLITE_FULL: (
        "is full",
        "retry once space is freed (placectl prune, PLACE_GATEWAY_RETENTION, more disk)",
    ),
    sqlite3.SQLITE_READONLY: ("is read-only", "retry once the database is writable again"),
}


def unwritable_reason(exc: BaseException) -> tuple[str, str] | None:
    """(why, what to do) if a write failed because the store takes no writes at all: SQLITE_FULL (the
    disk, or the ``max_bytes`` limit) or SQLITE_READONLY; None for any other error."""
    code = getattr(exc, "sqlite_errorcode", 0) & 0xFF if isinstance(exc, sqlite3.Error) else 0
    return UNWRITABLE.get(code)


def _open_read_only(path: Path) -> sqlite3.Connection:
    """An existing database nobody may write (read-only file system or file): ``mode=ro``; ``immutable=1``
    when its WAL index cannot be created either (nobody can change the file, so nothing is missed)."""
    for flags in ("mode=ro", "immutable=1"):
        try:
            conn = sqlite3.connect(f"{path.resolve().as_uri()}?{flags}", uri=True, timeout=BUSY_TIMEOUT_S)
        except sqlite3.Error:
            continue
        try:
            conn.isolation_level, conn.row_factory = None, sqlite3.Row
            row = conn.execute("SELECT version FROM schema_version").fetchone()
        except sqlite3.DatabaseError as exc:
            conn.close()
            if flags == "mode=ro" and _unwritable(exc):
                continue
            raise _refuse(path, f"is read-only and not a usable job database ({exc})") from None
        if row is None or row[0] != SCHEMA_VERSION:
            conn.close()
            found = "no version" if row is None else f"schema version {row[0]}"
            raise _refuse(path, f"is read-only and has {found}; this placectl reads version {SCHEMA_VERSION}")
        return conn
    raise _refuse(path, "cannot be opened, not even read-only")


def is_read_only(conn: sqlite3.Connection) -> bool:
    """Whether the connection cannot write its database (a read-only file system or file): a write that
    changes nothing, rolled back, is refused with SQLITE_READONLY."""
    try:
        conn.execute("BEGIN IMMEDIATE")
        conn.execute("UPDATE schema_version SET version = version")
    except sqlite3.OperationalError as exc:
        if not _unwritable(exc):
            raise
        return True
    finally:
        if conn.in_transaction:
            conn.execute("ROLLBACK")
    return False


def _create_or_check(conn: sqlite3.Connection, path: Path) -> None:
    conn.execute("BEGIN IMMEDIATE")
    try:
        tables = {row[0] for row in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        if "schema_version" not in tables:
            if tables - {"sqlite_sequence"}:
                raise _refuse(path, f"has other tables ({', '.join(sorted(tables))}) and no placectl schema version")
            for statement in filter(str.strip, _DDL.split(";")):  # executescript would COMMIT first
                conn.execute(statement)
            conn.execute("INSERT INTO schema_version (version) VALUES (?)", (SCHEMA_VERSION,))
        else:
            row = conn.execute("SELECT version FROM schema_version").fetchone()
            if row is not None and row[0] in MIGRATIONS:
                for statement in MIGRATIONS[row[0]]:
                    conn.execute(statement)
                conn.execute("UPDATE schema_version SET version = ?", (SCHEMA_VERSION,))
                row = (SCHEMA_VERSION,)
            if row is None or row[0] != SCHEMA_VERSION:
                found = "no version" if row is None else f"schema version {row[0]}"
                raise _refuse(path, f"has {found}; this placectl reads version {SCHEMA_VERSION}")
        conn.execute("COMMIT")
    except BaseException:
        conn.execute("ROLLBACK")
        raise
