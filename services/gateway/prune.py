"""Removing finished jobs from the job store: ``placectl prune`` and the gateway's retention
(PLACE_GATEWAY_RETENTION).

A job is removed only in a finished state (placed, not_placed, failed, cancelled: never a queued or
running one) and only once it ended (``jobs.updated_at``, its last change: the finish or the cancel)
before the cutoff. With it go everything that belongs to it (store_schema.py): its events, its
demonstrations (job_blobs.demo and every job_demos row), its last checkpoint and its result
(job_blobs), and its idempotency key (the ``key`` column of its row: a resubmission with that key then
creates a new job). :func:`delete_finished` runs inside the caller's write transaction, so a prune is
all or nothing and SQLite's write lock serialises it with the gateway's own writes (a gateway that
runs meanwhile waits at most its busy timeout, 10 s). The file does not shrink: the freed pages are
reused by later jobs (``VACUUM`` on a stopped gateway's file gives them back to the disk).
"""

from __future__ import annotations

import sqlite3
from collections.abc import Sequence
from dataclasses import asdict, dataclass

from placectl.errors import OptionError
from placectl.schemas.jobs import JobState

PRUNABLE_STATES = (JobState.PLACED, JobState.NOT_PLACED, JobState.FAILED, JobState.CANCELLED)


@dataclass(frozen=True)
class PruneCounts:
    """What one prune removed: jobs, and of theirs events, demonstrations, checkpoints, results, keys."""

    jobs: int = 0
    events: int = 0
    demos: int = 0
    checkpoints: int = 0
    results: int = 0
    keys: int = 0

    def as_dict(self) -> dict[str, int]:
        return asdict(self)

    def text(self) -> str:
        """``3 jobs (41 events, 3 demos, 2 checkpoints, 2 results, 1 key)``."""
        parts = [f"{n} {name if n != 1 else name[:-1]}" for name, n in self.as_dict().items() if name != "jobs"]
        return f"{self.jobs} job{'s' if self.jobs != 1 else ''} ({', '.join(parts)})"


def prunable_states(names: Sequence[str] | None) -> tuple[JobState, ...]:
    """The states of ``--state`` (None or empty: every finished state); an OptionError naming the valid ones."""
    if not names:
        return PRUNABLE_STATES
    valid = ", ".join(s.value for s in PRUNABLE_STATES)
    states = []
    for name in names:
        state = next((s for s in JobState if s.value == name), None)
        if state is None or state not in PRUNABLE_STATES:
            why = "is not a job state" if state is None else "is not finished: queued and running jobs are never pruned"
            raise OptionError(f"--state {name!r} {why}; expected one of {valid}")
        states.append(state)
    return tuple(dict.fromkeys(states))


def delete_finished(
    conn: sqlite3.Connection, *, cutoff_s: float, states: Sequence[JobState], limit: int | None = None
) -> PruneCounts:
    """Inside a write transaction: delete the jobs in ``states`` (finished ones only) whose last change is
    before ``cutoff_s`` [Unix s] (at most ``limit`` of them, those that ended first), and every row of
    theirs; the counts."""
    if not states or any(s not in PRUNABLE_STATES for s in states):
        raise OptionError(f"prune states {[s.value for s in states]}: expected finished states only")
    if not conn.in_transaction:
        raise RuntimeError("delete_finished runs inside the caller's write transaction")
    marks = ",".join("?" * len(states))
    doomed = f"SELECT job_id FROM jobs WHERE state IN ({marks}) AND updated_at < ? ORDER BY updated_at LIMIT ?"
    args = (*(s.value for s in states), cutoff_s, -1 if limit is None else int(limit))
    counted = conn.execute(
        "SELECT COUNT(*), COUNT(b.checkpoint), COUNT(b.result), COUNT(b.demo), COUNT(j.key) FROM jobs j"
        f" LEFT JOIN job_blobs b ON b.job_id = j.job_id WHERE j.job_id IN ({doomed})",
        args,
    ).fetchone()
    jobs, checkpoints, results, first_demos, keys = (int(n) for n in counted)
    if jobs == 0:
        return PruneCounts()
    events = conn.execute(f"DELETE FROM events WHERE job_id IN ({doomed})", args).rowcount
    more_demos = conn.execute(f"DELETE FROM job_demos WHERE job_id IN ({doomed})", args).rowcount
    conn.execute(f"DELETE FROM job_blobs WHERE job_id IN ({doomed})", args)
    deleted = conn.execute(f"DELETE FROM jobs WHERE job_id IN ({doomed})", args).rowcount
    if deleted != jobs:  # one transaction holds the write lock: nothing can change in between
        raise RuntimeError(f"pruned {deleted} jobs, counted {jobs}")
    return PruneCounts(
        jobs=jobs, events=events, demos=first_demos + more_demos, checkpoints=checkpoints, results=results, keys=keys
    )
