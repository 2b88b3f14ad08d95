"""A load driver for the job system: a whole stack of real processes, concurrent clients, and the figures.

Shared by tests/test_load.py (50 jobs from 5 clients at once, asserted) and benchmarks/soak.py (the
same, longer, on demand; it imports this module by path as the benchmarks import zenoh_helpers).

- :func:`running_stack`: a place-router on a free port of 127.0.0.1 (multicast scouting off), a
  place-gateway on a fresh SQLite file, a place-encoder, W place-sim-workers and L place-learners, all
  ``python -m ...`` processes started as tests/zenoh_helpers.py does; stopped by PID in reverse order
  (learners first, the router last) in a ``finally``, on errors and Ctrl-C too; the exit codes are
  kept in ``stack.exit_codes``.
- :class:`Sampler`: a thread that reads VmRSS (/proc/<pid>/status) of every process, and the gateway's
  open file descriptors (/proc/<pid>/fd), every ``interval_s``.
- :func:`run_clients`: C threads, each with its own zenoh session and client id, start together (a
  barrier) and submit their jobs: all at once (``window`` None) or keeping at most ``window`` of their
  jobs queued or running (a closed loop, for long runs). Every acknowledged submission is recorded
  with the client's clock before and after.
- :func:`wait_terminal`, :func:`collect`: wait until every job ended; read back, per job, the gateway's
  listing, its ``show`` (claims), its events and its result.
- :func:`analyse`: lost and duplicated jobs, claim order (FIFO), the wait to the first claim against a
  bound derived from the queue, the learners' idle gaps while jobs were queued, determinism (the result
  documents of equal options), throughput and the latencies (submission -> claim, first progress,
  finish), every time taken from the gateway's events (one clock).

Only 127.0.0.1; every loop is bounded by a deadline.
"""

from __future__ import annotations

import bisect
import contextlib
import json
import math
import os
import signal
import subprocess
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from importlib.resources import files
from pathlib import Path

from zenoh_helpers import start_router, start_service, stderr_text, stop_process, wait_for_line, wait_until

from placectl.clients import gateway as gw
from placectl.schemas.jobs import JobOptions, JobState, ProgressEvent

DEMO_NAME = "demo_partial.csv"
DEMO = files("placectl").joinpath("examples", DEMO_NAME).read_bytes()
SWITCHES_OFF = {"smooth_s": None, "jig_frame": False, "known_target": False, "shaping": 0.0, "keep_going": True}
# A small job: the thesis optimiser, 1 + 3 iterations x 2 rollouts (the search keeps its best sample's result).
# Seed 7 places, the others do not: both outcomes are in every load.
SEEDS = (18, 40, 7, 3, 2)
BUDGET = 7
FINISHED = (JobState.PLACED, JobState.NOT_PLACED, JobState.FAILED, JobState.CANCELLED)
GATEWAY_READY = "place-gateway serving"
ENCODER_READY = "place-encoder serving"
WORKER_READY = "place-sim-worker serving"
LEARNER_READY = "claiming jobs"
SUBMIT_TIMEOUT_S = (
    30.0  # under load the gateway's queue may hold a submission a while: never time out an acknowledged one
)
CLK_TCK = os.sysconf("SC_CLK_TCK")


def small_options(seed: int, budget: int = BUDGET) -> JobOptions:
    return JobOptions(optimizer="thesis", budget=budget, seed=seed, **SWITCHES_OFF)


# ------------------------------------------------------------------------------------------ the stack


@dataclass
class Stack:
    endpoint: str
    config: Path
    db: Path
    learners: list[str]
    workers: list[str]
    poll_s: float
    procs: dict[str, subprocess.Popen] = field(default_factory=dict)  # name -> process, in start order
    exit_codes: dict[str, int] = field(default_factory=dict)  # filled in when the stack stops

    def pids(self) -> dict[str, int]:
        return {name: p.pid for name, p in self.procs.items() if p.poll() is None}

    def db_bytes(self) -> int:
        """The database with its WAL and shared-memory files."""
        return sum(p.stat().st_size for p in (self.db, Path(f"{self.db}-wal"), Path(f"{self.db}-shm")) if p.exists())


@contextlib.contextmanager
def running_stack(
    config: Path,
    db: Path,
    *,
    learners: int,
    workers: int,
    poll_s: float = 0.2,
    lease_s: float | None = None,
    max_jobs_per_client: int | None = None,
    learner_prefix: str = "ld-l",
    worker_prefix: str = "ld-w",
) -> Iterator[Stack]:
    """Router, gateway, encoder, ``workers`` sim workers, ``learners`` learners (started together, each
    waited for by its ready line); all stopped by PID, last started first, whatever happens."""
    router, endpoint = start_router(config)
    stack = Stack(
        endpoint,
        config,
        db,
        [f"{learner_prefix}{i}" for i in range(1, learners + 1)],
        [f"{worker_prefix}{i}" for i in range(1, workers + 1)],
        poll_s,
    )
    stack.procs["router"] = router
    common = ["--connect", endpoint, "--config", str(config)]
    gateway = ["-m", "placectl.gateway.service", *common, "--db", str(db)]
    gateway += [] if lease_s is None else ["--lease-s", f"{lease_s:g}"]
    gateway += [] if max_jobs_per_client is None else ["--max-jobs-per-client", str(max_jobs_per_client)]
    specs = {
        "gateway": (gateway, GATEWAY_READY),
        "encoder": (["-m", "placectl.encoder.service", *common], ENCODER_READY),
    }
    for w in stack.workers:
        specs[w] = (["-m", "placectl.sim_worker.service", *common, "--worker-id", w], WORKER_READY)
    for learner in stack.learners:
        args = ["-m", "placectl.learner.service", *common, "--learner-id", learner, "--poll-s", f"{poll_s:g}"]
        specs[learner] = (args + ([] if lease_s is None else ["--lease-s", f"{lease_s:g}"]), LEARNER_READY)
    try:
        for name, (args, _) in specs.items():
            stack.procs[name] = start_service(args)
        for name, (_, ready) in specs.items():
            wait_for_line(stack.procs[name], ready, timeout_s=60.0)
        yield stack
    finally:
        for name, proc in reversed(list(stack.procs.items())):
            if proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(proc.pid, signal.SIGCONT)
                stack.exit_codes[name] = stop_process(proc)
            else:
                print(f"--- stderr of {name} {proc.args} (exit {proc.returncode}):\n{stderr_text(proc)}")
                stack.exit_codes[name] = int(proc.returncode)


def wait_ready(session, stack: Stack, timeout_s: float = 60.0) -> None:
    """The gateway, the encoder, every worker and every learner announced by their liveliness tokens."""
    from placectl.clients.encoder import encoders_alive
    from placectl.clients.workers import live_workers
    from placectl.schemas.keys import tokens_selector

    def learners_up() -> int:
        return len([r for r in session.liveliness().get(tokens_selector("learner"), timeout=1.0) if r.ok is not None])

    wait_until(
        lambda: gw.gateways_alive(session, timeout_s=1.0) and encoders_alive(session, timeout_s=1.0),
        "gateway and encoder",
        timeout_s,
    )
    wait_until(
        lambda: live_workers(session, timeout_s=1.0) == sorted(stack.workers), f"the workers {stack.workers}", timeout_s
    )
    wait_until(lambda: learners_up() == len(stack.learners), f"the learners {stack.learners}", timeout_s)


def served(session, worker_ids: list[str]) -> dict[str, int]:
    """Requests each worker answered with results so far."""
    from placectl.clients.workers import worker_info

    return {w: worker_info(session, w, timeout_s=5.0).served for w in worker_ids}


# ------------------------------------------------------------------------------------------ /proc


def rss_kb(pid: int) -> int | None:
    """VmRSS of a process [kB]; None once it is gone."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except (OSError, ValueError, IndexError):
        return None
    return None


def open_fds(pid: int) -> int | None:
    try:
        return len(os.listdir(f"/proc/{pid}/fd"))
    except OSError:
        return None


def cpu_s(pid: int) -> float | None:
    """utime + stime of a process, all its threads [s] (10 ms ticks)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / CLK_TCK
    except (OSError, IndexError, ValueError):
        return None


class Sampler:
    """Every ``interval_s``, on its own thread: VmRSS [kB] of each process and the gateway's open fds."""

    def __init__(self, pids: dict[str, int], interval_s: float = 0.5, fd_of: str = "gateway") -> None:
        self.pids, self.interval_s, self.fd_of = dict(pids), interval_s, fd_of
        self.samples: list[tuple[float, dict[str, int | None], int | None]] = []  # (unix time, name -> rss kB, fds)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="rss-sampler", daemon=True)

    def sample(self) -> dict[str, int | None]:
        rss = {name: rss_kb(pid) for name, pid in self.pids.items()}
        fds = open_fds(self.pids[self.fd_of]) if self.fd_of in self.pids else None
        self.samples.append((time.time(), rss, fds))
        return rss

    def _loop(self) -> None:
        while not self._stop.wait(self.interval_s):
            self.sample()

    def __enter__(self) -> Sampler:
        self.sample()
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=10)
        self.sample()

    def series(self, name: str) -> list[int]:
        return [rss[name] for _, rss, _ in self.samples if rss.get(name) is not None]

    def fds(self) -> list[int]:
        return [f for _, _, f in self.samples if f is not None]

    def figures(self) -> dict[str, dict[str, float]]:
        """Per process: RSS start / peak / end [MB] and the samples taken."""
        out = {}
        for name in self.pids:
            s = self.series(name)
            if s:
                out[name] = {
                    "start_mb": s[0] / 1024,
                    "peak_mb": max(s) / 1024,
                    "end_mb": s[-1] / 1024,
                    "samples": len(s),
                }
        return out


# ------------------------------------------------------------------------------------------ clients


@dataclass(frozen=True)
class Submission:
    client: str
    index: int  # the client's n-th job
    options: JobOptions
    key: str | None
    job_id: str
    created: bool
    sent_at: float  # the client's time.time() before and after the acknowledged submit
    acked_at: float


Plan = Callable[[int, int], tuple[JobOptions, str | None]]  # (client number, job number) -> (options, key)


def mixed_plan(client: int, index: int) -> tuple[JobOptions, str | None]:
    """Seeds in turn across clients (every seed comes from every client); every other job keyed."""
    seed = SEEDS[(client + index) % len(SEEDS)]
    return small_options(seed), (f"load-{index}" if index % 2 == 0 else None)


@dataclass
class ClientRun:
    submissions: list[Submission] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)  # one line per failed submission (never retried blindly)
    lock: threading.Lock = field(default_factory=threading.Lock)


def _client_loop(
    run: ClientRun,
    endpoint: str,
    config: Path,
    client: str,
    number: int,
    quota: int,
    plan: Plan,
    window: int | None,
    deadline: float,
    barrier: threading.Barrier,
    poll_s: float,
) -> None:
    from placectl.transport.config import connect_session

    session = connect_session([endpoint], config_path=config)
    try:
        barrier.wait(timeout=60)
        mine: list[str] = []
        index = 0
        while index < quota and time.monotonic() < deadline:
            if window is not None and mine:
                active = sum(
                    len(gw.list_jobs(session, state=s, client=client, limit=1000))
                    for s in (JobState.QUEUED, JobState.RUNNING)
                )
                if active >= window:
                    time.sleep(poll_s)
                    continue
            options, key = plan(number, index)
            sent = time.time()
            try:
                reply = gw.submit_job(
                    session,
                    DEMO,
                    client=client,
                    filename=DEMO_NAME,
                    options=options,
                    key=key,
                    timeout_s=SUBMIT_TIMEOUT_S,
                )
            except Exception as err:  # noqa: BLE001 - counted; an unkeyed retry could duplicate the job
                with run.lock:
                    run.errors.append(f"{client} job {index}: {type(err).__name__}: {err}")
                index += 1
                continue
            sub = Submission(client, index, options, key, reply.job_id, reply.created, sent, time.time())
            mine.append(reply.job_id)
            with run.lock:
                run.submissions.append(sub)
            index += 1
    finally:
        session.close()


def run_clients(
    endpoint: str,
    config: Path,
    clients: list[str],
    quota: int | list[int],
    plan: Plan = mixed_plan,
    *,
    window: int | None = None,
    duration_s: float = 3600.0,
    poll_s: float = 0.5,
) -> ClientRun:
    """Each client (a thread with its own session) submits ``quota`` jobs (or its own of a list): all at once
    (``window`` None) or keeping at most ``window`` queued or running; they start together. Returns when every
    thread is done submitting (not when the jobs are done) or ``duration_s`` passed."""
    quotas = quota if isinstance(quota, list) else [quota] * len(clients)
    run = ClientRun()
    barrier = threading.Barrier(len(clients))
    deadline = time.monotonic() + duration_s
    threads = [
        threading.Thread(
            target=_client_loop,
            name=f"client-{c}",
            daemon=True,
            args=(run, endpoint, config, c, n, quotas[n], plan, window, deadline, barrier, poll_s),
        )
        for n, c in enumerate(clients)
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=duration_s + 120)
    alive = [t.name for t in threads if t.is_alive()]
    if alive:
        run.errors.append(f"client threads still running after the deadline: {alive}")
    return run


def resubmit_keyed(session, submissions: list[Submission]) -> list[tuple[Submission, str, bool]]:
    """Submit every keyed job again (same client, key, options): (original, job id answered, created)."""
    out = []
    for sub in submissions:
        if sub.key is not None:
            reply = gw.submit_job(
                session,
                DEMO,
                client=sub.client,
                filename=DEMO_NAME,
                options=sub.options,
                key=sub.key,
                timeout_s=SUBMIT_TIMEOUT_S,
            )
            out.append((sub, reply.job_id, reply.created))
    return out


def listing(session, clients: list[str]) -> dict[str, list]:
    """The gateway's list of each client's jobs (every state, newest first)."""
    return {c: gw.list_jobs(session, client=c, limit=1000) for c in clients}


def wait_terminal(
    session, clients: list[str], expected: int, timeout_s: float, every_s: float = 0.5
) -> dict[str, list]:
    """Poll the listing until the clients have ``expected`` jobs in all and every one has ended; the listing."""
    deadline = time.monotonic() + timeout_s
    while True:
        jobs = listing(session, clients)
        flat = [j for js in jobs.values() for j in js]
        if len(flat) >= expected and all(j.state in FINISHED for j in flat):
            return jobs
        if time.monotonic() >= deadline:
            states: dict[str, int] = {}
            for j in flat:
                states[j.state.value] = states.get(j.state.value, 0) + 1
            raise TimeoutError(
                f"{len(flat)} jobs listed ({states}), {expected} expected all ended, within {timeout_s} s"
            )
        time.sleep(every_s)


# ------------------------------------------------------------------------------------------ records


@dataclass
class JobRecord:
    job_id: str
    client: str
    state: JobState
    queue_rank: int  # place in the gateway's queue order (0 = first submitted)
    options_json: str
    claims: int  # the gateway's count (show)
    events: list[ProgressEvent]
    doc: dict | None  # the result document, None if there is none

    def at(self, kind: str) -> list[float]:
        return [e.at for e in self.events if e.kind == kind]

    @property
    def submitted_at(self) -> float:
        return self.at("submitted")[0]

    @property
    def claimed_at(self) -> float | None:
        c = self.at("claimed")
        return c[0] if c else None

    @property
    def first_progress_at(self) -> float | None:
        p = self.at("progress")
        return p[0] if p else None

    @property
    def finished_at(self) -> float | None:
        f = self.at("finished")
        return f[-1] if f else None

    @property
    def holder(self) -> str | None:
        claimed = [e.data.get("learner_id") for e in self.events if e.kind == "claimed"]
        return claimed[-1] if claimed else None


def collect(session, jobs_by_client: dict[str, list]) -> list[JobRecord]:
    """Every listed job's show, events and result, in queue order (by the gateway's created_at)."""
    flat = sorted((j for js in jobs_by_client.values() for j in js), key=lambda j: (j.created_at, j.job_id))
    records = []
    for rank, summary in enumerate(flat):
        show = gw.show_job(session, summary.job_id, timeout_s=30.0)
        events, seq = [], 0
        for _ in range(100):  # bounded: 1000 events a reply
            reply = gw.job_events(session, summary.job_id, from_seq=seq, timeout_s=30.0)
            events += reply.events
            seq = reply.next_seq
            if not reply.events or seq <= events[-1].seq + 1:
                break
        doc = None
        if summary.state in (JobState.PLACED, JobState.NOT_PLACED):
            result = gw.job_result(session, summary.job_id, timeout_s=30.0)
            doc = json.loads(result.result) if result.result else None
        records.append(
            JobRecord(
                summary.job_id,
                summary.client,
                summary.state,
                rank,
                show.options.model_dump_json(),
                show.claims,
                events,
                doc,
            )
        )
    return records


# ------------------------------------------------------------------------------------------ analysis


def percentile(values: list[float], q: float) -> float:
    """Linear-interpolated percentile (numpy's default), nan for no values."""
    if not values:
        return math.nan
    v = sorted(values)
    pos = (len(v) - 1) * q / 100.0
    lo, hi = math.floor(pos), math.ceil(pos)
    return v[lo] + (v[hi] - v[lo]) * (pos - lo)


def stats(values: list[float]) -> dict[str, float]:
    return {
        "n": len(values),
        "p50": percentile(values, 50),
        "p95": percentile(values, 95),
        "max": max(values) if values else math.nan,
        "min": min(values) if values else math.nan,
    }


def differing(a: object, b: object, path: str = "") -> list[str]:
    """The paths where two JSON documents differ (at most 5)."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = [f"{path}.{k}" for k in sorted(set(a) ^ set(b))]
        for k in sorted(set(a) & set(b)):
            out += differing(a[k], b[k], f"{path}.{k}")
        return out[:5]
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in differing(x, y, f"{path}[{i}]")][:5]
    return [] if a == b else [f"{path}: {str(a)[:60]} != {str(b)[:60]}"]


PROVENANCE = ("learner_id", "claims", "resumed_from")  # who ran a job and how often: not its result


def comparable(doc: dict) -> dict:
    """A result document without what names the job and who ran it (the job id; the summary's learner,
    claims and checkpoint resumed from): what must be equal for equal inputs and seed."""
    out = {k: v for k, v in doc.items() if k != "job_id"}
    if isinstance(out.get("summary"), dict):
        out["summary"] = {k: v for k, v in out["summary"].items() if k not in PROVENANCE}
    return out


@dataclass
class Analysis:
    figures: dict  # JSON-able: counts, rates, latencies, fairness
    problems: list[str]  # every violated invariant, one line each (empty: all held)


def analyse(
    records: list[JobRecord], submissions: list[Submission], learners: int, poll_s: float, idle_allowance_s: float = 5.0
) -> Analysis:
    """The invariants and the figures of a finished load (see the module docstring)."""
    problems: list[str] = []
    by_id = {r.job_id: r for r in records}
    acked = {s.job_id for s in submissions}
    created = [s for s in submissions if s.created]
    lost = sorted(acked - set(by_id))
    unacked = sorted(
        set(by_id) - acked
    )  # listed but never acknowledged to a client: a timed-out submit, or a duplicate
    if lost:
        problems.append(f"{len(lost)} acknowledged jobs not listed by the gateway: {lost[:5]}")
    if unacked:
        problems.append(f"{len(unacked)} listed jobs no client was told about: {unacked[:5]}")
    if len(created) != len({s.job_id for s in created}):
        problems.append("a job id was answered as created twice")
    # each job: claimed once, never requeued, finished once (one finish event, claims 1 in it and in show)
    duplicated = []
    for r in records:
        kinds = [e.kind for e in r.events]
        fin = [e.data for e in r.events if e.kind == "finished"]
        if (
            kinds.count("claimed") != 1
            or "requeued" in kinds
            or len(fin) != 1
            or r.claims != 1
            or fin[0].get("claims") not in (None, 1)
            or fin[0].get("learner_id") != r.holder
        ):
            duplicated.append(r.job_id)
            problems.append(
                f"job {r.job_id}: claimed {kinds.count('claimed')}x (show {r.claims}), requeued "
                f"{kinds.count('requeued')}x, finished {len(fin)}x"
            )
        if [e.seq for e in r.events] != list(range(len(r.events))):
            problems.append(f"job {r.job_id}: event numbers not contiguous")
        if r.state is not JobState.PLACED and r.state is not JobState.NOT_PLACED:
            err = fin[0].get("error") if fin else None
            problems.append(f"job {r.job_id} ended {r.state.value}: {err}")
    # determinism: equal options (same demonstration) -> the same result document
    groups: dict[str, list[JobRecord]] = {}
    for r in records:
        if r.doc is not None:
            groups.setdefault(r.options_json, []).append(r)
    mismatched = 0
    for opts, rs in groups.items():
        ref = comparable(rs[0].doc)
        for r in rs[1:]:
            doc = comparable(r.doc)
            if doc != ref:
                mismatched += 1
                problems.append(
                    f"job {r.job_id}'s result differs from job {rs[0].job_id}'s (same options, seed "
                    f"{json.loads(opts)['seed']}) in {differing(ref, doc)}"
                )
    # claim order: the gateway hands out the oldest queued job, so claims follow the queue
    ended = [r for r in records if r.claimed_at is not None and r.finished_at is not None]
    order_violations = sum(1 for a, b in zip(ended, ended[1:]) if b.claimed_at < a.claimed_at)
    # a later-submitted job that finished before an earlier one was even claimed (scan from the back)
    overtaken, later_finishes = {}, []
    for r in reversed(ended):
        n = bisect.bisect_left(later_finishes, r.claimed_at)
        if n:
            overtaken[r.job_id] = n
        bisect.insort(later_finishes, r.finished_at)
    if order_violations:
        problems.append(f"{order_violations} jobs were claimed before a job submitted earlier (not FIFO)")
    if overtaken:
        problems.append(f"jobs waited while later ones finished: {dict(list(overtaken.items())[:5])}")
    # the wait for a learner against the queue: with L learners, each busy while jobs wait, a job with
    # `ahead` unfinished jobs before it in the queue waits at most (ahead / L + 1) x (the longest run + slack)
    runs = [r.finished_at - r.claimed_at for r in ended]
    longest = max(runs) if runs else 0.0
    slack = poll_s + idle_allowance_s
    wait_over, earlier_finishes = [], []
    for r in ended:
        ahead = len(earlier_finishes) - bisect.bisect_right(earlier_finishes, r.submitted_at)
        bound = (ahead / learners + 1) * (longest + slack)
        if r.claimed_at - r.submitted_at > bound:
            wait_over.append((r.job_id, round(r.claimed_at - r.submitted_at, 2), round(bound, 2)))
        bisect.insort(earlier_finishes, r.finished_at)
    if wait_over:
        problems.append(f"{len(wait_over)} jobs waited longer than the queue explains: {wait_over[:5]}")
    # learners idle while jobs were queued: from a learner's finish to its next claim, when some job was
    # waiting then (submitted before, claimed after: more submissions than claims up to that moment)
    submitted_sorted, claimed_sorted = sorted(r.submitted_at for r in ended), sorted(r.claimed_at for r in ended)
    idle_gaps = []
    per_learner: dict[str, list[JobRecord]] = {}
    for r in ended:
        per_learner.setdefault(r.holder or "?", []).append(r)
    for rs in per_learner.values():
        rs.sort(key=lambda r: r.claimed_at)
        for a, b in zip(rs, rs[1:]):
            t = a.finished_at
            if bisect.bisect_left(submitted_sorted, t) > bisect.bisect_right(claimed_sorted, t):
                idle_gaps.append(b.claimed_at - t)
    if idle_gaps and max(idle_gaps) > slack:
        problems.append(f"a learner stayed idle {max(idle_gaps):.2f} s while jobs were queued (allowed {slack:.2f} s)")
    # figures (the gateway's clock for all of them)
    to_claim = [r.claimed_at - r.submitted_at for r in ended]
    to_progress = [r.first_progress_at - r.submitted_at for r in ended if r.first_progress_at is not None]
    to_finish = [r.finished_at - r.submitted_at for r in ended]
    span = (max(r.finished_at for r in ended) - min(r.submitted_at for r in ended)) if ended else math.nan
    per_client: dict[str, dict] = {}
    for r in ended:
        c = per_client.setdefault(r.client, {"jobs": 0, "wait_s": []})
        c["jobs"] += 1
        c["wait_s"].append(r.claimed_at - r.submitted_at)
    queue_clients = [r.client for r in records]
    figures = {
        "jobs": len(records),
        "client_switches_in_queue": sum(1 for a, b in zip(queue_clients, queue_clients[1:]) if a != b),
        "acknowledged": len(acked),
        "ended": len(ended),
        "states": {
            s.value: sum(1 for r in records if r.state is s) for s in JobState if any(r.state is s for r in records)
        },
        "lost": len(lost),
        "unacknowledged": len(unacked),
        "duplicated": len(duplicated),
        "result_mismatches": mismatched,
        "option_groups": {opts: len(rs) for opts, rs in groups.items()},
        "span_s": span,
        "jobs_per_min": len(ended) / span * 60 if span and span > 0 else math.nan,
        "submit_to_claim_s": stats(to_claim),
        "submit_to_first_progress_s": stats(to_progress),
        "submit_to_finish_s": stats(to_finish),
        "run_s": stats(runs),
        "fifo_violations": order_violations,
        "overtaken": len(overtaken),
        "wait_over_bound": len(wait_over),
        "learner_idle_gap_s": stats(idle_gaps),
        "jobs_per_learner": {k: len(v) for k, v in sorted(per_learner.items())},
        "per_client_wait_s": {
            c: {"jobs": v["jobs"], "mean": sum(v["wait_s"]) / len(v["wait_s"])} for c, v in sorted(per_client.items())
        },
    }
    return Analysis(figures, problems)


def fmt_stats(s: dict[str, float]) -> str:
    return f"p50 {s['p50']:.2f} s, p95 {s['p95']:.2f} s, max {s['max']:.2f} s (n {s['n']})"


def local_outcomes(options: list[JobOptions]) -> dict[str, tuple[object, float]]:
    """``run_job`` of each options in this process, one after the other: options json -> (outcome, seconds)."""
    from placectl.search.job import run_job, spec_from_options

    out = {}
    for opts in options:
        t = time.perf_counter()
        outcome = run_job(DEMO, spec_from_options(opts), source=DEMO_NAME)
        out[opts.model_dump_json()] = (outcome, time.perf_counter() - t)
    return out


def differs_from_local(doc: dict, outcome) -> list[str]:
    """Where a stored result document differs from ``run_job``'s outcome (as test_job_faults.assert_same_as_local
    checks it): empty when it is the same, bit for bit."""
    from placectl.schemas.convert_dmp import sequence_to_model
    from placectl.search.job import progress_dict

    r, summary = outcome.result, doc["summary"]
    out = []
    if (summary["best_cost"], summary["rollouts"], summary["iterations"]) != (r.best_cost, r.rollouts, r.iterations):
        out.append(
            f"summary {summary['best_cost'], summary['rollouts'], summary['iterations']} != "
            f"{r.best_cost, r.rollouts, r.iterations}"
        )
    if summary["placed"] != outcome.learned_rollout.placed:
        out.append("placed")
    if doc["best_theta"] != [float(v) for v in r.best_theta]:
        out.append("best_theta")
    if doc["learned"] != json.loads(sequence_to_model(outcome.learned).model_dump_json()):
        out.append("learned")
    if doc["history"] != json.loads(json.dumps([progress_dict(p) for p in r.history])):
        out.append("history")
    return out
