"""One queued-queryable server for every service: bounded queue, N worker threads, one reply per query.

The zenoh callback (:meth:`QueuedServer.offer`) never blocks, because a blocking callback stalls the
whole session (docs/design.md, Zenoh): it takes a slot and queues the query, or answers at once with
``refused`` when all ``capacity`` slots (in progress + waiting) are taken, or ``unavailable`` once
:meth:`QueuedServer.stop` was called. Worker threads take the queries in order, call the handler of
the queryable the query came in on (``payload bytes -> (ok, reply bytes)``), send the reply (or the
error reply), drop the query and free its slot. A handler that raises is answered ``internal`` and
logged; a reply that fails (the caller has gone: zenoh offers no way to ask before replying) is logged
and the thread goes on.

:class:`QueuedServer` knows nothing of sessions: it is fed query objects (anything with ``payload``,
``reply``, ``reply_err``, ``drop``, e.g. a ``zenoh.Query``), so the queue and the threads are unit
tested without zenoh. :meth:`QueuedServer.declare` is the one zenoh call: a queryable whose queries go
to this server's queue.
"""

from __future__ import annotations

import queue
import sys
import threading
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

from placectl.errors import PlaceError, RefusedError, UnavailableError
from placectl.schemas.wire import encode_error

if TYPE_CHECKING:
    import zenoh

Handler = Callable[[bytes], tuple[bool, bytes]]
ErrorFactory = Callable[[], PlaceError]


class Payload(Protocol):
    def to_bytes(self) -> bytes: ...


class QueryLike(Protocol):
    """What the server needs of a query (``zenoh.Query`` has it)."""

    @property
    def payload(self) -> Payload | None: ...

    def reply(self, key_expr: str, payload: bytes) -> object: ...

    def reply_err(self, payload: bytes) -> object: ...

    def drop(self) -> object: ...


@dataclass(frozen=True)
class ServerStats:
    """Counters of one server at one moment (queries, not bytes)."""

    in_progress: int
    waiting: int
    served: int  # answered with an ok reply
    failed: int  # answered with an error reply by the handler
    refused: int  # answered ``refused`` at once (queue full)


def send_reply(query: QueryLike, key: str, ok: bool, payload: bytes) -> None:
    """Reply and drop the query; a failing reply (the caller has gone) is logged, never raised."""
    try:
        if ok:
            query.reply(key, payload)
        else:
            query.reply_err(payload)
    except Exception:  # noqa: BLE001 - a failed reply must not kill the thread that sends it
        traceback.print_exc(file=sys.stderr)
    finally:
        query.drop()


def error_reply(err: BaseException, unexpected: str) -> bytes:
    """The error reply for ``err``; one that is not a PlaceError is a bug: ``unexpected`` (a line saying
    where) and its traceback go to stderr first."""
    if not isinstance(err, PlaceError):
        print(unexpected, file=sys.stderr)
        traceback.print_exception(err, file=sys.stderr)
        sys.stderr.flush()
    return encode_error(err)


def _payload_bytes(query: QueryLike) -> bytes:
    return b"" if query.payload is None else query.payload.to_bytes()


class QueuedServer:
    """A bounded queue of queries served by ``threads`` worker threads.

    capacity: queries in progress plus waiting (>= 1); one more is answered ``busy()`` (a RefusedError).
    closing: the error of a query that arrives after :meth:`stop` (an UnavailableError).
    stopped: None to serve the queued queries on :meth:`stop`; else their error (an UnavailableError).
    """

    def __init__(
        self,
        name: str,
        *,
        threads: int,
        capacity: int,
        busy: ErrorFactory,
        closing: ErrorFactory,
        stopped: ErrorFactory | None = None,
    ) -> None:
        if threads < 1 or capacity < 1:
            raise ValueError(f"a server needs at least one thread and one slot; got {threads} and {capacity}")
        self._busy, self._closing_error, self._stopped_error = busy, closing, stopped
        self._queue: queue.Queue[tuple[QueryLike, str, Handler] | None] = queue.Queue()
        self._slots = threading.BoundedSemaphore(capacity)
        self._closing = threading.Event()
        self._lock = threading.Lock()  # guards the counters
        self._in_progress = self._waiting = self._served = self._failed = self._refused = 0
        self._threads = [threading.Thread(target=self._work, name=f"{name}-{i}", daemon=True) for i in range(threads)]

    def start(self) -> None:
        for thread in self._threads:
            thread.start()

    def declare(self, session: zenoh.Session, key: str, handler: Handler) -> zenoh.Queryable:
        """A queryable on ``key`` whose queries this server answers with ``handler``."""
        return session.declare_queryable(key, lambda query: self.offer(query, key, handler))

    def offer(self, query: QueryLike, key: str, handler: Handler) -> None:
        """Queue ``query`` for ``handler`` (its ok reply goes out on ``key``), or answer it at once. Never blocks."""
        if self._closing.is_set():
            send_reply(query, key, False, encode_error(self._closing_error()))
        elif not self._slots.acquire(blocking=False):
            with self._lock:
                self._refused += 1
            send_reply(query, key, False, encode_error(self._busy()))
        else:
            with self._lock:
                self._waiting += 1
            self._queue.put((query, key, handler))

    def stats(self) -> ServerStats:
        with self._lock:
            return ServerStats(self._in_progress, self._waiting, self._served, self._failed, self._refused)

    def _work(self) -> None:
        while (item := self._queue.get()) is not None:
            query, key, handler = item
            with self._lock:
                self._waiting -= 1
                self._in_progress += 1
            ok: bool | None = None
            try:
                if self._closing.is_set() and self._stopped_error is not None:
                    send_reply(query, key, False, encode_error(self._stopped_error()))
                    continue
                ok, reply = self._answer(handler, _payload_bytes(query))
                send_reply(query, key, ok, reply)
            finally:
                with self._lock:
                    self._in_progress -= 1
                    self._served += ok is True
                    self._failed += ok is False
                self._slots.release()

    @staticmethod
    def _answer(handler: Handler, payload: bytes) -> tuple[bool, bytes]:
        try:
            return handler(payload)
        except Exception as err:  # noqa: BLE001 - a handler's bug is answered ``internal``, never raised
            traceback.print_exc(file=sys.stderr)
            return False, encode_error(err)

    def close(self) -> None:
        """From now on answer new queries ``closing()``, and the queued ones ``stopped()`` if given. Never blocks."""
        self._closing.set()

    def stop(self, grace_s: float) -> None:
        """:meth:`close`; serve (or, with ``stopped``, answer) the queued queries; join the threads (bounded).

        Undeclare the queryables first so that no query arrives after this returns."""
        self.close()
        for _ in self._threads:
            self._queue.put(None)
        for thread in self._threads:
            if thread.is_alive():
                thread.join(timeout=grace_s)


def busy_error(message: str) -> ErrorFactory:
    """A ``busy`` factory: RefusedError(message)."""
    return lambda: RefusedError(message)


def unavailable_error(message: str) -> ErrorFactory:
    """A ``closing`` / ``stopped`` factory: UnavailableError(message)."""
    return lambda: UnavailableError(message)
