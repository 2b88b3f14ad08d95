"""The dispatcher's bookkeeping: its counters, what it knows of each worker, the items of a generation
and the requests in flight (the state machine's, dispatch_core.py), and the item size that shares a
generation evenly between the live workers (:func:`balanced_batch`). Plain data, no I/O.
"""

from __future__ import annotations

import heapq
import zlib
from collections.abc import Iterable
from dataclasses import dataclass, field

from placectl.learner.dispatch_events import Send


@dataclass
class DispatchStats:
    """Counters since the dispatcher was made (a copy is returned by :attr:`Dispatcher.stats`)."""

    requests: int = 0  # queries sent
    accepted: int = 0  # items whose results were taken
    samples: int = 0  # samples whose results were taken
    redispatched: int = 0  # items sent again after a failure
    timeouts: int = 0  # requests past request_timeout_s without an answer
    no_reply: int = 0  # queries that closed with zero replies (worker gone)
    error_replies: int = 0  # error replies, zenoh's own timeout included
    bad_replies: int = 0  # replies that are not this request's results
    duplicates: int = 0  # results of an item already taken (dropped)
    stale: int = 0  # replies to an earlier evaluate call (dropped)
    rests: int = 0  # times a worker was rested
    by_worker: dict[str, int] = field(default_factory=dict)  # items taken per worker


@dataclass
class WorkerState:
    worker_id: str
    alive: bool = True
    open: set[int] = field(default_factory=set)  # request ids of its open queries (slots in use)
    failures: int = 0  # consecutive
    rest_until: float = 0.0
    suspect: bool = False  # timed out: no new item until its open queries close or it answers


@dataclass
class Item:
    job_id: str
    iteration: int
    first: int
    count: int
    attempts: int = 0
    done: bool = False
    last_error: str = ""


@dataclass
class Request:
    rid: int
    gen: int
    item: Item
    worker_id: str
    deadline: float  # request_timeout_s after sending [s, the caller's clock]
    answered: bool = False
    requeued: bool = False  # the item went back to the queue (or was taken): do not re-queue it again
    failed: bool = False  # counted against the worker (once per request)

    def send(self, timeout_s: float) -> Send:
        """The action that sends this request (its query stays open ``timeout_s``)."""
        i = self.item
        return Send(self.rid, self.worker_id, i.job_id, i.iteration, i.first, i.count, self.deadline, timeout_s)


def free_heap(usable: Iterable[WorkerState], most: int, salt: str, ranks: dict[str, int]) -> list[tuple[int, int, str]]:
    """The workers that may take an item (not suspect, fewer than ``most`` open requests) as a heap of
    (open requests, rank, worker id): the least loaded first, ties by ``preference(salt, id)`` (cached in
    ``ranks``, one dict per salt). Popping one and pushing it back with one more request gives the order
    a sort before every send would, in O(log W) a send."""
    free = []
    for w in usable:
        if not w.suspect and len(w.open) < most:
            if w.worker_id not in ranks:
                ranks[w.worker_id] = preference(salt, w.worker_id)
            free.append((len(w.open), ranks[w.worker_id], w.worker_id))
    heapq.heapify(free)
    return free


def balanced_batch(n_samples: int, workers: int, max_batch: int) -> int:
    """The item size B in 1 .. max_batch whose items, shared by ``workers`` equally fast workers (each
    taking the next item when free), finish the generation soonest; among equals the largest B (fewer
    requests, the thesis's pair in one). 10 samples, 2 workers, max 2: B = 1 (5 + 5 samples; B = 2 would
    give 5 items, shared 3 / 2, i.e. 6 + 4). 12 samples: B = 2 (3 items each). 10 samples, 1 worker: B = 2.
    O(max_batch): each size's makespan in closed form.
    """

    def makespan(b: int) -> int:  # q full items dealt round-robin, then the short one to a least loaded worker
        q, r = divmod(n_samples, b)
        rounds, extra = divmod(q, workers)
        return (rounds + 1) * b if extra else rounds * b + r

    sizes = range(max(1, min(max_batch, n_samples)), 0, -1)
    return min(sizes, key=makespan)  # min keeps the first (largest) B of equal makespans


def preference(salt: str, worker_id: str) -> int:
    """A ranking of the workers for ties between equally loaded ones: a hash of (salt, worker id). The
    dispatcher salts it with its learner id, the job and the iteration, so learners do not all start
    on the same workers (ranking by id alone would send every learner's first items to the lowest-id
    workers) and one learner's single-sample generations do not always land on the same worker.
    Changes only who simulates what, never a result.
    """
    return zlib.crc32(f"{salt}/{worker_id}".encode())
