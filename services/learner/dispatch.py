"""Spreading a generation's rollouts over the live sim workers, each on its own key (docs/design.md, Zenoh).

Zenoh does not load-balance queries, so the learner does. :class:`Dispatcher` is the Zenoh shell of
the state machine in dispatch_core.py (which holds every rule: item sizes, who gets what, timeouts,
re-queues, rests, duplicates): it follows the workers' liveliness tokens (``place/alive/worker/*``: a
subscriber with history, plus one liveliness get at construction), sends each
:class:`~placectl.learner.dispatch_events.Send` as one RolloutRequest to ``place/worker/<id>/rollout``
(an async get whose replies and close come back as events), feeds the machine what zenoh reports and
the time, and returns the generation's results in sample order, so the learner's result depends only
on its inputs, not on which worker ran what, how fast, or what failed on the way.

A generation's requests name its problem by digest (schemas/problem.py); the machine says which of them
carry the problem (the first to each worker, and a re-send after ``needs_problem``). While no worker
is usable the generation waits (by default as long as it takes); ``on_wait`` hears when the wait is
said (with its start as Unix time) and when it ends (None), ``should_abort`` is asked all along.

Threads: zenoh calls back on its own threads; every callback here only puts one small event on a
``queue.Queue`` (a blocking callback stalls the whole session). A request's callbacks run directly on
zenoh's network thread (``indirect=False``): zenoh-python's default starts a Python thread per query,
which took about a third of the learner's CPU per request at 128-256 workers (benchmarks/README.md,
bench_farm.py). The price: the network thread takes the GIL for each reply, so a busy learner thread
can hold the next reply back by up to the interpreter's switch interval (5 ms). The state machine runs
in the thread that called :meth:`Dispatcher.evaluate` (one call at a time). Events that arrive between
calls (late replies, tokens) wait in the queue for the next call or :meth:`Dispatcher.settle`.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable

import zenoh

from placectl.clients.workers import MAX_REPLY_BYTES
from placectl.errors import UnavailableError
from placectl.learner import dispatch_events as ev
from placectl.learner.dispatch_core import DispatchCore
from placectl.learner.dispatch_events import (
    DEFAULT_MAX_ATTEMPTS,
    DEFAULT_MAX_SAMPLE_TRIES,
    DEFAULT_REQUEST_TIMEOUT_S,
    DEFAULT_WAIT_FOR_WORKERS_S,
    DEFAULT_WAITING_AFTER_S,
    AbortedError,
    DispatchRules,
)
from placectl.learner.dispatch_state import DispatchStats, item_counts
from placectl.schemas.keys import tokens_selector, worker_rollout_key
from placectl.schemas.rollout import RolloutRequest, SampleResultModel
from placectl.schemas.wire import encode_message
from placectl.transport.request import classify_reply

__all__ = ["AbortedError", "DispatchStats", "Dispatcher", "RequestFactory", "item_counts"]

RequestFactory = Callable[[int, int, bool], RolloutRequest]
"""(first_sample, n_samples, with_problem) -> the RolloutRequest of samples first_sample .. first_sample +
n_samples - 1, with the problem attached when ``with_problem``."""
WaitHook = Callable[[float | None], None]
"""Told the Unix time since which the generation waits for a usable worker, then None when one took it."""

MAX_WAKE_S = 0.25  # longest wait between checks of the abort callback and the deadlines
TOKEN_GET_TIMEOUT_S = 2.0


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
        max_samples_per_request: int = 8,
        wait_for_workers_s: float | None = DEFAULT_WAIT_FOR_WORKERS_S,
        waiting_after_s: float = DEFAULT_WAITING_AFTER_S,
        late_window_s: float | None = None,
        max_attempts: int = DEFAULT_MAX_ATTEMPTS,
        rollout_timeout_s: float | None = None,
        max_sample_tries: int = DEFAULT_MAX_SAMPLE_TRIES,
        clock: Callable[[], float] = time.monotonic,
        name: str = "",
    ) -> None:
        self.rules = DispatchRules(
            request_timeout_s=float(request_timeout_s),
            max_in_flight_per_worker=int(max_in_flight_per_worker),
            max_failures=int(max_failures),
            rest_s=float(rest_s),
            max_samples_per_request=int(max_samples_per_request),
            wait_for_workers_s=None if wait_for_workers_s is None else float(wait_for_workers_s),
            waiting_after_s=float(waiting_after_s),
            late_window_s=late_window_s,
            max_attempts=int(max_attempts),
            max_reply_bytes=MAX_REPLY_BYTES,
            rollout_timeout_s=None if rollout_timeout_s is None else float(rollout_timeout_s),
            max_sample_tries=int(max_sample_tries),
        )
        self._session, self._clock, self.name = session, clock, name
        self._core = DispatchCore(self.rules, name)  # the learner's id salts the order of equally loaded workers
        self._events: queue.Queue[ev.Event] = queue.Queue()
        self._call_lock = threading.Lock()  # one evaluate / settle at a time
        self._alive_lock = threading.Lock()  # guards _alive (read by live_workers from any thread)
        self._alive: set[str] = set()
        self._heard: set[str] = set()  # workers the subscriber reported (they override the initial get)
        self._cancel = zenoh.CancellationToken()
        self._closed = False
        self._subscriber = session.liveliness().declare_subscriber(
            tokens_selector("worker"), self._on_token, history=True
        )
        for reply in session.liveliness().get(tokens_selector("worker"), timeout=TOKEN_GET_TIMEOUT_S):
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
        self._events.put(ev.TokenChanged(worker_id, alive))

    def _handler(self, rid: int, timeout_s: float) -> zenoh.handlers.Callback:
        """The callbacks of one request sent now: each reply classified by :func:`classify_reply` (a timeout
        is zenoh's envelope-less error reply at the request's deadline, measured on this dispatcher's clock)."""
        events, clock, sent_s = self._events, self._clock, self._clock()

        def on_reply(reply: zenoh.Reply) -> None:
            kind, payload = classify_reply(reply, elapsed_s=clock() - sent_s, timeout_s=timeout_s)
            events.put(ev.Replied(rid, kind, payload))

        def on_close() -> None:
            events.put(ev.Closed(rid))

        return zenoh.handlers.Callback(on_reply, on_close, indirect=False)

    def live_workers(self) -> list[str]:
        """Ids of the workers whose tokens are up now (sorted)."""
        with self._alive_lock:
            return sorted(self._alive)

    @property
    def stats(self) -> DispatchStats:
        return self._core.stats

    @property
    def waiting(self) -> bool:
        """The generation being evaluated waits for a usable worker (read from the evaluating thread)."""
        return self._core.waiting

    def evaluate(
        self,
        job_id: str,
        iteration: int,
        request_factory: RequestFactory,
        n_samples: int,
        *,
        problem_digest: str = "",
        should_abort: Callable[[], bool] | None = None,
        on_wait: WaitHook | None = None,
    ) -> list[SampleResultModel | ev.FailedSample]:
        """The results of samples 0 .. n_samples - 1 of one generation of the problem ``problem_digest``
        ("": the requests carry none), in sample order; a FailedSample for a sample given up (its rollout
        killed or hung ``max_sample_tries`` workers, dispatch_ledger.py).

        ``request_factory(first, n, with_problem)`` builds the request of samples first .. first + n - 1
        (called at most once per item and ``with_problem``). Raises UnavailableError when no worker was
        usable for ``wait_for_workers_s`` (if set), the last error when an item failed ``max_attempts``
        times, AbortedError when ``should_abort()``; ``on_wait`` (WaitHook) hears of waits for workers.
        """
        if n_samples < 1:
            return []
        with self._call_lock:
            if self._closed:
                raise UnavailableError("the dispatcher is closed")
            self._drain(0.0)
            payloads: dict[tuple[int, int, bool], bytes] = {}  # (first sample, samples, with problem) -> request
            try:
                actions = self._core.begin(job_id, iteration, n_samples, self._clock(), problem_digest)
                while True:
                    done = self._execute(actions, request_factory, payloads, on_wait)
                    if done is not None:  # a tick's timeout gave the last sample up
                        return list(done.results)
                    if should_abort is not None and should_abort():
                        why = f"stopped while iteration {iteration} was being simulated"
                        self._core.handle(ev.Abort(why), self._clock())
                    done = self._drain(self._wait_s())
                    if done is not None:
                        return list(done.results)
                    actions = self._core.handle(ev.Tick(), self._clock())
            finally:
                self._core.abandon()  # after Done a no-op; else the generation's late answers are stale

    def settle(self, timeout_s: float) -> bool:
        """Handle events until no query is open (late answers are dropped and counted); True if none is left."""
        with self._call_lock:
            deadline = self._clock() + timeout_s
            while self._core.open_requests and self._clock() < deadline:
                self._drain(min(MAX_WAKE_S, max(0.0, deadline - self._clock())))
            return not self._core.open_requests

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

    def _execute(
        self,
        actions: list[ev.Action],
        factory: RequestFactory,
        payloads: dict[tuple[int, int, bool], bytes],
        on_wait: WaitHook | None,
    ) -> ev.Done | None:
        """Send what the machine asks to send (a send zenoh refuses goes back to it, which may send elsewhere);
        tell ``on_wait`` of waits for workers. The Done among the actions, if any."""
        todo, done = list(actions), None
        while todo:
            action = todo.pop(0)
            done = action if isinstance(action, ev.Done) else done
            if isinstance(action, (ev.Waiting, ev.WorkersBack)) and on_wait is not None:
                waited_s = self._clock() - action.since_s
                on_wait(time.time() - waited_s if isinstance(action, ev.Waiting) else None)
            if not isinstance(action, ev.Send):
                continue  # Requeued / Rested: the machine's own bookkeeping
            key = (action.first, action.count, action.with_problem)  # an isolated sample: its own request
            if key not in payloads:
                payloads[key] = encode_message(factory(action.first, action.count, action.with_problem))
            try:
                self._session.get(
                    worker_rollout_key(action.worker_id),
                    self._handler(action.rid, action.timeout_s),
                    payload=payloads[key],
                    timeout=action.timeout_s,
                    cancellation_token=self._cancel,
                )
            except Exception as err:  # noqa: BLE001 - zenoh refused to send: that worker's failure, not ours
                todo.extend(self._core.handle(ev.SendFailed(action.rid, str(err)), self._clock()))
        return done

    def _wait_s(self) -> float:
        """How long to wait for the next event: until the machine's next deadline, at most MAX_WAKE_S."""
        now = self._clock()
        wake = self._core.next_wake_s(now)
        return MAX_WAKE_S if wake is None else max(0.0, min(MAX_WAKE_S, wake - now))

    def _drain(self, timeout_s: float) -> ev.Done | None:
        """Feed every queued event to the machine (waiting up to ``timeout_s`` for the first); Done if it said so.

        The machine sends and says Waiting / WorkersBack only from ``begin``, a ``Tick`` and a ``SendFailed``
        (dispatch_core: replies, closes and tokens only free slots and re-queue items, a ``needs_problem``
        answer too: its re-send waits for the next Tick); the Requeued / Rested it returns here are its own
        bookkeeping, so nothing but Done needs acting on (a Tick may say Done as well: :meth:`_execute`)."""
        try:
            event = self._events.get(timeout=timeout_s) if timeout_s > 0 else self._events.get_nowait()
        except queue.Empty:
            return None
        done = None
        while True:
            for action in self._core.handle(event, self._clock()):
                done = action if isinstance(action, ev.Done) else done
            try:
                event = self._events.get_nowait()
            except queue.Empty:
                return done


def _worker_of(key_expr: object) -> str:
    return str(key_expr).rsplit("/", 1)[-1]
