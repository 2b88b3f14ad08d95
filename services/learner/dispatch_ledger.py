"""The dispatcher state machine's state and the moves its event handlers share (no I/O).

:class:`DispatchLedger` holds what dispatch_core.py's :class:`~placectl.learner.dispatch_core.DispatchCore`
knows (the workers, the open requests, the generation's items and results, the counters) and does with it
from more than one handler: which free worker takes the next item, making a request (with the problem
attached or not), counting a failure against its worker (resting it after ``max_failures`` in a row)
and re-queueing its item, and sending an item again with the problem after ``needs_problem``.
"""

from __future__ import annotations

import heapq
import itertools
from collections import deque
from dataclasses import replace

from placectl.errors import UnavailableError
from placectl.learner.dispatch_events import Action, DispatchRules, Done, FailedSample, Requeued, Rested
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
        self._isolated: deque[Item] = deque()  # exclusive single-sample items waiting for an idle worker
        self._tries: dict[int, list[tuple[str, str]]] = {}  # sample -> (worker id, what happened) per strike
        self._lives: dict[int, set[tuple[str, int]]] = {}  # sample -> (worker id, incarnation) it was struck on
        self._resend: deque[tuple[Item, str]] = deque()  # (item, worker): send it again there with the problem
        self._results: list = []
        self._left = 0
        # (deadline, rid) of the requests sent, and (rest until, worker id) of the rests: heaps, so that a tick
        # and the next wake look at what is due, not at every open request and worker (O(W) an event at 256 workers)
        self._deadlines: list[tuple[float, int]] = []
        self._rests: list[tuple[float, str]] = []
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
        return [w for w in self._workers.values() if w.alive and not w.hung and now_s >= w.rest_until]

    def _free(self, now_s: float) -> list[tuple]:
        """A heap of the workers that may take an item now (dispatch_state.free_heap): least loaded first;
        among equally loaded ones those that were sent the generation's problem first (a job keeps to the
        workers that hold it, and its problem is sent once to each), then this learner's own order. A worker
        running an exclusive item takes nothing else."""
        usable = [w for w in self._usable(now_s) if not self._runs_exclusive(w)]
        return free_heap(usable, self.rules.max_in_flight_per_worker, self._order)

    def _runs_exclusive(self, worker: WorkerState) -> bool:
        return any(self._requests[rid].item.exclusive for rid in worker.open if rid in self._requests)

    def _idle_for(self, item: Item, now_s: float) -> WorkerState | None:
        """The worker that takes an exclusive item now: idle (no open query), not suspect, and not one that
        was struck on its sample while another alive worker was not (then it waits for that one)."""
        struck_on = {worker_id for worker_id, _ in self._tries.get(item.first, [])}
        idle = [w for w in self._usable(now_s) if not w.open and not w.suspect]
        fresh = [w for w in idle if w.worker_id not in struck_on]
        if not fresh and any(w.alive and w.worker_id not in struck_on for w in self._workers.values()):
            return None
        return min(fresh or idle, key=self._order, default=None)

    def _order(self, worker: WorkerState) -> tuple[bool, int]:
        """The tie-break among equally loaded workers: lacks the generation's problem, then preference."""
        digest = self._digest
        return bool(digest) and digest not in worker.problems, self._rank(worker.worker_id)

    def _rank(self, worker_id: str) -> int:
        """preference(salt, worker), hashed once per worker and generation."""
        if worker_id not in self._ranks:
            self._ranks[worker_id] = preference(self._salt, worker_id)
        return self._ranks[worker_id]

    def _due(self, now_s: float) -> list[Request]:
        """The requests hoped for whose deadline has come (``now_s`` >= it), in the order they were sent."""
        due = []
        while self._deadlines and self._deadlines[0][0] <= now_s:
            _, rid = heapq.heappop(self._deadlines)
            req = self._requests.get(rid)
            if req is not None and self._hoped_for(req):  # once not hoped for, never again: dropped
                due.append(req)
        return sorted(due, key=lambda r: r.rid)

    def _next_deadline(self) -> float | None:
        """The earliest deadline of a request still hoped for (entries of the others dropped on the way)."""
        while self._deadlines:
            deadline, rid = self._deadlines[0]
            req = self._requests.get(rid)
            if req is not None and self._hoped_for(req):
                return deadline
            heapq.heappop(self._deadlines)
        return None

    def _rested(self, worker: WorkerState) -> None:
        heapq.heappush(self._rests, (worker.rest_until, worker.worker_id))

    def _next_rest_end(self, now_s: float) -> float | None:
        """The earliest end after ``now_s`` of a live worker's rest (ended or superseded rests dropped)."""
        while self._rests:
            until, worker_id = self._rests[0]
            worker = self._workers.get(worker_id)
            if until > now_s and worker is not None and worker.alive and worker.rest_until == until:
                return until
            heapq.heappop(self._rests)
        return None

    def _timeout_s(self, item: Item, worker: WorkerState) -> float:
        """How long the answer of ``item`` sent to ``worker`` now may take: rollout_timeout_s per rollout
        it waits for there (its own and those of the worker's unanswered requests), at most request_timeout_s."""
        rules = self.rules
        if rules.rollout_timeout_s is None:
            return rules.request_timeout_s
        ahead = sum(r.item.count for rid in worker.open if (r := self._requests.get(rid)) and not r.answered)
        return min(rules.request_timeout_s, rules.rollout_timeout_s * (ahead + item.count))

    def _request(self, item: Item, worker: WorkerState, now_s: float, *, with_problem: bool) -> None:
        deadline = now_s + self._timeout_s(item, worker)
        req = Request(
            next(self._rids), self._gen, item, worker.worker_id, deadline, with_problem=with_problem, sent_s=now_s
        )
        self._requests[req.rid] = req
        heapq.heappush(self._deadlines, (deadline, req.rid))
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
            (self._isolated if item.exclusive else self._pending).appendleft(item)  # none of it is hoped for now
            self._out.append(Requeued(item.first, item.count, why))

    def _leaves(self, item: Item) -> list[Item]:
        """The single items that stand for ``item`` now (itself unless it was split)."""
        return [item] if item.children is None else [leaf for c in item.children for leaf in self._leaves(c)]

    def _accept(self, item: Item, results: list) -> int:
        """Take ``results`` (one per sample of ``item``) for its leaves not done yet; how many were taken."""
        taken = 0
        for leaf in self._leaves(item):
            if not leaf.done:
                leaf.done = True
                offset = leaf.first - item.first
                self._results[leaf.first : leaf.first + leaf.count] = results[offset : offset + leaf.count]
                self._left -= 1
                taken += 1
        return taken

    def _strike(self, req: Request, why: str) -> None:
        """The request's worker died or hung: a try counted for each of its samples not done; re-queue the
        item as it is after its first strike, else split it into exclusive single-sample items, giving up
        the samples struck max_sample_tries times (see the module docstring)."""
        req.requeued = True
        item = req.item
        item.last_error = why
        leaves = [leaf for leaf in self._leaves(item) if not leaf.done]
        if not leaves:
            return
        samples = [s for leaf in leaves for s in range(leaf.first, leaf.first + leaf.count)]
        worker = self._worker(req.worker_id)
        life = (req.worker_id, worker.incarnation)
        if all(life in self._lives.get(s, ()) for s in samples):  # sent again to the same dead worker: not a try
            self._requeue(req, why)
            return
        self._stats.struck += 1
        again = item.exclusive or any(self._tries.get(s) for s in samples)
        for s in samples:
            if life not in self._lives.setdefault(s, set()):
                self._lives[s].add(life)
                self._tries.setdefault(s, []).append((req.worker_id, why))
        if not again:
            self._requeue(req, why)
            return
        for leaf in leaves:
            leaf.children = []
            self._left -= 1
            for s in range(leaf.first, leaf.first + leaf.count):
                child = Item(leaf.job_id, leaf.iteration, s, 1, exclusive=True, last_error=why)
                leaf.children.append(child)
                if len(self._tries[s]) >= self.rules.max_sample_tries:
                    child.done = True
                    self._results[s] = FailedSample(s, tuple(f"{w}: {what}" for w, what in self._tries[s]))
                    self._stats.failed_samples += 1
                else:
                    self._left += 1
                    self._stats.isolated += 1
                    self._isolated.append(child)
                    self._out.append(Requeued(s, 1, why))
        self._done_if_complete()

    def _done_if_complete(self) -> None:
        """Done (and the generation over) once every item has its results."""
        if self.active and self._left == 0:
            self._out.append(Done(tuple(self._results)))
            self.abandon()

    def abandon(self) -> None:
        """Give the generation up (its later answers are stale); nothing if none is being evaluated."""
        self._gen = 0
        self._pending, self._resend, self._isolated = deque(), deque(), deque()
        self._wait.reset()

    def _fail(self, req: Request, why: str, now_s: float, *, struck: bool = False) -> None:
        """A failed request: count it against its worker once (rest it after max_failures in a row) and
        re-queue its item if it belongs to the generation being evaluated (``struck``: the worker died or
        hung on it, :meth:`_strike`)."""
        worker = self._worker(req.worker_id)
        if not req.failed:
            req.failed = True
            worker.failures += 1
            if worker.failures >= self.rules.max_failures and worker.alive:
                worker.rest_until, worker.failures = now_s + self.rules.rest_s, 0
                self._rested(worker)
                self._stats.rests += 1
                self._out.append(Rested(worker.worker_id, worker.rest_until))
        if not req.requeued and req.gen == self._gen:
            (self._strike if struck else self._requeue)(req, why)
