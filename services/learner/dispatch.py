"""Spreading a generation's rollouts over the live sim workers, each on its own key (docs/design.md, Zenoh).

Zenoh does not load-balance queries, so the learner does: :class:`Dispatcher` follows the workers'
liveliness tokens (``place/alive/worker/*``: a subscriber with history, plus one liveliness get at
construction), splits a generation's samples into items of up to ``max_samples_per_request`` (2)
consecutive samples, sized so that the live workers share them evenly, and sends each item as one
RolloutRequest to ``place/worker/<id>/rollout`` of a worker with a free slot
(``max_in_flight_per_worker``, 2: one simulating, one waiting in the worker's queue). Results are
returned in sample order, so the learner's result depends only on its inputs, not on which worker
ran what, how fast, or what failed on the way.

Items: B consecutive samples, B chosen by :func:`balanced_batch`: the largest B up to
``max_samples_per_request`` whose items the live workers can share evenly. With 2 samples and B = 2 the
thesis's symmetric pair (rows 0 and 1) is one request on one worker; with 2 live workers each sample goes
alone, which halves the iteration's wall time; 10 samples on 2 workers go one per request (5 + 5) rather
than as 5 pairs shared 3 / 2. (The symmetric pairs of ``pgpe`` and ``cma`` are rows i and i + n/2, never
in one contiguous request.) A pair is never used half: a generation's results are returned only once
every sample is in. A rollout's result does not depend on the batch it was simulated in, so B changes
only the speed.

Failures and how each is handled:

- **timeout** (the worker is hung, e.g. SIGSTOPped, or too slow): after ``request_timeout_s`` the item
  goes back to the queue for another worker, and the worker gets no new item until its open requests
  close. The query itself stays open ``late_window_s`` longer: an answer arriving meanwhile still counts
  if it is the first for its samples (a slow worker is not wasted), otherwise it is dropped;
- **zero replies** (the worker died: its query closes with no reply, docs/design.md, Zenoh: SIGKILL seen in ~3 ms)
  and **token gone**: its items are re-queued at once;
- **error reply** (``refused``: its queue is full; ``unavailable``: shutting down; anything else) and a
  reply that is not this request's results: re-queued;
- ``max_failures`` (3) consecutive failures rest a worker for ``rest_s`` (10 s); a success resets the
  count. An item that failed ``max_attempts`` times raises the last error (a bug, not bad luck);
- only the first result per (job, iteration, sample) is taken; later ones (a timed-out worker's late
  answer, replies to an earlier call) are dropped and counted (:class:`DispatchStats`);
- no live worker: :meth:`Dispatcher.evaluate` waits, and raises UnavailableError once none has been
  usable for ``wait_for_workers_s``.

Threads: zenoh calls back on its own threads; every callback here only puts a small tuple on one
``queue.Queue`` (a blocking callback stalls the whole session). Decoding, bookkeeping and sending all
happen in the thread that called :meth:`Dispatcher.evaluate` (one call at a time). Events that arrive
between calls (late replies, tokens) wait in the queue for the next call or :meth:`Dispatcher.settle`.
"""

from __future__ import annotations

import itertools
import queue
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import replace

import zenoh

from placectl.clients.workers import MAX_REPLY_BYTES, ZENOH_TIMEOUT_PAYLOAD
from placectl.errors import BadMessageError, PlaceError, RemoteError, UnavailableError
from placectl.learner.dispatch_state import DispatchStats, Item, Request, WorkerState, balanced_batch, preference
from placectl.schemas.keys import worker_rollout_key, worker_tokens_selector
from placectl.schemas.rollout import RolloutReply, RolloutRequest, SampleResultModel
from placectl.schemas.wire import decode_message, encode_message

__all__ = ["AbortedError", "DispatchStats", "Dispatcher", "RequestFactory", "balanced_batch"]

RequestFactory = Callable[[int, int], RolloutRequest]
"""(first_sample, n_samples) -> the RolloutRequest of samples first_sample .. first_sample + n_samples - 1."""

DEFAULT_REQUEST_TIMEOUT_S = 30.0
DEFAULT_WAIT_FOR_WORKERS_S = 60.0
DEFAULT_MAX_ATTEMPTS = 10
MAX_WAKE_S = 0.25  # longest wait between checks of the abort callback and the deadlines
TOKEN_GET_TIMEOUT_S = 2.0


class AbortedError(PlaceError):
    """``should_abort()`` said to give up on the generation (a second stop signal)."""


class Dispatcher:
    """Rollouts on the live sim workers of one zenoh session. :meth:`close` when done (not in a callback)."""

    def __init__(
        self,
        session: zenoh.Session,
        *,
        request_timeout_s: float = DEFAULT_REQUEST_TIMEOUT_S,
        max_in_flight_per_worker: int = 2,
        max_failures: int = 3,
        rest_s: float = 10.0,
        max_samples_per_request: int = 2,
        wait_for_workers_s: float = DEFAULT_WAIT_FOR_WORKERS_S,
        late_window_s: float | None = None,
        max_attempts: int = DEFAULT_MAX_ATTEMPTS,
        clock: Callable[[], float] = time.monotonic,
        name: str = "",
    ) -> None:
        if not request_timeout_s > 0 or max_in_flight_per_worker < 1 or max_failures < 1 or rest_s < 0:
            raise ValueError("request_timeout_s > 0, max_in_flight_per_worker >= 1, max_failures >= 1, rest_s >= 0")
        self._session = session
        self.request_timeout_s = float(request_timeout_s)
        self.max_in_flight = int(max_in_flight_per_worker)
        self.max_failures, self.rest_s = int(max_failures), float(rest_s)
        self.max_samples_per_request = max(1, int(max_samples_per_request))
        self.wait_for_workers_s = float(wait_for_workers_s)
        self.late_window_s = 2.0 * self.request_timeout_s if late_window_s is None else float(late_window_s)
        self.max_attempts = int(max_attempts)
        self._clock = clock
        self.name = name  # the learner's id: with the job and iteration, the order of equally loaded workers
        self._salt = name
        self._ranks: dict[str, int] = {}  # worker -> preference(self._salt, worker), for the current call
        self._events: queue.Queue[tuple] = queue.Queue()
        self._workers: dict[str, WorkerState] = {}
        self._requests: dict[int, Request] = {}
        self._rids = itertools.count(1)
        self._gen = 0
        self._stats = DispatchStats()
        self._call_lock = threading.Lock()  # one evaluate / settle at a time
        self._alive_lock = threading.Lock()  # guards _alive (read by live_workers from any thread)
        self._alive: set[str] = set()
        self._heard: set[str] = set()  # workers the subscriber reported (they override the initial get)
        self._cancel = zenoh.CancellationToken()
        self._closed = False
        self._subscriber = session.liveliness().declare_subscriber(
            worker_tokens_selector(), self._on_token, history=True
        )
        for reply in session.liveliness().get(worker_tokens_selector(), timeout=TOKEN_GET_TIMEOUT_S):
            if reply.ok is not None:
                self._token_event(_worker_of(reply.ok.key_expr), True, from_get=True)

    def _on_token(self, sample: zenoh.Sample) -> None:
        self._token_event(_worker_of(sample.key_expr), sample.kind == zenoh.SampleKind.PUT, from_get=False)

    def _token_event(self, worker_id: str, alive: bool, *, from_get: bool) -> None:
        with self._alive_lock:
            if from_get and worker_id in self._heard:
                return
            if not from_get:
                self._heard.add(worker_id)
            (self._alive.add if alive else self._alive.discard)(worker_id)
        self._events.put(("token", worker_id, alive))

    def _handler(self, rid: int) -> zenoh.handlers.Callback:
        events = self._events

        def on_reply(reply: zenoh.Reply) -> None:
            if reply.ok is not None:
                events.put(("reply", rid, True, reply.ok.payload.to_bytes()))
            else:
                events.put(("reply", rid, False, b"" if reply.err is None else reply.err.payload.to_bytes()))

        def on_close() -> None:
            events.put(("closed", rid))

        return zenoh.handlers.Callback(on_reply, on_close)

    def live_workers(self) -> list[str]:
        """Ids of the workers whose tokens are up now (sorted)."""
        with self._alive_lock:
            return sorted(self._alive)

    @property
    def stats(self) -> DispatchStats:
        return replace(self._stats, by_worker=dict(self._stats.by_worker))

    def evaluate(
        self,
        job_id: str,
        iteration: int,
        request_factory: RequestFactory,
        n_samples: int,
        *,
        should_abort: Callable[[], bool] | None = None,
    ) -> list[SampleResultModel]:
        """The results of samples 0 .. n_samples - 1 of one generation, in sample order.

        ``request_factory(first, n)`` builds the request of samples first .. first + n - 1 (called at most
        once per item). Raises UnavailableError when no worker was usable for ``wait_for_workers_s``, the
        last error when an item failed ``max_attempts`` times, AbortedError when ``should_abort()``.
        """
        if n_samples < 1:
            return []
        with self._call_lock:
            if self._closed:
                raise UnavailableError("the dispatcher is closed")
            self._gen += 1
            gen = self._gen
            self._salt, self._ranks = f"{self.name}/{job_id}/{iteration}", {}  # dispatch_state.preference
            self._drain(0.0, gen)
            per = self._samples_per_request(n_samples)
            items = [Item(job_id, iteration, first, min(per, n_samples - first)) for first in range(0, n_samples, per)]
            results: list[SampleResultModel | None] = [None] * n_samples
            pending: deque[Item] = deque(items)
            left = len(items)
            no_worker_since: float | None = None
            while True:
                now = self._clock()
                for req in list(self._requests.values()):
                    if req.gen == gen and not req.answered and not req.requeued and now >= req.deadline:
                        self._stats.timeouts += 1
                        self._workers[req.worker_id].suspect = True
                        why = f"worker {req.worker_id} gave no answer within {self.request_timeout_s:g} s (hung or too slow)"
                        self._fail(req, pending, gen, why)
                self._send(pending, gen, job_id, iteration, request_factory)
                if pending and not self._usable():
                    no_worker_since = now if no_worker_since is None else no_worker_since
                    if now - no_worker_since >= self.wait_for_workers_s:
                        raise UnavailableError(self._no_worker_message(iteration, len(pending)))
                else:
                    no_worker_since = None
                if should_abort is not None and should_abort():
                    raise AbortedError(f"stopped while iteration {iteration} was being simulated")
                left -= self._drain(self._wait_s(gen, no_worker_since), gen, results, pending)
                if left == 0:
                    return results  # type: ignore[return-value]

    def settle(self, timeout_s: float) -> bool:
        """Handle events until no query is open (late answers are dropped and counted); True if none is left."""
        with self._call_lock:
            deadline = self._clock() + timeout_s
            while self._requests and self._clock() < deadline:
                self._drain(min(MAX_WAKE_S, max(0.0, deadline - self._clock())), self._gen + 1)
            return not self._requests

    def close(self) -> None:
        """Cancel the open queries and stop following the tokens. Not from a zenoh callback."""
        with self._call_lock:
            if self._closed:
                return
            self._closed = True
        self._cancel.cancel()
        self._subscriber.undeclare()

    def __enter__(self) -> Dispatcher:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _samples_per_request(self, n_samples: int) -> int:
        """The item size B: see :func:`balanced_batch` (the live workers counted now)."""
        return balanced_batch(n_samples, max(1, len(self.live_workers())), self.max_samples_per_request)

    def _worker(self, worker_id: str) -> WorkerState:
        if worker_id not in self._workers:
            self._workers[worker_id] = WorkerState(worker_id, alive=False)
        return self._workers[worker_id]

    def _usable(self) -> list[WorkerState]:
        now = self._clock()
        return [w for w in self._workers.values() if w.alive and now >= w.rest_until]

    def _free(self) -> list[WorkerState]:
        """Workers that may take an item now, least loaded first (ties in this dispatcher's own order: preference)."""
        free = [w for w in self._usable() if not w.suspect and len(w.open) < self.max_in_flight]
        return sorted(free, key=lambda w: (len(w.open), self._rank(w.worker_id), w.worker_id))

    def _rank(self, worker_id: str) -> int:
        """preference(salt, worker), hashed once per worker and evaluate call (_free sorts on every send)."""
        if worker_id not in self._ranks:
            self._ranks[worker_id] = preference(self._salt, worker_id)
        return self._ranks[worker_id]

    def _send(self, pending: deque[Item], gen: int, job_id: str, iteration: int, factory: RequestFactory) -> None:
        while pending:
            free = self._free()
            if not free:
                return
            item, worker = pending.popleft(), free[0]
            if item.done:
                continue
            if item.payload is None:
                item.payload = encode_message(factory(item.first, item.count))
            rid = next(self._rids)
            req = Request(rid, gen, item, worker.worker_id, self._clock() + self.request_timeout_s)
            self._requests[rid] = req
            worker.open.add(rid)
            item.attempts += 1
            self._stats.requests += 1
            self._stats.redispatched += item.attempts > 1
            try:
                self._session.get(
                    worker_rollout_key(worker.worker_id),
                    self._handler(rid),
                    payload=item.payload,
                    timeout=self.request_timeout_s + self.late_window_s,
                    cancellation_token=self._cancel,
                )
            except Exception as err:  # noqa: BLE001 - zenoh refused to send: treat as this worker's failure
                self._requests.pop(rid, None)
                worker.open.discard(rid)
                self._fail(req, pending, gen, f"could not send to worker {worker.worker_id}: {err}")

    def _wait_s(self, gen: int, no_worker_since: float | None) -> float:
        now = self._clock()
        wake = [now + MAX_WAKE_S]
        wake += [r.deadline for r in self._requests.values() if r.gen == gen and not r.answered and not r.requeued]
        wake += [w.rest_until for w in self._workers.values() if w.alive and w.rest_until > now]
        if no_worker_since is not None:
            wake.append(no_worker_since + self.wait_for_workers_s)
        return max(0.0, min(wake) - now)

    def _drain(
        self, timeout_s: float, gen: int, results: list | None = None, pending: deque[Item] | None = None
    ) -> int:
        """Handle every queued event (waiting up to ``timeout_s`` for the first); the number of items taken."""
        taken = 0
        try:
            event = self._events.get(timeout=timeout_s) if timeout_s > 0 else self._events.get_nowait()
        except queue.Empty:
            return 0
        while True:
            taken += self._handle(event, gen, results, pending if pending is not None else deque())
            try:
                event = self._events.get_nowait()
            except queue.Empty:
                return taken

    def _handle(self, event: tuple, gen: int, results: list | None, pending: deque[Item]) -> int:
        kind = event[0]
        if kind == "token":
            _, worker_id, alive = event
            worker = self._worker(worker_id)
            if alive and not worker.alive:
                worker.alive, worker.failures, worker.rest_until, worker.suspect = True, 0, 0.0, False
            elif not alive:
                worker.alive = False
                for rid in list(worker.open):  # its queries will close with no reply: do not wait for that
                    req = self._requests.get(rid)
                    if req is not None and req.gen == gen and not req.requeued and not req.item.done:
                        self._requeue(req, pending, f"worker {worker_id} went away (its liveliness token is gone)")
            return 0
        rid = event[1]
        req = self._requests.get(rid)
        if req is None:
            return 0
        worker = self._worker(req.worker_id)
        if kind == "closed":
            del self._requests[rid]
            worker.open.discard(rid)
            if not worker.open:
                worker.suspect = False
            if not req.answered:
                self._stats.no_reply += 1
                self._fail(req, pending, gen, f"worker {req.worker_id} closed the query with no reply (gone?)")
            return 0
        _, _, ok, payload = event
        if req.answered:  # a second reply to one query (a duplicate worker id): ignore it
            self._stats.duplicates += 1
            return 0
        req.answered = True
        if not ok:
            if payload == ZENOH_TIMEOUT_PAYLOAD:
                self._fail(
                    req,
                    pending,
                    gen,
                    f"worker {req.worker_id} did not answer within "
                    f"{self.request_timeout_s + self.late_window_s:g} s (zenoh timeout)",
                )
            else:
                self._stats.error_replies += 1
                self._fail(req, pending, gen, f"worker {req.worker_id}: {_error_text(payload)}")
            return 0
        try:
            reply = decode_message(payload, RolloutReply, max_bytes=MAX_REPLY_BYTES)
            got = (reply.iteration, reply.first_sample, len(reply.results))
            if got != (req.item.iteration, req.item.first, req.item.count) or reply.job_id != req.item.job_id:
                raise BadMessageError(f"answered another batch (iteration, first sample, samples) {got}")
        except PlaceError as err:
            self._stats.bad_replies += 1
            self._fail(req, pending, gen, f"worker {req.worker_id}: {err}")
            return 0
        worker.failures, worker.suspect = 0, False
        if req.item.done:  # e.g. a timed-out worker's late answer: the item was taken from another
            self._stats.duplicates += 1
            return 0
        if req.gen != gen or results is None:  # an earlier call gave up on it (it raised)
            self._stats.stale += 1
            return 0
        req.item.done = req.requeued = True
        results[req.item.first : req.item.first + req.item.count] = reply.results
        self._stats.accepted += 1
        self._stats.samples += req.item.count
        self._stats.by_worker[req.worker_id] = self._stats.by_worker.get(req.worker_id, 0) + 1
        return 1

    def _requeue(self, req: Request, pending: deque[Item], why: str) -> None:
        req.requeued = True
        item = req.item
        item.last_error = why
        if item.done:
            return
        if item.attempts >= self.max_attempts:
            first, last = item.first, item.first + item.count - 1
            raise UnavailableError(f"samples {first}-{last} failed on {item.attempts} attempts; the last: {why}")
        if all(r.item is not item or r.requeued for r in self._requests.values()):
            pending.appendleft(item)  # no other request of it is still hoped for

    def _fail(self, req: Request, pending: deque[Item], gen: int, why: str) -> None:
        """A failed request: count it against its worker once (rest it after max_failures in a row) and
        re-queue its item if it belongs to the generation being evaluated."""
        worker = self._worker(req.worker_id)
        if not req.failed:
            req.failed = True
            worker.failures += 1
            if worker.failures >= self.max_failures and worker.alive:
                worker.rest_until, worker.failures = self._clock() + self.rest_s, 0
                self._stats.rests += 1
        if not req.requeued and req.gen == gen:
            self._requeue(req, pending, why)

    def _no_worker_message(self, iteration: int, items: int) -> str:
        alive = [w.worker_id for w in self._workers.values() if w.alive]
        detail = f"{len(alive)} alive but resting after repeated failures" if alive else "none alive"
        return (
            f"no sim worker could take iteration {iteration}'s {items} waiting requests for "
            f"{self.wait_for_workers_s:g} s ({detail}): start place-sim-worker processes (`placectl up`)"
        )


def _worker_of(key_expr: object) -> str:
    return str(key_expr).rsplit("/", 1)[-1]


def _error_text(payload: bytes) -> str:
    try:
        decode_message(payload, RolloutReply, max_bytes=MAX_REPLY_BYTES)
    except RemoteError as err:
        return f"{err.code.value}: {err}"
    except PlaceError as err:
        return str(err)
    return "an error reply that carries no error envelope"
