#!/usr/bin/env python
"""Soak: the job system under a long load of real processes, with tests/test_load.py's driver (tests/load_driver.py).

One stack: a place-router on a free port of 127.0.0.1 (multicast scouting off), a place-gateway on a
fresh SQLite file, a place-encoder, --workers W place-sim-workers and --learners L place-learners, all
started by this script as `python -m ...` processes and stopped by their PIDs (SIGTERM, SIGKILL after
10 s; learners first, the router last) in a finally block: at the end, on errors, Ctrl-C and SIGTERM.

--clients C threads, each with its own zenoh session and client id, submit --jobs N jobs in all (a
closed loop: each keeps at most --window jobs queued or running, so the queue stays short and the
latencies mean something), until N were submitted or --duration-s S passed; the jobs already submitted
then get --grace-s to end (the rest are cancelled and counted as unfinished). The jobs are small:
the thesis optimiser with the switches off on the partial demonstration, --budget rollouts (1 + 3
iterations x 2 with the default 7; before issue 11 the learned parameters were simulated once more),
5 seeds in turn, every other job with a client key. At the end up to 50 keyed jobs are submitted
again: each must re-attach.

Measured (every latency from the gateway's events, one clock):
- jobs per minute (first submission -> last finish), p50 / p95 / max of submission -> claim, -> first
  progress event, -> finish; a job's run (claim -> finish);
- lost jobs (acknowledged, not listed), unacknowledged ones (listed, never acknowledged), duplicated
  ones (claimed or finished more than once, requeued), jobs that failed: all must be 0;
- claim order against the queue (FIFO violations, jobs overtaken), waits beyond the queue's bound, the
  learners' idle gaps while jobs waited (load_driver.analyse);
- determinism: every group of equal options has one result document, and it is run_job's (in this
  process) of the same options, bit for bit;
- per process, VmRSS (/proc/<pid>/status) sampled every --sample-s: start / peak / end and the growth
  per 100 jobs, overall and after the first 10 % of the jobs (warm); CPU seconds per job; the gateway's
  open file descriptors (start / peak / end); the database size (with WAL) and per job; the requests
  each worker served;
- then (--growth-jobs N, default 1000; 0: off) the database's growth per 1000 jobs without and with
  the gateway's retention (--retention, default 10s), side by side: N jobs of the shape of this soak's
  median job (its stored checkpoints, progress events and result size) through a real gateway each
  (benchmarks/store_growth.py).

Baselines, side by side:
- local: run_job of the 5 options one after the other in this process (--local-repeats times each):
  jobs per minute of a single sequential process with no job system. Ratio: the stack's rate over it;
- --one-learner-jobs K (default 0: off): the same kind of load, K jobs, on the same stack shape with
  one learner, first: the L-learner / 1-learner throughput ratio.

Nothing is asserted; lost / duplicated / failed / mismatched are printed as PASS / MISS (must be 0).
Only 127.0.0.1; every loop is bounded (deadlines).

Usage: python benchmarks/soak.py [--jobs N] [--clients C] [--learners L] [--workers W] [--duration-s S]
       [--window K] [--budget B] [--grace-s G] [--sample-s T] [--one-learner-jobs K] [--local-repeats R]
       [--growth-jobs N] [--retention D] [--json]
With --json, stdout carries one JSON object with every figure and the table goes to stderr.
"""

from __future__ import annotations

import sys

# ruff: noqa: E402 - the imports below follow pin(), which sets the BLAS thread variables before numpy loads
from blas_threads import BLAS_THREAD_VARS, pin

BLAS_THREADS = pin(sys.argv[1:], __name__ == "__main__")

import argparse
import contextlib
import io
import json
import math
import os
import signal
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))
import load_driver as ld
import store_growth
from zenoh_helpers import write_zenoh_config

from placectl.clients import gateway as gw
from placectl.durations import parse_duration_s
from placectl.errors import OptionError
from placectl.schemas.jobs import JobState
from placectl.transport.config import connect_session

MAX_JOBS_PER_CLIENT_LISTED = 1000  # the gateway lists at most 1000 jobs a query
RESUBMIT_AT_MOST = 50
REPORT_EVERY_S = 30.0
LOG_TAIL_LINES = 200


class TerminatedError(Exception):
    """SIGTERM: unwind so that the finally blocks stop every process."""


def on_sigterm(signum, frame) -> None:
    raise TerminatedError(f"signal {signum}")


def plan_of(budget: int) -> ld.Plan:
    def plan(client: int, index: int):
        seed = ld.SEEDS[(client + index) % len(ld.SEEDS)]
        return ld.small_options(seed, budget), (f"soak-{index}" if index % 2 == 0 else None)

    return plan


def quotas(jobs: int, clients: int) -> list[int]:
    return [jobs // clients + (1 if i < jobs % clients else 0) for i in range(clients)]


class Reporter:
    """Every REPORT_EVERY_S: the gateway's job counts per state, its RSS and fds (one line)."""

    def __init__(self, say, session, sampler: ld.Sampler, t0: float) -> None:
        self.say, self.session, self.sampler, self.t0 = say, session, sampler, t0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)

    def _loop(self) -> None:
        while not self._stop.wait(REPORT_EVERY_S):
            try:
                counts = {s.value: len(gw.list_jobs(self.session, state=s, limit=1000)) for s in JobState}
            except Exception as err:  # noqa: BLE001 - a report only
                counts = {"error": str(err)}
            _, rss, fds = self.sampler.samples[-1]
            g = rss.get("gateway")
            self.say(
                f"  {time.monotonic() - self.t0:6.0f} s: "
                + ", ".join(f"{v} {k}" for k, v in counts.items() if v)
                + f"; gateway {g / 1024 if g else math.nan:.1f} MB, {fds} fds"
            )

    def __enter__(self) -> Reporter:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(timeout=REPORT_EVERY_S + 10)


def rss_growth(sampler: ld.Sampler, records: list[ld.JobRecord]) -> dict[str, dict]:
    """Per process: RSS start / peak / end [MB], growth per 100 jobs overall and after the first 10 % of the jobs."""
    finishes = sorted(r.finished_at for r in records if r.finished_at is not None)
    n = len(finishes)
    warm_at = finishes[max(0, n // 10 - 1)] if n else math.inf
    out = {}
    for name, fig in sampler.figures().items():
        series = [(t, rss[name]) for t, rss, _ in sampler.samples if rss.get(name) is not None]
        warm = next((kb for t, kb in series if t >= warm_at), series[-1][1])
        after_warm = n - n // 10
        out[name] = {
            **fig,
            "growth_per_100_jobs_mb": (fig["end_mb"] - fig["start_mb"]) / n * 100 if n else math.nan,
            "warm_mb": warm / 1024,
            "warm_growth_per_100_jobs_mb": (fig["end_mb"] - warm / 1024) / after_warm * 100 if after_warm else math.nan,
        }
    return out


def run_phase(name: str, config: Path, tmp: Path, args, learners: int, jobs: int, say) -> dict:
    """One stack, one load; every figure of it."""
    clients = [f"{name}-c{i}" for i in range(1, args.clients + 1)]
    db = tmp / f"{name}.sqlite3"
    phase: dict = {
        "name": name,
        "learners": learners,
        "workers": args.workers,
        "clients": args.clients,
        "jobs_asked": jobs,
    }
    logs = io.StringIO()  # what the processes wrote to stderr (zenoh_helpers.stop_process prints it on stdout)
    try:
        with contextlib.redirect_stdout(logs):
            return _run_phase(name, config, db, clients, args, learners, jobs, say, phase)
    finally:
        if args.logs is not None:
            with open(args.logs, "a", encoding="utf-8") as f:
                f.write(f"===== {name}\n{logs.getvalue()}")
        if any(code != 0 for code in phase.get("exit_codes", {}).values()) or "exit_codes" not in phase:
            tail = logs.getvalue().splitlines()[-LOG_TAIL_LINES:]
            say(f"[{name}] the processes' logs (last {len(tail)} lines):\n" + "\n".join(tail))


def _run_phase(
    name: str, config: Path, db: Path, clients: list[str], args, learners: int, jobs: int, say, phase: dict
) -> dict:
    with ld.running_stack(
        config,
        db,
        learners=learners,
        workers=args.workers,
        poll_s=args.poll_s,
        max_jobs_per_client=max(20, args.window),
        learner_prefix=f"{name}-l",
        worker_prefix=f"{name}-w",
    ) as stack:
        session = connect_session([stack.endpoint], config_path=stack.config)
        try:
            ld.wait_ready(session, stack)
            pids = stack.pids()
            say(f"[{name}] stack up on {stack.endpoint}: " + ", ".join(f"{k} {v}" for k, v in pids.items()))
            served_before = ld.served(session, stack.workers)
            cpu_before = {k: ld.cpu_s(p) for k, p in pids.items()}
            t0 = time.monotonic()
            with ld.Sampler(pids, interval_s=args.sample_s) as sampler, Reporter(say, session, sampler, t0):
                run = ld.run_clients(
                    stack.endpoint,
                    stack.config,
                    clients,
                    quotas(jobs, args.clients),
                    plan_of(args.budget),
                    window=args.window,
                    duration_s=args.duration_s,
                )
                submitting_s = time.monotonic() - t0
                unfinished: list[str] = []
                try:
                    listed = ld.wait_terminal(session, clients, len(run.submissions), args.grace_s)
                except TimeoutError as err:
                    say(f"[{name}] {err}: cancelling the rest")
                    for js in ld.listing(session, clients).values():
                        for j in js:
                            if j.state in (JobState.QUEUED, JobState.RUNNING):
                                gw.cancel_job(session, j.job_id)
                                unfinished.append(j.job_id)
                    listed = ld.wait_terminal(session, clients, len(run.submissions), 60.0)
                wall_s = time.monotonic() - t0
                served_after = ld.served(session, stack.workers)
                cpu_after = {k: ld.cpu_s(p) for k, p in pids.items()}
                keyed = [s for s in run.submissions if s.key is not None][:RESUBMIT_AT_MOST]
                resubmitted = ld.resubmit_keyed(session, keyed)
                records = ld.collect(session, listed)
                listed_after = ld.listing(session, clients)
            db_bytes = stack.db_bytes()
        finally:
            session.close()
    analysis = ld.analyse(records, run.submissions, learners, args.poll_s)
    ended = analysis.figures["ended"] or 1
    fds = sampler.fds()
    phase.update(
        {
            "submitting_s": submitting_s,
            "wall_s": wall_s,
            "submission_errors": run.errors,
            "unfinished": len(unfinished),
            "resubmitted": len(resubmitted),
            "resubmit_created": sum(1 for _, _, c in resubmitted if c),
            "resubmit_other_id": sum(1 for s, j, _ in resubmitted if j != s.job_id),
            "listed_after_resubmit": sum(len(js) for js in listed_after.values()),
            "served": {w: served_after[w] - served_before[w] for w in stack.workers},
            "cpu_s_per_job": {
                k: (cpu_after[k] - cpu_before[k]) / ended
                for k in pids
                if cpu_after.get(k) is not None and cpu_before.get(k) is not None
            },
            "rss": rss_growth(sampler, records),
            "gateway_fds": {"start": fds[0], "peak": max(fds), "end": fds[-1]} if fds else {},
            "db_bytes": db_bytes,
            "db_bytes_per_job": db_bytes / max(1, len(records)),
            "exit_codes": stack.exit_codes,
            "problems": analysis.problems,
            **analysis.figures,
        }
    )
    phase["_records"] = records
    return phase


def typical_shape(records: list[ld.JobRecord]) -> store_growth.JobShape:
    """The stored reports of the soak's job with the median number of events (one that ended with a result)."""
    ended = sorted((r for r in records if r.doc is not None), key=lambda r: (len(r.events), r.job_id))
    return store_growth.shape_of(ended[len(ended) // 2]) if ended else store_growth.DEFAULT_SHAPE


def fmt_s(s: dict) -> str:
    return f"{s['p50']:7.2f} {s['p95']:7.2f} {s['max']:7.2f}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--jobs", type=int, default=300, help="jobs in all (default 300)")
    ap.add_argument("--clients", type=int, default=5, help="client threads, each its own session and id (default 5)")
    ap.add_argument("--learners", type=int, default=3, help="place-learner processes (default 3)")
    ap.add_argument("--workers", type=int, default=2, help="place-sim-worker processes (default 2)")
    ap.add_argument("--duration-s", type=float, default=300.0, help="stop submitting after this long (default 300)")
    ap.add_argument(
        "--window", type=int, default=4, help="jobs each client keeps queued or running at most (default 4)"
    )
    ap.add_argument("--budget", type=int, default=ld.BUDGET, help=f"rollouts per job (default {ld.BUDGET}: 1 + 3 x 2)")
    ap.add_argument(
        "--grace-s",
        type=float,
        default=120.0,
        help="time the submitted jobs get to end after the submitting (default 120)",
    )
    ap.add_argument("--sample-s", type=float, default=1.0, help="RSS / fd sampling interval (default 1)")
    ap.add_argument("--poll-s", type=float, default=0.2, help="the learners' --poll-s (default 0.2)")
    ap.add_argument(
        "--one-learner-jobs", type=int, default=0, help="baseline: first K jobs on a 1-learner stack (default 0: off)"
    )
    ap.add_argument(
        "--local-repeats",
        type=int,
        default=2,
        help="run_job of each of the 5 options this often, for the local rate (default 2; 0: off)",
    )
    ap.add_argument(
        "--blas-threads",
        type=int,
        default=1,
        metavar="N",
        help="BLAS threads of this process (default 1; 0 = the library's)",
    )
    ap.add_argument(
        "--logs",
        type=Path,
        help="append every process's stderr to this file (default: shown only if one exits non-zero)",
    )
    ap.add_argument(
        "--growth-jobs",
        type=int,
        default=1000,
        help="then: database growth per 1000 jobs without / with retention, this many jobs of the soak's shape"
        " a run (benchmarks/store_growth.py; default 1000, 0: off)",
    )
    ap.add_argument("--retention", default="10s", help="the growth run's PLACE_GATEWAY_RETENTION (default 10s)")
    ap.add_argument("--json", action="store_true", help="JSON with every figure on stdout, the table on stderr")
    args = ap.parse_args(argv)
    if (
        min(args.jobs, args.clients, args.learners, args.workers, args.window, args.budget) < 1
        or args.duration_s <= 0
        or args.grace_s <= 0
        or args.sample_s <= 0
        or args.one_learner_jobs < 0
        or args.local_repeats < 0
    ):
        ap.error("--jobs, --clients, --learners, --workers, --window, --budget at least 1; times > 0; counts >= 0")
    if math.ceil(max(args.jobs, args.one_learner_jobs) / args.clients) > MAX_JOBS_PER_CLIENT_LISTED:
        ap.error(f"at most {MAX_JOBS_PER_CLIENT_LISTED} jobs per client (the gateway lists 1000 a query)")
    try:
        parse_duration_s(args.retention, "--retention")
    except OptionError as err:
        ap.error(str(err))
    out = sys.stderr if args.json else sys.stdout

    def say(line: str = "") -> None:
        print(line, file=out, flush=True)

    previous = signal.signal(signal.SIGTERM, on_sigterm)
    load0 = os.getloadavg()
    say(
        f"soak: {args.jobs} jobs, {args.clients} clients (window {args.window}), {args.learners} learners, "
        f"{args.workers} workers, "
        f"budget {args.budget}, at most {args.duration_s:g} s; load average {load0[0]:.2f} {load0[1]:.2f} "
        f"{load0[2]:.2f}, "
        f"{os.cpu_count()} CPUs; BLAS " + ", ".join(f"{v}={os.environ.get(v, 'unset')}" for v in BLAS_THREAD_VARS)
    )
    report: dict = {"args": vars(args), "cpus": os.cpu_count(), "load_start": load0}
    try:
        options = [ld.small_options(seed, args.budget) for seed in ld.SEEDS]
        local: dict = {}
        if args.local_repeats:
            times: list[float] = []
            for _ in range(args.local_repeats):
                got = ld.local_outcomes(options)
                times += [t for _, t in got.values()]
                local = {k: o for k, (o, _) in got.items()}
            report["local"] = {
                "runs": len(times),
                "mean_s": sum(times) / len(times),
                "min_s": min(times),
                "jobs_per_min": 60 * len(times) / sum(times),
            }
            say(
                f"local run_job, sequential in this process: {report['local']['jobs_per_min']:.1f} jobs/min "
                f"(mean {report['local']['mean_s']:.2f} s, min {report['local']['min_s']:.2f} s a job, {len(times)} "
                "runs)"
            )
        with tempfile.TemporaryDirectory(prefix="soak_") as tmp_name:
            tmp = Path(tmp_name)
            config = write_zenoh_config(tmp / "zenoh.json5")
            phases = []
            if args.one_learner_jobs:
                phases.append(run_phase("one", config, tmp, args, 1, args.one_learner_jobs, say))
            phases.append(run_phase("soak", config, tmp, args, args.learners, args.jobs, say))
        soak_records = phases[-1]["_records"]
        for phase in phases:
            records = phase.pop("_records")
            mism = []
            for r in records:
                if (
                    r.doc is not None
                    and r.options_json in local
                    and (diff := ld.differs_from_local(r.doc, local[r.options_json]))
                ):
                    mism.append((r.job_id, diff))
            phase["local_mismatches"] = len(mism) if local else None
            if mism:
                phase["problems"].append(f"{len(mism)} results differ from run_job's: {mism[:3]}")
        report["phases"] = phases
        show(report, say)
        if args.growth_jobs:
            say()
            report["store_growth"] = store_growth.run(
                args.growth_jobs, args.retention, 1.0, typical_shape(soak_records), 100, say
            )
    except (KeyboardInterrupt, TerminatedError) as why:
        say(f"soak: interrupted ({type(why).__name__}); every process was stopped")
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
    if args.json:
        print(json.dumps(report, default=str, allow_nan=True))
    return 0


def show(report: dict, say) -> None:
    local = report.get("local")
    for p in report["phases"]:
        say()
        say(
            f"== {p['name']}: {p['jobs']} jobs ({p['states']}), {p['learners']} learners, {p['workers']} workers, "
            f"{p['clients']} clients; "
            f"submitting {p['submitting_s']:.0f} s, all ended after {p['wall_s']:.0f} s"
        )
        say(
            f"throughput: {p['jobs_per_min']:.1f} jobs/min (first submission -> last finish {p['span_s']:.0f} s)"
            + (
                f"; local sequential run_job {local['jobs_per_min']:.1f} jobs/min: ratio "
                f"{p['jobs_per_min'] / local['jobs_per_min']:.2f}"
                if local
                else ""
            )
        )
        say(f"{'latency [s]':32s} {'p50':>7s} {'p95':>7s} {'max':>7s}")
        for label, key in (
            ("submission -> claim", "submit_to_claim_s"),
            ("submission -> first progress", "submit_to_first_progress_s"),
            ("submission -> finish", "submit_to_finish_s"),
            ("claim -> finish (run)", "run_s"),
            ("learner idle while jobs waited", "learner_idle_gap_s"),
        ):
            say(f"{label:32s} {fmt_s(p[key])}")
        checks = [
            ("lost", p["lost"]),
            ("unacknowledged", p["unacknowledged"]),
            ("duplicated", p["duplicated"]),
            ("failed", p["states"].get("failed", 0)),
            ("result mismatches (equal options)", p["result_mismatches"]),
            ("results not run_job's", p["local_mismatches"] or 0),
            ("FIFO violations", p["fifo_violations"]),
            ("overtaken", p["overtaken"]),
            ("waits over the queue bound", p["wait_over_bound"]),
            ("submission errors", len(p["submission_errors"])),
            ("keyed resubmissions that created a job", p["resubmit_created"]),
            ("processes not exiting 0", sum(1 for c in p["exit_codes"].values() if c != 0)),
        ]
        say("checks (must be 0): " + "; ".join(f"{k} {v} {'PASS' if v == 0 else 'MISS'}" for k, v in checks))
        say(
            f"unfinished (cancelled after the grace): {p['unfinished']}; keyed resubmissions {p['resubmitted']} (all "
            "re-attached: "
            f"{p['resubmit_created'] == 0 and p['resubmit_other_id'] == 0}), listed after {p['listed_after_resubmit']}"
        )
        total = sum(p["served"].values()) or 1
        say(
            "requests served: "
            + ", ".join(f"{w} {n} ({n / total:.0%})" for w, n in p["served"].items())
            + "; jobs per learner: "
            + ", ".join(f"{k} {v}" for k, v in p["jobs_per_learner"].items())
        )
        say(
            f"{'process':10s} {'RSS start':>9s} {'peak':>7s} {'end':>7s} {'MB/100 jobs':>11s} {'warm MB/100':>11s} "
            f"{'CPU s/job':>9s}  (CPU: the process's, over all jobs)"
        )
        for name, r in p["rss"].items():
            say(
                f"{name:10s} {r['start_mb']:9.1f} {r['peak_mb']:7.1f} {r['end_mb']:7.1f} "
                f"{r['growth_per_100_jobs_mb']:11.2f} "
                f"{r['warm_growth_per_100_jobs_mb']:11.2f} {p['cpu_s_per_job'].get(name, math.nan):9.3f}"
            )
        f = p["gateway_fds"]
        say(
            f"gateway fds: start {f.get('start')}, peak {f.get('peak')}, end {f.get('end')}; database "
            f"{p['db_bytes'] / 1e6:.1f} MB "
            f"({p['db_bytes_per_job'] / 1e3:.0f} kB a job, {p['db_bytes_per_job'] / 1e3:.0f} MB per 1000 jobs)"
        )
        if p["problems"]:
            say("problems: " + " | ".join(p["problems"][:10]))
    phases = {p["name"]: p for p in report["phases"]}
    if "one" in phases:
        one, soak = phases["one"], phases["soak"]
        say(
            f"\n{soak['learners']} learners / 1 learner: {soak['jobs_per_min']:.1f} / {one['jobs_per_min']:.1f} "
            "jobs/min = "
            f"{soak['jobs_per_min'] / one['jobs_per_min']:.2f}x"
        )


if __name__ == "__main__":
    sys.exit(main())
