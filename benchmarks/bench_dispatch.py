#!/usr/bin/env python
"""Dispatch benchmark: the same job of rollouts over Zenoh (router + place-sim-worker processes + the
learner's Dispatcher) against an in-process PoolEvaluator of as many spawned processes, side by side.

The job: the partial demonstration placectl/examples/demo_partial.csv, encoded with THESIS_SPEC's
EncodeOptions and prepared with the switches off (learner.job.problem_of: no smoothing, no jig frame,
no known target, shaping 0, jerk weight 0), so that a sim worker costs every sample exactly as the local
evaluators do. Then a fixed list of --batches K batches (default 8) of --batch B samples (default 10,
the learner's default popsize): theta0 + sigma * N(0, 1), sigma = ParamLayout.sigma(0.02, 0.005)
(weights / goals, as tests/test_dispatch.py draws them), generator default_rng(--seed). A fixed list
rather than a live CMA run: every configuration evaluates exactly the same samples whatever it returns,
so a wrong result cannot change the later batches. With these sigmas almost every sample passes the
pre-check and is simulated (78 of 80 with the defaults; the output counts them), so physics and IK
dominate.

The configurations, for each N in --workers (default 1,2):

- zenoh-N: one place-router and N place-sim-worker processes (started as tests/zenoh_helpers.py does:
  `python -m ...`, own session, multicast scouting off), and in this process a zenoh client session, a
  Dispatcher (its defaults: up to 8 samples per request, 2 requests in flight per worker) and a
  RemoteEvaluator. Each N has its own router, so the N = 1 dispatcher never sees the N = 2 workers
  and all configurations stay up for the round-robin timing;
- pool-N: learner.local_eval.PoolEvaluator(problem, N): N spawned processes, pool.map over the samples
  with chunksize 1, the same rollout function (SampleEvaluator.evaluate);
- local (reference, --no-local to drop it): LocalEvaluator in this process, no IPC at all.

Measured per batch: the wall time of the evaluate call (per batch and per rollout); the CPU time of
this process (time.process_time, all its threads, zenoh's included), of the router and of every worker
(/proc/<pid>/stat utime + stime, 10 ms ticks, so only the sums over all batches are shown); for zenoh,
every RolloutReply's elapsed_s and worker_id (recorded by a wrapper around the decode_message that
dispatch.py calls, no extra decoding). From these:

- Zenoh / pool per N: paired per batch (zenoh time / pool time of the same batch in the same round,
  median over all), and as ratios of the medians and of the mins. Target: at most 1.10;
- the 1 -> N speed-up of each path (median and min, and paired). Target for zenoh: at least 1.8 with
  2 workers. The Dispatcher splits a batch into items of consecutive samples (dispatch_state.item_counts:
  sizes within one, up to --samples-per-request, one or a few per worker): 10 samples on 2 workers make
  2 items of 5. The speed-up the split allows is printed (B / the samples of the busiest worker). A line
  splits the speed-up into: the ideal N, a sample's elapsed_s with N workers against with 1 (two
  simulations at once), the busiest worker's summed elapsed_s over the mean worker's, the overhead;
- the dispatch overhead per rollout: (wall time - the busiest worker's summed elapsed_s) / B, i.e.
  the batch's wall time that is not a worker simulating, on the critical path. elapsed_s runs from
  the worker's handling of the request (decode) to the reply built, so the overhead holds: encoding the
  requests, zenoh through the router both ways, the queueing a pipelined worker does not hide (the
  first request's trip, the last reply's trip), decoding the replies. Target: under 1 ms;
- the CPU this process and the router spend per request; the same overhead for a single request
  (--single calls of 1 sample: no pipelining, each after an idle gap), i.e. the round trip;
- that the results are identical: cost (float ==), placed and executed of every sample, and the whole
  reply model (SampleResultModel, msgpack bytes) of every configuration and every round.

Timing: time.perf_counter around each evaluate call, the garbage collector off while timing, one
untimed warm-up batch per configuration. Round-robin: for every round and every batch, each
configuration evaluates that batch once, in an order rotated from batch to batch, so the shared VM's
drifting speed hits all of them alike. Medians and mins over rounds x batches. A contention check
(the zenoh workers' CPU time over their elapsed_s, the in-process evaluation's CPU share: about 100 %
on an idle machine) says when other processes held the cores.

BLAS threads: pinned to 1 (OPENBLAS/OMP/MKL_NUM_THREADS, set before numpy is imported; inherited by
the workers and the pool's processes) unless --blas-threads says otherwise (0 = the library's default).

Every process is started by this script and stopped by its PID (SIGTERM, SIGKILL after 10 s) in
reverse order in a finally block, on errors, Ctrl-C and SIGTERM too; the pools are closed (terminated
on errors).

Robust mode (--worlds K > 1): each batch's B candidates are evaluated in the same K worlds
(benchmarks/robust_job.py: placectl.sim.worlds.training_worlds of the batch's index, tiled
candidate-major), one generation of B x K samples, e.g. 10 x 8 = 80 (passed to the evaluators when they
take worlds, else simulated in the nominal cell). Its 1 -> 2 worker speed-up is the one to read for
robust jobs (target 1.8); 80 samples per batch take seconds, so fewer batches and rounds suffice:
--worlds 8 --batches 2 --rounds 2 --single 0 --no-local.

Usage: python benchmarks/bench_dispatch.py [--batches K] [--batch B] [--worlds K] [--rounds R] [--workers 1,2]
       [--seed S] [--single N] [--samples-per-request N] [--no-local] [--blas-threads N] [--json]
With --json, stdout carries one JSON object with every figure and the table goes to stderr.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import io
import json
import os
import platform
import signal
import sys
import tempfile
import time
import traceback
from pathlib import Path

# ruff: noqa: E402 - the imports below follow pin(), which sets the BLAS thread variables before numpy loads
from bench_util import TerminatedError, gc_off, on_sigterm, proc_cpu_s
from blas_threads import BLAS_THREAD_VARS, pin

BLAS_THREADS = pin(sys.argv[1:], __name__ == "__main__")

import msgpack
import numpy as np
import robust_job

import placectl.learner.dispatch_replies as dispatch_mod  # where the dispatcher decodes replies
from placectl.learner.dispatch import Dispatcher
from placectl.learner.dispatch_events import DispatchRules
from placectl.learner.remote_eval import RemoteEvaluator, problem_models
from placectl.schemas.convert_sim import result_to_model
from placectl.schemas.rollout import RolloutReply
from placectl.search.local_eval import LocalEvaluator, PoolEvaluator
from placectl.transport.config import connect_session

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))
from zenoh_helpers import start_router, start_service, stop_process, wait_for_line, write_zenoh_config

WORKER_READY = "place-sim-worker serving"
DEMO_NAME = "examples/demo_partial.csv"
DEFAULT_SEED = 0
W_SIGMA = 0.02  # weights: the forcing term's own units
G_SIGMA = 0.005  # goals: m for x, y, z; rad for roll, pitch, yaw
RATIO_TARGET = 1.10  # zenoh / pool, at most
SPEEDUP_TARGET = 1.8  # zenoh 1 -> 2 workers, at least
OVERHEAD_TARGET_MS = 1.0  # per rollout, under


REPLIES: list[tuple[str, int, str, int, int, float]] = []  # job, iteration, worker, first sample, samples, elapsed_s
_DECODE = dispatch_mod.decode_message


def _recording_decode(payload, model, **kwargs):
    """dispatch_replies.py's decode_message, recording each RolloutReply's worker and elapsed_s (same decode, once)."""
    msg = _DECODE(payload, model, **kwargs)
    if isinstance(msg, RolloutReply):
        REPLIES.append((msg.job_id, msg.iteration, msg.worker_id, msg.first_sample, len(msg.results), msg.elapsed_s))
    return msg


class Config:
    """One way to evaluate a batch: a name, evaluate(W, G) -> [SampleResult], the PIDs to account CPU to."""

    kind = "?"
    workers = 0

    def __init__(self, name: str) -> None:
        self.name = name

    def pids(self) -> dict[str, int]:
        return {}

    def evaluate(self, W: np.ndarray, G: np.ndarray, worlds: np.ndarray | None = None) -> list:
        raise NotImplementedError


class LocalConfig(Config):
    kind = "local"

    def __init__(self, problem) -> None:
        super().__init__("local")
        self.ev = LocalEvaluator(problem)
        self.workers = 1

    def evaluate(self, W, G, worlds=None):
        return robust_job.evaluate(self.ev, W, G, worlds)


class PoolConfig(Config):
    kind = "pool"

    def __init__(self, problem, n: int, stack: contextlib.ExitStack) -> None:
        super().__init__(f"pool-{n}")
        self.workers = n
        self.ev = PoolEvaluator(problem, n)
        self._ok = False
        stack.callback(self._close)

    def _close(self) -> None:
        if self._ok:
            self.ev.close()  # close + join: every task has finished
        else:
            self.ev.pool.terminate()
            self.ev.pool.join()

    def mark_ok(self) -> None:
        self._ok = True

    def pids(self):
        return {f"proc{i}": p.pid for i, p in enumerate(self.ev.pool._pool)}

    def evaluate(self, W, G, worlds=None):
        return robust_job.evaluate(self.ev, W, G, worlds)


class ZenohConfig(Config):
    """A place-router, n place-sim-workers, and in this process a session, a Dispatcher and a RemoteEvaluator."""

    kind = "zenoh"

    def __init__(
        self,
        problem,
        n: int,
        config_path: Path,
        stack: contextlib.ExitStack,
        logs: dict,
        timeout_s: float,
        samples_per_request: int,
        in_flight: int,
    ) -> None:
        super().__init__(f"zenoh-{n}")
        self.workers = n
        self.procs: dict[str, object] = {}
        router, endpoint = start_router(config_path)
        self._stop_later(stack, f"{self.name} router", router, logs)
        self.procs["router"] = router
        self.worker_ids = [f"bench-{n}w-{i}" for i in range(n)]
        started = []
        for wid in self.worker_ids:
            proc = start_service(
                [
                    "-m",
                    "placectl.sim_worker.service",
                    "--connect",
                    endpoint,
                    "--config",
                    str(config_path),
                    "--worker-id",
                    wid,
                ]
            )
            self._stop_later(stack, wid, proc, logs)
            self.procs[wid] = proc
            started.append(proc)
        for proc in started:
            wait_for_line(proc, WORKER_READY)
        self.session = connect_session([endpoint], config_path=config_path)
        stack.callback(self.session.close)
        self.dispatcher = Dispatcher(
            self.session,
            request_timeout_s=timeout_s,
            max_samples_per_request=samples_per_request,
            max_in_flight_per_worker=in_flight,
        )
        stack.callback(self._close_dispatcher)
        deadline = time.monotonic() + 30.0
        while self.dispatcher.live_workers() != sorted(self.worker_ids):
            if time.monotonic() > deadline:
                raise TimeoutError(
                    f"{self.name}: the dispatcher sees {self.dispatcher.live_workers()}, not {self.worker_ids}"
                )
            time.sleep(0.01)
        self.job_id = f"bench-dispatch-{n}"
        self.remote = RemoteEvaluator(self.dispatcher, problem_models(problem), self.job_id)
        self.endpoint = endpoint
        self.last_replies: list[tuple] = []

    @staticmethod
    def _stop_later(stack: contextlib.ExitStack, name: str, proc, logs: dict) -> None:
        def stop() -> None:
            buf = io.StringIO()
            with contextlib.redirect_stdout(buf):  # stop_process prints the stderr log: keep it for the report
                code = stop_process(proc)
            logs[name] = {"pid": proc.pid, "exit": code, "log": buf.getvalue()}

        stack.callback(stop)

    def _close_dispatcher(self) -> None:
        with contextlib.suppress(Exception):
            self.dispatcher.settle(5.0)
        self.dispatcher.close()

    def pids(self):
        return {name: p.pid for name, p in self.procs.items()}

    def evaluate(self, W, G, worlds=None):
        iteration, start = self.remote.iteration, len(REPLIES)
        results = robust_job.evaluate(self.remote, W, G, worlds)
        seen: set[int] = set()
        self.last_replies = []
        for r in REPLIES[start:]:
            if r[0] == self.job_id and r[1] == iteration and r[3] not in seen:
                seen.add(r[3])
                self.last_replies.append(r)
        del REPLIES[start:]
        return results


def make_job(batches: int, batch: int, seed: int, w_sigma: float, g_sigma: float):
    from importlib.resources import files

    from placectl.dmp.pipeline import encode_demo
    from placectl.search.job import THESIS_SPEC, problem_of
    from placectl.search.params import ParamLayout

    spec = THESIS_SPEC  # switches off
    data = files("placectl").joinpath(DEMO_NAME).read_bytes()
    problem = problem_of(encode_demo(data, spec.encode, source=DEMO_NAME), spec)
    layout = ParamLayout.of(problem.sequence)
    theta0 = layout.initial(problem.sequence)
    rng = np.random.default_rng(seed)
    sigma = layout.sigma(w_sigma, g_sigma)
    job = [layout.unflatten(theta0 + rng.standard_normal((batch, layout.size)) * sigma) for _ in range(batches)]
    return spec, problem, layout, job


def packed(results: list) -> list[bytes]:
    return [msgpack.packb(result_to_model(r).model_dump()) for r in results]


def summary(results: list) -> list[tuple[float, bool, bool]]:
    return [(float(r.cost), bool(r.placed), bool(r.executed)) for r in results]


def timed_call(cfg: Config, W, G, worlds=None) -> tuple[list, dict]:
    pids = cfg.pids()
    c_before = {name: proc_cpu_s(pid) for name, pid in pids.items()}
    m0 = time.process_time()
    t0 = time.perf_counter()
    results = cfg.evaluate(W, G, worlds)
    t1 = time.perf_counter()
    m1 = time.process_time()
    c_after = {name: proc_cpu_s(pid) for name, pid in pids.items()}
    rec = {"wall_s": t1 - t0, "main_cpu_s": m1 - m0, "cpu_s": {n: c_after[n] - c_before[n] for n in pids}}
    if isinstance(cfg, ZenohConfig):
        per_worker: dict[str, list[float]] = {}
        for _, _, wid, _, count, elapsed in cfg.last_replies:
            acc = per_worker.setdefault(wid, [0.0, 0])
            acc[0] += elapsed
            acc[1] += count
        busiest = max((v[0] for v in per_worker.values()), default=0.0)
        rec.update(
            {
                "elapsed_sum_s": sum(v[0] for v in per_worker.values()),
                "busiest_elapsed_s": busiest,
                "samples_per_worker": {w: v[1] for w, v in sorted(per_worker.items())},
                "elapsed_per_worker_s": {w: v[0] for w, v in sorted(per_worker.items())},
                "requests": len(cfg.last_replies),
                "overhead_s": (t1 - t0) - busiest,
            }
        )
    return results, rec


def stat_ms(seconds: list[float]) -> dict[str, float]:
    return {"median_ms": 1e3 * float(np.median(seconds)), "min_ms": 1e3 * float(np.min(seconds)), "n": len(seconds)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--batches", type=int, default=8, help="batches in the job (default 8)")
    ap.add_argument("--batch", type=int, default=10, help="candidates per batch (default 10, the learner's popsize)")
    ap.add_argument("--worlds", type=int, default=1, help="worlds per candidate (default 1; more: robust_job.py)")
    ap.add_argument("--rounds", type=int, default=3, help="times the whole job is timed, round-robin (default 3)")
    ap.add_argument("--workers", default="1,2", help="worker counts N, comma separated (default 1,2)")
    ap.add_argument("--seed", type=int, default=DEFAULT_SEED, help=f"seed of the samples (default {DEFAULT_SEED})")
    ap.add_argument("--w-sigma", type=float, default=W_SIGMA, help=f"weight sigma (default {W_SIGMA})")
    ap.add_argument("--g-sigma", type=float, default=G_SIGMA, help=f"goal sigma, m / rad (default {G_SIGMA})")
    ap.add_argument(
        "--single",
        type=int,
        default=10,
        help="single-sample round trips per configuration of N = 1 (default 10; 0 = none)",
    )
    ap.add_argument("--no-local", action="store_true", help="leave out the in-process LocalEvaluator reference")
    ap.add_argument(
        "--request-timeout", type=float, default=60.0, help="the Dispatcher's request_timeout_s (default 60)"
    )
    ap.add_argument(
        "--samples-per-request",
        type=int,
        default=DispatchRules().max_samples_per_request,
        help=f"the Dispatcher's max_samples_per_request (default {DispatchRules().max_samples_per_request}: its own)",
    )
    ap.add_argument(
        "--in-flight", type=int, default=2, help="the Dispatcher's max_in_flight_per_worker (default 2, its default)"
    )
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
        counts = sorted({int(v) for v in args.workers.split(",") if v.strip()})
    except ValueError:
        ap.error("--workers: comma-separated integers, e.g. 1,2")
    if (
        not counts
        or counts[0] < 1
        or args.batches < 1
        or args.batch < 1
        or args.worlds < 1
        or args.rounds < 1
        or args.single < 0
        or args.samples_per_request < 1
        or args.in_flight < 1
    ):
        ap.error(
            "--workers, --batches, --batch, --worlds, --rounds, --samples-per-request and --in-flight must be at "
            "least 1, --single at least 0"
        )
    out = sys.stderr if args.json else sys.stdout

    def say(line: str = "") -> None:
        print(line, file=out, flush=True)

    previous_sigterm = signal.signal(signal.SIGTERM, on_sigterm)
    dispatch_mod.decode_message = _recording_decode
    t_start = time.perf_counter()
    load_start = os.getloadavg()
    blas_desc = {v: os.environ.get(v, "unset") for v in BLAS_THREAD_VARS}
    say(
        f"bench_dispatch: load average at the start {load_start[0]:.2f} {load_start[1]:.2f} {load_start[2]:.2f} "
        f"(1, 5, 15 min), {os.cpu_count()} CPUs; BLAS threads: " + ", ".join(f"{k}={v}" for k, v in blas_desc.items())
    )

    spec, problem, layout, job = make_job(args.batches, args.batch, args.seed, args.w_sigma, args.g_sigma)
    if args.worlds > 1:  # robust: each batch's candidates in the same K worlds, popsize x K samples
        job = [robust_job.robust_generation(W, G, args.worlds, args.seed, k) for k, (W, G) in enumerate(job)]
    else:
        job = [(W, G, None) for W, G in job]
    B, K = args.batch * args.worlds, args.batches
    logs: dict[str, dict] = {}
    configs: list[Config] = []
    rows: dict[str, list[dict]] = {}
    results_of: dict[str, list[list]] = {}  # name -> the results of every timed batch, round after round
    single: dict[str, list[dict]] = {}
    stats: dict[str, dict] = {}
    start_s: dict[str, float] = {}
    error: str | None = None
    with tempfile.TemporaryDirectory(prefix="bench_dispatch_") as tmp, contextlib.ExitStack() as stack:
        try:
            config_path = write_zenoh_config(Path(tmp) / "zenoh.json5")
            for n in counts:
                t0 = time.perf_counter()
                configs.append(
                    ZenohConfig(
                        problem,
                        n,
                        config_path,
                        stack,
                        logs,
                        args.request_timeout,
                        args.samples_per_request,
                        args.in_flight,
                    )
                )
                start_s[configs[-1].name] = time.perf_counter() - t0
                t0 = time.perf_counter()
                configs.append(PoolConfig(problem, n, stack))
                start_s[configs[-1].name] = time.perf_counter() - t0
            if not args.no_local:
                configs.append(LocalConfig(problem))
            say(
                "started: "
                + "; ".join(
                    f"{c.name} ({', '.join(f'{k} pid {p}' for k, p in c.pids().items()) or 'this process'}"
                    + (f", {start_s[c.name]:.1f} s" if c.name in start_s else "")
                    + ")"
                    for c in configs
                )
            )
            # warm-up: one untimed batch each (also checks that every path works)
            for cfg in configs:
                cfg.evaluate(*job[0])
                rows[cfg.name], results_of[cfg.name] = [], []
            # the timed job, round-robin per batch, order rotated
            with gc_off():
                for r in range(args.rounds):
                    for k in range(K):
                        shift = (r * K + k) % len(configs)
                        for cfg in configs[shift:] + configs[:shift]:
                            res, rec = timed_call(cfg, *job[k])
                            rec.update(
                                {
                                    "round": r,
                                    "batch": k,
                                    "executed": sum(x.executed for x in res),
                                    "placed": sum(x.placed for x in res),
                                }
                            )
                            rows[cfg.name].append(rec)
                            results_of[cfg.name].append(res)
                    gc.collect()  # between rounds, outside the timing
            # single-sample round trips (no pipelining), configurations of N = counts[0]
            singles = [c for c in configs if c.workers == counts[0] or c.kind == "local"]
            W1, G1, worlds1 = job[0][0][:1], job[0][1][:1], None if job[0][2] is None else job[0][2][:1]
            if args.single:
                with gc_off():
                    for cfg in singles:
                        single[cfg.name] = []
                    for i in range(args.single):
                        for cfg in singles[i % len(singles) :] + singles[: i % len(singles)]:
                            _, rec = timed_call(cfg, W1, G1, worlds1)
                            single[cfg.name].append(rec)
            for cfg in configs:
                if isinstance(cfg, ZenohConfig):
                    s = cfg.dispatcher.stats
                    stats[cfg.name] = {k: v for k, v in vars(s).items()}
                if isinstance(cfg, PoolConfig):
                    cfg.mark_ok()
        except (Exception, KeyboardInterrupt, TerminatedError) as exc:  # noqa: BLE001 - reported; finally stops every process
            error = f"{type(exc).__name__}: {exc}"
            if isinstance(exc, Exception) and not isinstance(exc, TerminatedError):
                traceback.print_exc(file=out)
            say(f"ERROR: {error}")
        finally:
            say("stopping every process by its PID (SIGTERM, SIGKILL after 10 s), in reverse order ...")
    signal.signal(signal.SIGTERM, previous_sigterm)
    dispatch_mod.decode_message = _DECODE
    stopped = {name: (v["pid"], v["exit"]) for name, v in logs.items()}
    say("stopped: " + ", ".join(f"{name} (pid {pid}) exit {code}" for name, (pid, code) in stopped.items()))
    bad_exits = {name: v for name, v in logs.items() if v["exit"] != 0}
    for name, v in bad_exits.items():
        say(f"--- {name} exited {v['exit']}; its log:\n{v['log'][-3000:]}")
    if error is not None:
        return 1

    # equality: every configuration, every round, against the first configuration's first round
    ref_name = configs[0].name
    mismatches = []
    ref = {k: results_of[ref_name][k] for k in range(K)}  # round 0
    ref_packed = {k: packed(ref[k]) for k in range(K)}
    ref_summary = {k: summary(ref[k]) for k in range(K)}
    for cfg in configs:
        for i, res in enumerate(results_of[cfg.name]):
            k = i % K
            if summary(res) != ref_summary[k]:
                mismatches.append(f"{cfg.name} round {i // K} batch {k}: cost / placed / executed differ")
            elif packed(res) != ref_packed[k]:
                mismatches.append(f"{cfg.name} round {i // K} batch {k}: reply models differ")
    identical = not mismatches
    n_exec = sum(sum(x.executed for x in ref[k]) for k in range(K))
    n_placed = sum(sum(x.placed for x in ref[k]) for k in range(K))

    # figures
    def walls(name: str) -> list[float]:
        return [row["wall_s"] for row in rows[name]]

    per_cfg = {}
    for cfg in configs:
        rs = rows[cfg.name]
        wall_sum = sum(walls(cfg.name))
        cpu = {"main_share": sum(row["main_cpu_s"] for row in rs) / wall_sum}
        for pname in cfg.pids():
            cpu[f"{pname}_share"] = sum(row["cpu_s"][pname] for row in rs) / wall_sum
        cpu["total_cores"] = cpu["main_share"] + sum(
            v for k, v in cpu.items() if k.endswith("_share") and k != "main_share"
        )
        entry = {
            "kind": cfg.kind,
            "workers": cfg.workers,
            "batch": stat_ms(walls(cfg.name)),
            "rollout": stat_ms([w / B for w in walls(cfg.name)]),
            "cpu": cpu,
        }
        if isinstance(cfg, ZenohConfig):
            entry["worker_ids"] = cfg.worker_ids
            entry["overhead_per_rollout"] = stat_ms([row["overhead_s"] / B for row in rs])
            entry["elapsed_per_sample"] = stat_ms([row["elapsed_sum_s"] / B for row in rs])
            splits = [tuple(sorted(row["samples_per_worker"].values(), reverse=True)) for row in rs]
            entry["samples_per_worker"] = {"/".join(map(str, s)): splits.count(s) for s in sorted(set(splits))}
            entry["balance_bound"] = float(np.median([B / max(row["samples_per_worker"].values()) for row in rs]))
            # the busiest worker's summed elapsed_s over the mean worker's (1.0 = perfectly balanced)
            imbalance = [row["busiest_elapsed_s"] / (row["elapsed_sum_s"] / cfg.workers) for row in rs]
            entry["imbalance"] = {"median": float(np.median(imbalance)), "max": float(np.max(imbalance))}
            entry["requests_per_batch"] = float(np.median([row["requests"] for row in rs]))
            n_req = sum(row["requests"] for row in rs)
            entry["cpu_per_request_ms"] = {
                "this process": 1e3 * sum(row["main_cpu_s"] for row in rs) / n_req,
                "router": 1e3 * sum(row["cpu_s"]["router"] for row in rs) / n_req,
            }
            entry["dispatch_stats"] = stats.get(cfg.name)
            # CPU a worker got while it was simulating (its CPU time / its summed elapsed_s): 1.0 on an idle
            # machine; lower when other processes held the cores
            entry["worker_cpu_while_busy"] = {
                wid: sum(row["cpu_s"][wid] for row in rs)
                / max(1e-9, sum(row["elapsed_per_worker_s"].get(wid, 0.0) for row in rs))
                for wid in cfg.worker_ids
            }
        per_cfg[cfg.name] = entry

    def paired(a: str, b: str) -> dict:
        x, y = np.array(walls(a)), np.array(walls(b))
        p = x / y
        return {
            "paired_median": float(np.median(p)),
            "paired_range": [float(p.min()), float(p.max())],
            "of_medians": float(np.median(x) / np.median(y)),
            "of_mins": float(np.min(x) / np.min(y)),
        }

    ratios = {n: paired(f"zenoh-{n}", f"pool-{n}") for n in counts}
    n0 = counts[0]
    speedups = {}
    for kind in ("zenoh", "pool"):
        for n in counts[1:]:
            speedups[f"{kind} {n0}->{n}"] = paired(f"{kind}-{n0}", f"{kind}-{n}")
    single_fig = {}
    for name, recs in single.items():
        entry = {"wall": stat_ms([r["wall_s"] for r in recs])}
        if name.startswith("zenoh"):
            entry["round_trip_overhead"] = stat_ms([r["overhead_s"] for r in recs])
            entry["elapsed"] = stat_ms([r["elapsed_sum_s"] for r in recs])
        single_fig[name] = entry

    targets = []
    for n in counts:
        v = ratios[n]["paired_median"]
        targets.append(
            {
                "name": f"zenoh-{n} / pool-{n} <= {RATIO_TARGET:g} (paired median per batch)",
                "status": "PASS" if v <= RATIO_TARGET else "MISS",
                "value": v,
            }
        )
    if 2 in counts and n0 == 1:
        v = speedups["zenoh 1->2"]["of_medians"]
        targets.append(
            {
                "name": f"zenoh speed-up 1 -> 2 workers >= {SPEEDUP_TARGET:g} (ratio of median batch times)",
                "status": "PASS" if v >= SPEEDUP_TARGET else "MISS",
                "value": v,
            }
        )
    for n in counts:
        v = per_cfg[f"zenoh-{n}"]["overhead_per_rollout"]["median_ms"]
        targets.append(
            {
                "name": f"zenoh-{n} dispatch overhead < {OVERHEAD_TARGET_MS:g} ms per rollout (median)",
                "status": "PASS" if v < OVERHEAD_TARGET_MS else "MISS",
                "value": v,
            }
        )
    targets.append(
        {
            "name": "results identical (cost, placed, executed, whole reply model) across configurations and rounds",
            "status": "PASS" if identical else "MISS",
            "value": len(mismatches),
        }
    )

    busy = [v for n in counts for v in per_cfg[f"zenoh-{n}"]["worker_cpu_while_busy"].values()]
    contention = {
        "zenoh_worker_cpu_while_busy": [min(busy), max(busy)],
        "local_cpu_share": per_cfg["local"]["cpu"]["main_share"] if "local" in per_cfg else None,
    }

    load_end = os.getloadavg()
    wall_s = time.perf_counter() - t_start
    import mujoco
    import zenoh

    report = {
        "benchmark": "bench_dispatch",
        "machine": {
            "python": platform.python_version(),
            "numpy": np.__version__,
            "mujoco": mujoco.__version__,
            "zenoh": getattr(zenoh, "__version__", "?"),
            "platform": platform.platform(),
            "cpus": os.cpu_count(),
            "blas_threads": blas_desc,
            "loadavg_start": list(load_start),
            "loadavg_end": list(load_end),
        },
        "job": {
            "demo": DEMO_NAME,
            "switches": "off (THESIS_SPEC)",
            "plan_points": int(problem.demo_pose.shape[0]),
            "segments": layout.n_segments,
            "parameters": layout.size,
            "batches": K,
            "batch": B,
            "candidates": args.batch,
            "worlds": args.worlds,
            "seed": args.seed,
            "w_sigma": args.w_sigma,
            "g_sigma": args.g_sigma,
            "samples": K * B,
            "executed": n_exec,
            "placed": n_placed,
        },
        "timing": {
            "rounds": args.rounds,
            "order": "round-robin per batch, rotated",
            "clock": "time.perf_counter",
            "gc": "disabled while timing",
            "warmup": "1 batch per configuration",
            "wall_s": wall_s,
        },
        "startup_s": start_s,
        "configs": per_cfg,
        "zenoh_over_pool": ratios,
        "speedups": speedups,
        "single_request": single_fig,
        "identical": identical,
        "mismatches": mismatches[:20],
        "contention": contention,
        "stopped": stopped,
        "targets": targets,
    }

    # table
    def ms(t: dict, width: int = 8) -> str:
        return f"{t['median_ms']:{width}.2f} ({t['min_ms']:{width - 1}.2f})"

    say(
        f"job: {DEMO_NAME}, switches off: {report['job']['plan_points']} plan points, {layout.n_segments} segments, "
        f"{layout.size} parameters; {K} batches of {B} samples theta0 + N(0, 1) * sigma (weights {args.w_sigma:g}, "
        f"goals {args.g_sigma:g}), default_rng({args.seed}): {n_exec} of {K * B} executed (passed the pre-check), "
        f"{n_placed} placed"
        + (
            f"; robust: each batch is {args.batch} candidates x {args.worlds} worlds (robust_job.py)"
            if args.worlds > 1
            else ""
        )
    )
    say(
        f"timing: {args.rounds} rounds x {K} batches per configuration, round-robin per batch (order rotated), "
        f"median (min) over the {args.rounds * K} batches, ms; 1 untimed warm-up batch each"
    )
    say()
    say("== 1. wall time per batch and per rollout ==")
    say(f"{'config':9} {'batch ms':>19}  {'per rollout ms':>17}  {'rollouts/s':>10}  {'CPU (share of one core)':s}")
    for name, e in per_cfg.items():
        cpu = e["cpu"]
        parts = [f"this process {100 * cpu['main_share']:.0f} %"]
        if e["kind"] == "zenoh":
            parts.append(f"router {100 * cpu['router_share']:.0f} %")
            parts += [f"w{i} {100 * cpu[f'{wid}_share']:.0f} %" for i, wid in enumerate(e["worker_ids"])]
        elif e["kind"] == "pool":
            parts += [f"p{i} {100 * cpu[f'proc{i}_share']:.0f} %" for i in range(e["workers"])]
        parts.append(f"total {cpu['total_cores']:.2f} cores")
        say(
            f"{name:9} {ms(e['batch'], 9)}  {ms(e['rollout'])}  {1e3 / e['rollout']['median_ms']:10.2f}  "
            f"{', '.join(parts)}"
        )
    say(
        f"contention check: the zenoh workers ran {100 * min(busy):.0f}-{100 * max(busy):.0f} % of the time they were "
        f"simulating (their CPU time / their elapsed_s)"
        + (
            f"; the in-process evaluation got {100 * contention['local_cpu_share']:.0f} % of a core"
            if contention["local_cpu_share"] is not None
            else ""
        )
        + (
            "; about 100 % on an idle machine"
            if min(busy) >= 0.9
            else "; below 90 %: other processes held the cores, so the times and speed-ups are not this code's alone"
        )
    )
    say()
    say("== 2. Zenoh / pool (same batch, same round) ==")
    for n, v in ratios.items():
        say(
            f"N = {n}: paired median {v['paired_median']:.3f} (range "
            f"{v['paired_range'][0]:.3f}-{v['paired_range'][1]:.3f}), "
            f"ratio of medians {v['of_medians']:.3f}, of mins {v['of_mins']:.3f}"
        )
    say()
    say("== 3. speed-up with more workers (batch time of N0 / of N) ==")
    for name, v in speedups.items():
        say(f"{name:12} x{v['of_medians']:.2f} (of mins x{v['of_mins']:.2f}; paired median x{v['paired_median']:.2f})")
    for n in counts:
        e = per_cfg[f"zenoh-{n}"]
        split = ", ".join(f"{s} in {c} batches" for s, c in e["samples_per_worker"].items())
        say(
            f"zenoh-{n}: {e['requests_per_batch']:.0f} requests per batch; samples per worker {split}; "
            f"the split allows at most x{e['balance_bound']:.2f} over one worker"
        )
    for n in counts[1:]:
        e, e0 = per_cfg[f"zenoh-{n}"], per_cfg[f"zenoh-{n0}"]
        slower = e["elapsed_per_sample"]["median_ms"] / e0["elapsed_per_sample"]["median_ms"]
        imb = e["imbalance"]["median"]
        over = e["overhead_per_rollout"]["median_ms"] * B / e["batch"]["median_ms"]
        say(
            f"zenoh {n0}->{n}, where the speed-up goes (medians): x{n / n0:g} ideal / {slower:.3f} (a sample's "
            "elapsed_s "
            f"{e['elapsed_per_sample']['median_ms']:.1f} ms with {n} workers against "
            f"{e0['elapsed_per_sample']['median_ms']:.1f} "
            f"with {n0}) / {imb:.3f} (the busiest worker's elapsed_s over the mean worker's) / {1 / (1 - over):.3f} "
            f"(the overhead, {100 * over:.1f} % of the batch) = x{n / n0 / slower / imb * (1 - over):.2f} "
            "(approximately: "
            f"a product of medians)"
        )
    say()
    say("== 4. dispatch overhead (wall time - the busiest worker's summed elapsed_s, per rollout) ==")
    for n in counts:
        e = per_cfg[f"zenoh-{n}"]
        say(
            f"zenoh-{n}: {ms(e['overhead_per_rollout'], 7)} ms per rollout; the workers' elapsed_s "
            f"{ms(e['elapsed_per_sample'], 7)} ms per sample; CPU per request: this process "
            f"{e['cpu_per_request_ms']['this process']:.2f} ms, the router {e['cpu_per_request_ms']['router']:.2f} ms"
        )
    if "local" in per_cfg:
        say(f"(local, in this process without IPC: {ms(per_cfg['local']['rollout'], 7)} ms per rollout)")
    if single_fig:
        say(f"single-sample requests ({args.single} each, N = {n0}, round-robin):")
        for name, e in single_fig.items():
            extra = ""
            if "round_trip_overhead" in e:
                extra = (
                    f"; worker elapsed_s {ms(e['elapsed'], 7)}; round trip beyond it {ms(e['round_trip_overhead'], 6)}"
                )
            say(f"  {name:9} wall {ms(e['wall'], 7)}{extra}")
    say()
    say("== 5. results ==")
    say(
        f"reference {ref_name} round 0; every configuration and round compared on cost (==), placed, executed and the "
        f"whole SampleResultModel: {'identical' if identical else f'{len(mismatches)} mismatches'}"
    )
    for line in mismatches[:10]:
        say(f"  {line}")
    for name, s in stats.items():
        say(
            f"{name} dispatcher: requests {s['requests']}, accepted {s['accepted']}, redispatched {s['redispatched']}, "
            f"timeouts {s['timeouts']}, error replies {s['error_replies']}, duplicates {s['duplicates']}, "
            f"by worker {s['by_worker']}"
        )
    say()
    say("== targets ==")
    for tg in targets:
        val = f"{tg['value']:.3f}" if isinstance(tg["value"], float) else str(tg["value"])
        say(f"{tg['status']:4}  {tg['name']}  [{val}]")
    say(
        f"load average at the end {load_end[0]:.2f} {load_end[1]:.2f} {load_end[2]:.2f} (1, 5, 15 min); "
        f"total wall time {wall_s:.1f} s"
    )

    if args.json:
        json.dump(report, sys.stdout, indent=1, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o))
        sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
