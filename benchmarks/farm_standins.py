#!/usr/bin/env python
"""Stand-in sim workers for bench_farm.py: a benchmark device, never part of the product.

One process hosts ``--count`` stand-in workers on one zenoh client session. Each is what the learner's
Dispatcher sees of a place-sim-worker: its own queryable ``place/worker/<id>/rollout`` and its own
liveliness token ``place/alive/worker/<id>`` (declared after the queryable, as services/sim_worker/
service.py does). Instead of simulating, a stand-in answers after ``--sample-ms`` per sample of the
request (a worker simulates its requests one after the other, so a second request waits for the first).

No thread per worker: the zenoh callback only queues (arrival time, worker, query); one thread decodes
each request with the schemas' own decoder (``decode_request(payload, RolloutRequest)``), builds its
RolloutReply (one SampleResultModel per sample, see :func:`result_of`) and puts the reply on a heap by
due time; one timer thread sends each reply when it is due. So the stand-ins read of a request only its
job, iteration, first sample and number of samples: a change of the rest of the wire format does not
touch them. A request that does not decode is answered at once with the error reply a worker would give.

``benchfarm/<host>/stats`` (outside ``place/``: the dispatcher never sees it) answers with a JSON object
of this host's counters since the last such query: replies, samples, and how late the timer thread sent
them (ms after their due time; CPU contention shows here).

BLAS threads: the environment's (bench_farm.py pins them to one before it starts this process).
CPU priority: ``--nice`` (default 19, the lowest) before the session starts, so its threads inherit it.
The stand-ins stand for workers on other machines: their decoding and bookkeeping should take only
the cores the learner and the router leave idle, as a remote machine's would take none of them. If
they are starved, their timer falls behind, and bench_farm.py reports that (late p99).
Runs until SIGTERM / SIGINT: undeclares the tokens first, then closes the session, exits 0.
"""

from __future__ import annotations

import argparse
import heapq
import itertools
import json
import os
import queue
import signal
import sys
import threading
import time
import zlib

import numpy as np

from placectl.schemas.keys import token_key, worker_rollout_key
from placectl.schemas.rollout import RolloutReply, RolloutRequest, SampleResultModel
from placectl.schemas.wire import decode_request, encode_message
from placectl.transport.config import connect_session
from placectl.transport.server import error_reply, send_reply

READY = "farm stand-ins serving"
MAX_REQUEST_BYTES = 64 * 1024 * 1024


def stats_key(host: str) -> str:
    return f"benchfarm/{host}/stats"


def cost_of(job_id: str, iteration: int, sample: int) -> float:
    """The stand-in cost of one sample, in [0, 1): a hash of (job, iteration, sample)."""
    return zlib.crc32(f"{job_id}/{iteration}/{sample}".encode()) / 2**32


def result_of(job_id: str, iteration: int, sample: int) -> SampleResultModel:
    """The stand-in result of one sample (its cost: :func:`cost_of`), so the learner can check that
    every result came back, in sample order."""
    cost = cost_of(job_id, iteration, sample)
    return SampleResultModel(
        placed=False,
        executed=True,
        ik_fraction=1.0,
        reason="stand-in",
        pose_error=np.zeros(6),
        peak_force_n=0.0,
        cost=cost,
        segment_costs=np.array([cost]),
    )


class StandInHost:
    """``worker_ids`` stand-in workers on one session; answers ``sample_s`` per sample after arrival."""

    def __init__(self, session, host: str, worker_ids: list[str], sample_s: float) -> None:
        self._session, self._host, self._ids, self._sample_s = session, host, worker_ids, sample_s
        self._inbox: queue.SimpleQueue = queue.SimpleQueue()
        self._heap: list = []
        self._wake = threading.Condition()
        self._seq = itertools.count()
        self._busy_until = dict.fromkeys(worker_ids, 0.0)
        self._lock = threading.Lock()  # guards the counters
        self._late_ms: list[float] = []
        self._samples = self._errors = 0
        self._stopping = False
        self._entities: list = []
        self._threads = [
            threading.Thread(target=self._decode_loop, name="decode", daemon=True),
            threading.Thread(target=self._timer_loop, name="timer", daemon=True),
        ]

    def start(self) -> None:
        for thread in self._threads:
            thread.start()
        for wid in self._ids:
            self._entities.append(self._session.declare_queryable(worker_rollout_key(wid), self._offer(wid)))
        self._entities.append(self._session.declare_queryable(stats_key(self._host), self._on_stats))
        for wid in self._ids:  # the tokens last: once visible, the queryables are known to the router
            self._entities.append(self._session.liveliness().declare_token(token_key("worker", wid)))

    def _offer(self, wid: str):
        inbox = self._inbox

        def on_query(query) -> None:  # a zenoh thread: only queue
            inbox.put((time.monotonic(), wid, query))

        return on_query

    def _decode_loop(self) -> None:
        while (item := self._inbox.get()) is not None:
            arrived_s, wid, query = item
            key = worker_rollout_key(wid)
            try:
                payload = b"" if query.payload is None else query.payload.to_bytes()
                req = decode_request(payload, RolloutRequest, max_bytes=MAX_REQUEST_BYTES)
                n = req.n_samples
                results = [result_of(req.job_id, req.iteration, req.first_sample + b) for b in range(n)]
                reply = RolloutReply(
                    job_id=req.job_id,
                    iteration=req.iteration,
                    first_sample=req.first_sample,
                    worker_id=wid,
                    results=results,
                    elapsed_s=n * self._sample_s,
                )
                start_s = max(arrived_s, self._busy_until[wid])
                due_s = self._busy_until[wid] = start_s + n * self._sample_s
                entry = (due_s, next(self._seq), query, key, True, encode_message(reply), n)
            except Exception as err:  # noqa: BLE001 - answered as a worker would, never raised
                entry = (time.monotonic(), next(self._seq), query, key, False, error_reply(err, "stand-in:"), 0)
            with self._wake:
                heapq.heappush(self._heap, entry)
                self._wake.notify()

    def _timer_loop(self) -> None:
        while True:
            with self._wake:
                while not self._stopping and (not self._heap or self._heap[0][0] > time.monotonic()):
                    self._wake.wait(None if not self._heap else self._heap[0][0] - time.monotonic())
                if self._stopping:
                    return
                due_s, _, query, key, ok, payload, n = heapq.heappop(self._heap)
            send_reply(query, key, ok, payload)
            with self._lock:
                self._late_ms.append(1e3 * (time.monotonic() - due_s))
                self._samples += n
                self._errors += not ok

    def _on_stats(self, query) -> None:
        with self._lock:
            late, self._late_ms = self._late_ms, []
            body = {"host": self._host, "replies": len(late), "samples": self._samples, "errors": self._errors}
            self._samples = self._errors = 0
        if late:
            q = np.percentile(late, [50, 99, 100])
            body.update({"late_ms_p50": float(q[0]), "late_ms_p99": float(q[1]), "late_ms_max": float(q[2])})
        send_reply(query, stats_key(self._host), True, json.dumps(body).encode())

    def stop(self) -> None:
        for entity in reversed(self._entities):  # tokens first: the dispatcher stops sending here
            entity.undeclare()
        with self._wake:
            self._stopping = True
            self._wake.notify_all()
        self._inbox.put(None)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--connect", required=True, help="the router's endpoint, e.g. tcp/127.0.0.1:7447")
    ap.add_argument("--config", help="zenoh json5 config (multicast scouting off)")
    ap.add_argument("--host", required=True, help="this host's name (its workers are <host>-<i>)")
    ap.add_argument("--count", type=int, required=True, help="stand-in workers in this process")
    ap.add_argument("--sample-ms", type=float, required=True, help="the time one sample takes [ms]")
    ap.add_argument("--nice", type=int, default=19, help="CPU niceness added to this process (default 19)")
    args = ap.parse_args(argv)
    os.nice(args.nice)  # before the session: zenoh's threads inherit it (Linux's niceness is per thread)
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    session = connect_session([args.connect], config_path=args.config)
    host = StandInHost(session, args.host, [f"{args.host}-{i}" for i in range(args.count)], args.sample_ms / 1e3)
    host.start()
    print(f"{READY} {args.count} workers as {args.host}-0 .. {args.host}-{args.count - 1}", file=sys.stderr, flush=True)
    while not stop.wait(0.5):
        pass
    host.stop()
    session.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
