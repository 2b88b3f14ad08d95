"""The dispatcher's bookkeeping: its counters, what it knows of each worker, the items of a generation
and the requests in flight (the state machine's, dispatch_core.py), the item sizes that share a generation
evenly between the live workers (:func:`item_counts`) and the order in which free workers take items
(:func:`free_heap`). Plain data, no I/O.
"""

from __future__ import annotations

import heapq
import zlib
from collections.abc import Callable, Iterable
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
    problems_sent: int = 0  # requests that carried their problem (the worker may not have held it)
    needs_problem: int = 0  # needs_problem answers (the worker lacked the problem): re-sent with it, no failure
    waits: int = 0  # times a generation waited for a usable worker (past waiting_after_s)
    struck: int = 0  # requests whose worker died (token gone, query closed with no reply) or hung past its deadline
    isolated: int = 0  # samples sent again alone after a second such failure (dispatch_core: poison samples)
    failed_samples: int = 0  # samples given up after max_sample_tries such failures (a failed result)
    by_worker: dict[str, int] = field(default_factory=dict)  # items taken per worker


@dataclass
class WorkerState:
    worker_id: str
    alive: bool = True
    open: set[int] = field(default_factory=set)  # request ids of its open queries (slots in use)
    failures: int = 0  # consecutive
    rest_until: float = 0.0
    suspect: bool = False  # timed out: no new item until its open queries close or it answers
    hung: bool = False  # timed out: not usable until it answers (any reply of its own) or its token comes back
    incarnation: int = 0  # times its token came up: a restarted worker is another try for a poison sample
    problems: set[str] = field(default_factory=set)  # digests of the problems sent to it (it is assumed to hold)


@dataclass
class Item:
    job_id: str
    iteration: int
    first: int
    count: int
    attempts: int = 0
    done: bool = False
    last_error: str = ""
    exclusive: bool = False  # one suspected poison sample: sent only to an idle worker, which then gets nothing else
    children: list[Item] | None = None  # superseded by these single-sample items (a late answer still fills them)


@dataclass
class Request:
    rid: int
    gen: int
    item: Item
    worker_id: str
    deadline: float  # when its answer is hoped for by (DispatchLedger._timeout_s after sending) [s, the caller's clock]
    answered: bool = False
    requeued: bool = False  # the item went back to the queue (or was taken): do not re-queue it again
    failed: bool = False  # counted against the worker (once per request)
    with_problem: bool = False  # carries the generation's problem
    sent_s: float = 0.0  # when it was sent [s, the caller's clock]

    def send(self, timeout_s: float) -> Send:
        """The action that sends this request (its query stays open ``timeout_s``)."""
        i = self.item
        return Send(
            self.rid,
            self.worker_id,
            i.job_id,
            i.iteration,
            i.first,
            i.count,
            self.deadline,
            timeout_s,
            self.with_problem,
        )


def free_heap(usable: Iterable[WorkerState], most: int, order: Callable[[WorkerState], tuple]) -> list[tuple]:
    """The workers that may take an item (not suspect, fewer than ``most`` open requests) as a heap of
    (open requests, *order(worker), worker id): the least loaded first, ties in ``order``. Popping one and
    pushing it back with its new entry after a send gives the order a sort before every send would, in
    O(log W) a send."""
    free = [(len(w.open), *order(w), w.worker_id) for w in usable if not w.suspect and len(w.open) < most]
    heapq.heapify(free)
    return free


def preference(salt: str, worker_id: str) -> int:
    """A ranking of the workers for ties between equally loaded ones: a hash of (salt, worker id). The
    dispatcher salts it with its learner id, the job and the iteration, so learners do not all start
    on the same workers (ranking by id alone would send every learner's first items to the lowest-id
    workers) and one learner's single-sample generations do not always land on the same worker.
    Changes only who simulates what, never a result.
    """
    return zlib.crc32(f"{salt}/{worker_id}".encode())


def item_counts(n_samples: int, workers: int, max_batch: int) -> list[int]:
    """The sizes of a generation's items, in sample order: as few rounds of one item per worker as items of
    up to ``max_batch`` samples allow, sizes within one of each other, the larger first. Equally fast
    workers, each taking the next item when free, then finish after ceil(n_samples / workers) samples, and
    every worker gets work; the larger items go out first, so the workers whose first request is sent
    last (a learner sends one after the other) get the smaller ones. 640 samples, 256 workers, at most 8:
    128 of 3, then 128 of 2. 10 samples, 2 workers: 5 + 5. The thesis's pair on one worker: one item of 2.
    """
    items = min(n_samples, -(-n_samples // (workers * max_batch)) * workers)
    q, r = divmod(n_samples, items)
    return [q + 1] * r + [q] * (items - r)
