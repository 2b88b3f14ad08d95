"""The learner's side of the gateway protocol: claims, and reports stored exactly once through outages.

Every checkpoint, progress report and end of a job is one call to the gateway (placectl.clients.gateway).
:class:`GatewayLink` makes each one stick:

- while the gateway is away (UnavailableError) the call is retried every ``retry_s`` for at most
  ``patience_s``, unless a stop signal comes or the lease is lost meanwhile (:meth:`GatewayLink.until_stored`);
- a failed call may have been stored all the same, its answer lost (the router or the gateway died
  between the gateway's commit and its answer): before each retry the job's events since this claim's
  last stored one say whether it was (:meth:`GatewayLink.stored`), so nothing is stored twice;
- a refusal (RefusedError, wire code ``refused``) means the job is no longer this learner's: the lease
  gives up, cancelled or not as the job's state in the gateway's typed events reply says
  (:meth:`GatewayLink.is_cancelled`; the refusal's text is never read).

An iteration whose checkpoint and progress are not stored is not followed by another, so nothing is
lost while the gateway is away. The gateway calls come from ``ops`` (the client module), the time from
``clock`` and the waiting from ``sleep``: the tests run the protocol without a gateway and without waiting.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from types import ModuleType

import zenoh

from placectl.clients import gateway as gw
from placectl.errors import PlaceError, RefusedError, UnavailableError
from placectl.learner.lease import CALL_TIMEOUT_S, Lease, log
from placectl.schemas.jobs import MAX_INT, ClaimedJob, JobAck, JobState

STORE_RETRY_S = 0.5  # while the gateway is away, checkpoints, progress and ends are retried this often
STORE_PATIENCE_S = 600.0  # and for this long
CLAIM_TIMEOUT_S = 30.0
CHECKPOINT_TIMEOUT_S = 60.0


class GatewayLink:
    """One learner's calls to the gateway (``ops``: placectl.clients.gateway or a stand-in with its functions)."""

    def __init__(
        self,
        session: zenoh.Session | None,
        learner_id: str,
        *,
        stop: threading.Event | None = None,
        ops: ModuleType | object = gw,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
        retry_s: float = STORE_RETRY_S,
        patience_s: float = STORE_PATIENCE_S,
    ) -> None:
        self.session, self.learner_id, self.ops = session, learner_id, ops
        self.stop = stop or threading.Event()
        self.clock, self.sleep, self.retry_s, self.patience_s = clock, sleep, retry_s, patience_s

    def claim(self, lease_s: float | None) -> ClaimedJob | None:
        """The next job for this learner, or None (PlaceError when the gateway cannot be asked)."""
        return self.ops.claim_job(self.session, self.learner_id, lease_s, timeout_s=CLAIM_TIMEOUT_S)

    def reports(self, lease: Lease, claims: int) -> ClaimReports:
        """The checkpoints and progress reports of one claim (the ``claims``-th) of ``lease.job_id``."""
        return ClaimReports(self, lease, claims)

    def finish(
        self, job_id: str, state: str, result: bytes = b"", summary: dict | None = None, error: str | None = None
    ) -> None:
        """Store the job's end (retried while the gateway is away); a failure is logged, not raised."""
        try:
            self.until_stored(
                job_id,
                f"its end ({state})",
                lambda: self.ops.finish_job(self.session, job_id, self.learner_id, state, result, summary, error),
            )
        except PlaceError as err:
            log(f"job {job_id}: could not store its end ({state}): {err}")

    def until_stored(
        self,
        job_id: str,
        what: str,
        call: Callable[[], JobAck],
        lease: Lease | None = None,
        stored: Callable[[], int | None] | None = None,
    ) -> int:
        """Call until the gateway answers; UnavailableError is retried every ``retry_s`` for at most
        ``patience_s``, unless a stop signal comes or the lease is lost meanwhile. The number of the
        stored event. Before each retry ``stored()`` (if given) says the number of the event the earlier
        attempt stored (its answer lost), or None, so that nothing is stored twice."""
        deadline = self.clock() + self.patience_s
        warned = False
        while True:
            try:
                if warned and stored is not None and (seq := stored()) is not None:
                    log(f"job {job_id}: {what} was stored, its answer lost; not sent again")
                    return seq
                seq = call().seq
                if warned:
                    log(f"job {job_id}: {what} stored after the gateway came back")
                return seq
            except UnavailableError as err:
                gone = self.stop.is_set() or (lease is not None and lease.lost.is_set())
                if gone or self.clock() > deadline:
                    raise
                if not warned:
                    log(f"job {job_id}: {what} not stored yet ({err}); retrying until the gateway answers")
                    warned = True
                self.sleep(self.retry_s)

    def stored(self, job_id: str, claims: int, after_seq: int | None, kind: str, iteration: int) -> int | None:
        """The number of this learner's ``claims``-th claim's ``kind`` event of ``iteration`` stored after
        event ``after_seq`` (None: from the claim on), or None if there is none."""
        seq, ours = (0, False) if after_seq is None else (after_seq + 1, True)
        while True:
            reply = self.ops.learner_job_events(self.session, job_id, seq, timeout_s=CALL_TIMEOUT_S)
            for e in reply.events:
                if e.kind == "claimed":  # this claim's start, or another's (then nothing later is ours)
                    ours = e.data.get("learner_id") == self.learner_id and e.data.get("claims") == claims
                elif ours and e.kind == kind and e.data.get("iteration") == iteration:
                    return e.seq
            if not reply.events or reply.next_seq <= seq:
                return None
            seq = reply.next_seq

    def is_cancelled(self, job_id: str) -> bool:
        """Whether the job is cancelled, from the state field of the gateway's events reply (False if it
        cannot say: the refusal then counts as a lost lease)."""
        try:
            reply = self.ops.learner_job_events(self.session, job_id, MAX_INT, max_events=1, timeout_s=CALL_TIMEOUT_S)
        except PlaceError:
            return False
        return reply.state is JobState.CANCELLED


class ClaimReports:
    """One claim's checkpoints and progress reports, each stored once; ``acked`` is the number of the
    claim's last stored event (None: none yet), where the search for a stored-but-unanswered one starts."""

    def __init__(self, link: GatewayLink, lease: Lease, claims: int) -> None:
        self.link, self.lease, self.claims = link, lease, claims
        self.acked: int | None = None

    def checkpoint(self, iteration: int, state: bytes, progress: dict) -> int | None:
        """Store the checkpoint of ``iteration`` (with the summary's ``progress`` fields)."""
        link, job_id = self.link, self.lease.job_id
        return self.report(
            "checkpoint",
            iteration,
            lambda: link.ops.save_checkpoint(
                link.session,
                job_id,
                link.learner_id,
                iteration,
                state,
                progress=progress,
                timeout_s=CHECKPOINT_TIMEOUT_S,
            ),
        )

    def progress(self, iteration: int, data: dict) -> int | None:
        """Store the progress report of ``iteration``."""
        link, job_id = self.link, self.lease.job_id
        return self.report(
            "progress",
            iteration,
            lambda: link.ops.report_progress(link.session, job_id, link.learner_id, data, timeout_s=CALL_TIMEOUT_S),
        )

    def note(self, data: dict) -> int | None:
        """A progress event between iterations (a wait for sim workers begun or ended), tried once: it only
        informs, and the next iteration's reports supersede it. A refusal gives the lease up, as for any
        report; any other failure is logged. The number of its stored event (None if not stored)."""
        link, lease = self.link, self.lease
        try:
            return link.ops.report_progress(
                link.session, lease.job_id, link.learner_id, data, timeout_s=CALL_TIMEOUT_S
            ).seq
        except RefusedError as err:
            lease.give_up(str(err), cancelled=link.is_cancelled(lease.job_id))
        except PlaceError as err:
            log(f"job {lease.job_id}: progress note not stored: {err}")
        return None

    def report(self, what: str, iteration: int, call: Callable[[], JobAck]) -> int | None:
        """A report (``what``: its event kind) of ``iteration``; the number of its stored event (None if not
        stored). A refusal means the job is no longer ours (cancelled or taken): the lease gives up."""
        link, lease, after_seq = self.link, self.lease, self.acked

        def stored() -> int | None:
            return link.stored(lease.job_id, self.claims, after_seq, what, iteration)

        try:
            seq = link.until_stored(lease.job_id, what, call, lease, stored)
        except RefusedError as err:
            lease.give_up(str(err), cancelled=link.is_cancelled(lease.job_id))
            return None
        except PlaceError as err:  # not the gateway being away, or it stayed away too long
            log(f"job {lease.job_id}: {what} not stored: {err}")
            return None
        self.acked = seq
        return seq
