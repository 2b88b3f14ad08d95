"""The job store's connection: one SQLite file, its write transactions and the events they commit.

Every operation of the store is one ``BEGIN IMMEDIATE`` transaction (:meth:`StoreConnection.transaction`),
so it happens entirely or not at all and two connections (two threads, or two processes on one file)
are serialised by SQLite's write lock. Events appended inside a transaction are kept once it commits,
for :meth:`StoreConnection.drain_events`, so the gateway publishes exactly what was stored. ``clock``
gives the time [Unix s] so that tests can expire leases without sleeping. Used from one thread (the
connection belongs to that thread).

The operations are built on it: the learners' in :mod:`placectl.gateway.leases`, the users' in
:mod:`placectl.gateway.store`.
"""

from __future__ import annotations

import contextlib
import json
import sqlite3
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Self

from pydantic import ValidationError

from placectl.errors import InputError, NotFoundError
from placectl.gateway.store_schema import is_read_only, open_database
from placectl.schemas.jobs import ProgressEvent
from placectl.schemas.keys import validate_id
from placectl.settings_util import first_error_line

Clock = Callable[[], float]


def no_such_job(job_id: str) -> NotFoundError:
    """The refusal of an operation on a job id this store does not hold."""
    return NotFoundError(f"no job {job_id!r} in this gateway's store: give a job id as submit or list returned it")


class StoreConnection:
    """The open database of a store, its clock, and the events of its committed transactions."""

    def __init__(self, path: str | Path, *, clock: Clock = time.time, max_bytes: int | None = None) -> None:
        self.path, self._clock = Path(path), clock
        self._conn = open_database(self.path, max_bytes=max_bytes)
        self.read_only = is_read_only(self._conn)
        self._txn_events: list[ProgressEvent] = []
        self._committed_events: list[ProgressEvent] = []

    def close(self) -> None:
        self._conn.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def now(self) -> float:
        """The store's clock [Unix s]."""
        return float(self._clock())

    @contextlib.contextmanager
    def transaction(self) -> Iterator[sqlite3.Connection]:
        """One write transaction: committed on leaving the block, rolled back on an exception."""
        self._conn.execute("BEGIN IMMEDIATE")
        try:
            yield self._conn
            self._conn.execute("COMMIT")
        except BaseException:
            self._txn_events.clear()
            if self._conn.in_transaction:
                self._conn.execute("ROLLBACK")
            raise
        self._committed_events.extend(self._txn_events)
        self._txn_events.clear()

    def drain_events(self) -> list[ProgressEvent]:
        """The events committed since the last call, in order (the gateway publishes them)."""
        events, self._committed_events = self._committed_events, []
        return events

    def row(self, job_id: str) -> sqlite3.Row:
        """The jobs row of ``job_id``; NotFoundError if there is none."""
        row = self._conn.execute(
            "SELECT * FROM jobs WHERE job_id = ?", (validate_id(job_id, what="job id"),)
        ).fetchone()
        if row is None:
            raise no_such_job(job_id)
        return row

    def append_event(self, job_id: str, kind: str, data: dict | None = None) -> ProgressEvent:
        """Append the job's next event (number = the job's next_seq); inside a transaction of the caller's
        or in its own one."""
        validate_id(job_id, what="job id")
        if not self._conn.in_transaction:
            with self.transaction():
                return self.append_event(job_id, kind, data)
        try:
            event = ProgressEvent(job_id=job_id, seq=0, kind=kind, at=self.now(), data=data or {})
        except ValidationError as exc:
            raise InputError(f"event of job {job_id}: {first_error_line(exc)}") from None
        got = self._conn.execute(
            "UPDATE jobs SET next_seq = next_seq + 1 WHERE job_id = ? RETURNING next_seq - 1", (job_id,)
        ).fetchone()
        if got is None:
            raise no_such_job(job_id)
        event = event.model_copy(update={"seq": int(got[0])})
        self._conn.execute(
            "INSERT INTO events (job_id, seq, kind, at, data) VALUES (?, ?, ?, ?, ?)",
            (job_id, event.seq, event.kind, event.at, json.dumps(event.data, allow_nan=False)),
        )
        self._txn_events.append(event)
        return event
