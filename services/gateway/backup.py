"""A consistent copy of a job database while its gateway runs: ``placectl backup FILE``.

SQLite's online backup (``sqlite3.Connection.backup``, all pages in one step) copies the file as of one
read transaction: in WAL mode that read takes no lock from the gateway (its writes go on into the WAL
meanwhile) and sees every transaction committed before it, none after, so the copy holds each job whole
with all its events, checkpoint and result as they were at that instant. The source is opened
read-only (``mode=ro``), never created, and must be a placectl job database. The copy is written to a
temporary file next to FILE, checked (``PRAGMA quick_check``), put in rollback-journal mode (one
self-contained file; a gateway started on it switches it to WAL again), synced and renamed to FILE: a
failed or interrupted backup leaves no half-written FILE. An existing FILE is refused unless
``force``.
"""

from __future__ import annotations

import os
import sqlite3
import time
from dataclasses import dataclass
from pathlib import Path

from placectl.errors import NotFoundError, OptionError, UnavailableError
from placectl.gateway.store_schema import BUSY_TIMEOUT_S, SCHEMA_VERSION


@dataclass(frozen=True)
class BackupInfo:
    """What a backup copied: jobs, events, the copy's size [bytes] and how long it took [s]."""

    path: Path
    jobs: int
    events: int
    size_bytes: int
    took_s: float


def open_existing(db: Path) -> sqlite3.Connection:
    """The job database at ``db``, read-only; NotFoundError / OptionError in one line when it is none."""
    if not db.is_file():
        what = "is a directory" if db.is_dir() else "does not exist"
        raise NotFoundError(
            f"job database {str(db)!r} {what}: give --db the file the gateway uses (PLACE_GATEWAY_DB; "
            "placectl up's is .placectl/jobs.sqlite3)"
        )
    try:
        conn = sqlite3.connect(f"{db.resolve().as_uri()}?mode=ro", uri=True, timeout=BUSY_TIMEOUT_S)
        row = conn.execute("SELECT version FROM schema_version").fetchone()
    except sqlite3.DatabaseError as exc:
        raise OptionError(f"{str(db)!r} is not a placectl job database ({exc}): give --db the gateway's") from None
    if row is None or row[0] != SCHEMA_VERSION:
        conn.close()
        found = "no schema version" if row is None else f"schema version {row[0]}"
        raise OptionError(f"job database {str(db)!r} has {found}; this placectl reads version {SCHEMA_VERSION}")
    return conn


def check_destination(dest: Path, db: Path, *, force: bool) -> None:
    """FILE is new (or ``force``), not the database itself, in an existing directory."""
    if dest.is_dir():
        raise OptionError(f"backup FILE {str(dest)!r} is a directory: give a file name such as jobs-backup.sqlite3")
    if not dest.parent.is_dir():
        raise OptionError(f"backup FILE {str(dest)!r}: directory {str(dest.parent)!r} does not exist")
    if dest.exists() and db.exists() and dest.resolve() == db.resolve():
        raise OptionError(f"backup FILE {str(dest)!r} is the database itself: give another file name")
    if dest.exists() and not force:
        raise OptionError(f"backup FILE {str(dest)!r} exists: give a new file name, or --force to replace it")


def backup_database(db: Path, dest: Path, *, force: bool = False) -> BackupInfo:
    """Copy the job database ``db`` to ``dest`` consistently, while a gateway may be writing it."""
    db, dest = Path(db), Path(dest)
    check_destination(dest, db, force=force)
    t0 = time.monotonic()
    source = open_existing(db)
    partial = dest.with_name(f".{dest.name}.partial-{os.getpid()}")
    try:
        target = sqlite3.connect(str(partial), isolation_level=None)
        try:
            source.backup(target)  # pages=-1: every page in one step, under one read transaction
            target.execute("PRAGMA journal_mode=DELETE")
            problems = [r[0] for r in target.execute("PRAGMA quick_check")]
            if problems != ["ok"]:
                raise UnavailableError(f"the copy of {str(db)!r} failed its check: {problems[0]}; nothing written")
            jobs = target.execute("SELECT COUNT(*) FROM jobs").fetchone()[0]
            events = target.execute("SELECT COUNT(*) FROM events").fetchone()[0]
        finally:
            target.close()
        with open(partial, "rb+") as fh:
            os.fsync(fh.fileno())
        for stale in (Path(f"{dest}-wal"), Path(f"{dest}-shm")):  # another database's WAL must not meet the copy
            stale.unlink(missing_ok=True)
        os.replace(partial, dest)
        dir_fd = os.open(dest.parent, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
    except (sqlite3.Error, OSError) as exc:
        raise UnavailableError(f"backup of {str(db)!r} to {str(dest)!r} failed ({exc}); nothing written") from None
    finally:
        source.close()
        for leftover in (partial, Path(f"{partial}-journal")):
            leftover.unlink(missing_ok=True)
    return BackupInfo(dest, int(jobs), int(events), dest.stat().st_size, time.monotonic() - t0)
