"""The learners' side of the job store: claim a job for a lease, renew it, report progress, checkpoint, finish.

A job is held by exactly one learner at a time. :meth:`LeaseOps.claim` takes the oldest queued job, or
a running job whose lease has expired, with a single ``UPDATE ... WHERE`` whose condition re-checks
"queued, or running with an expired lease" on the row it changes: of two concurrent claimers (even on
two connections) only one can change a given row, the other takes the next job or none.

A learner keeps its job by renewing the lease before it expires. A lease that expired is lost only
once the job is taken away: by :meth:`LeaseOps.requeue_expired` (the gateway calls it every second:
running -> queued, event "requeued") or by another learner's claim (events "requeued" then "claimed").
Until then the late learner still holds the job (nobody else works on it) and may renew it. Progress,
checkpoints and the finish are accepted only from the holder; the next learner gets the latest
checkpoint with the job and resumes from it. A cancelled job answers its learner's next renew with
``cancelled`` and refuses its progress.

Built on :class:`placectl.gateway.store_connection.StoreConnection` (the connection, ``transaction``,
``row``, ``append_event`` and ``now``); :class:`placectl.gateway.store.JobStore` adds the users' side.
"""

from __future__ import annotations

import json
import math
import sqlite3

from placectl.errors import InputError, RefusedError
from placectl.gateway.store_connection import StoreConnection
from placectl.schemas.demo_files import DemoFile
from placectl.schemas.jobs import (
    MAX_LEASE_S,
    MAX_STATE_BYTES,
    WAITING_FIELD,
    ClaimedJob,
    JobAck,
    JobOptions,
    JobState,
    RenewReply,
)
from placectl.schemas.keys import validate_id

FINISH_STATES = (JobState.PLACED, JobState.NOT_PLACED, JobState.FAILED)
DEFAULT_MAX_CLAIMS = 3
MAX_MAX_CLAIMS = 1000
_CLAIMABLE = "(state = 'queued' OR (state = 'running' AND lease_expires_at < :now))"
CLAIM_SQL = f"""
UPDATE jobs SET state = 'running', previous_holder = claimed_by, claimed_by = :learner,
                lease_expires_at = :expires, claims = claims + 1, updated_at = :now, waiting_since = NULL
WHERE queue_pos = (SELECT queue_pos FROM jobs WHERE {_CLAIMABLE} ORDER BY queue_pos LIMIT 1) AND {_CLAIMABLE}
RETURNING job_id, previous_holder, claims, filename, options, checkpoint_iteration
"""
REQUEUE_SQL = """
UPDATE jobs SET state = 'queued', previous_holder = claimed_by, claimed_by = NULL, lease_expires_at = NULL,
    updated_at = :now
WHERE state = 'running' AND lease_expires_at < :now
RETURNING job_id, previous_holder
"""
STALE_CLAIMS_SQL = """
SELECT COUNT(*) FROM events WHERE job_id = :job AND kind = 'claimed' AND seq > COALESCE(
    (SELECT MAX(seq) FROM events WHERE job_id = :job AND kind = 'checkpoint'), -1)
"""
POISON_SQL = """
UPDATE jobs SET state = 'failed', claimed_by = NULL, lease_expires_at = NULL, error = :error, summary = :summary,
    updated_at = :now
WHERE job_id = :job
"""
# progress field -> (jobs column, accepted types): the summary a listing shows
SUMMARY_FIELDS = {
    "iteration": ("iterations", (int,)),
    "iterations": ("iterations", (int,)),
    "rollouts": ("rollouts", (int,)),
    "best_cost": ("best_cost", (int, float)),
    "placed": ("placed", (bool,)),
    "first_placed_rollout": ("first_placed_rollout", (int,)),
    WAITING_FIELD: ("waiting_since", (int, float, type(None))),
}


def check_ids(job_id: str, learner_id: str) -> None:
    """Both identifiers pass validate_id (before any SQL runs)."""
    validate_id(job_id, what="job id")
    validate_id(learner_id, what="learner id")


def check_lease(lease_s: float) -> float:
    if not (isinstance(lease_s, (int, float)) and math.isfinite(lease_s) and 0 < lease_s <= MAX_LEASE_S):
        raise InputError(f"lease {lease_s!r} s out of range: expected 0 < lease <= {MAX_LEASE_S:g} s")
    return float(lease_s)


def summary_updates(data: dict) -> dict[str, object]:
    """The jobs columns a report updates (values of the wrong type are left out). Any report without
    ``waiting_for_workers_since`` (an iteration's, a finish) says the job no longer waits for sim workers."""
    updates: dict[str, object] = {"waiting_since": None}
    for name, value in data.items():
        column, types = SUMMARY_FIELDS.get(name, (None, ()))
        if column is not None and type(value) in types and not (isinstance(value, float) and not math.isfinite(value)):
            updates[column] = int(value) if column == "placed" else value
    return updates


class LeaseOps(StoreConnection):
    """Claim, renew, progress, checkpoint, finish, requeue_expired (see the module docstring)."""

    def claim(self, learner_id: str, lease_s: float, max_claims: int = DEFAULT_MAX_CLAIMS) -> ClaimedJob | None:
        """Hand the oldest claimable job to ``learner_id`` for ``lease_s``; None when there is none. A job
        already claimed ``max_claims`` times since its last checkpoint fails instead (:meth:`_fail_poison`)
        and the next one is taken."""
        validate_id(learner_id, what="learner id")
        lease_s = check_lease(lease_s)
        if not (isinstance(max_claims, int) and 1 <= max_claims <= MAX_MAX_CLAIMS):
            raise InputError(f"max_claims {max_claims!r}: expected an integer from 1 to {MAX_MAX_CLAIMS}")
        with self.transaction() as conn:
            now = self.now()
            while True:
                got = conn.execute(CLAIM_SQL, {"learner": learner_id, "expires": now + lease_s, "now": now}).fetchone()
                if got is None:
                    return None
                job_id = got["job_id"]
                if got["previous_holder"] is not None:
                    self.append_event(
                        job_id, "requeued", {"learner_id": got["previous_holder"], "reason": "lease expired"}
                    )
                stale = conn.execute(STALE_CLAIMS_SQL, {"job": job_id}).fetchone()[0]
                if stale < max_claims:
                    break
                self._fail_poison(job_id, got["claims"], stale + 1, max_claims)
            blobs = conn.execute("SELECT demo, checkpoint FROM job_blobs WHERE job_id = ?", (job_id,)).fetchone()
            more_demos = self.more_demos(job_id)
            self.append_event(
                job_id,
                "claimed",
                {
                    "learner_id": learner_id,
                    "claims": got["claims"],
                    "lease_s": lease_s,
                    "checkpoint_iteration": got["checkpoint_iteration"],
                },
            )
        return ClaimedJob(
            job_id=job_id,
            demo=bytes(blobs["demo"]),
            filename=got["filename"],
            more_demos=more_demos,
            options=JobOptions.model_validate_json(got["options"]),
            checkpoint=None if blobs["checkpoint"] is None else bytes(blobs["checkpoint"]),
            checkpoint_iteration=got["checkpoint_iteration"],
            lease_s=lease_s,
            claims=got["claims"],
        )

    def _fail_poison(self, job_id: str, claims: int, stale: int, max_claims: int) -> None:
        """Inside the claim's transaction: fail a job claimed ``stale`` times without progress (event "finished")."""
        error = (
            f"claimed {stale} times by learners that did not report progress (PLACE_GATEWAY_MAX_CLAIMS={max_claims})"
        )
        summary = {"claims": claims, "claims_without_progress": stale, "max_claims": max_claims}
        self._conn.execute(
            POISON_SQL, {"job": job_id, "error": error, "summary": json.dumps(summary), "now": self.now()}
        )
        self.append_event(job_id, "finished", {**summary, "state": JobState.FAILED.value, "error": error})

    def more_demos(self, job_id: str) -> list[DemoFile]:
        """A job's further demonstrations, in the order submitted (empty for a job of one)."""
        rows = self._conn.execute("SELECT filename, demo FROM job_demos WHERE job_id = ? ORDER BY pos", (job_id,))
        return [DemoFile(data=bytes(r["demo"]), filename=r["filename"]) for r in rows]

    def requeue_expired(self) -> list[str]:
        """Running jobs whose lease expired go back to the queue (event "requeued"); their ids."""
        with self.transaction() as conn:
            rows = conn.execute(REQUEUE_SQL, {"now": self.now()}).fetchall()
            for row in rows:
                self.append_event(
                    row["job_id"], "requeued", {"learner_id": row["previous_holder"], "reason": "lease expired"}
                )
        return [row["job_id"] for row in rows]

    def extend_leases(self, lease_s: float) -> int:
        """After a gateway restart: every running job's lease lasts at least ``lease_s`` more, so learners that
        could not renew while the gateway was down keep their jobs. The number of running jobs."""
        lease_s = check_lease(lease_s)
        with self.transaction() as conn:
            until = self.now() + lease_s
            cur = conn.execute(
                "UPDATE jobs SET lease_expires_at = MAX(COALESCE(lease_expires_at, 0), ?) WHERE state = 'running'",
                (until,),
            )
        return cur.rowcount

    @staticmethod
    def _not_held(row: sqlite3.Row, learner_id: str) -> str | None:
        """Why ``learner_id`` does not hold the job (None if it does)."""
        job_id, state, holder = row["job_id"], JobState(row["state"]), row["claimed_by"]
        if state is JobState.RUNNING and holder == learner_id:
            return None
        if state is JobState.CANCELLED:
            return f"job {job_id} was cancelled; stop working on it"
        if state is not JobState.RUNNING and state is not JobState.QUEUED:
            return f"job {job_id} already finished ({state.value}); stop working on it"
        if state is JobState.QUEUED:
            return (
                f"job {job_id} is queued, not held by learner {learner_id} (a lease expired, or it was never"
                " claimed); claim a job again"
            )
        return f"job {job_id} is held by learner {holder}, not {learner_id} (your lease expired); claim a job again"

    def _holder_row(self, job_id: str, learner_id: str) -> sqlite3.Row:
        """Inside a transaction: the job's row if ``learner_id`` holds it, else RefusedError saying why."""
        row = self.row(job_id)
        why = self._not_held(row, learner_id)
        if why is not None:
            raise RefusedError(why)
        return row

    def renew(self, job_id: str, learner_id: str, lease_s: float) -> RenewReply:
        """Extend the holder's lease to now + ``lease_s``; ok False (and whether cancelled) for anyone else."""
        check_ids(job_id, learner_id)
        lease_s = check_lease(lease_s)
        with self.transaction() as conn:
            row = self.row(job_id)
            why = self._not_held(row, learner_id)
            if why is not None:
                cancelled = row["state"] == JobState.CANCELLED.value
                return RenewReply(ok=False, cancelled=cancelled, lease_expires_at=None, message=why)
            expires = self.now() + lease_s
            conn.execute("UPDATE jobs SET lease_expires_at = ? WHERE job_id = ?", (expires, job_id))
        return RenewReply(
            ok=True, cancelled=False, lease_expires_at=expires, message=f"job {job_id} held for {lease_s:g} s more"
        )

    def _update_summary(self, job_id: str, data: dict, **more: object) -> None:
        updates = {**summary_updates(data), **more, "updated_at": self.now()}
        sets = ", ".join(f"{column} = ?" for column in updates)
        self._conn.execute(f"UPDATE jobs SET {sets} WHERE job_id = ?", (*updates.values(), job_id))

    def _repeat_of_last(self, job_id: str, kind: str, data: dict) -> int | None:
        """The number of the job's last event if it is this very report (kind and data equal): a
        learner's retry after its answer was lost (the router or the gateway died between the commit
        and the answer). A learner sends its reports one at a time, so a retry always follows its own
        original directly."""
        last = self._conn.execute(
            "SELECT seq, kind, data FROM events WHERE job_id = ? ORDER BY seq DESC LIMIT 1", (job_id,)
        ).fetchone()
        if last is None or last[1] != kind:
            return None
        return int(last[0]) if json.loads(last[2]) == json.loads(json.dumps(data, allow_nan=False)) else None

    def progress(self, job_id: str, learner_id: str, data: dict) -> JobAck:
        """The holder's progress report: an event "progress"; the listed summary follows it. The same
        report again right after it (a retry) is acknowledged with the stored event's number."""
        check_ids(job_id, learner_id)
        with self.transaction():
            self._holder_row(job_id, learner_id)
            if (seq := self._repeat_of_last(job_id, "progress", data)) is not None:
                return JobAck(job_id=job_id, seq=seq)
            self._update_summary(job_id, data)
            event = self.append_event(job_id, "progress", data)
        return JobAck(job_id=job_id, seq=event.seq)

    def checkpoint(
        self, job_id: str, learner_id: str, iteration: int, state: bytes, progress: dict | None = None
    ) -> JobAck:
        """Keep the holder's resumable state after ``iteration`` (replacing the previous one); event "checkpoint"."""
        check_ids(job_id, learner_id)
        progress = progress or {}
        if not isinstance(iteration, int) or iteration < 0:
            raise InputError(f"checkpoint iteration {iteration!r}: expected an integer >= 0")
        if len(state) > MAX_STATE_BYTES:
            raise RefusedError(
                f"checkpoint of {len(state)} bytes is over the limit of {MAX_STATE_BYTES} bytes (64 MiB)"
            )
        with self.transaction() as conn:
            self._holder_row(job_id, learner_id)
            data = {**progress, "iteration": iteration, "state_bytes": len(state)}
            if (seq := self._repeat_of_last(job_id, "checkpoint", data)) is not None:
                conn.execute("UPDATE job_blobs SET checkpoint = ? WHERE job_id = ?", (bytes(state), job_id))
                return JobAck(job_id=job_id, seq=seq)  # a retry: the state stored again, no second event
            conn.execute("UPDATE job_blobs SET checkpoint = ? WHERE job_id = ?", (bytes(state), job_id))
            self._update_summary(job_id, {"iteration": iteration, **progress}, checkpoint_iteration=iteration)
            event = self.append_event(job_id, "checkpoint", data)
        return JobAck(job_id=job_id, seq=event.seq)

    def finish(
        self,
        job_id: str,
        learner_id: str,
        state: JobState | str,
        result: bytes = b"",
        summary: dict | None = None,
        error: str | None = None,
    ) -> JobAck:
        """The holder's outcome: placed, not_placed or failed, with the result bytes; event "finished". The same
        finish again from the learner that finished the job (a retry after a lost answer) is acknowledged
        with the stored event; any other finish of a finished job is refused."""
        check_ids(job_id, learner_id)
        summary = summary or {}
        final = JobState(state) if state in {s.value for s in FINISH_STATES} else None
        if final is None:
            raise InputError(f"finish state {state!r}: expected one of {', '.join(s.value for s in FINISH_STATES)}")
        if len(result) > MAX_STATE_BYTES:
            raise RefusedError(f"result of {len(result)} bytes is over the limit of {MAX_STATE_BYTES} bytes (64 MiB)")
        error = None if error is None else " ".join(str(error).split())[:2000]
        with self.transaction() as conn:
            row = self.row(job_id)
            if (
                row["state"] == final.value and row["claimed_by"] == learner_id
            ):  # this learner's retry after a lost answer?
                seq = self._repeat_of_last(job_id, "finished", {**summary, "state": final.value, "error": error})
                if seq is not None:
                    return JobAck(job_id=job_id, seq=seq)
            self._holder_row(job_id, learner_id)
            conn.execute("UPDATE job_blobs SET result = ? WHERE job_id = ?", (bytes(result), job_id))
            placed = {JobState.PLACED: 1, JobState.NOT_PLACED: 0}.get(final, summary_updates(summary).get("placed"))
            self._update_summary(
                job_id,
                summary,
                state=final.value,
                lease_expires_at=None,
                placed=placed,
                error=error,
                summary=json.dumps(summary, allow_nan=False),
            )
            event = self.append_event(job_id, "finished", {**summary, "state": final.value, "error": error})
        return JobAck(job_id=job_id, seq=event.seq)
