"""The dispatcher's rules as a state machine without I/O: events and the time in, actions out (docs/design.md, Zenoh).

:class:`DispatchCore` follows the workers' tokens, splits a generation into items of consecutive
samples (dispatch_state.item_counts: one or a few per live worker), gives each to a free worker (fewer than
``max_in_flight_per_worker`` open requests, not resting, not suspect; least loaded first, ties by
dispatch_state.preference) and judges every answer. It never sends, sleeps, reads a clock or starts a
thread: the Zenoh adapter (dispatch.py) executes its Send actions and feeds it what zenoh reports.

Failures and how each is handled:

- **timeout** (no answer ``request_timeout_s`` after sending, seen on a :class:`Tick`): the item goes back
  to the queue for another worker, and the worker is suspect (no new item until its open requests close
  or it answers). An answer arriving later still counts if it is the first for its samples;
- **zero replies** (the query closed without a reply: the worker died) and **token gone**: re-queued at once;
- **error reply**, zenoh's timeout, a reply that is not this request's results, a refused send: re-queued;
- ``max_failures`` consecutive failures rest a worker for ``rest_s``; a success resets the count. An
  item that failed ``max_attempts`` times raises UnavailableError with the last error;
- only the first result per (job, iteration, sample) is taken; later ones are dropped and counted
  (duplicates; stale when the generation was given up);
- no usable worker for ``wait_for_workers_s`` while items wait: UnavailableError.

An error raised by :meth:`DispatchCore.handle` gives the generation up, as does :class:`Abort`
(AbortedError): the answers still to come for it are dropped and counted as stale.
"""

from __future__ import annotations

import heapq
import itertools
from collections import deque
from dataclasses import replace

from placectl.errors import PlaceError, UnavailableError
from placectl.learner.dispatch_events import (
    Abort,
    AbortedError,
    Action,
    Closed,
    DispatchRules,
    Done,
    Event,
    Replied,
    ReplyKind,
    Requeued,
    Rested,
    SendFailed,
    Tick,
    TokenChanged,
)
from placectl.learner.dispatch_replies import error_text, item_results
from placectl.learner.dispatch_state import DispatchStats, Item, Request, WorkerState, free_heap, item_counts


class DispatchCore:
    """One learner's dispatch state: generations one at a time (:meth:`begin`, then :meth:`handle` until Done)."""

    def __init__(self, rules: DispatchRules | None = None, name: str = "") -> None:
        self.rules, self.name = rules or DispatchRules(), name
        self._workers: dict[str, WorkerState] = {}
        self._requests: dict[int, Request] = {}
        self._rids = itertools.count(1)
        self._stats = DispatchStats()
        self._gen, self._last_gen = 0, 0  # the generation being evaluated (0: none, between calls), the last one
        self._salt, self._ranks = name, {}
        self._iteration = 0
        self._pending: deque[Item] = deque()
        self._results: list = []
        self._left = 0
        self._no_worker_since: float | None = None
        self._out: list[Action] = []

    @property
    def stats(self) -> DispatchStats:
        """A copy of the counters."""
        return replace(self._stats, by_worker=dict(self._stats.by_worker))

    @property
    def active(self) -> bool:
        """A generation is being evaluated."""
        return self._gen != 0

    @property
    def open_requests(self) -> int:
        """Queries not closed yet (of any generation)."""
        return len(self._requests)

    def alive_workers(self) -> list[str]:
        return sorted(w.worker_id for w in self._workers.values() if w.alive)

    def begin(self, job_id: str, iteration: int, n_samples: int, now_s: float) -> list[Action]:
        """Start a generation of ``n_samples`` samples; its first sends (Done at once for no samples)."""
        if self.active:
            raise RuntimeError("a generation is already being evaluated")
        if n_samples < 1:
            return [Done(())]
        self._last_gen += 1
        self._gen, self._iteration = self._last_gen, iteration
        self._salt, self._ranks = f"{self.name}/{job_id}/{iteration}", {}
        counts = item_counts(n_samples, max(1, len(self.alive_workers())), self.rules.max_samples_per_request)
        firsts = itertools.accumulate(counts, initial=0)
        items = [Item(job_id, iteration, first, count) for first, count in zip(firsts, counts)]
        self._pending, self._results, self._left = deque(items), [None] * n_samples, len(items)
        self._no_worker_since = None
        return self.handle(Tick(), now_s)

    def abandon(self) -> None:
        """Give the generation up (its later answers are stale); nothing if none is being evaluated."""
        self._gen = 0
        self._pending = deque()

    def handle(self, event: Event, now_s: float) -> list[Action]:
        """What to do after ``event`` at ``now_s``. Raises UnavailableError (no worker for too long, an item
        failed ``max_attempts`` times) or AbortedError; either gives the generation up."""
        self._out = []
        try:
            if isinstance(event, Tick):
                self._tick(now_s)
            elif isinstance(event, Replied):
                self._replied(event, now_s)
            elif isinstance(event, Closed):
                self._closed(event.rid, now_s)
            elif isinstance(event, TokenChanged):
                self._token(event.worker_id, event.alive)
            elif isinstance(event, SendFailed):
                self._send_failed(event, now_s)
            elif isinstance(event, Abort):
                raise AbortedError(event.why)
            else:
                raise TypeError(f"not a dispatch event: {event!r}")
        except PlaceError:
            self.abandon()
            raise
        return self._out

    def next_wake_s(self, now_s: float) -> float | None:
        """When the next :class:`Tick` is due (a deadline, a rest's end, the end of the wait for workers)."""
        wake = [r.deadline for r in self._requests.values() if self._hoped_for(r)]
        wake += [w.rest_until for w in self._workers.values() if w.alive and w.rest_until > now_s]
        if self._no_worker_since is not None:
            wake.append(self._no_worker_since + self.rules.wait_for_workers_s)
        return min(wake) if wake else None

    def _hoped_for(self, req: Request) -> bool:
        return req.gen == self._gen and not req.answered and not req.requeued

    def _tick(self, now_s: float) -> None:
        for req in list(self._requests.values()):
            if self._hoped_for(req) and now_s >= req.deadline:
                self._stats.timeouts += 1
                self._workers[req.worker_id].suspect = True
                why = f"gave no answer within {self.rules.request_timeout_s:g} s (hung or too slow)"
                self._fail(req, f"worker {req.worker_id} {why}", now_s)
        self._send(now_s)
        if self._pending and not self._usable(now_s):
            since = self._no_worker_since = now_s if self._no_worker_since is None else self._no_worker_since
            if now_s - since >= self.rules.wait_for_workers_s:
                raise UnavailableError(self._no_worker_message())
        else:
            self._no_worker_since = None

    def _worker(self, worker_id: str) -> WorkerState:
        if worker_id not in self._workers:
            self._workers[worker_id] = WorkerState(worker_id, alive=False)
        return self._workers[worker_id]

    def _usable(self, now_s: float) -> list[WorkerState]:
        return [w for w in self._workers.values() if w.alive and now_s >= w.rest_until]

    def _send(self, now_s: float) -> None:
        """Give the waiting items to the free workers, each to the least loaded one then (ties: preference)."""
        most = self.rules.max_in_flight_per_worker
        free = free_heap(self._usable(now_s), most, self._salt, self._ranks) if self._pending else []
        while self._pending and free:
            item = self._pending.popleft()
            if item.done:
                continue
            load, rank, worker_id = heapq.heappop(free)
            if load + 1 < most:
                heapq.heappush(free, (load + 1, rank, worker_id))
            worker = self._workers[worker_id]
            req = Request(next(self._rids), self._gen, item, worker.worker_id, now_s + self.rules.request_timeout_s)
            self._requests[req.rid] = req
            worker.open.add(req.rid)
            item.attempts += 1
            self._stats.requests += 1
            self._stats.redispatched += item.attempts > 1
            self._out.append(req.send(self.rules.query_timeout_s))

    def _send_failed(self, event: SendFailed, now_s: float) -> None:
        req = self._requests.pop(event.rid, None)
        if req is None:
            return
        self._worker(req.worker_id).open.discard(event.rid)
        self._fail(req, f"could not send to worker {req.worker_id}: {event.why}", now_s)
        self._send(now_s)  # nothing pending once the generation is given up

    def _token(self, worker_id: str, alive: bool) -> None:
        worker = self._worker(worker_id)
        if alive and not worker.alive:
            worker.alive, worker.failures, worker.rest_until, worker.suspect = True, 0, 0.0, False
        elif not alive:
            worker.alive = False
            for rid in list(worker.open):  # its queries will close with no reply: do not wait for that
                req = self._requests.get(rid)
                if req is not None and req.gen == self._gen and not req.requeued and not req.item.done:
                    self._requeue(req, f"worker {worker_id} went away (its liveliness token is gone)")

    def _closed(self, rid: int, now_s: float) -> None:
        req = self._requests.pop(rid, None)
        if req is None:
            return
        worker = self._worker(req.worker_id)
        worker.open.discard(rid)
        if not worker.open:
            worker.suspect = False
        if not req.answered:
            self._stats.no_reply += 1
            self._fail(req, f"worker {req.worker_id} closed the query with no reply (gone?)", now_s)

    def _replied(self, event: Replied, now_s: float) -> None:
        req = self._requests.get(event.rid)
        if req is None:
            return
        if req.answered:  # a second reply to one query (a duplicate worker id): ignore it
            self._stats.duplicates += 1
            return
        req.answered = True
        if event.kind is ReplyKind.TIMEOUT:
            why = f"did not answer within {self.rules.query_timeout_s:g} s (zenoh timeout)"
            self._fail(req, f"worker {req.worker_id} {why}", now_s)
            return
        if event.kind is ReplyKind.ERROR:
            self._stats.error_replies += 1
            self._fail(req, f"worker {req.worker_id}: {error_text(event.payload, self.rules.max_reply_bytes)}", now_s)
            return
        item = req.item
        try:
            results = item_results(event.payload, item, self.rules.max_reply_bytes)
        except PlaceError as err:
            self._stats.bad_replies += 1
            self._fail(req, f"worker {req.worker_id}: {err}", now_s)
            return
        worker = self._worker(req.worker_id)
        worker.failures, worker.suspect = 0, False
        if item.done:  # e.g. a timed-out worker's late answer: the item was taken from another
            self._stats.duplicates += 1
            return
        if req.gen != self._gen:  # its generation was given up (an error, an abort)
            self._stats.stale += 1
            return
        item.done = req.requeued = True
        self._results[item.first : item.first + item.count] = results
        self._stats.accepted += 1
        self._stats.samples += item.count
        self._stats.by_worker[req.worker_id] = self._stats.by_worker.get(req.worker_id, 0) + 1
        self._left -= 1
        if self._left == 0:
            self._out.append(Done(tuple(self._results)))
            self.abandon()

    def _requeue(self, req: Request, why: str) -> None:
        req.requeued = True
        item = req.item
        item.last_error = why
        if item.done:
            return
        if item.attempts >= self.rules.max_attempts:
            first, last = item.first, item.first + item.count - 1
            raise UnavailableError(f"samples {first}-{last} failed on {item.attempts} attempts; the last: {why}")
        if all(r.item is not item or r.requeued for r in self._requests.values()):
            self._pending.appendleft(item)  # no other request of it is still hoped for
            self._out.append(Requeued(item.first, item.count, why))

    def _fail(self, req: Request, why: str, now_s: float) -> None:
        """A failed request: count it against its worker once (rest it after max_failures in a row) and
        re-queue its item if it belongs to the generation being evaluated."""
        worker = self._worker(req.worker_id)
        if not req.failed:
            req.failed = True
            worker.failures += 1
            if worker.failures >= self.rules.max_failures and worker.alive:
                worker.rest_until, worker.failures = now_s + self.rules.rest_s, 0
                self._stats.rests += 1
                self._out.append(Rested(worker.worker_id, worker.rest_until))
        if not req.requeued and req.gen == self._gen:
            self._requeue(req, why)

    def _no_worker_message(self) -> str:
        alive = [w.worker_id for w in self._workers.values() if w.alive]
        detail = f"{len(alive)} alive but resting after repeated failures" if alive else "none alive"
        return (
            f"no sim worker could take iteration {self._iteration}'s {len(self._pending)} waiting requests for "
            f"{self.rules.wait_for_workers_s:g} s ({detail}): start place-sim-worker processes (`placectl up`)"
        )
