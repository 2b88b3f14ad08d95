#!/usr/bin/env python
"""Database growth per 1000 jobs, without and with the gateway's retention (PLACE_GATEWAY_RETENTION).

Two runs side by side, each on a real place-router (127.0.0.1, a free port, multicast off) and a real
place-gateway on a fresh SQLite file, both processes started here and stopped by PID: first without
retention, then with ``--retention`` (pruned every ``--prune-every-s``). In each, --jobs jobs go through
the real wire one after the other, this script acting as their learner: submit (the soak's
demonstration, 94 kB), claim, then the stored reports of one real soak job replayed in order (its
checkpoints with state of the same size, random bytes; its progress events with the same data; its
finish with a result document of the same size). The reports are the learner's, so the database holds
what a real job leaves; the rollouts are not run, so 1000 jobs take a minute, not hours (benchmarks/soak.py
runs real ones and passes the shape of its own jobs here). The figures: the file with its WAL and
shared-memory files after every ``--every`` jobs; growth per 1000 jobs over the whole run and over its
second half (with retention that is the steady state: the jobs pruned free the pages the new ones
take); jobs kept at the end. After the run without retention, beside its gateway: the time of a
backup of that database and of a prune of all its jobs, and the longest a submission through the
gateway waited while the prune held the write lock.

Usage: python benchmarks/store_growth.py [--jobs 1000] [--retention 10s] [--prune-every-s 1] [--json]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))
import load_driver as ld  # noqa: E402 - tests/ is on the path only now
from zenoh_helpers import running, running_router, write_zenoh_config  # noqa: E402

from placectl.clients import gateway as gw  # noqa: E402
from placectl.durations import parse_duration_s  # noqa: E402
from placectl.transport.config import connect_session  # noqa: E402

Report = tuple[str, dict]  # (event kind, its data) as the gateway stored it


@dataclass(frozen=True)
class JobShape:
    """What one job's learner stores after its claim: the reports in order, and the result's size."""

    reports: tuple[Report, ...]
    result_bytes: int

    def describe(self) -> str:
        ck = [d["state_bytes"] for k, d in self.reports if k == "checkpoint"]
        kinds = [k for k, _ in self.reports]
        return (
            f"{len(ck)} checkpoints of {np.mean(ck) / 1e3 if ck else 0:.1f} kB, {kinds.count('progress')} progress "
            f"events, a {self.result_bytes / 1e3:.1f} kB result"
        )


# The median job of `python benchmarks/soak.py --jobs 40 --local-repeats 0` on 2026-12-18 (budget 7: 1 + 3
# iterations x 2 rollouts; the shape that run printed): 4 checkpoints of 73.6 kB, 4 progress events, a 128.1 kB
# result. Used when no soak passes its own.
DEFAULT_SHAPE = JobShape(
    reports=tuple(
        report
        for i in range(4)
        for report in (
            ("checkpoint", {"iteration": i, "state_bytes": 73_600, "rollouts": 1 + 2 * i, "best_cost": 1.0}),
            ("progress", {"iteration": i, "rollouts": 1 + 2 * i, "best_cost": 1.0, "evaluator": "remote"}),
        )
    ),
    result_bytes=128_100,
)


def shape_of(record: ld.JobRecord) -> JobShape:
    """The reports a real job stored after its (last) claim, and its result document's size."""
    claimed = max(i for i, e in enumerate(record.events) if e.kind == "claimed")
    kept = ("checkpoint", "progress")
    reports = tuple((e.kind, dict(e.data)) for e in record.events[claimed + 1 :] if e.kind in kept)
    doc = json.dumps(record.doc).encode() if record.doc is not None else b""
    return JobShape(reports, len(doc))


def run_job(session, shape: JobShape, rng: np.random.Generator, index: int) -> None:
    """One job through the real gateway: submitted, claimed, its reports stored, finished."""
    job_id = gw.submit_job(session, ld.DEMO, client="growth", filename=ld.DEMO_NAME, options=ld.small_options(7)).job_id
    claimed = gw.claim_job(session, "growth-learner", lease_s=60)
    if claimed is None or claimed.job_id != job_id:
        raise RuntimeError(f"job {index}: claimed {claimed and claimed.job_id}, expected {job_id}")
    for kind, data in shape.reports:
        if kind == "checkpoint":
            progress = {k: v for k, v in data.items() if k not in ("iteration", "state_bytes")}
            state = rng.bytes(int(data["state_bytes"]))
            gw.save_checkpoint(session, job_id, "growth-learner", int(data["iteration"]), state, progress)
        else:
            gw.report_progress(session, job_id, "growth-learner", data)
    result = json.dumps({"pad": "x" * max(0, shape.result_bytes - 11)}).encode()
    gw.finish_job(session, job_id, "growth-learner", "not_placed", result, {"rollouts": 7})


def db_bytes(db: Path) -> int:
    """The database with its WAL and shared-memory files."""
    return sum(p.stat().st_size for p in (db, Path(f"{db}-wal"), Path(f"{db}-shm")) if p.exists())


def wal_bytes(db: Path) -> int:
    wal = Path(f"{db}-wal")
    return wal.stat().st_size if wal.exists() else 0


def time_store_ops(session, db: Path) -> dict:
    """Beside the running gateway: ``placectl backup``'s copy of ``db`` and a prune of every ended job (one
    transaction), timed; meanwhile a thread submits jobs through the gateway (writes that must wait for the
    prune's lock): the longest a submission waited."""
    from placectl.gateway.backup import backup_database
    from placectl.gateway.store import JobStore

    info = backup_database(db, db.with_name(f"{db.stem}-backup.sqlite3"))
    waits_s: list[float] = []
    stop = threading.Event()

    def submitter() -> None:
        while not stop.is_set():  # a client each: the per-client limit (20 queued) never refuses
            t0, client = time.monotonic(), f"growth-ops-{len(waits_s)}"
            gw.submit_job(session, ld.DEMO, client=client, filename=ld.DEMO_NAME, options=ld.small_options(7))
            waits_s.append(time.monotonic() - t0)

    thread = threading.Thread(target=submitter, daemon=True)
    thread.start()
    time.sleep(0.5)
    before = len(waits_s)
    t0 = time.monotonic()
    with JobStore(db) as store:
        removed = store.prune(0)
    prune_s = time.monotonic() - t0
    time.sleep(0.5)
    stop.set()
    thread.join(timeout=60)
    return {
        "backup_s": info.took_s,
        "backup_bytes": info.size_bytes,
        "backup_jobs": info.jobs,
        "prune_s": prune_s,
        "pruned_jobs": removed.jobs,
        "submit_s_before_prune_max": max(waits_s[:before], default=float("nan")),
        "submit_s_during_prune_max": max(waits_s[before:], default=float("nan")),
        "submissions": len(waits_s),
    }


def measure(
    config: Path,
    db: Path,
    jobs: int,
    shape: JobShape,
    every: int,
    retention: str | None,
    prune_every_s: float,
    time_ops: bool = False,
) -> dict:
    """One gateway, ``jobs`` jobs; the database's size every ``every`` jobs and the growth figures."""
    env = {} if retention is None else {"PLACE_GATEWAY_RETENTION": retention}
    env["PLACE_GATEWAY_PRUNE_EVERY_S"] = f"{prune_every_s:g}"
    with running_router(config) as endpoint:
        args = ["-m", "placectl.gateway.service", "--connect", endpoint, "--config", str(config), "--db", str(db)]
        with running(args, ld.GATEWAY_READY, env=env) as proc:
            session = connect_session([endpoint], config_path=config)
            try:
                ld.wait_until(lambda: gw.gateways_alive(session, timeout_s=1.0), "the gateway", 30)
                rng, sizes, t0 = np.random.default_rng(0), [(0, db_bytes(db))], time.monotonic()
                for i in range(jobs):
                    run_job(session, shape, rng, i)
                    if (i + 1) % every == 0 or i + 1 == jobs:
                        sizes.append((i + 1, db_bytes(db)))
                took_s, wal_end = time.monotonic() - t0, wal_bytes(db)
                kept = len(gw.list_jobs(session, limit=1000))
                ops = time_store_ops(session, db) if time_ops else None
            finally:
                session.close()
            pruned_lines = sum(1 for line in ld.stderr_text(proc).splitlines() if ": removed " in line)
    half = next(s for n, s in sizes if n >= jobs // 2)
    return {
        "retention": retention,
        "jobs": jobs,
        "took_s": took_s,
        "sizes": sizes,
        "end_bytes": sizes[-1][1],
        "per_1000_jobs_bytes": (sizes[-1][1] - sizes[0][1]) / jobs * 1000,
        "per_1000_jobs_second_half_bytes": (sizes[-1][1] - half) / (jobs - jobs // 2) * 1000,
        "wal_end_bytes": wal_end,
        "jobs_kept": kept,
        "prunes_logged": pruned_lines,
        "ops": ops,
    }


def run(jobs: int, retention: str, prune_every_s: float, shape: JobShape, every: int, say) -> dict:
    """Both runs (no retention, then ``retention``), printed side by side; the figures."""
    say(f"store growth: {jobs} jobs a run through a real gateway; each job: {shape.describe()}")
    with tempfile.TemporaryDirectory(prefix="store_growth_") as tmp_name:
        tmp = Path(tmp_name)
        config = write_zenoh_config(tmp / "zenoh.json5")
        runs = []
        for label, keep in (("off", None), ("on", retention)):
            with contextlib.redirect_stdout(sys.stderr):  # stop_process prints each process's stderr
                db = tmp / f"{label}.sqlite3"
                runs.append(measure(config, db, jobs, shape, every, keep, prune_every_s, time_ops=keep is None))
    off, on = runs
    title = f"retention {retention} (pruned every {prune_every_s:g} s)"
    say(f"{'database (file + WAL + shm)':38s} {'no retention':>14s} {title:>34s}")
    rows = [
        ("at the end [MB]", off["end_bytes"] / 1e6, on["end_bytes"] / 1e6, "{:14.1f}"),
        ("growth per 1000 jobs [MB]", off["per_1000_jobs_bytes"] / 1e6, on["per_1000_jobs_bytes"] / 1e6, "{:14.1f}"),
        (
            "growth per 1000 jobs, 2nd half [MB]",
            off["per_1000_jobs_second_half_bytes"] / 1e6,
            on["per_1000_jobs_second_half_bytes"] / 1e6,
            "{:14.1f}",
        ),
        ("of it the WAL [MB]", off["wal_end_bytes"] / 1e6, on["wal_end_bytes"] / 1e6, "{:14.1f}"),
        ("jobs kept at the end (listed, <= 1000)", off["jobs_kept"], on["jobs_kept"], "{:14d}"),
        ("jobs per second", jobs / off["took_s"], jobs / on["took_s"], "{:14.1f}"),
    ]
    for label, a, b, fmt in rows:
        say(f"{label:38s} {fmt.format(a)} {fmt.format(b):>34s}")
    ops = off["ops"]
    say(
        f"beside the gateway, on the {jobs}-job database: backup {ops['backup_bytes'] / 1e6:.1f} MB "
        f"({ops['backup_jobs']} jobs) in {ops['backup_s']:.2f} s; prune of {ops['pruned_jobs']} ended jobs in "
        f"{ops['prune_s']:.2f} s (one transaction); a submission waited at most "
        f"{ops['submit_s_during_prune_max']:.2f} s during it, {ops['submit_s_before_prune_max']:.2f} s before"
    )
    return {"shape": shape.describe(), "off": off, "on": on}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--jobs", type=int, default=1000, help="jobs a run (default 1000)")
    ap.add_argument("--retention", default="10s", help="the second run's PLACE_GATEWAY_RETENTION (default 10s)")
    ap.add_argument("--prune-every-s", type=float, default=1.0, help="PLACE_GATEWAY_PRUNE_EVERY_S (default 1)")
    ap.add_argument("--every", type=int, default=100, help="size sampled every this many jobs (default 100)")
    ap.add_argument("--json", action="store_true", help="JSON on stdout, the table on stderr")
    args = ap.parse_args(argv)
    parse_duration_s(args.retention, "--retention")
    if args.jobs < 2 or args.every < 1 or args.prune_every_s <= 0:
        ap.error("--jobs at least 2, --every at least 1, --prune-every-s > 0")
    out = sys.stderr if args.json else sys.stdout

    def say(line: str) -> None:
        print(line, file=out, flush=True)

    report = run(args.jobs, args.retention, args.prune_every_s, DEFAULT_SHAPE, args.every, say)
    if args.json:
        print(json.dumps(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
