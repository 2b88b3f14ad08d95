#!/usr/bin/env python
"""Farm benchmark: one robust job's dispatch (a real Dispatcher and RemoteEvaluator, a real zenoh router
on 127.0.0.1) over 16, 64, 128 and 256 sim workers, against a perfect dispatcher's time.

The workers are stand-ins (benchmarks/farm_standins.py: a few processes, each hosting up to
--workers-per-host workers with their own queryable and liveliness token) that answer after
--rollout-ms per sample instead of simulating; so this measures the dispatch, not the physics.

The job: bench_dispatch.py's (examples/demo_partial.csv, switches off, 384 parameters), robust: each
generation is --popsize candidates theta0 + sigma N(0, 1) (default_rng(--seed)), each in --worlds K
worlds, tiled candidate-major into popsize x K rollouts (default 10 x 64 = 640: at least twice the
largest farm). The worlds (placectl.sim.worlds.training_worlds, common random numbers) are passed to
RemoteEvaluator when it takes them; the requests are whatever RemoteEvaluator builds.

Baseline, a perfect dispatcher: every worker busy from the generation's start, no cost per request,
so a generation takes ceil(rollouts / workers) x the rollout time. efficiency = the sum of that over
the timed generations / their measured wall time. Targets: >= 0.9 at 128 workers, >= 0.8 at 256.

Measured per farm size (--generations timed generations after one untimed warm-up, the garbage
collector off): wall time per generation; the learner's CPU (this process: time.process_time, and of
it the thread that runs the dispatcher, time.thread_time; the rest is zenoh's threads); the router's
and the stand-in processes' CPU (/proc/<pid>/stat); the whole machine's busy CPU (/proc/stat), so the
cores taken by other processes show; request bytes and counts (a proxy around the session's get); when
every worker had its first request (the ramp); how late the stand-ins answered (their timer thread
behind its schedule: CPU contention). All of it runs on this machine's cores: the learner, the router
and the stand-ins compete for them, which a real farm would not.

Every result is checked: the stand-in's deterministic cost of (job, iteration, sample), in order.

Usage: python benchmarks/bench_farm.py [--workers 16,64,128,256] [--popsize 10] [--worlds 64]
       [--generations 4] [--rollout-ms 81.7] [--workers-per-host 64] [--samples-per-request N]
       [--in-flight N] [--profile] [--json]
With --json stdout carries {"workers", "efficiency", "request_bytes_per_sample",
"learner_cpu_ms_per_rollout", ...} and the table goes to stderr.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

# ruff: noqa: E402 - the imports below follow pin(), which sets the BLAS thread variables before numpy loads
from blas_threads import pin

pin(sys.argv[1:], __name__ == "__main__")

from bench_dispatch import make_job
from bench_util import on_sigterm
from farm_run import FarmRun, RunOptions
from zenoh_helpers import write_zenoh_config

from placectl.learner.dispatch_events import DEFAULT_REQUEST_TIMEOUT_S

ROLLOUT_MS = 81.7  # one sample, bench_sim.py on this machine (benchmarks/README.md, bench_sim.py)
TARGETS = {128: 0.9, 256: 0.8}


def parse(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--workers", default="16,64,128,256", help="farm sizes, comma separated")
    ap.add_argument("--popsize", type=int, default=10, help="candidates per generation (default 10)")
    ap.add_argument("--worlds", type=int, default=64, help="worlds per candidate, K (default 64)")
    ap.add_argument("--generations", type=int, default=4, help="timed generations per farm size (default 4)")
    ap.add_argument("--rollout-ms", type=float, default=ROLLOUT_MS, help=f"one sample [ms] (default {ROLLOUT_MS})")
    ap.add_argument("--workers-per-host", type=int, default=64, help="stand-in workers per process (default 64)")
    ap.add_argument("--samples-per-request", type=int, help="the Dispatcher's max_samples_per_request (its default)")
    ap.add_argument("--in-flight", type=int, help="the Dispatcher's max_in_flight_per_worker (its default)")
    ap.add_argument("--request-timeout", type=float, default=DEFAULT_REQUEST_TIMEOUT_S, help="[s]")
    ap.add_argument("--seed", type=int, default=0, help="seed of the candidates and the worlds (default 0)")
    ap.add_argument("--profile", action="store_true", help="cProfile the dispatcher's thread at the largest farm")
    ap.add_argument("--blas-threads", type=int, default=1, help="BLAS threads (default 1; 0 = the library's)")
    ap.add_argument("--json", action="store_true", help="JSON on stdout, the table on stderr")
    args = ap.parse_args(argv)
    try:
        args.sizes = sorted({int(v) for v in args.workers.split(",") if v.strip()})
    except ValueError:
        ap.error("--workers: comma-separated integers, e.g. 16,64")
    if not args.sizes or min(args.sizes) < 1 or min(args.popsize, args.worlds, args.generations) < 1:
        ap.error("--workers, --popsize, --worlds and --generations must be at least 1")
    if args.rollout_ms <= 0 or args.workers_per_host < 1:
        ap.error("--rollout-ms must be positive, --workers-per-host at least 1")
    return args


def table(report: dict, say) -> None:
    job = report["job"]
    say(
        f"bench_farm: {job['popsize']} candidates x {job['worlds']} worlds = {job['rollouts']} rollouts per "
        f"generation, {job['generations']} timed generations after 1 warm-up, stand-ins answering "
        f"{job['rollout_ms']:g} ms per sample; {report['machine']['cpus']} CPUs, load average "
        f"{report['machine']['loadavg_start'][0]:.2f} at the start"
    )
    head = (
        f"{'workers':>7} {'B':>3} {'req/gen':>7} {'ideal ms':>9} {'measured ms':>12} {'(min)':>8} {'effic.':>6} "
        f"{'ramp ms':>7} {'learner CPU ms/rollout':>22} {'router ms/req':>13} {'stand-ins ms/req':>16} "
        f"{'cores: ours + others':>20} {'late p99 ms':>11}"
    )
    say(head)
    for r in report["runs"]:
        cpu = r["learner_cpu_ms_per_rollout"]
        say(
            f"{r['workers']:7d} {r['samples_per_request']:>3} {r['requests_per_generation']:7.0f} "
            f"{r['ideal_ms']:9.1f} {r['median_ms']:12.1f} {r['min_ms']:8.1f} {r['efficiency']:6.3f} "
            f"{r['ramp_ms']:7.1f} {cpu['all']:8.3f} (main {cpu['main']:.3f}){'':2} "
            f"{r['router_cpu_ms_per_request']:13.3f} {r['standins_cpu_ms_per_request']:16.3f} "
            f"{r['cores']['ours']:9.2f} + {r['cores']['others']:4.2f}{'':5} {r['standins_late_ms_p99']:11.1f}"
        )
    say(
        "ideal: a perfect dispatcher, ceil(rollouts / workers) x the rollout time per generation; efficiency = "
        "ideal / measured over the timed generations; ramp: from a generation's start until every worker had "
        "a request (median); cores: the CPU of the learner + router + stand-ins, and of every other process, "
        "over the wall time (2 = both cores busy)"
    )
    say(
        f"request bytes per rollout {report['request_bytes_per_sample']:.0f}; learner CPU per rollout "
        f"{report['learner_cpu_ms_per_rollout']:.3f} ms (all farm sizes)"
    )
    for t in report["targets"]:
        say(f"{t['status']:4}  {t['name']}  [{t['value']:.3f}]")
    if report.get("profile"):
        say(report["profile"])


def main(argv: list[str] | None = None) -> int:
    import signal

    args = parse(argv)
    out = sys.stderr if args.json else sys.stdout

    def say(line: str = "") -> None:
        print(line, file=out, flush=True)

    signal.signal(signal.SIGTERM, on_sigterm)
    _, problem, _, candidates = make_job(args.generations + 1, args.popsize, args.seed, 0.02, 0.005)
    opts = RunOptions(
        popsize=args.popsize,
        worlds=args.worlds,
        rollout_s=args.rollout_ms / 1e3,
        workers_per_host=args.workers_per_host,
        samples_per_request=args.samples_per_request,
        in_flight=args.in_flight,
        request_timeout_s=args.request_timeout,
        seed=args.seed,
    )
    small = [n for n in args.sizes if args.popsize * args.worlds < 2 * n]
    if small:
        say(f"note: a generation of {args.popsize * args.worlds} rollouts is less than twice {small} workers")
    load_start = os.getloadavg()
    runs = []
    with tempfile.TemporaryDirectory(prefix="bench_farm_") as tmp:
        config_path = write_zenoh_config(Path(tmp) / "zenoh.json5")
        for n in args.sizes:
            profile = args.profile and n == args.sizes[-1]
            runs.append(FarmRun(n, opts, problem, config_path).run(candidates, profile=profile))
            r = runs[-1]
            say(f"  {n} workers: efficiency {r['efficiency']:.3f} ({r['median_ms']:.0f} ms, ideal {r['ideal_ms']:.0f})")
    rollouts = args.popsize * args.worlds
    samples = sum(r["samples_sent"] for r in runs)
    learner_s = sum(r["learner_cpu_s"] for r in runs)
    report = {
        "workers": args.sizes,
        "efficiency": [r["efficiency"] for r in runs],
        "request_bytes_per_sample": sum(r["request_bytes"] for r in runs) / max(1, samples),
        "learner_cpu_ms_per_rollout": 1e3 * learner_s / (rollouts * args.generations * len(runs)),
        "targets": [
            {
                "name": f"efficiency >= {goal:g} at {n} workers",
                "status": "PASS" if r["efficiency"] >= goal else "MISS",
                "value": r["efficiency"],
            }
            for r in runs
            for n, goal in TARGETS.items()
            if r["workers"] == n
        ],
        "job": {
            "demo": "examples/demo_partial.csv",
            "popsize": args.popsize,
            "worlds": args.worlds,
            "rollouts": rollouts,
            "generations": args.generations,
            "rollout_ms": args.rollout_ms,
            "seed": args.seed,
        },
        "machine": {"cpus": os.cpu_count(), "loadavg_start": list(load_start), "loadavg_end": list(os.getloadavg())},
        "runs": [{k: v for k, v in r.items() if k != "profile"} for r in runs],
        "profile": next((r["profile"] for r in runs if r.get("profile")), None),
    }
    table(report, say)
    if args.json:
        print(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
