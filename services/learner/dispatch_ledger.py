"""The dispatcher state machine's state and the moves its event handlers share (no I/O).

:class:`DispatchLedger` holds what dispatch_core.py's :class:`~placectl.learner.dispatch_core.DispatchCore`
knows (the workers, the open requests, the generation's items and results, the counters) and does with it
from more than one handler: which free worker takes the next item, making a request (with the problem
attached or not), counting a failure against its worker (resting it after ``max_failures`` in a row)
and re-queueing its item, and sending an item again with the problem after ``needs_problem``.
"""

from __future__ import annotations

import itertools
from collections import deque
from dataclasses import replace

from placectl.errors import UnavailableError
from placectl.learner.dispatch_events import Action, DispatchRules, Requeued, Rested
from placectl.learner.dispatch_state import DispatchStats, Item, Request, WorkerState, free_heap, preference
from placectl.learner.dispatch_wait import WorkerWait


class DispatchLedger:
    """The state of one learner's dispatch; the base of DispatchCore (which adds the events)."""

    def __init__(self, rules: DispatchRules | None = None, name: str = "") -> None:
        self.rules, self.name = rules or DispatchRules(), name
        self._workers: dict[str, WorkerState] = {}
        self._requests: dict[int, Request] = {}
        self._rids = itertools.count(1)
        self._stats = DispatchStats()
        self._gen, self._last_gen = 0, 0  # the generation being evaluated (0: none, between calls), the last one
        self._salt, self._ranks = name, {}
        self._iteration, self._digest = 0, ""
        self._pending: deque[Item] = deque()
        self._resend: deque[tuple[Item, str]] = deque()  # (item, worker): send it again there with the problem
        self._results: list = []
        self._left = 0
        self._wait = WorkerWait(self.rules)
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

    @property
    def waiting(self) -> bool:
        """The generation waits for a usable worker (Waiting was said, WorkersBack not yet)."""
        return self.active and self._wait.waiting

    def alive_workers(self) -> list[str]:
        return sorted(w.worker_id for w in self._workers.values() if w.alive)

    def _hoped_for(self, req: Request) -> bool:
        return req.gen == self._gen and not req.answered and not req.requeued

    def _worker(self, worker_id: str) -> WorkerState:
        if worker_id not in self._workers:
            self._workers[worker_id] = WorkerState(worker_id, alive=False)
        return self._workers[worker_id]

    def _usable(self, now_s: float) -> list[WorkerState]:
        return [w for w in self._workers.values() if w.alive and now_s >= w.rest_until]

    def _free(self, now_s: float) -> list[tuple]:
        """A heap of the workers that may take an item now (dispatch_state.free_heap): least loaded first;
        among equally loaded ones those that were sent the generation's problem first (a job keeps to the
        workers that hold it, and its problem is sent once to each), then this learner's own order."""
        return free_heap(self._usable(now_s), self.rules.max_in_flight_per_worker, self._order)

    def _order(self, worker: WorkerState) -> tuple[bool, int]:
        """The tie-break among equally loaded workers: lacks the generation's problem, then preference."""
        digest = self._digest
        return bool(digest) and digest not in worker.problems, self._rank(worker.worker_id)

    def _rank(self, worker_id: str) -> int:
        """preference(salt, worker), hashed once per worker and generation."""
        if worker_id not in self._ranks:
            self._ranks[worker_id] = preference(self._salt, worker_id)
        return self._ranks[worker_id]

    def _request(self, item: Item, worker: WorkerState, now_s: float, *, with_problem: bool) -> None:
        deadline = now_s + self.rules.request_timeout_s
        req = Request(next(self._rids), self._gen, item, worker.worker_id, deadline, with_problem=with_problem)
        self._requests[req.rid] = req
        worker.open.add(req.rid)
        if with_problem:
            worker.problems.add(self._digest)
            self._stats.problems_sent += 1
        self._stats.requests += 1
        self._out.append(req.send(self.rules.query_timeout_s))

    def _needs_problem(self, req: Request) -> None:
        """The worker lacks the problem: send it the item again with it (not a failure, not an attempt)."""
        self._stats.needs_problem += 1
        self._worker(req.worker_id).problems.discard(self._digest)
        if req.requeued or req.gen != self._gen or req.item.done:
            return  # the item went elsewhere already, or its generation was given up
        req.requeued = True
        self._resend.append((req.item, req.worker_id))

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
