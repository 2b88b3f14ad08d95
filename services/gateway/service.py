"""``place-gateway``: the job system's front door and memory, one queryable per operation ``place/gateway/<op>``.

    place-gateway [--connect tcp/...] [--db ./placectl-jobs.sqlite3] [--lease-s 30] ...

Operations (schemas/jobs.py:GATEWAY_OPS): submit, list, show, cancel, events, result for users; claim,
renew, progress, checkpoint, finish for learners. Every event the store appends is published on
``place/job/<job_id>/progress`` after it is committed; watchers that missed some read them again with
``events`` from any number. Liveliness token ``place/alive/gateway/<zid>``.

Threads: zenoh callbacks only queue the query (a blocking callback stalls the whole session, docs/design.md,
Zenoh). Two intake threads decode and check the requests, one for submissions (each demonstration
is read with the encoder's reader, up to seconds for a large file: a malformed file is refused at
once) and one for every other operation, so that reading demonstrations never delays the learners'
renewals and progress or the users' small requests; both hand the valid requests to the store thread,
which owns the SQLite connection, runs the operation, publishes the new events, replies and drops the
query (events first: a client that subscribes once answered gets only later events); every second it
also requeues jobs whose learner's lease expired. Replies are sent after COMMIT, so an acknowledged
job survives a SIGKILL of the gateway. On start, running jobs get one more lease (their learners could
not renew while no gateway ran). Beyond ``max_queued`` waiting requests, or ``max_queued_submits``
waiting submissions (each holds its demonstration in memory): ``refused``.
SIGINT/SIGTERM: stop taking queries, answer the queued ones, close the store and the session, exit 0.

One gateway per database file: zenoh does not load-balance queries, two gateways would both answer.
"""

from __future__ import annotations

import queue
import sys
import threading
import time
import traceback
from collections.abc import Callable, Sequence

import zenoh

from placectl.errors import PlaceError, RefusedError, UnavailableError
from placectl.gateway.handlers import answer, decode_request, failure_reply, run_op
from placectl.gateway.settings import PROG, GatewaySettings, parse_settings
from placectl.gateway.store import Clock, JobStore
from placectl.schemas.jobs import GATEWAY_OPS, JobState
from placectl.schemas.keys import gateway_key, gateway_selector, gateway_token_key, job_progress_key
from placectl.schemas.wire import encode_error, encode_message
from placectl.settings_util import run_main
from placectl.transport.runner import serve

SWEEP_INTERVAL_S = 1.0
OPEN_TIMEOUT_S = 60.0
SHUTDOWN_GRACE_S = 30.0

Item = tuple[str, zenoh.Query, object] | None


class GatewayService:
    """The queryables, the intake and store threads, and the liveliness token on one open session."""

    def __init__(self, session: zenoh.Session, settings: GatewaySettings, clock: Clock = time.time) -> None:
        self._session, self._settings, self._clock = session, settings, clock
        self._intake: queue.Queue[Item] = queue.Queue()
        self._submit_intake: queue.Queue[Item] = queue.Queue()
        self._work: queue.Queue[Item] = queue.Queue()
        self._slots = threading.BoundedSemaphore(settings.max_queued)
        self._submit_slots = threading.BoundedSemaphore(settings.max_queued_submits)
        self._closing = threading.Event()
        self._opened = threading.Event()
        self._open_error: BaseException | None = None
        self.job_counts: dict[str, int] = {}
        self._threads = [
            threading.Thread(target=self._intake_loop, args=(self._intake,), name="gateway-intake", daemon=True),
            threading.Thread(
                target=self._intake_loop, args=(self._submit_intake,), name="gateway-submit-intake", daemon=True
            ),
            threading.Thread(target=self._store_loop, name="gateway-store", daemon=True),
        ]
        self._intakes = 2
        self._entities: list = []

    def start(self) -> None:
        """Open the store (on its thread), then serve every operation, then announce the token."""
        for thread in self._threads:
            thread.start()
        if not self._opened.wait(OPEN_TIMEOUT_S):
            raise UnavailableError(
                f"the job database {str(self._settings.db)!r} did not open within {OPEN_TIMEOUT_S:g} s"
            )
        if self._open_error is not None:
            self._intake.put(None)
            self._submit_intake.put(None)
            raise self._open_error
        for op in GATEWAY_OPS:
            self._entities.append(self._session.declare_queryable(gateway_key(op), self._callback(op)))
        self._entities.append(self._session.liveliness().declare_token(gateway_token_key(str(self._session.zid()))))

    def _callback(self, op: str) -> Callable[[zenoh.Query], None]:
        submit = op == "submit"
        slots, intake = (self._submit_slots, self._submit_intake) if submit else (self._slots, self._intake)
        busy = (
            f"{self._settings.max_queued_submits} submissions waiting to be read, PLACE_GATEWAY_MAX_QUEUED_SUBMITS"
            if submit
            else f"{self._settings.max_queued} requests waiting, PLACE_GATEWAY_MAX_QUEUED"
        )

        def on_query(query: zenoh.Query) -> None:
            """Runs on a zenoh thread: never block here."""
            if self._closing.is_set():
                self._reply_error(query, UnavailableError("the gateway is shutting down; retry when it is back"))
            elif not slots.acquire(blocking=False):
                self._reply_error(query, RefusedError(f"the gateway is busy ({busy}); retry later"))
            else:
                intake.put((op, query, None))

        return on_query

    @staticmethod
    def _reply_error(query: zenoh.Query, err: PlaceError) -> None:
        try:
            query.reply_err(encode_error(err))
        except Exception:  # noqa: BLE001 - the querier may be gone
            traceback.print_exc(file=sys.stderr)
        finally:
            query.drop()

    def _intake_loop(self, intake: queue.Queue[Item]) -> None:
        """Decode and check each request; hand the valid ones to the store thread, answer the others."""
        while (item := intake.get()) is not None:
            op, query, _ = item
            try:
                payload = b"" if query.payload is None else query.payload.to_bytes()
                self._work.put((op, query, decode_request(op, payload, self._settings)))
            except Exception as err:  # noqa: BLE001 - answered, never raised
                self._finish(op, query, False, failure_reply(op, err))
        self._work.put(None)

    def _finish(self, op: str, query: zenoh.Query, ok: bool, reply: bytes) -> None:
        try:
            if ok:
                query.reply(gateway_key(op), reply)
            else:
                query.reply_err(reply)
        except Exception:  # noqa: BLE001 - a failed reply (querier gone) must not stop the gateway
            traceback.print_exc(file=sys.stderr)
        finally:
            query.drop()
            (self._submit_slots if op == "submit" else self._slots).release()

    def _store_loop(self) -> None:
        try:
            store = JobStore(self._settings.db, limits=self._settings.limits(), clock=self._clock)
            store.extend_leases(self._settings.lease_s)
            self.job_counts = store.counts()
        except BaseException as err:  # noqa: BLE001 - reported by start() in the main thread
            self._open_error = err
            self._opened.set()
            return
        self._opened.set()
        try:
            self._serve(store)
        finally:
            store.close()

    def _serve(self, store: JobStore) -> None:
        next_sweep_s = time.monotonic()
        intakes_open = self._intakes
        while True:
            if time.monotonic() >= next_sweep_s:
                self._sweep(store)
                next_sweep_s = time.monotonic() + SWEEP_INTERVAL_S
            try:
                item = self._work.get(timeout=max(0.0, next_sweep_s - time.monotonic()))
            except queue.Empty:
                continue
            if item is None:  # one intake thread is done; the last one ends the store's work
                intakes_open -= 1
                if intakes_open == 0:
                    return
                continue
            op, query, request = item
            ok, reply = answer(op, lambda: run_op(op, request, store, self._settings))
            self._publish(store)  # before the reply: whoever subscribes once answered gets only later events
            self._finish(op, query, ok, reply)

    def _sweep(self, store: JobStore) -> None:
        """Requeue the jobs whose learner's lease expired; publish the events."""
        try:
            store.requeue_expired()
        except Exception as err:  # noqa: BLE001 - logged; the next sweep tries again
            failure_reply("requeue", err)
        self._publish(store)

    def _publish(self, store: JobStore) -> None:
        for event in store.drain_events():
            try:
                self._session.put(job_progress_key(event.job_id), encode_message(event))
            except Exception:  # noqa: BLE001 - the event is stored; watchers can replay it
                traceback.print_exc(file=sys.stderr)

    def stop(self, grace_s: float = SHUTDOWN_GRACE_S) -> None:
        """Stop taking queries (token first), answer the queued ones, close the store (bounded)."""
        self._closing.set()
        for entity in reversed(self._entities):
            entity.undeclare()
        self._entities.clear()
        self._intake.put(None)
        self._submit_intake.put(None)
        for thread in self._threads:
            thread.join(timeout=grace_s)


def run(settings: GatewaySettings) -> int:
    """Connect, serve until SIGINT/SIGTERM, shut down cleanly."""

    def ready(service: GatewayService) -> str:
        counts = ", ".join(
            f"{service.job_counts[s.value]} {s.value}" for s in JobState if s.value in service.job_counts
        )
        return f"serving {gateway_selector()} with {settings.db} ({counts or 'no jobs'})"

    return serve(PROG, settings, lambda session: GatewayService(session, settings), ready)


def main(argv: Sequence[str] | None = None) -> int:
    """Console-script entry point."""
    return run_main(PROG, parse_settings, run, argv)


if __name__ == "__main__":
    sys.exit(main())
