"""The dispatcher's rules as a state machine without I/O: events and the time in, actions out (docs/design.md, Zenoh).

:class:`DispatchCore` follows the workers' tokens, splits a generation into items of consecutive
samples (dispatch_state.item_counts: one or a few per live worker), gives each to a free worker (fewer than
``max_in_flight_per_worker`` open requests, not resting, not suspect; least loaded first, ties by
dispatch_state.preference) and judges every answer. It never sends, sleeps, reads a clock or starts a
thread: the Zenoh adapter (dispatch.py) executes its Send actions and feeds it what zenoh reports.

Failures and how each is handled:

- **timeout** (no answer by the request's deadline, seen on a :class:`Tick`: ``request_timeout_s`` after
  sending, or with ``rollout_timeout_s`` that long per rollout the request waits for on its worker, at
  most ``request_timeout_s``): the item goes back to the queue for another worker, and the worker is
  hung (no new item until it answers something or its token comes back). An answer arriving later
  still counts if it is the first for its samples;
- **zero replies** (the query closed without a reply: the worker died) and **token gone**: re-queued at once
  (after zero replies the worker gets nothing for ``rest_s`` or until its token comes back);
- **error reply**, zenoh's timeout, a reply that is not this request's results, a refused send: re-queued;
- ``max_failures`` consecutive failures rest a worker for ``rest_s``; a success resets the count. An
  item that failed ``max_attempts`` times raises UnavailableError with the last error;
- only the first result per (job, iteration, sample) is taken; later ones are dropped and counted
  (duplicates; stale when the generation was given up);
- **needs_problem** (the worker does not hold the generation's problem: it restarted, or its cache let
  the problem go): the same item goes again to the same worker with the problem attached, at the next
  Tick. Not a failure: no rest, no attempt counted; only a worker that answers so to a request that
  carried the problem has failed;
- no usable worker while items wait: :class:`Waiting` after ``waiting_after_s``, :class:`WorkersBack`
  when one takes them again (dispatch_wait.py); UnavailableError only after ``wait_for_workers_s``, if
  set (by default the wait lasts until the caller gives the generation up).

The problem (a digest given to :meth:`DispatchCore.begin`) is attached to the first request to each
worker; the machine remembers which worker was sent which digest, and forgets them all when a worker's
token goes (a worker that comes back is assumed to have lost its cache).

A timeout, zero replies and a token gone while a request is open also count a try for each of its
samples: a sample that killed or hung ``max_sample_tries`` workers is given up (a FailedSample in its
place in Done's results; dispatch_ledger.py says how, and why that does not depend on the workers).

An error raised by :meth:`DispatchCore.handle` gives the generation up, as does :class:`Abort`
(AbortedError): the answers still to come for it are dropped and counted as stale.
"""

from __future__ import annotations

import heapq
import itertools
from collections import deque

from placectl.errors import PlaceError, WireCode
from placectl.learner.dispatch_events import (
    Abort,
    AbortedError,
    Action,
    Closed,
    Done,
    Event,
    Replied,
    ReplyKind,
    SendFailed,
    Tick,
    TokenChanged,
    Waiting,
)
from placectl.learner.dispatch_ledger import DispatchLedger
from placectl.learner.dispatch_replies import error_of, item_results
from placectl.learner.dispatch_state import Item, item_counts


class DispatchCore(DispatchLedger):
    """One learner's dispatch state: generations one at a time (:meth:`begin`, then :meth:`handle` until Done)."""

    def begin(
        self, job_id: str, iteration: int, n_samples: int, now_s: float, problem_digest: str = ""
    ) -> list[Action]:
        """Start a generation of ``n_samples`` samples of the problem named ``problem_digest`` ("": requests
        carry no problem); its first sends (Done at once for no samples)."""
        if self.active:
            raise RuntimeError("a generation is already being evaluated")
        if n_samples < 1:
            return [Done(())]
        self._last_gen += 1
        self._gen, self._iteration, self._digest = self._last_gen, iteration, problem_digest
        self._salt, self._ranks = f"{self.name}/{job_id}/{iteration}", {}
        counts = item_counts(n_samples, max(1, len(self.alive_workers())), self.rules.max_samples_per_request)
        firsts = itertools.accumulate(counts, initial=0)
        items = [Item(job_id, iteration, first, count) for first, count in zip(firsts, counts)]
        self._pending, self._results, self._left = deque(items), [None] * n_samples, len(items)
        self._isolated, self._tries, self._lives = deque(), {}, {}
        self._wait.reset()
        return self.handle(Tick(), now_s)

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
        wake = [t for t in (self._next_deadline(), self._next_rest_end(now_s)) if t is not None]
        if (wait := self._wait.next_wake_s()) is not None:
            wake.append(wait)
        if self._resend:
            wake.append(now_s)
        return min(wake) if wake else None

    def _tick(self, now_s: float) -> None:
        for req in self._due(now_s):
            if self._hoped_for(req):  # a timeout before it in this loop may have taken it (the same item)
                self._stats.timeouts += 1
                worker = self._workers[req.worker_id]
                worker.suspect = worker.hung = True
                why = f"gave no answer within {req.deadline - req.sent_s:g} s (hung or too slow)"
                self._fail(req, f"worker {req.worker_id} {why}", now_s, struck=True)
        self._send(now_s)
        if self.active:
            waiting = len(self._pending) + len(self._isolated)
            no_worker = bool(waiting) and not self._usable(now_s)
            alive = sum(w.alive for w in self._workers.values()) if no_worker else 0  # said only when waiting
            said = self._wait.update(no_worker, now_s, alive, waiting, self._iteration)
            self._stats.waits += sum(isinstance(a, Waiting) for a in said)
            self._out += said

    def _send(self, now_s: float) -> None:
        while self._resend:  # needs_problem answers: the same worker, now with the problem (no attempt counted)
            item, worker_id = self._resend.popleft()
            worker = self._worker(worker_id)
            if item.done:
                continue
            if worker.alive and now_s >= worker.rest_until:
                self._request(item, worker, now_s, with_problem=True)
            else:
                (self._isolated if item.exclusive else self._pending).appendleft(item)
        for item in list(self._isolated):  # suspected poison samples: alone on an idle worker, first
            if item.done or item.children is not None:
                self._isolated.remove(item)
            elif (worker := self._idle_for(item, now_s)) is not None:
                self._isolated.remove(item)
                item.attempts += 1
                self._stats.redispatched += 1
                self._request(
                    item, worker, now_s, with_problem=bool(self._digest) and self._digest not in worker.problems
                )
        free = self._free(now_s) if self._pending else []
        while self._pending and free:
            item = self._pending.popleft()
            if item.done or item.children is not None:
                continue
            worker = self._workers[heapq.heappop(free)[-1]]
            item.attempts += 1
            self._stats.redispatched += item.attempts > 1
            self._request(item, worker, now_s, with_problem=bool(self._digest) and self._digest not in worker.problems)
            if len(worker.open) < self.rules.max_in_flight_per_worker:  # back in, with its new load (and problem)
                heapq.heappush(free, (len(worker.open), *self._order(worker), worker.worker_id))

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
            worker.alive, worker.failures, worker.rest_until, worker.suspect, worker.hung = True, 0, 0.0, False, False
            worker.incarnation += 1
            worker.problems.clear()  # a worker that comes back (a restart?) holds no problem
        elif not alive:
            worker.alive = False
            worker.problems.clear()
            for rid in list(worker.open):  # its queries will close with no reply: do not wait for that
                req = self._requests.get(rid)
                if req is not None and req.gen == self._gen and not req.requeued and not req.item.done:
                    self._strike(req, f"worker {worker_id} went away (its liveliness token is gone)")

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
            # gone, most likely: nothing more for it until its token says (a restart resets the rest), so that
            # requests sent to it before its token goes are not counted as further tries of their samples
            worker.rest_until = max(worker.rest_until, now_s + self.rules.rest_s)
            self._rested(worker)
            self._fail(req, f"worker {req.worker_id} closed the query with no reply (gone?)", now_s, struck=True)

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
        self._worker(req.worker_id).hung = False  # it answered: alive, not hung
        if event.kind is ReplyKind.ERROR:
            code, text = error_of(event.payload, self.rules.max_reply_bytes)
            if code is WireCode.NEEDS_PROBLEM and not req.with_problem:
                self._needs_problem(req)
                return
            self._stats.error_replies += 1
            self._fail(req, f"worker {req.worker_id}: {text}", now_s)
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
        if all(leaf.done for leaf in self._leaves(item)):  # e.g. a timed-out worker's late answer: taken elsewhere
            self._stats.duplicates += 1
            return
        if req.gen != self._gen:  # its generation was given up (an error, an abort)
            self._stats.stale += 1
            return
        req.requeued = True
        taken = self._accept(item, results)  # a split item's late answer fills its samples not done yet
        self._stats.accepted += 1
        self._stats.samples += item.count if item.children is None else taken
        self._stats.by_worker[req.worker_id] = self._stats.by_worker.get(req.worker_id, 0) + 1
        self._done_if_complete()
