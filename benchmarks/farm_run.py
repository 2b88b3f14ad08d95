"""One farm size of bench_farm.py: a router, the stand-in processes, a Dispatcher, the timed generations.

Every process is started here and stopped by its PID (SIGTERM, SIGKILL after 10 s) in reverse order in
a finally block (ExitStack), on errors and SIGTERM too (bench_util.on_sigterm raises).
"""

from __future__ import annotations

import contextlib
import cProfile
import io
import json
import math
import pstats
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from bench_util import CLK_TCK, gc_off, proc_cpu_s
from farm_standins import READY, cost_of, stats_key
from robust_job import evaluate, robust_generation

from placectl.learner.dispatch import Dispatcher
from placectl.learner.dispatch_events import DispatchRules
from placectl.learner.dispatch_state import item_counts
from placectl.learner.remote_eval import RemoteEvaluator, problem_models
from placectl.transport.config import connect_session

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from zenoh_helpers import start_router, start_service, stop_process, wait_for_line  # noqa: E402

STANDINS = str(Path(__file__).resolve().parent / "farm_standins.py")
LIVE_TIMEOUT_S = 60.0


@dataclass(frozen=True)
class RunOptions:
    popsize: int
    worlds: int
    rollout_s: float
    workers_per_host: int
    samples_per_request: int | None
    in_flight: int | None
    request_timeout_s: float
    seed: int


class CountingSession:
    """The learner's zenoh session, counting the requests the Dispatcher sends (bytes, when)."""

    def __init__(self, session) -> None:
        self._session = session
        self.bytes = self.requests = 0
        self.sent_s: list[float] = []

    def get(self, selector, handler=None, **kwargs):
        payload = kwargs.get("payload")
        self.bytes += 0 if payload is None else len(payload)
        self.requests += 1
        self.sent_s.append(time.perf_counter())
        return self._session.get(selector, handler, **kwargs)

    def liveliness(self):
        return self._session.liveliness()


def machine_busy_s() -> float:
    """CPU time every core of the machine spent busy since boot [s] (/proc/stat: all but idle and iowait)."""
    with open("/proc/stat") as f:
        fields = [int(v) for v in f.readline().split()[1:]]
    return (sum(fields[:8]) - fields[3] - fields[4]) / CLK_TCK


def _quiet_stop(proc) -> int:
    with contextlib.redirect_stdout(io.StringIO()) as buf:
        code = stop_process(proc)
    if code != 0:
        print(f"--- {proc.args} exited {code}:\n{buf.getvalue()[-3000:]}", file=sys.stderr)
    return code


class FarmRun:
    """``n`` stand-in workers behind one router, and this process's Dispatcher over them."""

    def __init__(self, n: int, opts: RunOptions, problem, config_path: Path) -> None:
        self.n, self.opts, self.problem, self.config_path = n, opts, problem, config_path
        self.rollouts = opts.popsize * opts.worlds
        self.job_id = f"bench-farm-{n}"

    def generation(self, candidates, iteration: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(weights, goals, worlds) of one robust generation, candidate-major: popsize x K rollouts."""
        return robust_generation(*candidates, self.opts.worlds, self.opts.seed, iteration)

    def run(self, candidates: list, *, profile: bool = False) -> dict:
        with contextlib.ExitStack() as stack:
            router, endpoint = start_router(self.config_path)
            stack.callback(_quiet_stop, router)
            hosts = self._start_hosts(endpoint, stack)
            session = connect_session([endpoint], config_path=self.config_path)
            stack.callback(session.close)
            counting = CountingSession(session)
            kwargs = {"request_timeout_s": self.opts.request_timeout_s, "name": "bench-farm"}
            if self.opts.samples_per_request is not None:
                kwargs["max_samples_per_request"] = self.opts.samples_per_request
            if self.opts.in_flight is not None:
                kwargs["max_in_flight_per_worker"] = self.opts.in_flight
            dispatcher = Dispatcher(counting, **kwargs)
            stack.callback(dispatcher.close)
            deadline = time.monotonic() + LIVE_TIMEOUT_S
            while len(dispatcher.live_workers()) < self.n:
                if time.monotonic() > deadline:
                    raise TimeoutError(f"the dispatcher sees {len(dispatcher.live_workers())} of {self.n} workers")
                time.sleep(0.02)
            remote = RemoteEvaluator(dispatcher, problem_models(self.problem), self.job_id)
            self._check(0, self._evaluate(remote, self.generation(candidates[0], 0)))  # warm-up, untimed
            self._host_stats(session, hosts)  # reset the stand-ins' counters
            return self._timed(remote, dispatcher, counting, session, router, hosts, candidates[1:], profile)

    def _start_hosts(self, endpoint: str, stack: contextlib.ExitStack) -> dict[str, object]:
        hosts: dict[str, object] = {}
        per = self.opts.workers_per_host
        for j, first in enumerate(range(0, self.n, per)):
            name = f"farm{self.n}h{j}"
            args = [STANDINS, "--connect", endpoint, "--config", str(self.config_path), "--host", name]
            args += ["--count", str(min(per, self.n - first)), "--sample-ms", repr(1e3 * self.opts.rollout_s)]
            hosts[name] = start_service(args)
            stack.callback(_quiet_stop, hosts[name])
        for proc in hosts.values():
            wait_for_line(proc, READY)
        return hosts

    def _evaluate(self, remote: RemoteEvaluator, args: tuple) -> list:
        """One generation's results; ``args`` from :meth:`generation` (built before the clock starts)."""
        return evaluate(remote, *args)

    def _check(self, iteration: int, results: list) -> None:
        want = [cost_of(self.job_id, iteration, i) for i in range(self.rollouts)]
        if [r.cost for r in results] != want:
            raise AssertionError(f"{self.n} workers, iteration {iteration}: results missing or out of order")

    def _host_stats(self, session, hosts: dict) -> list[dict]:
        got = []
        for name in hosts:
            for reply in session.get(stats_key(name), timeout=10.0):
                if reply.ok is not None:
                    got.append(json.loads(reply.ok.payload.to_bytes()))
        return got

    def _timed(self, remote, dispatcher, counting, session, router, hosts, candidates, profile: bool) -> dict:
        pids = {"router": router.pid, **{name: p.pid for name, p in hosts.items()}}
        cpu0 = {k: proc_cpu_s(pid) for k, pid in pids.items()}
        stats0, bytes0, requests0 = dispatcher.stats, counting.bytes, counting.requests
        busy0, wall0 = machine_busy_s(), time.perf_counter()
        walls, ramps, learner_s, main_s = [], [], 0.0, 0.0
        profiler = cProfile.Profile() if profile else None
        with gc_off():
            for cand in candidates:
                iteration = remote.iteration
                args, sent0 = self.generation(cand, iteration), len(counting.sent_s)
                p0, th0, t0 = time.process_time(), time.thread_time(), time.perf_counter()
                with profiler or contextlib.nullcontext():
                    results = self._evaluate(remote, args)
                walls.append(time.perf_counter() - t0)
                learner_s += time.process_time() - p0
                main_s += time.thread_time() - th0
                self._check(iteration, results)
                sent = counting.sent_s[sent0:]
                ramps.append(sent[min(self.n, len(sent)) - 1] - t0)
        wall_s = time.perf_counter() - wall0
        busy_s = machine_busy_s() - busy0
        cpu = {k: proc_cpu_s(pid) - cpu0[k] for k, pid in pids.items()}
        stats = dispatcher.stats
        requests = counting.requests - requests0
        host_stats = self._host_stats(session, hosts)
        ideal_s = math.ceil(self.rollouts / self.n) * self.opts.rollout_s
        rollouts = self.rollouts * len(walls)
        ours = learner_s + sum(cpu.values())
        rules = DispatchRules(**{k: v for k, v in _rule_args(self.opts).items() if v is not None})
        late = [h for h in host_stats if h.get("replies")]
        return {
            "workers": self.n,
            "hosts": len(hosts),
            "samples_per_request": _sizes(item_counts(self.rollouts, self.n, rules.max_samples_per_request)),
            "requests_per_generation": requests / len(walls),
            "ideal_ms": 1e3 * ideal_s,
            "median_ms": 1e3 * float(np.median(walls)),
            "min_ms": 1e3 * float(np.min(walls)),
            "walls_ms": [1e3 * w for w in walls],
            "efficiency": ideal_s * len(walls) / sum(walls),
            "ramp_ms": 1e3 * float(np.median(ramps)),
            "learner_cpu_s": learner_s,
            "learner_cpu_ms_per_rollout": {"all": 1e3 * learner_s / rollouts, "main": 1e3 * main_s / rollouts},
            "learner_cpu_ms_per_request": 1e3 * learner_s / max(1, requests),
            "router_cpu_ms_per_request": 1e3 * cpu["router"] / max(1, requests),
            "standins_cpu_ms_per_request": 1e3 * sum(v for k, v in cpu.items() if k != "router") / max(1, requests),
            "cores": {"ours": ours / wall_s, "others": max(0.0, busy_s - ours) / wall_s, "machine": busy_s / wall_s},
            "request_bytes": counting.bytes - bytes0,
            "samples_sent": stats.samples - stats0.samples + _resent_samples(stats, stats0),
            "requests": requests,
            "redispatched": stats.redispatched - stats0.redispatched,
            "timeouts": stats.timeouts - stats0.timeouts,
            "standins": host_stats,
            "standins_late_ms_p99": max((h["late_ms_p99"] for h in late), default=float("nan")),
            "profile": _profile_text(profiler) if profiler is not None else None,
        }


def _sizes(counts: list[int]) -> str:
    """The item sizes the dispatcher chooses, e.g. '3' or '3/2' (the larger first)."""
    return "/".join(str(c) for c in sorted(set(counts), reverse=True))


def _rule_args(opts: RunOptions) -> dict:
    return {
        "request_timeout_s": opts.request_timeout_s,
        "max_samples_per_request": opts.samples_per_request,
        "max_in_flight_per_worker": opts.in_flight,
    }


def _resent_samples(stats, stats0) -> int:
    """Samples sent more than once (redispatched items), estimated as one average item each."""
    redispatched = stats.redispatched - stats0.redispatched
    accepted = max(1, stats.accepted - stats0.accepted)
    return round(redispatched * (stats.samples - stats0.samples) / accepted)


def _profile_text(profiler: cProfile.Profile) -> str:
    buf = io.StringIO()
    st = pstats.Stats(profiler, stream=buf)
    st.sort_stats("cumulative").print_stats(30)
    st.sort_stats("tottime").print_stats(15)
    return (
        "cProfile of the dispatcher's thread at the largest farm (wall time, cumulative then own):\n" + buf.getvalue()
    )
