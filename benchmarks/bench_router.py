#!/usr/bin/env python
"""Router benchmark: the learner's rollout traffic through a place-router to N instant queryables, against
the same traffic sent directly (peer to peer, no router), side by side; plus the learner's and the
gateway's own costs per request and per iteration. The inputs of docs/capacity.md.

The traffic is real in size and shape, not in content: a client session (the learner's role) sends
RolloutRequests of the example job (placectl/examples/demo_noisy.csv with the gateway's default job
options, JobOptions(), encoded and prepared as the learner does: learner.job.spec_from_options,
encode_demo, problem_of, remote_eval.problem_models with the optimiser's learned entries; --demo picks
another file; the "raw" cells send the request with its problem attached, as the first request to a
worker, the "small" cells the same request naming the problem by digest, as every later one) to N queryables on
their own keys place/worker/<id>/rollout, each with a liveliness token place/alive/worker/<id>, as sim
workers serve them. The queryables answer at once with a RolloutReply of the real size: its results are
real SampleResultModels of the example job (the fitted parameters and one perturbed sample, simulated
once at start-up by LocalEvaluator); the queryable only reads the request's envelope (job, iteration,
first sample, sample count) so that the reply matches it. This isolates the cost of routing from the
simulation. The N queryables live in --procs (2) server processes, several zenoh sessions each (one
session per queryable, as one per worker), so the process count stays small on 2 cores.

Two paths, for each N in --queryables (1, 4, 16, 64):

- router: one place-router (python -m placectl.router, as tests/zenoh_helpers.py starts it: its own
  session, 127.0.0.1 and a free port, multicast scouting off); every queryable session and the client
  session are zenoh clients of it, as the services are;
- direct (the baseline): the client session is a zenoh peer listening on 127.0.0.1 (a free port), each
  queryable session a peer connected to it (gossip scouting off, so the queryable peers do not mesh):
  the same queries, the same replies, no router in between.

Measured for each N, path and K in --inflight (1, 2) queries in flight per queryable ("raw" cells: the
client sends the same pre-encoded request again as soon as a query closes, as the Dispatcher frees a
slot on the close, the zenoh callbacks only put a tuple on a queue, the sending happens in the main
thread): queries per second end to end; per-query latency, send -> reply callback (median, p99); CPU per
query of the router, of the client process (time.process_time: all its threads, zenoh's included) and
of the queryable processes (/proc/<pid>/stat utime + stime, 10 ms ticks, summed over a cell of
--seconds); bytes per second in and out of the router (the TCP counters bytes_received / bytes_sent of
its sockets, `ss -tin`, zenoh's framing included; also the payload bytes); router / direct ratios.

The learner's own cost ("dispatch" cells, both paths): the real Dispatcher (its defaults: up to 2
samples per request, 2 requests in flight per worker) and RemoteEvaluator of the example job on the
same client session, evaluating generations of B samples (--generations 10, 100; 10 is the default
popsize) on the instant queryables: generations, samples and requests per second, and this process's CPU
per request: building and encoding the requests, zenoh, decoding the replies, the bookkeeping. Then the
same pieces without zenoh (encode a request, decode a reply) and the optimiser's ask/tell per generation
(LearnRun.step with an instant fake evaluation: CMA-ES on the goals, the gateway's default, and the
thesis's PGPE on all parameters).

The gateway's cost: a JobStore (services/gateway/store.py: SQLite, WAL, synchronous=FULL) in a fresh
file under --store-dir (default: the system's temp dir; the file system is printed): one job submitted
and claimed, then --store-iterations iterations of what the learner sends after each iteration, a
checkpoint of the real size (the example job's LearnRun and Problem as learner.job_state.checkpoint_bytes
writes them after its default 300-rollout budget) and a progress report: iterations per second the store can record.

Also printed: the router's and the queryable processes' resident memory (VmRSS) for each N.

Timing: time.perf_counter; the garbage collector off during each cell; within an N, --rounds (3) rounds,
each running every cell once in an order rotated from round to round, so the shared VM's drifting speed
hits both paths alike; the router / direct ratios are paired (the same round), medians over the rounds.
Contention check, per cell: the machine's busy CPU time (/proc/stat) minus this benchmark's processes'
= what other processes took meanwhile (in cores), and the hypervisor's steal time; the load average at
the start and the end. On a shared 2-core machine the client, the router and the queryables compete for
the same 2 cores, so the query rates here are lower bounds of what a router can do: the CPU per query is
the steadier figure (a router core's rate ~ 1 / its CPU per query, an estimate).

Every process is started by this script and stopped by its PID (SIGTERM, SIGKILL after 10 s) in a
finally block, on errors, Ctrl-C and SIGTERM too. Every loop is bounded (--seconds, --max-queries, a
10 s wait for any reply). Only 127.0.0.1.

Usage: python benchmarks/bench_router.py [--queryables 1,4,16,64] [--inflight 1,2] [--generations 10,100]
       [--rounds R] [--seconds S] [--procs P] [--samples N] [--demo FILE] [--store-iterations N]
       [--store-dir DIR] [--no-dispatch] [--no-store] [--json]
With --json, stdout carries one JSON object with every figure and the table goes to stderr.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import platform
import queue
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from pathlib import Path

# ruff: noqa: E402 - the imports below follow pin(), which sets the BLAS thread variables before numpy loads
from bench_util import CLK_TCK, TerminatedError, gc_off, median_s, on_sigterm, proc_cpu_s
from blas_threads import BLAS_THREAD_VARS, pin

SERVE = len(sys.argv) > 1 and sys.argv[1] == "--serve"
BLAS_THREADS = pin(sys.argv[1:], __name__ == "__main__" and not SERVE)

import msgpack
import zenoh

from placectl.schemas.keys import token_key, tokens_selector, worker_rollout_key
from placectl.transport.config import build_config, open_session

REPO = Path(__file__).resolve().parents[1]
SCRIPT = Path(__file__).resolve()
SERVER_READY = "bench_router server ready"
GATEWAY_READY = "place-gateway serving"
DEMO_NAME = "examples/demo_noisy.csv"
SIZE_DEMOS = ("examples/demo_clean.csv", "examples/demo_noisy.csv", "examples/demo_partial.csv")
REPLY_WAIT_S = 10.0  # longest wait for any event while queries are open
CONTENTION_CORES = 0.25  # other processes' CPU above this (in cores) during a cell: flagged


def peer_config(*, connect: list[str], listen: list[str], config_path: str | None) -> zenoh.Config:
    """A peer session on 127.0.0.1 without gossip (so peers connect only where told)."""
    cfg = build_config(connect=connect, listen=listen, mode="peer", config_path=config_path)
    cfg.insert_json5("scouting/gossip/enabled", "false")
    return cfg


def serve(spec_path: str) -> int:
    """A queryable process: one zenoh session per queryable (spec file: sessions, config, reply results)."""
    spec = json.loads(Path(spec_path).read_text(encoding="utf-8"))
    results = msgpack.unpackb(Path(spec["results"]).read_bytes(), raw=False)  # RolloutReply results, wire form
    reply_type = spec["reply_type"]
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())

    def handler(key: str, worker_id: str):
        cache: dict[tuple, bytes] = {}

        def on_query(query: zenoh.Query) -> None:
            try:
                body = msgpack.unpackb(query.payload.to_bytes(), raw=False)["body"]
                n = int(body["params"]["shape"][0])
                k = (body["job_id"], body["iteration"], body["first_sample"], n)
                reply = cache.get(k)
                if reply is None:
                    reply = msgpack.packb(
                        {
                            "v": 1,
                            "type": reply_type,
                            "body": {
                                "job_id": body["job_id"],
                                "iteration": body["iteration"],
                                "first_sample": body["first_sample"],
                                "worker_id": worker_id,
                                "results": [results[i % len(results)] for i in range(n)],
                                "elapsed_s": 0.0,
                            },
                        },
                        use_bin_type=True,
                    )
                    if len(cache) >= 64:
                        cache.clear()
                    cache[k] = reply
                query.reply(key, reply)
            except Exception:  # noqa: BLE001 - answer, never raise into zenoh
                traceback.print_exc(file=sys.stderr)
                with contextlib.suppress(Exception):
                    query.reply_err(b"bench_router server error")
            finally:
                query.drop()

        return on_query

    sessions, entities = [], []
    try:
        for s in spec["sessions"]:
            if s["mode"] == "peer":
                cfg = peer_config(connect=s["connect"], listen=["tcp/127.0.0.1:0"], config_path=spec["config"])
            else:
                cfg = build_config(connect=s["connect"], mode="client", config_path=spec["config"])
            session = open_session(cfg)
            sessions.append(session)
            key = worker_rollout_key(s["worker_id"])
            entities.append(session.declare_queryable(key, handler(key, s["worker_id"])))
            entities.append(session.liveliness().declare_token(token_key("worker", s["worker_id"])))
        print(f"{SERVER_READY}: {len(sessions)} sessions", file=sys.stderr, flush=True)
        while not stop.wait(0.5):
            pass
    finally:
        for e in reversed(entities):
            with contextlib.suppress(Exception):
                e.undeclare()
        for session in sessions:
            with contextlib.suppress(Exception):
                session.close()
    print("bench_router server stopped", file=sys.stderr, flush=True)
    return 0


def proc_rss_mb(pid: int) -> float:
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return float("nan")


def machine_cpu_s() -> tuple[float, float]:
    """(busy, steal) CPU time of the whole machine since boot [s], from /proc/stat."""
    with open("/proc/stat") as f:
        v = [int(x) for x in f.readline().split()[1:]]
    user, nice, system, _idle, _iowait, irq, softirq, steal = (v + [0] * 8)[:8]
    return (user + nice + system + irq + softirq) / CLK_TCK, steal / CLK_TCK


def socket_bytes(port: int) -> tuple[int, int] | None:
    """(received, sent) bytes of the established TCP sockets whose local port is ``port`` (``ss -tin``)."""
    try:
        out = subprocess.run(
            ["ss", "-tinH", "state", "established", "(", "sport", "=", f":{port}", ")"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    rx = sum(int(m) for m in re.findall(r"bytes_received:(\d+)", out))
    tx = sum(int(m) for m in re.findall(r"bytes_sent:(\d+)", out))
    return rx, tx


def quantiles_ms(values: list[float]) -> dict:
    import numpy as np

    if not values:
        return {"median_ms": float("nan"), "p99_ms": float("nan"), "min_ms": float("nan"), "n": 0}
    a = 1e3 * np.asarray(values)
    return {
        "median_ms": float(np.median(a)),
        "p99_ms": float(np.percentile(a, 99)),
        "min_ms": float(a.min()),
        "n": int(a.size),
    }


class Path_:
    """One way from the client to the N queryables: a client-side session, its port for `ss`, the keys."""

    def __init__(
        self, name: str, session: zenoh.Session, port: int, worker_ids: list[str], router_pids: list[int]
    ) -> None:
        self.name, self.session, self.port, self.worker_ids = name, session, port, worker_ids
        self.keys = [worker_rollout_key(w) for w in worker_ids]
        self.router_pids = router_pids  # the routers on the way, in order (none for direct)
        self.dispatcher = None
        self.remote = None


def raw_cell(path: Path_, inflight: int, payload: bytes, seconds: float, max_queries: int) -> dict:
    """K queries in flight per key, the next one sent when a query closes, for ``seconds``."""
    events: queue.SimpleQueue = queue.SimpleQueue()
    sent_at: dict[int, tuple[int, float]] = {}
    lat: list[float] = []
    errors = 0
    reply_bytes = 0
    next_id = 0

    def handler(qid: int) -> zenoh.handlers.Callback:
        def on_reply(reply: zenoh.Reply) -> None:
            t = time.perf_counter()
            if reply.ok is not None:
                events.put(("r", qid, t, len(reply.ok.payload.to_bytes())))
            else:
                events.put(("e", qid, t, 0))

        def on_close() -> None:
            events.put(("c", qid, time.perf_counter(), 0))

        return zenoh.handlers.Callback(on_reply, on_close)

    def send(k: int) -> None:
        nonlocal next_id
        qid, next_id = next_id, next_id + 1
        sent_at[qid] = (k, time.perf_counter())
        path.session.get(path.keys[k], handler(qid), payload=payload, timeout=REPLY_WAIT_S)

    t0 = time.perf_counter()
    end = t0 + seconds
    for k in range(len(path.keys)):
        for _ in range(inflight):
            send(k)
    done = 0
    t_last = t0
    while sent_at:
        try:
            kind, qid, t, nbytes = events.get(timeout=REPLY_WAIT_S)
        except queue.Empty:
            raise TimeoutError(
                f"{path.name}: no reply within {REPLY_WAIT_S:g} s ({len(sent_at)} queries open)"
            ) from None
        if kind == "r":
            lat.append(t - sent_at[qid][1])
            reply_bytes += nbytes
        elif kind == "e":
            errors += 1
        else:
            k, _ = sent_at.pop(qid)
            done += 1
            t_last = t
            if t < end and next_id < max_queries:
                send(k)
    return {
        "queries": done,
        "replies": len(lat),
        "errors": errors,
        "wall_s": t_last - t0,
        "latency_s": lat,
        "reply_bytes": reply_bytes,
        "request_bytes": len(payload) * done,
    }


def dispatch_cell(path: Path_, W, G, seconds: float, max_generations: int) -> dict:
    """Generations of B samples through the real Dispatcher and RemoteEvaluator, for ``seconds``."""
    before = path.dispatcher.stats
    walls: list[float] = []
    t0 = time.perf_counter()
    end = t0 + seconds
    while time.perf_counter() < end and len(walls) < max_generations:
        t = time.perf_counter()
        results = path.remote(W, G)
        walls.append(time.perf_counter() - t)
        if len(results) != W.shape[0]:
            raise RuntimeError(f"{path.name}: {len(results)} results for {W.shape[0]} samples")
    wall = time.perf_counter() - t0
    after = path.dispatcher.stats
    return {
        "generations": len(walls),
        "wall_s": wall,
        "generation_s": walls,
        "samples": len(walls) * int(W.shape[0]),
        "requests": after.requests - before.requests,
        "redispatched": after.redispatched - before.redispatched,
        "timeouts": after.timeouts - before.timeouts,
        "error_replies": after.error_replies - before.error_replies,
    }


def measured(path: Path_, server_pids: list[int], fn, *args) -> dict:
    """Run one cell with the CPU, socket and machine counters around it."""
    b_sock = socket_bytes(path.port)
    b_machine, b_steal = machine_cpu_s()
    b_routers = [proc_cpu_s(p) for p in path.router_pids]
    b_servers = sum(proc_cpu_s(p) for p in server_pids)
    b_self = proc_cpu_s(os.getpid())
    b_proc = time.process_time()
    with gc_off():
        rec = fn(path, *args)
    a_proc = time.process_time()
    a_self = proc_cpu_s(os.getpid())
    a_servers = sum(proc_cpu_s(p) for p in server_pids)
    a_routers = [proc_cpu_s(p) for p in path.router_pids]
    a_machine, a_steal = machine_cpu_s()
    a_sock = socket_bytes(path.port)
    routers = [a - b for a, b in zip(a_routers, b_routers)]
    ours = (a_self - b_self) + (a_servers - b_servers) + sum(routers)
    rec.update(
        {
            "client_cpu_s": a_proc - b_proc,
            "router_cpu_s": sum(routers),
            "routers_cpu_s": routers,
            "servers_cpu_s": a_servers - b_servers,
            "others_cpu_s": max(0.0, (a_machine - b_machine) - ours),
            "steal_s": a_steal - b_steal,
            "socket_rx": None if a_sock is None or b_sock is None else a_sock[0] - b_sock[0],
            "socket_tx": None if a_sock is None or b_sock is None else a_sock[1] - b_sock[1],
        }
    )
    return rec


def job_of(demo: str, options=None):
    """(spec, problem, models) of a demonstration with the gateway's default job options (or THESIS_SPEC);
    the rollout problem learns what the job's optimiser learns (its active mask), as the learner's does."""
    from importlib.resources import files

    from placectl.dmp.pipeline import encode_demo
    from placectl.learner.remote_eval import problem_models
    from placectl.search.job import THESIS_SPEC, encode_options_of, new_run, problem_of, spec_from_options

    spec = THESIS_SPEC if options is None else spec_from_options(options)
    data = files("placectl").joinpath(demo).read_bytes()
    problem = problem_of(encode_demo(data, encode_options_of(spec), source=demo), spec)
    learned = getattr(new_run(problem, spec).optimizer, "active", None)
    return spec, problem, problem_models(problem, learned), data


def request_of(models, W, G, with_problem: bool = False):
    """The RolloutRequest of samples W, G (their learned parameters), with the problem or (as it mostly
    travels, the worker holding the problem) without."""
    return models.request("job-bench", 1, 0, models.core.learned_params(W, G), with_problem=with_problem)


def samples_of(problem, n: int, seed: int = 0, models=None):
    """n samples: the fit, then perturbations of it (of the entries ``models`` learns; all without it)."""
    import numpy as np

    from placectl.search.params import ParamLayout

    layout = ParamLayout.of(problem.sequence)
    theta0 = layout.initial(problem.sequence)
    rng = np.random.default_rng(seed)
    learned = 1.0 if models is None else layout.flatten(models.core.learned_weights, models.core.learned_goals)
    theta = theta0 + rng.standard_normal((n, layout.size)) * layout.sigma(0.02, 0.005) * learned
    theta[0] = theta0
    return layout, theta0, layout.unflatten(theta)


def median_us(fn, repeats: int) -> float:
    for _ in range(3):
        fn()
    return 1e6 * median_s(fn, repeats)


def sizes_section(models_main, reply_models, problem_main) -> dict:
    """Request and reply bytes for every example demo, and the learner's encode / decode cost without zenoh."""
    from placectl.clients.workers import MAX_REPLY_BYTES
    from placectl.schemas.convert_sim import result_from_model
    from placectl.schemas.jobs import JobOptions
    from placectl.schemas.rollout import RolloutReply
    from placectl.schemas.wire import decode_message, encode_message

    rows = []
    for demo in SIZE_DEMOS:
        for label, options in (("JobOptions()", JobOptions()), ("THESIS_SPEC", None)):
            _, problem, models, data = job_of(demo, options)
            _, _, (W, G) = samples_of(problem, 2, models=models)
            req = {n: len(encode_message(request_of(models, W[:n], G[:n]))) for n in (1, 2)}
            first = len(encode_message(request_of(models, W[:1], G[:1], with_problem=True)))
            rows.append(
                {
                    "demo": demo,
                    "options": label,
                    "demo_bytes": len(data),
                    "plan_points": int(problem.demo_pose.shape[0]),
                    "segments": len(problem.sequence.segments),
                    "parameters": int(W[0].size + G[0].size),
                    "request_1": req[1],
                    "request_2": req[2],
                    "per_sample": req[2] - req[1],
                    "first_request_1": first,
                }
            )
    replies = {}
    for n in (1, 2):
        reply = RolloutReply(
            job_id="job-bench", iteration=1, first_sample=0, worker_id="w-0", results=reply_models[:n], elapsed_s=0.1
        )
        replies[n] = encode_message(reply)
    _, _, (W, G) = samples_of(problem_main, 2, models=models_main)
    cost = {}
    for n in (1, 2):
        cost[f"encode_request_{n}_us"] = median_us(
            lambda n=n: encode_message(request_of(models_main, W[:n], G[:n])), 200
        )
        cost[f"decode_reply_{n}_us"] = median_us(
            lambda n=n: [
                result_from_model(m)
                for m in decode_message(replies[n], RolloutReply, max_bytes=MAX_REPLY_BYTES).results
            ],
            200,
        )
    return {
        "rows": rows,
        "reply_1": len(replies[1]),
        "reply_2": len(replies[2]),
        "reply_bytes": {1: replies[1], 2: replies[2]},
        "learner_cpu": cost,
    }


def learner_section(spec, problem, reply_models) -> dict:
    """The optimiser's ask / tell per generation with an instant fake evaluation; the checkpoint's size."""
    import dataclasses

    import numpy as np

    from placectl.learner.job_state import JobState, checkpoint_bytes
    from placectl.schemas.convert_sim import result_from_model
    from placectl.search.job import new_run

    base = dataclasses.replace(result_from_model(reply_models[0]), placed=False)
    n_seg = len(problem.sequence.segments)
    out = {}
    cases = [
        ("cma, goals (JobOptions())", spec),
        (
            "thesis PGPE, all",
            dataclasses.replace(spec, subspace="all", config=dataclasses.replace(spec.config, optimizer="thesis")),
        ),
    ]
    for name, sp in cases:
        sp = dataclasses.replace(sp, config=dataclasses.replace(sp.config, stop_on_placed=False))
        run = new_run(problem, sp)
        W0, G0 = run.layout.unflatten(run.theta0[None])
        spent = [0.0]

        def evaluate(W, G, W0=W0, G0=G0, spent=spent):  # this case's centre and clock, bound now
            t = time.perf_counter()
            c = 1.0 + ((W - W0) ** 2).sum(axis=(1, 2, 3)) + 100.0 * ((G - G0) ** 2).sum(axis=(1, 2))
            res = [
                dataclasses.replace(base, cost=float(ci), segment_costs=np.full(n_seg, float(ci) / n_seg)) for ci in c
            ]
            spent[0] += time.perf_counter() - t
            return res

        run.start(evaluate)
        steps = []
        with gc_off():
            while not run.stop_reason():
                spent[0] = 0.0
                t = time.perf_counter()
                run.step(evaluate)
                steps.append(time.perf_counter() - t - spent[0])
        ckpt = checkpoint_bytes("job-bench", JobState(problem, run, None), None)
        out[name] = {
            "iterations": run.iteration,
            "rollouts": run.rollouts,
            "popsize": sp.config.popsize,
            "step_ms": {"median": 1e3 * float(np.median(steps)), "max": 1e3 * float(np.max(steps))},
            "checkpoint_bytes": len(ckpt),
            "checkpoint": ckpt,
            "budget": {"iterations": sp.config.max_iterations, "rollouts": sp.config.max_rollouts},
        }
    return out


def store_section(demo_bytes: bytes, checkpoint: bytes, iterations: int, store_dir: str | None) -> dict:
    """A JobStore's rate of (checkpoint + progress) per learner iteration, on a fresh file."""
    from placectl.gateway.store import JobStore
    from placectl.schemas.jobs import JobOptions

    with tempfile.TemporaryDirectory(prefix="bench_router_store_", dir=store_dir) as tmp:
        fs = subprocess.run(["df", "-T", tmp], capture_output=True, text=True).stdout.splitlines()[-1].split()
        with JobStore(Path(tmp) / "jobs.sqlite3") as store:
            store.submit(client="bench", demo=demo_bytes, filename="demo_noisy.csv", options=JobOptions())
            claimed = store.claim("bench-learner", 600.0)
            job_id = claimed.job_id
            store.drain_events()
            pairs, ckpts, progs = [], [], []
            data = {
                "iteration": 0,
                "rollouts": 1,
                "best_cost": 1000.5,
                "current_cost": 1000.5,
                "placed": False,
                "first_placed_rollout": None,
                "executed": 10,
                "sigma_weights": 0.0,
                "sigma_goals": 0.0123,
                "live_workers": 1000,
                "rollouts_per_s": 123.456,
                "evaluator": "workers",
                "learner_id": "bench-learner",
                "resumed_from": None,
            }
            with gc_off():
                for i in range(iterations):
                    data = {**data, "iteration": i, "rollouts": 1 + 10 * i}
                    t0 = time.perf_counter()
                    store.checkpoint(
                        job_id,
                        "bench-learner",
                        i,
                        checkpoint,
                        progress={k: data[k] for k in ("rollouts", "best_cost", "placed")},
                    )
                    t1 = time.perf_counter()
                    store.progress(job_id, "bench-learner", data)
                    t2 = time.perf_counter()
                    store.drain_events()
                    ckpts.append(t1 - t0)
                    progs.append(t2 - t1)
                    pairs.append(t2 - t0)
    return {
        "iterations": iterations,
        "checkpoint_bytes": len(checkpoint),
        "progress_json_bytes": len(json.dumps(data)),
        "filesystem": {"type": fs[1] if len(fs) > 1 else "?", "mount": fs[-1] if fs else "?"},
        "checkpoint": quantiles_ms(ckpts),
        "progress": quantiles_ms(progs),
        "pair": quantiles_ms(pairs),
        "pairs_per_s": len(pairs) / sum(pairs),
    }


def gateway_section(
    router_ep: str, config_path: Path, gateway_pid: int, demo_bytes: bytes, checkpoint: bytes, iterations: int
) -> dict:
    """What a learner sends the gateway after each iteration (checkpoint + progress), over zenoh, back to back."""
    import numpy as np

    from placectl.clients import gateway as gw
    from placectl.schemas.jobs import JobOptions

    session = open_session(build_config(connect=[router_ep], mode="client", config_path=config_path))
    try:
        gw.submit_job(session, demo_bytes, client="bench", filename="demo_noisy.csv", options=JobOptions())
        claimed = gw.claim_job(session, "bench-learner", lease_s=600.0)
        job_id = claimed.job_id
        data = {
            "iteration": 0,
            "rollouts": 1,
            "best_cost": 1000.5,
            "current_cost": 1000.5,
            "placed": False,
            "first_placed_rollout": None,
            "executed": 10,
            "sigma_weights": 0.0,
            "sigma_goals": 0.0123,
            "live_workers": 1000,
            "rollouts_per_s": 123.456,
            "evaluator": "workers",
            "learner_id": "bench-learner",
            "resumed_from": None,
        }
        for i in range(3):  # warm-up
            gw.save_checkpoint(session, job_id, "bench-learner", i, checkpoint, progress={"rollouts": 1})
            gw.report_progress(session, job_id, "bench-learner", data)
        pairs, ckpts = [], []
        c0, m0 = proc_cpu_s(gateway_pid), time.process_time()
        with gc_off():
            for i in range(3, 3 + iterations):
                data = {**data, "iteration": i, "rollouts": 1 + 10 * i}
                t0 = time.perf_counter()
                gw.save_checkpoint(
                    session,
                    job_id,
                    "bench-learner",
                    i,
                    checkpoint,
                    progress={k: data[k] for k in ("rollouts", "best_cost", "placed")},
                )
                t1 = time.perf_counter()
                gw.report_progress(session, job_id, "bench-learner", data)
                t2 = time.perf_counter()
                ckpts.append(t1 - t0)
                pairs.append(t2 - t0)
        c1, m1 = proc_cpu_s(gateway_pid), time.process_time()
    finally:
        session.close()
    wall = float(np.sum(pairs))
    return {
        "iterations": iterations,
        "checkpoint": quantiles_ms(ckpts),
        "pair": quantiles_ms(pairs),
        "pairs_per_s": iterations / wall,
        "gateway_cpu_ms_per_iteration": 1e3 * (c1 - c0) / iterations,
        "gateway_cores": (c1 - c0) / wall,
        "learner_cpu_ms_per_iteration": 1e3 * (m1 - m0) / iterations,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--queryables", default="1,4,16,64", help="queryable counts N, comma separated (default 1,4,16,64)")
    ap.add_argument("--inflight", default="1,2", help="queries in flight per queryable K (default 1,2)")
    ap.add_argument("--generations", default="10,100", help="samples per Dispatcher generation B (default 10,100)")
    ap.add_argument("--rounds", type=int, default=3, help="rounds of every cell per N, round-robin (default 3)")
    ap.add_argument("--seconds", type=float, default=1.5, help="length of one cell (default 1.5 s)")
    ap.add_argument(
        "--max-queries", type=int, default=200_000, help="bound on the queries of one cell (default 200000)"
    )
    ap.add_argument("--procs", type=int, default=2, help="queryable processes (default 2; several sessions each)")
    ap.add_argument(
        "--samples", type=int, default=2, choices=(1, 2), help="samples per raw request (default 2, the Dispatcher's)"
    )
    ap.add_argument(
        "--demo", default=DEMO_NAME, help=f"the example job's demonstration, package data (default {DEMO_NAME})"
    )
    ap.add_argument("--store-iterations", type=int, default=200, help="gateway store iterations (default 200)")
    ap.add_argument(
        "--store-dir", default=None, help="directory of the store's temp file (default: the system temp dir)"
    )
    ap.add_argument("--no-dispatch", action="store_true", help="leave out the Dispatcher cells")
    ap.add_argument("--no-store", action="store_true", help="leave out the gateway store")
    ap.add_argument(
        "--blas-threads",
        type=int,
        default=1,
        metavar="N",
        help="BLAS threads (default 1; 0 = the library's default); applied before numpy is imported",
    )
    ap.add_argument("--json", action="store_true", help="JSON with every figure on stdout, the table on stderr")
    args = ap.parse_args(argv)
    try:
        counts = sorted({int(v) for v in args.queryables.split(",") if v.strip()})
        inflight = sorted({int(v) for v in args.inflight.split(",") if v.strip()})
        gens = sorted({int(v) for v in args.generations.split(",") if v.strip()}) if not args.no_dispatch else []
    except ValueError:
        ap.error("--queryables, --inflight, --generations: comma-separated integers")
    if (
        not counts
        or min(counts) < 1
        or not inflight
        or min(inflight) < 1
        or (gens and min(gens) < 1)
        or args.rounds < 1
        or args.seconds <= 0
        or args.procs < 1
        or args.store_iterations < 1
    ):
        ap.error("counts, rounds, procs and store iterations must be at least 1, --seconds positive")
    out = sys.stderr if args.json else sys.stdout

    def say(line: str = "") -> None:
        print(line, file=out, flush=True)

    import numpy as np

    sys.path.insert(0, str(REPO / "tests"))
    from zenoh_helpers import (
        TEST_ZENOH_CONFIG,
        free_tcp_port,
        start_router,
        start_service,
        stop_process,
        wait_for_line,
        write_zenoh_config,
    )

    from placectl.clients.workers import MAX_REPLY_BYTES
    from placectl.learner.dispatch import Dispatcher
    from placectl.learner.remote_eval import RemoteEvaluator
    from placectl.schemas.convert_sim import result_to_model
    from placectl.schemas.jobs import JobOptions
    from placectl.schemas.messages import MESSAGE_TYPES
    from placectl.schemas.rollout import RolloutReply
    from placectl.schemas.wire import decode_message, encode_message
    from placectl.search.local_eval import LocalEvaluator

    previous_sigterm = signal.signal(signal.SIGTERM, on_sigterm)
    t_start = time.perf_counter()
    load_start = os.getloadavg()
    blas_desc = {v: os.environ.get(v, "unset") for v in BLAS_THREAD_VARS}
    say(
        f"bench_router: load average at the start {load_start[0]:.2f} {load_start[1]:.2f} {load_start[2]:.2f} "
        f"(1, 5, 15 min), {os.cpu_count()} CPUs; BLAS threads: " + ", ".join(f"{k}={v}" for k, v in blas_desc.items())
    )

    # the example job, real replies (two rollouts simulated here once)
    spec, problem, models, demo_bytes = job_of(args.demo, JobOptions())
    layout, theta0, (W2, G2) = samples_of(problem, 2, models=models)
    local = LocalEvaluator(problem)
    reply_models = [result_to_model(r) for r in local(W2, G2)]
    sizes = sizes_section(models, reply_models, problem)
    request = {n: encode_message(request_of(models, W2[:n], G2[:n], with_problem=True)) for n in (1, 2)}
    payload = request[args.samples]  # as the first request to a worker: with the problem
    small_payload = encode_message(request_of(models, W2[: args.samples], G2[: args.samples]))  # the digest only
    rollout_s = []
    for _ in range(3):
        t = time.perf_counter()
        local(W2[:1], G2[:1])
        rollout_s.append(time.perf_counter() - t)
    with contextlib.suppress(Exception):
        local.close()
    reply_type = next(name for name, cls in MESSAGE_TYPES.items() if cls is RolloutReply)
    reply_wire = msgpack.unpackb(sizes["reply_bytes"][2], raw=False)["body"]["results"]

    learner = learner_section(spec, problem, reply_models)
    store = None
    if not args.no_store:
        store = store_section(
            demo_bytes, learner["cma, goals (JobOptions())"]["checkpoint"], args.store_iterations, args.store_dir
        )

    logs: dict[str, dict] = {}
    cells: dict[str, list[dict]] = {}  # "raw N K path" / "dispatch N B path" -> one record per round
    memory: dict[int, dict] = {}
    startup_s: dict[int, float] = {}
    error: str | None = None
    gateway_fig: dict | None = None
    gen_samples = {b: samples_of(problem, b, seed=b, models=models)[2] for b in gens}

    def stop_later(stack: contextlib.ExitStack, name: str, proc) -> None:
        def stop() -> None:
            buf = io.StringIO()
            with contextlib.redirect_stdout(buf):
                code = stop_process(proc)
            logs[name] = {"pid": proc.pid, "exit": code, "log": buf.getvalue()}

        stack.callback(stop)

    with tempfile.TemporaryDirectory(prefix="bench_router_") as tmp:
        config_path = write_zenoh_config(Path(tmp) / "zenoh.json5")
        results_path = Path(tmp) / "results.msgpack"
        results_path.write_bytes(msgpack.packb(reply_wire, use_bin_type=True))
        try:
            for n in counts:
                with contextlib.ExitStack() as stack:
                    t0 = time.perf_counter()
                    router, router_ep = start_router(config_path)
                    stop_later(stack, f"router N={n}", router)
                    router_port = int(router_ep.rsplit(":", 1)[1])
                    client = open_session(build_config(connect=[router_ep], mode="client", config_path=config_path))
                    stack.callback(client.close)
                    for attempt in range(5):
                        direct_port = free_tcp_port()
                        direct_ep = f"tcp/127.0.0.1:{direct_port}"
                        try:
                            peer = open_session(
                                peer_config(connect=[], listen=[direct_ep], config_path=str(config_path))
                            )
                            break
                        except Exception:  # the port was taken meanwhile: try another one
                            if attempt == 4:
                                raise
                    stack.callback(peer.close)
                    # two routers in a chain: the client's (edge_a) connected to the queryables' (edge_b), which
                    # connects to edge_a through its config file's connect/endpoints
                    edge_a, edge_a_ep = start_router(config_path)
                    stop_later(stack, f"router A N={n}", edge_a)
                    mesh_config = Path(tmp) / f"router-b-{n}.json5"
                    mesh_config.write_text(
                        TEST_ZENOH_CONFIG.rstrip().rstrip("}") + f'  connect: {{ endpoints: ["{edge_a_ep}"] }},\n}}\n'
                    )
                    edge_b, edge_b_ep = start_router(mesh_config)
                    stop_later(stack, f"router B N={n}", edge_b)
                    mesh_client = open_session(
                        build_config(connect=[edge_a_ep], mode="client", config_path=config_path)
                    )
                    stack.callback(mesh_client.close)
                    r_ids = [f"bench-r{n}-{i}" for i in range(n)]
                    d_ids = [f"bench-d{n}-{i}" for i in range(n)]
                    m_ids = [f"bench-m{n}-{i}" for i in range(n)]
                    procs = min(args.procs, n)
                    servers = []
                    for p in range(procs):
                        sessions = [{"mode": "client", "connect": [router_ep], "worker_id": w} for w in r_ids[p::procs]]
                        sessions += [{"mode": "peer", "connect": [direct_ep], "worker_id": w} for w in d_ids[p::procs]]
                        sessions += [
                            {"mode": "client", "connect": [edge_b_ep], "worker_id": w} for w in m_ids[p::procs]
                        ]
                        spec_path = Path(tmp) / f"server-{n}-{p}.json"
                        spec_path.write_text(
                            json.dumps(
                                {
                                    "sessions": sessions,
                                    "config": str(config_path),
                                    "results": str(results_path),
                                    "reply_type": reply_type,
                                }
                            )
                        )
                        proc = start_service([str(SCRIPT), "--serve", str(spec_path)])
                        stop_later(stack, f"server N={n} #{p}", proc)
                        servers.append(proc)
                    for proc in servers:
                        wait_for_line(proc, SERVER_READY, timeout_s=120.0)
                    server_pids = [p.pid for p in servers]
                    paths = [
                        Path_("router", client, router_port, r_ids, [router.pid]),
                        Path_("direct", peer, direct_port, d_ids, []),
                        Path_(
                            "2-router", mesh_client, int(edge_b_ep.rsplit(":", 1)[1]), m_ids, [edge_a.pid, edge_b.pid]
                        ),
                    ]
                    for path in paths:
                        deadline = time.monotonic() + 60.0
                        while True:  # every queryable reachable: its token seen, then one query each answered
                            seen = {
                                str(r.ok.key_expr).rsplit("/", 1)[-1]
                                for r in path.session.liveliness().get(tokens_selector("worker"), timeout=2.0)
                                if r.ok is not None
                            }
                            if set(path.worker_ids) <= seen:
                                break
                            if time.monotonic() > deadline:
                                raise TimeoutError(
                                    f"{path.name} N={n}: sees {len(seen & set(path.worker_ids))} of {n} queryables"
                                )
                            time.sleep(0.1)
                        for key in path.keys:
                            got = [r for r in path.session.get(key, payload=payload, timeout=REPLY_WAIT_S)]
                            if len(got) != 1 or got[0].ok is None:
                                raise RuntimeError(
                                    f"{path.name} N={n}: {key} answered {len(got)} replies, "
                                    f"ok={[r.ok is not None for r in got]}"
                                )
                            rep = decode_message(got[0].ok.payload.to_bytes(), RolloutReply, max_bytes=MAX_REPLY_BYTES)
                            if len(rep.results) != args.samples:
                                raise RuntimeError(f"{path.name} N={n}: reply of {len(rep.results)} results")
                        if gens and path.name != "2-router":
                            path.dispatcher = Dispatcher(path.session, request_timeout_s=REPLY_WAIT_S)
                            stack.callback(path.dispatcher.close)
                            deadline = time.monotonic() + 30.0
                            while path.dispatcher.live_workers() != sorted(path.worker_ids):
                                if time.monotonic() > deadline:
                                    raise TimeoutError(
                                        f"{path.name} N={n}: the dispatcher sees "
                                        f"{len(path.dispatcher.live_workers())} workers"
                                    )
                                time.sleep(0.02)
                            path.remote = RemoteEvaluator(path.dispatcher, models, f"bench-{path.name}-{n}")
                            for b in gens:  # warm-up generation
                                path.remote(*gen_samples[b])
                        raw_cell(path, 1, payload, 0.2, 10_000)  # warm-up
                    startup_s[n] = time.perf_counter() - t0
                    kmax = max(inflight)
                    plan = [("raw", k, p, payload) for k in inflight for p in paths]
                    plan += [("raw", kmax, p, small_payload) for p in paths[:2]]
                    plan += [("dispatch", b, p, None) for b in gens for p in paths[:2]]
                    say(
                        f"N = {n}: {procs} queryable processes ({2 * n} client sessions: router and 2-router paths, "
                        f"{n} peer sessions: direct), router pid {router.pid}; "
                        f"{args.rounds} rounds x {len(plan)} cells of {args.seconds:g} s ..."
                    )
                    for rnd in range(args.rounds):
                        shift = rnd % len(plan)
                        for kind, arg, path, body in plan[shift:] + plan[:shift]:
                            name = f"{kind} N={n} {'K' if kind == 'raw' else 'B'}={arg} {path.name}"
                            name += " small" if body is small_payload else ""
                            if kind == "raw":
                                rec = measured(path, server_pids, raw_cell, arg, body, args.seconds, args.max_queries)
                            else:
                                rec = measured(
                                    path, server_pids, dispatch_cell, *gen_samples[arg], args.seconds, 100_000
                                )
                            rec.update(
                                {
                                    "kind": kind,
                                    "n": n,
                                    "arg": arg,
                                    "path": path.name,
                                    "round": rnd,
                                    "small": body is small_payload,
                                }
                            )
                            cells.setdefault(name, []).append(rec)
                    for path in paths:
                        if path.dispatcher is not None:
                            path.dispatcher.settle(5.0)
                    memory[n] = {
                        "router_rss_mb": proc_rss_mb(router.pid),
                        "router_a_rss_mb": proc_rss_mb(edge_a.pid),
                        "router_b_rss_mb": proc_rss_mb(edge_b.pid),
                        "server_rss_mb": [proc_rss_mb(p) for p in server_pids],
                        "sessions_per_server": 3 * n / procs,
                    }
            if not args.no_store:
                with contextlib.ExitStack() as stack:
                    router, router_ep = start_router(config_path)
                    stop_later(stack, "router (gateway)", router)
                    gateway = start_service(
                        [
                            "-m",
                            "placectl.gateway.service",
                            "--connect",
                            router_ep,
                            "--config",
                            str(config_path),
                            "--db",
                            str(Path(tmp) / "gateway.sqlite3"),
                        ]
                    )
                    stop_later(stack, "gateway", gateway)
                    wait_for_line(gateway, GATEWAY_READY)
                    say("gateway over zenoh: checkpoint + progress per iteration ...")
                    gateway_fig = gateway_section(
                        router_ep,
                        config_path,
                        gateway.pid,
                        demo_bytes,
                        learner["cma, goals (JobOptions())"]["checkpoint"],
                        args.store_iterations,
                    )
                    gateway_fig["gateway_rss_mb"] = proc_rss_mb(gateway.pid)
        except (Exception, KeyboardInterrupt, TerminatedError) as exc:  # noqa: BLE001 - reported; finally stops every process
            error = f"{type(exc).__name__}: {exc}"
            if isinstance(exc, Exception) and not isinstance(exc, TerminatedError):
                traceback.print_exc(file=out)
            say(f"ERROR: {error}")
    signal.signal(signal.SIGTERM, previous_sigterm)
    stopped = {name: (v["pid"], v["exit"]) for name, v in logs.items()}
    bad = {name: v for name, v in logs.items() if v["exit"] != 0}
    say("stopped: " + ", ".join(f"{name} (pid {pid}) exit {code}" for name, (pid, code) in stopped.items()))
    for name, v in bad.items():
        say(f"--- {name} exited {v['exit']}; its log:\n{v['log'][-3000:]}")
    if error is not None:
        return 1

    # figures
    def agg_raw(recs: list[dict]) -> dict:
        lat = [x for r in recs for x in r["latency_s"]]
        q = sum(r["queries"] for r in recs)
        wall = sum(r["wall_s"] for r in recs)
        e = {
            "n": recs[0]["n"],
            "k": recs[0]["arg"],
            "path": recs[0]["path"],
            "small": recs[0]["small"],
            "request_bytes": recs[0]["request_bytes"] // max(1, recs[0]["queries"]),
            "queries": q,
            "errors": sum(r["errors"] for r in recs),
            "qps_per_round": [r["queries"] / r["wall_s"] for r in recs],
            "qps": q / wall,
            "latency": quantiles_ms(lat),
            "latency_median_per_round_ms": [1e3 * float(np.median(r["latency_s"])) for r in recs],
            "client_cpu_ms_per_query": 1e3 * sum(r["client_cpu_s"] for r in recs) / q,
            "router_cpu_ms_per_query": 1e3 * sum(r["router_cpu_s"] for r in recs) / q,
            "each_router_cpu_ms_per_query": [
                1e3 * sum(r["routers_cpu_s"][i] for r in recs) / q for i in range(len(recs[0]["routers_cpu_s"]))
            ],
            "servers_cpu_ms_per_query": 1e3 * sum(r["servers_cpu_s"] for r in recs) / q,
            "router_cores": sum(r["router_cpu_s"] for r in recs) / wall,
            "client_cores": sum(r["client_cpu_s"] for r in recs) / wall,
            "others_cores": [r["others_cpu_s"] / r["wall_s"] for r in recs],
            "steal_cores": [r["steal_s"] / r["wall_s"] for r in recs],
            "payload_mb_s": (sum(r["request_bytes"] + r["reply_bytes"] for r in recs)) / wall / 1e6,
        }
        if all(r["socket_rx"] is not None for r in recs):
            e["socket_in_mb_s"] = sum(r["socket_rx"] for r in recs) / wall / 1e6
            e["socket_out_mb_s"] = sum(r["socket_tx"] for r in recs) / wall / 1e6
            e["socket_in_bytes_per_query"] = sum(r["socket_rx"] for r in recs) / q
            e["socket_out_bytes_per_query"] = sum(r["socket_tx"] for r in recs) / q
        return e

    def agg_dispatch(recs: list[dict]) -> dict:
        req = sum(r["requests"] for r in recs)
        wall = sum(r["wall_s"] for r in recs)
        samples = sum(r["samples"] for r in recs)
        gens_ = sum(r["generations"] for r in recs)
        return {
            "n": recs[0]["n"],
            "b": recs[0]["arg"],
            "path": recs[0]["path"],
            "generations": gens_,
            "requests": req,
            "samples": samples,
            "generations_per_s": gens_ / wall,
            "samples_per_s": samples / wall,
            "requests_per_s": req / wall,
            "requests_per_s_per_round": [r["requests"] / r["wall_s"] for r in recs],
            "generation": quantiles_ms([x for r in recs for x in r["generation_s"]]),
            "client_cpu_ms_per_request": 1e3 * sum(r["client_cpu_s"] for r in recs) / req,
            "client_cpu_ms_per_sample": 1e3 * sum(r["client_cpu_s"] for r in recs) / samples,
            "client_cores": sum(r["client_cpu_s"] for r in recs) / wall,
            "router_cpu_ms_per_request": 1e3 * sum(r["router_cpu_s"] for r in recs) / req,
            "others_cores": [r["others_cpu_s"] / r["wall_s"] for r in recs],
            "redispatched": sum(r["redispatched"] for r in recs),
            "timeouts": sum(r["timeouts"] for r in recs),
            "error_replies": sum(r["error_replies"] for r in recs),
        }

    raw = {name: agg_raw(recs) for name, recs in cells.items() if recs[0]["kind"] == "raw"}
    disp = {name: agg_dispatch(recs) for name, recs in cells.items() if recs[0]["kind"] == "dispatch"}

    def paired(a: list[float], b: list[float]) -> float:
        return float(np.median(np.asarray(a) / np.asarray(b)))

    def total_cpu(e: dict) -> float:
        return e["client_cpu_ms_per_query"] + e["router_cpu_ms_per_query"] + e["servers_cpu_ms_per_query"]

    def ratio(a: dict, b: dict) -> dict:
        return {
            "qps": paired(a["qps_per_round"], b["qps_per_round"]),
            "latency_median": paired(a["latency_median_per_round_ms"], b["latency_median_per_round_ms"]),
            "client_cpu_per_query": a["client_cpu_ms_per_query"] / b["client_cpu_ms_per_query"],
            "total_cpu_per_query": total_cpu(a) / total_cpu(b),
        }

    ratios = {}
    kmax = max(inflight)
    for n in counts:
        for k in inflight:
            ratios[f"N={n} K={k} router/direct"] = ratio(raw[f"raw N={n} K={k} router"], raw[f"raw N={n} K={k} direct"])
        for k in inflight:
            ratios[f"N={n} K={k} 2-router/router"] = ratio(
                raw[f"raw N={n} K={k} 2-router"], raw[f"raw N={n} K={k} router"]
            )
        ratios[f"N={n} K={kmax} small router/direct"] = ratio(
            raw[f"raw N={n} K={kmax} router small"], raw[f"raw N={n} K={kmax} direct small"]
        )
        for b in gens:
            r, d = disp[f"dispatch N={n} B={b} router"], disp[f"dispatch N={n} B={b} direct"]
            ratios[f"N={n} B={b} dispatch"] = {
                "requests_per_s": paired(r["requests_per_s_per_round"], d["requests_per_s_per_round"]),
                "client_cpu_per_request": r["client_cpu_ms_per_request"] / d["client_cpu_ms_per_request"],
            }
    router_raw = [e for e in raw.values() if e["path"] == "router" and not e["small"]]
    best = max(router_raw, key=lambda e: e["qps"])
    best_name = next(name for name, e in raw.items() if e is best)
    router_ms = [e["router_cpu_ms_per_query"] for e in router_raw]
    others = [x for e in list(raw.values()) + list(disp.values()) for x in e["others_cores"]]
    steal = [x for e in raw.values() for x in e["steal_cores"]]
    flagged = sorted(
        {name for name, e in list(raw.items()) + list(disp.items()) if max(e["others_cores"]) > CONTENTION_CORES}
    )
    dispatch_ms = [e["client_cpu_ms_per_request"] for e in disp.values() if e["path"] == "router"]
    small_ms = [e["router_cpu_ms_per_query"] for e in raw.values() if e["path"] == "router" and e["small"]]
    hop_ms = [x for e in raw.values() if e["path"] == "2-router" for x in e["each_router_cpu_ms_per_query"]]
    load_end = os.getloadavg()
    wall_s = time.perf_counter() - t_start

    capacity = {
        "router_cpu_ms_per_query": {
            "min": min(router_ms),
            "median": float(np.median(router_ms)),
            "max": max(router_ms),
        },
        "router_queries_per_core_s_estimate": 1e3 / float(np.median(router_ms)),
        "router_max_measured_qps": {"cell": best_name, "qps": best["qps"], "router_cores": best["router_cores"]},
        "router_cpu_ms_per_small_query": {"min": min(small_ms), "max": max(small_ms), "bytes": len(small_payload)},
        "router_cpu_ms_per_query_per_hop_2_routers": {"min": min(hop_ms), "max": max(hop_ms)},
        "rollout_example_job_ms": {"median": 1e3 * float(np.median(rollout_s)), "min": 1e3 * float(np.min(rollout_s))},
        "learner_cpu_ms_per_request": {"min": min(dispatch_ms), "max": max(dispatch_ms)} if dispatch_ms else None,
        "learner_requests_per_core_s_estimate": 1e3 / float(np.median(dispatch_ms)) if dispatch_ms else None,
        "gateway_iterations_per_s_estimate": 1e3 / gateway_fig["gateway_cpu_ms_per_iteration"] if gateway_fig else None,
    }
    report = {
        "benchmark": "bench_router",
        "machine": {
            "python": platform.python_version(),
            "numpy": np.__version__,
            "zenoh": getattr(zenoh, "__version__", "?"),
            "platform": platform.platform(),
            "cpus": os.cpu_count(),
            "blas_threads": blas_desc,
            "loadavg_start": list(load_start),
            "loadavg_end": list(load_end),
        },
        "job": {
            "demo": args.demo,
            "options": "JobOptions() (the gateway's defaults)",
            "plan_points": int(problem.demo_pose.shape[0]),
            "segments": len(problem.sequence.segments),
            "parameters": layout.size,
            "raw_request_samples": args.samples,
            "raw_request_bytes": len(payload),
            "raw_reply_bytes": sizes[f"reply_{args.samples}"],
            "small_request_bytes": len(small_payload),
            "rollout_s": rollout_s,
        },
        "timing": {
            "rounds": args.rounds,
            "seconds_per_cell": args.seconds,
            "order": "round-robin per N, rotated",
            "clock": "time.perf_counter",
            "gc": "disabled during each cell",
            "wall_s": wall_s,
            "procs": args.procs,
        },
        "sizes": {k: v for k, v in sizes.items() if k != "reply_bytes"},
        "learner": {k: {kk: vv for kk, vv in v.items() if kk != "checkpoint"} for k, v in learner.items()},
        "store": store,
        "gateway": gateway_fig,
        "raw": raw,
        "dispatch": disp,
        "ratios": ratios,
        "memory": memory,
        "startup_s": startup_s,
        "contention": {
            "others_cores": {"median": float(np.median(others)), "max": float(np.max(others))},
            "steal_cores_max": float(np.max(steal)),
            "flagged_cells": flagged,
            "threshold_cores": CONTENTION_CORES,
        },
        "capacity_inputs": capacity,
        "stopped": stopped,
    }

    # table
    say()
    say(
        f"job: {args.demo} with JobOptions() (the gateway's defaults): {report['job']['plan_points']} plan points, "
        f"{report['job']['segments']} segments, {layout.size} parameters in the sequence"
    )
    say("== 1. message sizes (msgpack envelope, bytes) ==")
    say(
        f"{'demo':28} {'options':13} {'points':>6} {'seg':>3} {'params':>6} {'request 1':>10} {'request 2':>10} "
        f"{'per sample':>10}"
    )
    for r in sizes["rows"]:
        say(
            f"{r['demo']:28} {r['options']:13} {r['plan_points']:6d} {r['segments']:3d} {r['parameters']:6d} "
            f"{r['request_1']:10d} {r['request_2']:10d} {r['per_sample']:10d}"
        )
    say(
        f"one rollout of the example job's fitted parameters in this process (LocalEvaluator, 3 calls): "
        f"{1e3 * min(rollout_s):.0f}-{1e3 * max(rollout_s):.0f} ms"
    )
    say(
        f"RolloutReply of this job's real results: 1 sample {sizes['reply_1']} bytes, 2 samples {sizes['reply_2']} "
        "bytes"
    )
    c = sizes["learner_cpu"]
    say(
        f"learner side without zenoh (median of 200): build + encode a request {c['encode_request_1_us']:.0f} us (1 "
        "sample), "
        f"{c['encode_request_2_us']:.0f} us (2); decode a reply + result_from_model {c['decode_reply_1_us']:.0f} us "
        "(1), "
        f"{c['decode_reply_2_us']:.0f} us (2)"
    )
    say()
    say(
        f"== 2. raw traffic: {args.samples}-sample requests of {len(payload)} B with the problem (small: "
        f"{len(small_payload)} B, the same request naming its problem by digest, as it travels once the worker "
        f"holds it), replies of {sizes[f'reply_{args.samples}']} B; {args.rounds} rounds x "
        f"{args.seconds:g} s per cell; "
        f"latency = send -> reply callback =="
    )
    say(
        f"{'N':>3} {'K':>2} {'path':14} {'queries/s':>9} {'lat med ms':>10} {'p99 ms':>7}  "
        f"{'CPU ms/query: client':>20} "
        f"{'router(s)':>11} {'queryables':>10}  {'router cores':>12} {'wire MB/s in / out':>19}  {'others cores':>12}"
    )
    for e in raw.values():
        label = e["path"] + (" small" if e["small"] else "")
        wire = f"{e['socket_in_mb_s']:7.1f} / {e['socket_out_mb_s']:7.1f}" if "socket_in_mb_s" in e else "n/a"
        routers = "+".join(f"{x:.3f}" for x in e["each_router_cpu_ms_per_query"]) or "-"
        say(
            f"{e['n']:>3} {e['k']:>2} {label:14} {e['qps']:9.0f} {e['latency']['median_ms']:10.2f} "
            f"{e['latency']['p99_ms']:7.2f}  "
            f"{e['client_cpu_ms_per_query']:20.3f} {routers:>11} {e['servers_cpu_ms_per_query']:10.3f}  "
            f"{e['router_cores']:12.2f} "
            f"{wire:>19}  {np.median(e['others_cores']):5.2f}-{max(e['others_cores']):4.2f}"
            + (f"  errors {e['errors']}" if e["errors"] else "")
        )
    say(
        "(wire MB/s: the TCP bytes of the sockets on the router's listening port, zenoh's framing included; for "
        "direct, of the "
        "client's listening port, i.e. the client's own traffic; for 2-router, of router B, the queryables' router)"
    )
    say("ratios (paired per round, median over the rounds; CPU: sums over the rounds):")
    for key, v in ratios.items():
        if "dispatch" in key:
            continue
        say(
            f"  {key:28} q/s x{v['qps']:.2f}, latency x{v['latency_median']:.2f}, client CPU per query "
            f"x{v['client_cpu_per_query']:.2f}, "
            f"all processes' CPU per query x{v['total_cpu_per_query']:.2f}"
        )
    e0 = raw[f"raw N={counts[0]} K={inflight[0]} router"]
    if "socket_in_bytes_per_query" in e0:
        say(
            f"wire bytes per query at the router (N={counts[0]} K={inflight[0]}): in "
            f"{e0['socket_in_bytes_per_query']:.0f}, "
            f"out {e0['socket_out_bytes_per_query']:.0f} (payloads {len(payload)} + {sizes[f'reply_{args.samples}']})"
        )
    if disp:
        say()
        say("== 3. the learner's Dispatcher + RemoteEvaluator on instant queryables (generations of B samples) ==")
        say(
            f"{'N':>3} {'B':>3} {'path':6} {'gen/s':>7} {'samples/s':>9} {'requests/s':>10} {'gen med ms':>10} "
            f"{'p99':>7}  "
            f"{'learner CPU ms/request':>22} {'/sample':>7} {'cores':>5}  {'router ms/req':>13}  {'others cores':>12}"
        )
        for e in disp.values():
            p = e["path"]
            say(
                f"{e['n']:>3} {e['b']:>3} {p:6} {e['generations_per_s']:7.1f} {e['samples_per_s']:9.0f} "
                f"{e['requests_per_s']:10.0f} "
                f"{e['generation']['median_ms']:10.2f} {e['generation']['p99_ms']:7.2f}  "
                f"{e['client_cpu_ms_per_request']:22.3f} "
                f"{e['client_cpu_ms_per_sample']:7.3f} {e['client_cores']:5.2f}  "
                f"{e['router_cpu_ms_per_request'] if p == 'router' else float('nan'):13.3f}  "
                f"{np.median(e['others_cores']):5.2f}-{max(e['others_cores']):4.2f}"
                + (
                    f"  redispatched {e['redispatched']} timeouts {e['timeouts']} errors {e['error_replies']}"
                    if e["redispatched"] or e["timeouts"] or e["error_replies"]
                    else ""
                )
            )
    say()
    say("== 4. the learner's optimiser per generation (instant fake evaluation) and its checkpoint ==")
    for name, e in learner.items():
        say(
            f"{name:28} {e['iterations']} iterations of {e['popsize']} ({e['rollouts']} rollouts, budget "
            f"{e['budget']}): "
            f"ask + tell {e['step_ms']['median']:.2f} ms median ({e['step_ms']['max']:.2f} max); checkpoint "
            f"{e['checkpoint_bytes']} bytes"
        )
    if store is not None:
        say()
        say(
            f"== 5. the gateway's JobStore: checkpoint ({store['checkpoint_bytes']} B) + progress per iteration, "
            f"{store['iterations']} iterations, {store['filesystem']['type']} at {store['filesystem']['mount']} =="
        )
        say(
            f"checkpoint {store['checkpoint']['median_ms']:.2f} ms (p99 {store['checkpoint']['p99_ms']:.2f}), progress "
            f"{store['progress']['median_ms']:.2f} ms (p99 {store['progress']['p99_ms']:.2f}); the pair "
            f"{store['pair']['median_ms']:.2f} ms "
            f"median: {store['pairs_per_s']:.0f} learner iterations per second on one store"
        )
    if gateway_fig is not None:
        g = gateway_fig
        say(
            f"the same through place-gateway over zenoh (one learner, back to back, {g['iterations']} iterations): "
            "checkpoint "
            f"{g['checkpoint']['median_ms']:.2f} ms (p99 {g['checkpoint']['p99_ms']:.2f}), the pair "
            f"{g['pair']['median_ms']:.2f} ms "
            f"(p99 {g['pair']['p99_ms']:.2f}): {g['pairs_per_s']:.0f} iterations per second; the gateway's CPU "
            f"{g['gateway_cpu_ms_per_iteration']:.2f} ms per iteration ({g['gateway_cores']:.2f} cores), the learner's "
            f"{g['learner_cpu_ms_per_iteration']:.2f} ms; gateway RSS {g['gateway_rss_mb']:.0f} MB"
        )
    say()
    say("== 6. memory (VmRSS) ==")
    for n, m in memory.items():
        say(
            f"N = {n}: router {m['router_rss_mb']:.1f} MB (routers A / B {m['router_a_rss_mb']:.1f} / "
            f"{m['router_b_rss_mb']:.1f}); "
            f"queryable processes "
            + ", ".join(f"{x:.1f}" for x in m["server_rss_mb"])
            + f" MB ({m['sessions_per_server']:.0f} sessions each)"
        )
    say()
    say("== capacity inputs ==")
    say(
        "router CPU per query: "
        f"{capacity['router_cpu_ms_per_query']['min']:.3f}-{capacity['router_cpu_ms_per_query']['max']:.3f} ms "
        f"(median {capacity['router_cpu_ms_per_query']['median']:.3f}) -> about "
        f"{capacity['router_queries_per_core_s_estimate']:.0f} "
        f"queries/s per router core (estimate: 1 / CPU per query)"
    )
    say(
        f"router CPU per query with the small request ({len(small_payload)} B): "
        f"{min(small_ms):.3f}-{max(small_ms):.3f} ms; "
        f"two routers in a chain: {min(hop_ms):.3f}-{max(hop_ms):.3f} ms per query in each"
    )
    say(
        f"highest measured rate through the router: {best['qps']:.0f} queries/s ({best_name}), the router using "
        f"{best['router_cores']:.2f} cores, while the client and the queryables shared the same 2 cores (a lower bound)"
    )
    if dispatch_ms:
        say(
            "learner CPU per request (Dispatcher + RemoteEvaluator + zenoh, this process): "
            f"{min(dispatch_ms):.3f}-{max(dispatch_ms):.3f} ms "
            f"-> about {capacity['learner_requests_per_core_s_estimate']:.0f} requests/s per learner core (estimate)"
        )
    if gateway_fig is not None:
        say(
            f"gateway: {gateway_fig['gateway_cpu_ms_per_iteration']:.2f} ms of its CPU per learner iteration "
            "(checkpoint + progress) -> "
            f"about {1e3 / gateway_fig['gateway_cpu_ms_per_iteration']:.0f} iterations/s for one gateway process "
            "(estimate; its "
            f"intake and store threads share one GIL); the store alone {store['pairs_per_s']:.0f}/s"
        )
    say(
        f"contention check: other processes took {np.median(others):.2f} cores (median over cells, max "
        f"{np.max(others):.2f}); "
        f"steal up to {np.max(steal):.2f} cores; "
        + (
            f"{len(flagged)} of {len(raw) + len(disp)} cells had a round above "
            f"{CONTENTION_CORES:g} cores"
            + (f" ({', '.join(flagged)})" if len(flagged) <= 6 else "")
            + ": their rates and latencies are not this code's alone (the CPU per query is the steadier figure)"
            if flagged
            else f"no cell above {CONTENTION_CORES:g} cores"
        )
    )
    say(
        f"load average at the end {load_end[0]:.2f} {load_end[1]:.2f} {load_end[2]:.2f} (1, 5, 15 min); total wall "
        f"time {wall_s:.1f} s"
    )

    if args.json:
        json.dump(report, sys.stdout, indent=1, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o))
        sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    if SERVE:
        sys.exit(serve(sys.argv[2]))
    sys.exit(main())
