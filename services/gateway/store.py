"""The job store: jobs, their numbered events, checkpoints and results in one SQLite file (stdlib sqlite3).

Every operation is one transaction (:mod:`placectl.gateway.store_connection`: the connection, its
transactions, the committed events, the clock). The store answers with the gateway's reply models
(schemas/jobs.py); refusals are PlaceErrors with one-line messages. Every identifier passes
``validate_id`` before it reaches a query.

The learners' side (claim, renew, progress, checkpoint, finish, lease expiry) is in
:mod:`placectl.gateway.leases`; this module is submission, listing and reading.
"""

from __future__ import annotations

import hashlib
import json
import secrets
import sqlite3
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from placectl.errors import DemoTooLargeError, OptionError, RefusedError
from placectl.gateway.leases import LeaseOps
from placectl.gateway.prune import PRUNABLE_STATES, PruneCounts, delete_finished
from placectl.gateway.store_connection import Clock
from placectl.schemas.demo_files import DemoFile
from placectl.schemas.jobs import (
    ACTIVE_STATES,
    MAX_EVENTS_PER_REPLY,
    MAX_LIST_JOBS,
    CancelReply,
    EventsReply,
    JobOptions,
    JobState,
    JobSummary,
    ProgressEvent,
    ResultReply,
    ShowReply,
    SubmitReply,
)
from placectl.schemas.keys import validate_id
from placectl.settings_util import DEFAULT_MAX_DEMO_BYTES

DEFAULT_MAX_JOBS_PER_CLIENT = 20
JOB_ID_PREFIX = "job-"


@dataclass(frozen=True)
class StoreLimits:
    """What one store accepts (the gateway's settings)."""

    max_demo_bytes: int = DEFAULT_MAX_DEMO_BYTES
    max_jobs_per_client: int = DEFAULT_MAX_JOBS_PER_CLIENT
    max_db_bytes: int | None = None  # the database file grows to at most about this size (None: the disk's)


def new_job_id() -> str:
    """``job-`` and 12 random hex digits (a key chunk: passes validate_id)."""
    return JOB_ID_PREFIX + secrets.token_hex(6)


_SUMMARY_COLUMNS = [
    "job_id",
    "key",
    "client",
    "filename",
    "state",
    "created_at",
    "updated_at",
    "iterations",
    "rollouts",
    "best_cost",
]
_SUMMARY_COLUMNS += ["first_placed_rollout", "claimed_by", "error"]
_SHOW_COLUMNS = ["demo_bytes", "demo_sha256", "claims", "lease_expires_at", "checkpoint_iteration", "next_seq"]


def summary_of(row: sqlite3.Row) -> JobSummary:
    """A jobs row as the listed summary (``placed`` is stored as 0/1/NULL; a wait for sim workers is shown
    only while the job runs)."""
    placed = None if row["placed"] is None else bool(row["placed"])
    waiting = row["waiting_since"] if row["state"] == JobState.RUNNING.value else None
    return JobSummary(
        **{name: row[name] for name in _SUMMARY_COLUMNS}, placed=placed, waiting_for_workers_since=waiting
    )


class JobStore(LeaseOps):
    """Jobs in one SQLite file. Open with a path; :meth:`close` when done (or use ``with``).

    Users: submit, get, list, cancel, events, result. Learners (LeaseOps): claim, renew, progress,
    checkpoint, finish; requeue_expired.
    """

    def __init__(self, path: str | Path, *, limits: StoreLimits = StoreLimits(), clock: Clock = time.time) -> None:
        super().__init__(path, clock=clock, max_bytes=limits.max_db_bytes)
        self.limits = limits

    def submit(
        self,
        *,
        client: str,
        demo: bytes,
        filename: str,
        options: JobOptions,
        key: str | None = None,
        more_demos: list[DemoFile] = (),
    ) -> SubmitReply:
        """Store a new queued job; with ``key``, the same client's resubmission re-attaches (created False).
        ``more_demos``: further demonstrations of the same task, kept in order (table job_demos)."""
        validate_id(client, what="client id")
        if key is not None:
            validate_id(key, what="job key")
        total = len(demo) + sum(len(m.data) for m in more_demos)
        if total > self.limits.max_demo_bytes:
            what = "file is" if not more_demos else f"the {1 + len(more_demos)} files are"
            raise DemoTooLargeError(
                f"{what} {total} bytes, over the gateway's limit of {self.limits.max_demo_bytes} bytes"
                " (PLACE_MAX_DEMO_BYTES)",
                source=filename,
            )
        sha256, options_json = hashlib.sha256(demo).hexdigest(), options.model_dump_json()
        more_sha = [hashlib.sha256(m.data).hexdigest() for m in more_demos]
        with self.transaction() as conn:
            if key is not None:
                old = conn.execute("SELECT * FROM jobs WHERE client = ? AND key = ?", (client, key)).fetchone()
                if old is not None:
                    old_more = [hashlib.sha256(m.data).hexdigest() for m in self.more_demos(old["job_id"])]
                    if (old["demo_sha256"], old["options"], old_more) != (sha256, options_json, more_sha):
                        raise RefusedError(
                            f"key {key!r} of client {client!r} names job {old['job_id']} submitted with another "
                            "demonstration or other options; resubmit the same request to re-attach, or use a new key"
                        )
                    return SubmitReply(job_id=old["job_id"], created=False, state=old["state"])
            active = conn.execute(
                f"SELECT COUNT(*) FROM jobs WHERE client = ? AND state IN ({','.join('?' * len(ACTIVE_STATES))})",
                (client, *(s.value for s in ACTIVE_STATES)),
            ).fetchone()[0]
            limit = self.limits.max_jobs_per_client
            if active >= limit:
                raise RefusedError(
                    f"client {client} has {active} jobs queued or running;"
                    f" the limit is {limit} (PLACE_MAX_JOBS_PER_CLIENT)"
                )
            job_id, now = new_job_id(), self.now()
            while conn.execute("SELECT 1 FROM jobs WHERE job_id = ?", (job_id,)).fetchone():
                job_id = new_job_id()
            conn.execute(
                "INSERT INTO jobs (job_id, client, key, filename, demo_sha256, demo_bytes, options, state,"
                " created_at, updated_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (job_id, client, key, filename, sha256, len(demo), options_json, JobState.QUEUED.value, now, now),
            )
            conn.execute("INSERT INTO job_blobs (job_id, demo) VALUES (?, ?)", (job_id, demo))
            conn.executemany(
                "INSERT INTO job_demos (job_id, pos, filename, demo) VALUES (?, ?, ?, ?)",
                [(job_id, pos, m.filename, m.data) for pos, m in enumerate(more_demos, 1)],
            )
            self.append_event(
                job_id, "submitted", {"client": client, "key": key, "filename": filename[:200], "demo_bytes": len(demo)}
            )
        return SubmitReply(job_id=job_id, created=True, state=JobState.QUEUED)

    def get(self, job_id: str) -> ShowReply:
        """Everything about one job but its blobs."""
        row = self.row(job_id)
        return ShowReply(
            job=summary_of(row),
            options=JobOptions.model_validate_json(row["options"]),
            **{name: row[name] for name in _SHOW_COLUMNS},
        )

    def list(
        self, *, state: JobState | str | None = None, client: str | None = None, limit: int = 100
    ) -> list[JobSummary]:
        """Jobs, newest first, optionally only those in ``state`` and/or of ``client``."""
        if not 1 <= limit <= MAX_LIST_JOBS:
            raise OptionError(f"list limit {limit} out of range: expected 1 to {MAX_LIST_JOBS} jobs")
        where, args = [], []
        if state is not None:
            if state not in {s.value for s in JobState}:
                raise OptionError(f"job state {state!r}: expected one of {', '.join(s.value for s in JobState)}")
            where.append("state = ?")
            args.append(JobState(state).value)
        if client is not None:
            where.append("client = ?")
            args.append(validate_id(client, what="client id"))
        sql = (
            "SELECT * FROM jobs"
            + (f" WHERE {' AND '.join(where)}" if where else "")
            + " ORDER BY queue_pos DESC LIMIT ?"
        )
        return [summary_of(row) for row in self._conn.execute(sql, (*args, limit))]

    def cancel(self, job_id: str) -> CancelReply:
        """queued / running -> cancelled (a running job's learner learns it at its next renew); else unchanged."""
        validate_id(job_id, what="job id")
        with self.transaction() as conn:
            row = self.row(job_id)
            state = JobState(row["state"])
            if state not in ACTIVE_STATES:
                why = "was already cancelled" if state is JobState.CANCELLED else f"already finished ({state.value})"
                return CancelReply(
                    job_id=job_id, cancelled=False, state=state, message=f"job {job_id} {why}; nothing to cancel"
                )
            conn.execute(
                "UPDATE jobs SET state = ?, lease_expires_at = NULL, updated_at = ? WHERE job_id = ?",
                (JobState.CANCELLED.value, self.now(), job_id),
            )
            self.append_event(job_id, "cancelled", {"was": state.value, "learner_id": row["claimed_by"]})
        return CancelReply(
            job_id=job_id,
            cancelled=True,
            state=JobState.CANCELLED,
            message=f"job {job_id} cancelled (was {state.value})",
        )

    def events(self, job_id: str, from_seq: int = 0, limit: int = MAX_EVENTS_PER_REPLY) -> EventsReply:
        """The job's events numbered ``from_seq`` and up, at most ``limit`` of them, in order."""
        row = self.row(job_id)
        if from_seq < 0 or not 1 <= limit <= MAX_EVENTS_PER_REPLY:
            raise OptionError(
                f"events from {from_seq}, limit {limit}: expected from >= 0 and 1 to {MAX_EVENTS_PER_REPLY} events"
            )
        rows = self._conn.execute(
            "SELECT seq, kind, at, data FROM events WHERE job_id = ? AND seq >= ? ORDER BY seq LIMIT ?",
            (job_id, from_seq, limit),
        ).fetchall()
        events = [
            ProgressEvent(job_id=job_id, seq=r["seq"], kind=r["kind"], at=r["at"], data=json.loads(r["data"]))
            for r in rows
        ]
        return EventsReply(job_id=job_id, events=events, next_seq=row["next_seq"], state=row["state"])

    def result(self, job_id: str) -> ResultReply:
        """The learner's result of a finished job (None before it finished, and for cancelled jobs)."""
        row = self.row(job_id)
        blob = self._conn.execute("SELECT result FROM job_blobs WHERE job_id = ?", (job_id,)).fetchone()
        summary = json.loads(row["summary"]) if row["summary"] else {}
        return ResultReply(
            job_id=job_id,
            state=row["state"],
            result=None if blob is None else blob["result"],
            summary=summary,
            error=row["error"],
        )

    def demo(self, job_id: str) -> bytes:
        """The demonstration file of a job, as submitted."""
        self.row(job_id)
        return bytes(self._conn.execute("SELECT demo FROM job_blobs WHERE job_id = ?", (job_id,)).fetchone()["demo"])

    def prune(
        self, older_than_s: float, states: Sequence[JobState] = PRUNABLE_STATES, limit: int | None = None
    ) -> PruneCounts:
        """Remove the jobs in ``states`` (finished ones only) that ended over ``older_than_s`` ago (at most
        ``limit``, the first ended), with everything that belongs to them, in one transaction
        (:mod:`placectl.gateway.prune`)."""
        with self.transaction() as conn:
            return delete_finished(conn, cutoff_s=self.now() - older_than_s, states=states, limit=limit)

    def counts(self) -> dict[str, int]:
        """Jobs per state (for the gateway's start line)."""
        return {r["state"]: r["n"] for r in self._conn.execute("SELECT state, COUNT(*) AS n FROM jobs GROUP BY state")}
