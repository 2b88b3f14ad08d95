"""``place-gateway``: the job system's front door and memory, one queryable per operation.

    place-gateway [--connect tcp/...] [--db ./placectl-jobs.sqlite3] [--lease-s 30] ...

Operations (schemas/jobs.py:GATEWAY_OPS): submit, list, show, cancel, events, result for users, each
on ``place/gateway/*/<op>``: the user is the key's middle chunk, never the payload's, and sees only its
own jobs (identity.py); claim, renew, progress, checkpoint, finish for learners on ``place/gateway/<op>``.
Every event the store appends is published on ``place/job/<user>/<job_id>/progress`` (``user``: the
job's submitter) after it is committed; watchers that missed some read them again with ``events`` from
any number. Liveliness token ``place/alive/gateway/<zid>``.

Threads: zenoh callbacks only queue the query (placectl.transport.server: a blocking callback stalls the
whole session, docs/design.md, Zenoh). Two queued servers decode and check the requests, one (one thread)
for submissions (each demonstration is read with the encoder's reader, up to seconds for a large file: a
malformed file is refused at once) and one (two threads) for every other operation, so that reading
demonstrations never delays the learners' renewals and progress or the users' small requests; both hand
the valid requests to the store thread, which owns the SQLite connection, runs the operation and
publishes the new events before the server thread replies (events first: a client that subscribes once
answered gets only later events); every second it also requeues jobs whose learner's lease expired
(not while the router it had is gone: router_contact.py), and
with PLACE_GATEWAY_RETENTION every ``prune_every_s`` (60 s) it removes the finished jobs that ended
longer ago (placectl.gateway.prune).
A database that takes no writes (full: SQLITE_FULL from the disk or PLACE_GATEWAY_MAX_DB_BYTES;
read-only: opened so) answers every write with ``store_unwritable`` and keeps serving every read.
Replies are sent after COMMIT, so an acknowledged job survives a SIGKILL of the gateway. On start,
running jobs get one more lease (their learners could not renew while no gateway ran). Beyond
``max_queued`` requests in progress or waiting, or ``max_queued_submits`` submissions (each holds its
demonstration in memory): ``refused``.
SIGINT/SIGTERM: stop taking queries, answer the queued ones, close the store and the session, exit 0.

One gateway per database file: zenoh does not load-balance queries, two gateways would both answer.
"""

from __future__ import annotations

import functools
import queue
import sys
import threading
import time
import traceback
from collections.abc import Sequence
from concurrent.futures import Future

import zenoh

from placectl.errors import BadMessageError, NotFoundError, PlaceError, UnavailableError
from placectl.gateway.handlers import answer, decode_request, failure_reply, run_op
from placectl.gateway.identity import owner
from placectl.gateway.router_contact import Contact, RouterContact
from placectl.gateway.settings import PROG, GatewaySettings, parse_settings
from placectl.gateway.store import Clock, JobStore
from placectl.schemas.jobs import LEARNER_OPS, USER_OPS, JobState, Message
from placectl.schemas.keys import (
    gateway_key,
    gateway_selector,
    gateway_users_selector,
    job_progress_key,
    token_key,
    user_of_gateway_key,
)
from placectl.schemas.wire import encode_message
from placectl.settings_util import run_main
from placectl.transport.runner import serve, undeclare_all
from placectl.transport.server import Handler, QueuedServer, busy_error, unavailable_error

SWEEP_INTERVAL_S = 1.0
RETENTION_BATCH_JOBS = 200  # jobs one retention transaction removes at most (the store thread waits for it)
OPEN_TIMEOUT_S = 60.0
SHUTDOWN_GRACE_S = 30.0
OPS_THREADS = 2  # one decodes the next request while the other waits for the store

Work = tuple[str, Message, str | None, "Future[tuple[bool, bytes]]"] | None


class GatewayService:
    """The queryables (two queued servers), the store thread and the liveliness token on one open session."""

    def __init__(self, session: zenoh.Session, settings: GatewaySettings, clock: Clock = time.time) -> None:
        self._session, self._settings, self._clock = session, settings, clock
        closing = unavailable_error("the gateway is shutting down; retry when it is back")
        self._ops = QueuedServer(
            "gateway-intake",
            threads=OPS_THREADS,
            capacity=settings.max_queued,
            busy=busy_error(
                f"the gateway is busy ({settings.max_queued} requests waiting, PLACE_GATEWAY_MAX_QUEUED); retry later"
            ),
            closing=closing,
        )
        self._submits = QueuedServer(
            "gateway-submit-intake",
            threads=1,
            capacity=settings.max_queued_submits,
            busy=busy_error(
                f"the gateway is busy ({settings.max_queued_submits} submissions waiting to be read, "
                "PLACE_GATEWAY_MAX_QUEUED_SUBMITS); retry later"
            ),
            closing=closing,
        )
        self._work: queue.Queue[Work] = queue.Queue()
        self._opened = threading.Event()
        self._open_error: BaseException | None = None
        self.job_counts: dict[str, int] = {}
        self.read_only = False
        self._store_thread = threading.Thread(target=self._store_loop, name="gateway-store", daemon=True)
        self._contact = RouterContact()  # owned by the store thread
        self._entities: list = []

    def start(self) -> None:
        """Open the store (on its thread), then serve every operation, then announce the token."""
        self._store_thread.start()
        if not self._opened.wait(OPEN_TIMEOUT_S):
            raise UnavailableError(
                f"the job database {str(self._settings.db)!r} did not open within {OPEN_TIMEOUT_S:g} s"
            )
        if self._open_error is not None:
            raise self._open_error
        self._ops.start()
        self._submits.start()
        for op in LEARNER_OPS:
            self._entities.append(self._ops.declare(self._session, gateway_key(op), self._handler(op)))
        for op in USER_OPS:
            server = self._submits if op == "submit" else self._ops
            self._entities.append(self._declare_user_op(server, op))
        self._entities.append(self._session.liveliness().declare_token(token_key("gateway", str(self._session.zid()))))

    def _declare_user_op(self, server: QueuedServer, op: str) -> zenoh.Queryable:
        """The queryable of user operation ``op`` for every user; each query is answered as the user its key
        names (a key that names none, e.g. a wildcard there: ``bad_message``), its reply sent on that key."""

        def offer(query: zenoh.Query) -> None:
            key = str(query.key_expr)
            try:
                handler = self._handler(op, user_of_gateway_key(key, op))
            except PlaceError as err:  # a wildcard or selector where the user goes: not a request to serve
                handler = functools.partial(_refuse, op, BadMessageError(str(err)))
            server.offer(query, key, handler)

        return self._session.declare_queryable(gateway_users_selector(op), offer)

    def _handler(self, op: str, user: str | None = None) -> Handler:
        def handle(payload: bytes) -> tuple[bool, bytes]:
            """On a server thread: decode and check, then let the store thread run it; (ok, reply)."""
            try:
                request = decode_request(op, payload, self._settings)
            except Exception as err:  # noqa: BLE001 - answered, never raised
                return False, failure_reply(op, err)
            done: Future[tuple[bool, bytes]] = Future()
            self._work.put((op, request, user, done))
            return done.result()

        return handle

    def _store_loop(self) -> None:
        try:
            store = JobStore(self._settings.db, limits=self._settings.limits(), clock=self._clock)
            if not store.read_only:
                store.extend_leases(self._settings.lease_s)
            self.job_counts, self.read_only = store.counts(), store.read_only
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
        next_sweep_s = next_prune_s = time.monotonic()
        while True:
            if time.monotonic() >= next_prune_s and self._settings.retention_s is not None and not store.read_only:
                more = self._retain(store)  # a full batch: the next one after the requests waiting now
                next_prune_s = time.monotonic() + (0.0 if more else self._settings.prune_every_s)
            if time.monotonic() >= next_sweep_s:
                if self._check_contact(store) is not Contact.HOLD:
                    self._sweep(store)
                next_sweep_s = time.monotonic() + SWEEP_INTERVAL_S
            try:
                item = self._work.get(timeout=max(0.0, next_sweep_s - time.monotonic()))
            except queue.Empty:
                continue
            if item is None:  # both servers have stopped: nothing more will come
                return
            op, request, user, done = item
            self._check_contact(store)  # a router back: the leases are extended before this request runs
            ok, reply = answer(op, functools.partial(run_op, op, request, store, self._settings, user))
            self._publish(store)  # before the reply: whoever subscribes once answered gets only later events
            done.set_result((ok, reply))

    def _check_contact(self, store: JobStore) -> Contact:
        """router_contact.py: after an outage of the router, every running job gets one more lease."""
        contact = self._contact.observe(frozenset(str(z) for z in self._session.info.routers_zid()))
        if contact is Contact.EXTEND and not store.read_only:
            try:
                running = store.extend_leases(self._settings.lease_s)
            except Exception as err:  # noqa: BLE001 - logged; leases then expire as usual
                failure_reply("extend_leases", err)
            else:
                print(
                    f"{PROG}: the router is back; {running} running job(s) keep their learners for "
                    f"{self._settings.lease_s:g} s more",
                    file=sys.stderr,
                    flush=True,
                )
        return contact

    def _sweep(self, store: JobStore) -> None:
        """Requeue the jobs whose learner's lease expired; publish the events (not on a read-only store)."""
        if store.read_only:
            return
        try:
            store.requeue_expired()
        except Exception as err:  # noqa: BLE001 - logged; the next sweep tries again
            failure_reply("requeue", err)
        self._publish(store)

    def _retain(self, store: JobStore) -> bool:
        """PLACE_GATEWAY_RETENTION: remove the jobs that ended longer ago (RETENTION_BATCH_JOBS at most, so
        that the requests waiting meanwhile are answered soon), logging what went; whether more may be due."""
        try:
            removed = store.prune(self._settings.retention_s, limit=RETENTION_BATCH_JOBS)
        except Exception as err:  # noqa: BLE001 - logged; the next prune tries again
            failure_reply("prune", err)
            return False
        if removed.jobs:
            print(
                f"{PROG}: retention {self._settings.retention}: removed {removed.text()} of jobs ended before then",
                file=sys.stderr,
                flush=True,
            )
        return removed.jobs == RETENTION_BATCH_JOBS

    def _publish(self, store: JobStore) -> None:
        for event in store.drain_events():
            try:
                key = job_progress_key(owner(store, event.job_id), event.job_id)
                self._session.put(key, encode_message(event))
            except NotFoundError:  # the job was removed since: nobody may watch it any more
                continue
            except Exception:  # noqa: BLE001 - the event is stored; watchers can replay it
                traceback.print_exc(file=sys.stderr)

    def serving_line(self) -> str:
        counts = ", ".join(f"{self.job_counts[s.value]} {s.value}" for s in JobState if s.value in self.job_counts)
        kept = "" if self._settings.retention is None else f"; retention {self._settings.retention}"
        ro = "; READ-ONLY: every write is refused (store_unwritable)" if self.read_only else ""
        return f"serving {gateway_selector()} with {self._settings.db} ({counts or 'no jobs'}{kept}){ro}"

    def stop(self, grace_s: float = SHUTDOWN_GRACE_S) -> None:
        """Stop taking queries (token first), answer the queued ones, close the store (bounded)."""
        undeclare_all(self._entities)
        self._ops.close()
        self._submits.close()
        self._ops.stop(grace_s)
        self._submits.stop(grace_s)
        self._work.put(None)
        if self._store_thread.is_alive():
            self._store_thread.join(timeout=grace_s)


def _refuse(op: str, err: PlaceError, payload: bytes) -> tuple[bool, bytes]:
    """The answer to a user operation asked on a key that names no user."""
    return False, failure_reply(op, err)


def main(argv: Sequence[str] | None = None) -> int:
    """Console-script entry point: settings from flags and PLACE_* variables, then serve until SIGINT/SIGTERM."""
    return run_main(PROG, parse_settings, lambda settings: serve(PROG, settings, GatewayService), argv)


if __name__ == "__main__":
    sys.exit(main())
