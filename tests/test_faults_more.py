"""More faults under a running job (issue 7): the learner SIGKILLed, a worker's late answers counted by
the dispatcher, and the router itself SIGKILLed and restarted on the same port. Real processes.

What tests/test_job_faults.py already covers is not repeated: a sim worker SIGKILLed mid-job, a sim
worker SIGSTOPped and SIGCONTed (the late answer seen in the workers' served counts), the gateway
SIGKILLed and restarted, each compared with ``run_job`` (``assert_same_as_local``).

Here, on one router (replaceable: it is killed), gateway, encoder and two sim workers for the module;
each test starts its own learners. Every job is compared bit for bit with ``run_job`` of its options:

1. the learner holding a job is SIGKILLed mid-iteration (right after its progress report of iteration
   2); a second learner, already running, claims the job once the dead one's 3 s lease expired and
   resumes it from the checkpoint of iteration 2 (not from 0): claims 2, resumed_from 2, its progress
   reports 3 .. n; the result is run_job's;
2. a worker SIGSTOPped at a checkpoint and SIGCONTed once the next iteration was done without it: the
   learner's own Dispatcher counters (printed by tests/netns.py's learner wrapper) show the one
   timeout, the one re-dispatch and the late answer dropped as a duplicate, nothing counted twice;
3. the router SIGKILLed while a worker simulates a rollout of the job, and started again on the same
   port at once: every service (gateway, encoder, both workers, the learner; same processes, never
   restarted) reconnects by itself (zenoh's client mode re-opens the session with placectl's retry
   settings and re-declares the session's queryables, subscribers and liveliness tokens), the rollouts
   in flight are re-sent, the learner keeps its lease (10 s, longer than the outage) and the job ends
   with run_job's result, with one claim and contiguous progress. A fresh job after the restart (it
   needs the encoder again) also gives run_job's result. The figures are printed: router killed ->
   listening again, -> every token seen again, and the job's wall time against the same job without
   the fault;
4. the router down for longer than the learner's lease: the gateway, still running, requeues nothing
   while it has no router (nobody could renew) and extends the running leases once one is back
   (router_contact.py): the learner keeps its job throughout, claimed once: the same result.

Measured on this 2-core machine (shared with other test runs; printed with ``pytest -s``): the router
SIGKILLed, its successor bound the same port at the first attempt every time, and every service's
token was seen again 0.32-0.72 s after the kill (0.2-0.7 s after the new router started: zenoh's
client reconnect with placectl's 0.1-0.5 s retry period); the 10-iteration job took 1.7-2.9 s against
1.3-2.1 s without the fault (+0.2-0.7 s), 2-4 rollouts re-sent. Router down 4.5 s: every token back
0.2-0.7 s after it was started again; the job 6.1-7.7 s. The learner SIGKILLed: the job claimed again
2.4-2.7 s after the kill (lease 3 s, renewed every 1 s). The file: 45-55 s.

5. the gateway stores a progress report but its answer is lost with the router (the router SIGKILLed
   between the gateway's commit and its answer): the learner's retry must not store it a second time.
"""

from __future__ import annotations

import contextlib
import os
import queue
import signal
import subprocess
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest
import zenoh
from netns import dispatch_stats, learner_command
from test_job_faults import (
    FINISHED,
    LEASE_S,
    LONGER,
    OPTIONS,
    Stack,
    assert_contiguous,
    assert_one_claim,
    assert_same_as_local,
    local_outcome,
    processes,
    progress_of,
    signal_at,
    submit,
    wait_finished,
    wait_iteration,
    wait_until,
)
from zenoh_helpers import ROUTER_READY, free_tcp_port, start_service, stderr_text, stop_process, wait_for_line

from placectl.clients import gateway as gw
from placectl.schemas.jobs import JobState, ProgressEvent
from placectl.transport.config import connect_session

WORKERS = ["mw-1", "mw-2"]
ROUTER_LEASE_S = 10.0  # the learner's lease in the router test: longer than the outage, so it keeps the job
REBIND_TIMEOUT_S = 20.0
BACK_TIMEOUT_S = 20.0


def start_router_on(endpoint: str, config: Path, timeout_s: float = REBIND_TIMEOUT_S) -> tuple[subprocess.Popen, int]:
    """A place-router listening on ``endpoint`` (the same port as before): started again until it binds
    (a port of a killed process can be busy a moment). The process and the number of failed binds."""
    deadline = time.monotonic() + timeout_s
    failed = 0
    while True:
        proc = start_service(["-m", "placectl.router", "--listen", endpoint, "--config", str(config)])
        try:
            wait_for_line(proc, f"{ROUTER_READY} {endpoint}")
            return proc, failed
        except RuntimeError as err:  # exited before listening
            stop_process(proc)
            if "Address already in use" not in str(err) or time.monotonic() > deadline:
                raise
            failed += 1
            time.sleep(0.05)
        except BaseException:
            stop_process(proc)
            raise


@dataclass
class Tokens:
    """Every liveliness token change the observer saw: (monotonic time, key, put)."""

    seen: list[tuple[float, str, bool]] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def on_sample(self, sample: zenoh.Sample) -> None:
        with self.lock:
            self.seen.append((time.monotonic(), str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT))

    def since(self, t: float) -> list[tuple[float, str, bool]]:
        with self.lock:
            return [s for s in self.seen if s[0] >= t]

    def back(self, t: float, expected: list[str]) -> dict[str, float] | None:
        """For each expected key prefix, when its token was put again after ``t`` (None until all are)."""
        puts = [(when, key) for when, key, put in self.since(t) if put]
        found = {}
        for prefix in expected:
            first = next((when for when, key in puts if key.startswith(prefix)), None)
            if first is None:
                return None
            found[prefix] = first
        return found


@dataclass
class RouterStack(Stack):
    """test_job_faults' Stack, whose router this module owns (killed and restarted)."""

    router: subprocess.Popen | None = None
    workers: dict[str, subprocess.Popen] = field(default_factory=dict)

    def kill_router(self) -> float:
        """SIGKILL the router; when (monotonic)."""
        t = time.monotonic()
        os.kill(self.router.pid, signal.SIGKILL)
        assert self.router.wait(10) == -signal.SIGKILL
        print(f"--- stderr of the killed router:\n{stderr_text(self.router)}")
        return t

    def restart_router(self) -> int:
        self.router, failed = start_router_on(self.endpoint, self.config)
        return failed

    def stats_learner(self, learner_id: str, *extra: str) -> tuple[list[str], str]:
        """A place-learner printing its Dispatcher's counters after every generation (tests/netns.py)."""
        args, ready = self.learner(learner_id)
        return learner_command([*args[2:], *extra]), ready  # args[:2] is "-m placectl.learner.service"


@pytest.fixture(scope="module")
def stack(zenoh_config_file: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[RouterStack]:
    """Router (on a port of its own, restartable), gateway, encoder and the two sim workers."""
    db = tmp_path_factory.mktemp("faults-more") / "jobs.sqlite3"
    router, _ = start_router_on(f"tcp/127.0.0.1:{free_tcp_port()}", zenoh_config_file)
    s = RouterStack(router.args[router.args.index("--listen") + 1], zenoh_config_file, db, router=router)
    try:
        encoder = (["-m", "placectl.encoder.service", *s.common()], "place-encoder serving")
        with processes(s.gateway_spec(), encoder, *(s.worker(w) for w in WORKERS)) as (gateway, _, *workers):
            s.gateway, s.workers = gateway, dict(zip(WORKERS, workers))
            yield s
    finally:
        assert stop_process(s.router) == 0, "the (restarted) router did not exit 0 on SIGTERM"


@pytest.fixture(scope="module")
def observer(stack: RouterStack) -> Iterator[tuple[zenoh.Session, Tokens]]:
    """The test's session (a client of the router like the services) and the token changes it sees."""
    from placectl.clients.encoder import encoders_alive
    from placectl.clients.workers import live_workers

    session = connect_session([stack.endpoint], config_path=stack.config)
    tokens = Tokens()
    subscriber = session.liveliness().declare_subscriber("place/alive/**", tokens.on_sample, history=True)
    try:
        wait_until(
            lambda: gw.gateways_alive(session, timeout_s=1.0) and encoders_alive(session, timeout_s=1.0),
            "gateway and encoder up",
        )
        wait_until(lambda: live_workers(session, timeout_s=1.0) == WORKERS, f"the workers {WORKERS} up")
        yield session, tokens
    finally:
        subscriber.undeclare()
        session.close()


@pytest.fixture(scope="module")
def local():
    return local_outcome(OPTIONS)


@pytest.fixture(scope="module")
def local_longer():
    return local_outcome(LONGER)


def wait_learners(session: zenoh.Session, learner_ids: list[str]) -> None:
    from placectl.schemas.keys import tokens_selector

    def up() -> bool:
        replies = session.liveliness().get(tokens_selector("learner"), timeout=1.0)
        return sorted(str(r.ok.key_expr).rsplit("/", 1)[-1] for r in replies if r.ok is not None) == sorted(learner_ids)

    wait_until(up, f"the learners {learner_ids} up")


def job_wall_s(events: list[ProgressEvent]) -> float:
    """Submitted -> finished on the gateway's clock."""
    return next(e.at for e in events if e.kind == "finished") - events[0].at


def catch_any_busy(session: zenoh.Session, worker_ids: list[str], timeout_s: float = 15.0) -> str:
    """Poll the workers until one is simulating; its id."""
    from placectl.clients.workers import worker_info

    return wait_until(
        lambda: next((w for w in worker_ids if worker_info(session, w).busy), None),
        f"one of {worker_ids} seen simulating",
        timeout_s,
        every_s=0.002,
    )


def stats_since(lines: list[dict], job_id: str) -> dict:
    """The Dispatcher's counters over one job (its last line minus the last line before the job)."""
    mine = [i for i, s in enumerate(lines) if s["job_id"] == job_id]
    end = lines[mine[-1]]
    before = lines[mine[0] - 1] if mine[0] > 0 else {}
    delta = {k: v - before.get(k, 0) for k, v in end.items() if isinstance(v, int) and k != "iteration"}
    by_before = before.get("by_worker", {})
    delta["by_worker"] = {w: n - by_before.get(w, 0) for w, n in end["by_worker"].items() if n - by_before.get(w, 0)}
    return delta


# ---------------------------------------------------------------- 1. the learner SIGKILLed mid-job


@pytest.mark.zenoh
def test_a_learner_sigkilled_mid_job_its_job_is_resumed_from_the_checkpoint_by_the_other_learner(
    stack: RouterStack, observer: tuple[zenoh.Session, Tokens], local
) -> None:
    """Both learners run before the job is submitted; whichever claims it is SIGKILLed on its progress
    event of iteration 2, while it simulates iteration 3 (its rollouts in flight). The other one claims
    the job when the dead one's lease (3 s) expired and goes on after iteration 2."""
    session, _ = observer
    killed_at = 2
    ids = ["ml-a", "ml-b"]
    with processes(stack.learner(ids[0]), stack.learner(ids[1])) as procs:
        pid_of = dict(zip(ids, (p.pid for p in procs)))
        wait_learners(session, ids)
        job_id = submit(session, OPTIONS, "t-learner-kill")
        killed: list[tuple[str, float]] = []

        def on_event(event: ProgressEvent) -> None:
            if event.kind == "progress" and event.data.get("iteration") == killed_at and not killed:
                os.kill(pid_of[event.data["learner_id"]], signal.SIGKILL)  # one syscall on zenoh's thread
                killed.append((event.data["learner_id"], time.monotonic()))

        subscriber = gw.subscribe_progress(session, job_id, on_event)
        try:
            wait_until(lambda: killed, f"the progress event of iteration {killed_at}", 30)
        finally:
            subscriber.undeclare()
        dead, t_kill = killed[0]
        (survivor,) = [i for i in ids if i != dead]
        assert procs[ids.index(dead)].wait(10) == -signal.SIGKILL
        assert wait_finished(session, job_id, timeout_s=60) in (JobState.PLACED, JobState.NOT_PLACED)
        t_end = time.monotonic()
        log = stderr_text(procs[ids.index(survivor)])
    events = gw.job_events(session, job_id).events
    claims = [e for e in events if e.kind == "claimed"]
    second_claim_s = claims[-1].at - (
        next(e.at for e in events if e.kind == "progress" and e.data["iteration"] == killed_at)
    )
    print(
        f"{dead} SIGKILLed at its progress of iteration {killed_at}; {survivor} claimed the job {second_claim_s:.2f} "
        "s later "
        f"(lease {LEASE_S:g} s); job done {t_end - t_kill:.2f} s after the kill"
    )
    doc = assert_same_as_local(session, job_id, local)
    summary, n = doc["summary"], local.result.iterations
    # resumed from the checkpoint of iteration 2 (3 only if this process was starved > 0.1 s before its kill)
    resumed_from = summary["resumed_from"]
    assert resumed_from in (killed_at, killed_at + 1) and resumed_from < n, (
        f"resumed from {resumed_from}, not a checkpoint mid-job"
    )
    assert [(c.data["learner_id"], c.data["claims"]) for c in claims] == [(dead, 1), (survivor, 2)]
    assert claims[-1].data["checkpoint_iteration"] == resumed_from  # the claim handed it that checkpoint
    assert [e.data["learner_id"] for e in events if e.kind == "requeued"] == [dead]
    assert summary["claims"] == 2 and summary["learner_id"] == survivor
    by = [(p["iteration"], p["learner_id"], p["resumed_from"]) for p in progress_of(events)]
    assert by == [(i, dead, None) for i in range(resumed_from + 1)] + [
        (i, survivor, resumed_from) for i in range(resumed_from + 1, n + 1)
    ], by  # iterations 0 .. 2 by the dead learner, 3 .. n by the survivor: none done twice, none skipped
    assert_contiguous(events, local)
    assert f"resumed after iteration {resumed_from}" in log
    assert second_claim_s >= LEASE_S - LEASE_S / 3 - 0.5, "claimed before the dead learner's lease could have expired"


# ---------------------------------------------------------------- 2. a worker's late answer, counted by the dispatcher


@pytest.mark.zenoh
def test_a_sim_worker_sigstopped_then_sigconted_its_late_answer_is_dropped_as_a_duplicate(
    stack: RouterStack, observer: tuple[zenoh.Session, Tokens], local_longer
) -> None:
    """With two workers each iteration sends one sample to each. mw-1 is stopped at the checkpoint of
    iteration 2: its sample of iteration 3 times out after 1 s and is re-sent to mw-2; mw-1 is continued
    once iteration 3 is reported, within the query's late window (2 s), and answers: the dispatcher drops
    that answer (duplicates 1), and the result is run_job's."""
    session, _ = observer
    stopped = WORKERS[0]
    pid = stack.workers[stopped].pid
    with processes(stack.stats_learner("ml-stop", "--request-timeout-s", "1")) as (learner,):
        wait_learners(session, ["ml-stop"])
        job_id = submit(session, LONGER, "t-stop-stats")
        signal_at(session, job_id, "checkpoint", 2, pid, signal.SIGSTOP)
        t_stop = time.monotonic()
        try:
            wait_iteration(session, job_id, 3, timeout_s=15)
            waited_s = time.monotonic() - t_stop
        finally:
            os.kill(pid, signal.SIGCONT)
        assert wait_finished(session, job_id) in (JobState.PLACED, JobState.NOT_PLACED)
        stats = stats_since(dispatch_stats(stderr_text(learner)), job_id)
    print(
        f"{stopped} SIGSTOPped at the checkpoint of iteration 2, SIGCONTed {waited_s:.2f} s later; dispatcher: {stats}"
    )
    assert_same_as_local(session, job_id, local_longer)
    events = gw.job_events(session, job_id).events
    assert_one_claim(events, "ml-stop")
    assert_contiguous(events, local_longer)
    samples = local_longer.result.rollouts  # every rollout of the search (no final re-simulation)
    assert (stats["timeouts"], stats["redispatched"], stats["duplicates"], stats["stale"]) == (1, 1, 1, 0), stats
    assert stats["samples"] == samples and stats["accepted"] == samples  # every sample taken once
    assert stats["requests"] == samples + 1  # the one re-sent


# ---------------------------------------------------------------- 3. the router SIGKILLed and restarted


@dataclass
class RouterOutage:
    job_id: str
    t_kill: float
    killed_at: float  # time.time() of the kill (the dispatcher's lines are stamped so)
    listening_s: float  # killed -> the new router's ready line (it listens a little before it prints it)
    failed_binds: int
    back_s: dict[str, float]  # killed -> each service's token seen again by the observer
    stats: dict  # the learner's dispatcher counters over the job
    events_after: int  # progress events the observer's subscriber got after the restart
    log: str


def expected_tokens(learner_id: str) -> list[str]:
    return [
        "place/alive/gateway/",
        "place/alive/encoder/",
        *(f"place/alive/worker/{w}" for w in WORKERS),
        f"place/alive/learner/{learner_id}",
    ]


def router_outage(stack: RouterStack, observer: tuple[zenoh.Session, Tokens], learner, down_s: float) -> RouterOutage:
    """Run LONGER with ``learner`` (a stats learner's process); SIGKILL the router while a worker
    simulates a rollout of iteration 3 or later, start it again on the same port after ``down_s``; wait
    for the tokens and the end."""
    session, tokens = observer
    learner_id = learner.args[learner.args.index("--learner-id") + 1]
    job_id = submit(session, LONGER, "t-router")
    seen: list[tuple[float, str]] = []  # (time, kind) of each event the subscriber got
    subscriber = gw.subscribe_progress(session, job_id, lambda e: seen.append((time.monotonic(), e.kind)))
    try:
        wait_iteration(session, job_id, 3)
        catch_any_busy(session, WORKERS)
        killed_at = time.time()
        t_kill = stack.kill_router()
        time.sleep(down_s)
        failed = stack.restart_router()
        listening_s = time.monotonic() - t_kill
        with contextlib.suppress(AssertionError):  # asserted by the test, after the figures are printed
            wait_until(lambda: tokens.back(t_kill, expected_tokens(learner_id)), "every token again", BACK_TIMEOUT_S)
        back = tokens.back(t_kill, expected_tokens(learner_id)) or {}
        assert wait_finished(session, job_id, timeout_s=90) in FINISHED
        with contextlib.suppress(AssertionError):  # the subscriber may have missed it: events_after says
            wait_until(lambda: any(kind == "finished" for _, kind in seen), "the finished event at the subscriber", 5)
    finally:
        subscriber.undeclare()
    return RouterOutage(
        job_id,
        t_kill,
        killed_at,
        listening_s,
        failed,
        {k: t - t_kill for k, t in back.items()},
        stats_since(dispatch_stats(stderr_text(learner)), job_id),
        len([t for t, _ in seen if t > t_kill]),
        stderr_text(learner),
    )


def print_outage(o: RouterOutage, walls: dict[str, float], tokens: Tokens) -> None:
    print(
        f"router SIGKILLed; its successor's ready line on the same port {o.listening_s:.2f} s later ({o.failed_binds} "
        "failed binds); "
        f"tokens seen again after (s): { ({k.split('/', 2)[-1]: round(v, 3) for k, v in o.back_s.items()}) }"
    )
    print(
        f"job wall time (gateway clock): {', '.join(f'{k} {v:.2f} s' for k, v in walls.items())}; dispatcher over the "
        f"job: {o.stats}; progress events seen live after the restart: {o.events_after}"
    )
    changes = [
        (round(t - o.t_kill, 3), k.split("/", 2)[-1], "put" if put else "delete")
        for t, k, put in tokens.since(o.t_kill - 0.1)
    ]
    print(f"token changes from the kill: {changes}")
    print(f"--- learner:\n{o.log}")


@pytest.mark.zenoh
def test_the_router_sigkilled_and_restarted_on_the_same_port_every_service_reconnects_and_the_job_ends_the_same(
    stack: RouterStack, observer: tuple[zenoh.Session, Tokens], local, local_longer
) -> None:
    session, tokens = observer
    services = [stack.gateway, *stack.workers.values()]
    # items of 2 samples (5 a generation), as before the learner's default of 8: a worker resting after the
    # outage still gets items once its rest ends, so every worker serves after the restart
    learner_args = ("--lease-s", f"{ROUTER_LEASE_S:g}", "--samples-per-request", "2")
    with processes(stack.stats_learner("ml-router", *learner_args)) as (learner,):
        wait_learners(session, ["ml-router"])
        baseline = submit(session, LONGER, "t-router-baseline")
        assert wait_finished(session, baseline) in (JobState.PLACED, JobState.NOT_PLACED)
        o = router_outage(stack, observer, learner, 0.0)
        after = submit(session, OPTIONS, "t-router-after")  # a fresh job: encoder, claim, everything anew
        assert wait_finished(session, after) in (JobState.PLACED, JobState.NOT_PLACED)
        assert learner.poll() is None and all(p.poll() is None for p in services)  # the same processes throughout
        assert stack.gateway is services[0]
    events = gw.job_events(session, o.job_id).events
    walls = {
        "without the fault": job_wall_s(gw.job_events(session, baseline).events),
        "with the router killed": job_wall_s(events),
        "a shorter job after the restart": job_wall_s(gw.job_events(session, after).events),
    }
    print_outage(o, walls, tokens)
    assert o.back_s and set(o.back_s) == set(expected_tokens("ml-router")), (
        f"not every service's token came back: {o.back_s}"
    )
    assert_same_as_local(session, o.job_id, local_longer)
    assert_one_claim(events, "ml-router")  # kept its lease through the outage
    assert_contiguous(events, local_longer)
    assert o.events_after > 0, "the observer's progress subscriber got nothing after the restart"
    assert o.stats["samples"] == local_longer.result.rollouts, o.stats  # every sample taken once
    # the kill hit the rollouts in flight (re-sent), or else the learner's next gateway call (retried)
    assert o.stats["redispatched"] >= 1 or "not stored yet" in o.log, o.stats
    lines = [s for s in dispatch_stats(o.log) if s["job_id"] == o.job_id]
    before = [s for s in lines if s["at"] < o.killed_at][-1]["by_worker"]
    served_after = {w: lines[-1]["by_worker"].get(w, 0) - before.get(w, 0) for w in WORKERS}
    assert progress_of(events)[-1]["live_workers"] == len(WORKERS)
    assert all(n > 0 for n in served_after.values()), f"not every worker served after the restart: {served_after}"
    assert_same_as_local(session, after, local)


@pytest.mark.zenoh
def test_the_router_down_longer_than_the_lease_takes_no_job_from_its_learner(
    stack: RouterStack, observer: tuple[zenoh.Session, Tokens], local_longer
) -> None:
    """The learner's lease (3 s) runs out while the router is down (4.5 s), but nobody could renew: the
    gateway requeues nothing then, and once the router is back every running lease lasts one more lease.
    The learner keeps the job, claimed once, and it ends as run_job's."""
    session, tokens = observer
    down_s = LEASE_S * 1.5
    with processes(stack.stats_learner("ml-long")) as (learner,):
        wait_learners(session, ["ml-long"])
        o = router_outage(stack, observer, learner, down_s)
    events = gw.job_events(session, o.job_id).events
    print_outage(o, {"with the router down": job_wall_s(events)}, tokens)
    assert o.back_s and set(o.back_s) == set(expected_tokens("ml-long")), (
        f"not every service's token came back: {o.back_s}"
    )
    assert_same_as_local(session, o.job_id, local_longer)
    assert_contiguous(events, local_longer)
    assert_one_claim(events, "ml-long")
    assert gw.job_result(session, o.job_id).summary["resumed_from"] is None
    assert "the router is back; 1 running job(s) keep their learners" in stderr_text(stack.gateway)


# ---------------------------------------------------------------- 5. an answer lost with the router


REPORT_MIN_BYTES = 250  # a progress report's query is about 340 bytes; the other traffic seen, 113 at a time


def socket_backlog_bytes(pid: int) -> int:
    """Bytes received but not yet read in the TCP sockets of process ``pid`` (the rx_queue column of
    /proc/<pid>/net/tcp and tcp6 for the socket inodes among its file descriptors)."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        with contextlib.suppress(OSError):
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
            if target.startswith("socket:["):
                inodes.add(target[len("socket:[") : -1])
    total = 0
    for table in ("tcp", "tcp6"):
        with open(f"/proc/{pid}/net/{table}") as lines:
            next(lines)
            for line in lines:
                cols = line.split()
                if cols[9] in inodes:
                    total += int(cols[4].split(":")[1], 16)
    return total


def backlog_reaches(pid: int, min_bytes: int, timeout_s: float) -> bool:
    """Whether at least ``min_bytes`` wait unread in the sockets of the stopped process ``pid`` within timeout_s."""
    deadline = time.monotonic() + timeout_s
    while socket_backlog_bytes(pid) < min_bytes:
        if time.monotonic() > deadline:
            return False
        time.sleep(0.005)
    return True


def stop_with_a_report_waiting(session: zenoh.Session, job_id: str, gateway_pid: int, first_iteration: int) -> int:
    """SIGSTOP the gateway on the job's checkpoint event of an iteration >= first_iteration, such that the
    learner's progress report of that iteration waits in the stopped gateway's socket; that iteration.

    The gateway stores a checkpoint, publishes its event, then answers; the stop, sent on the event, lands
    before or after the answer went out (the gateway's race). Only after it does the learner send its
    progress report, which then arrives within a few ms: seen in the socket within 0.5 s (room for a loaded
    machine, the suite runs on two processes), the fault is set; not seen, the gateway is let go on and
    stopped again at the next checkpoint."""
    stopped: queue.Queue[int] = queue.Queue()
    armed = threading.Event()
    armed.set()

    def on_event(event: ProgressEvent) -> None:
        iteration = event.data.get("iteration")
        if event.kind == "checkpoint" and iteration is not None and iteration >= first_iteration and armed.is_set():
            armed.clear()
            os.kill(gateway_pid, signal.SIGSTOP)
            stopped.put(iteration)

    subscriber = gw.subscribe_progress(session, job_id, on_event)
    try:
        while True:
            try:
                iteration = stopped.get(timeout=30.0)
            except queue.Empty:
                raise AssertionError(
                    "the job ended before a progress report was caught in the gateway's socket"
                ) from None
            if backlog_reaches(gateway_pid, REPORT_MIN_BYTES, timeout_s=0.5):
                return iteration
            armed.set()
            os.kill(gateway_pid, signal.SIGCONT)
    finally:
        subscriber.undeclare()


@pytest.mark.zenoh
def test_a_progress_report_stored_but_whose_answer_was_lost_with_the_router_is_not_stored_twice(
    stack: RouterStack, observer: tuple[zenoh.Session, Tokens], local_longer
) -> None:
    """The gateway stores a report, and the router dies before the answer reaches the learner: the
    learner's query closes with no reply, as when nothing was stored. Made to happen: the gateway is
    SIGSTOPped on its checkpoint event of an iteration k >= 3 with its answer to the checkpoint already
    sent, so that the learner's progress report of iteration k waits in the gateway's socket (seen there,
    in /proc, not assumed after a delay: stop_with_a_report_waiting); the router is SIGKILLed, the
    gateway SIGCONTed (it reads the report, stores it, its answer goes nowhere), the router started again.
    The learner, retrying once the gateway answers, first looks whether its report was stored: iteration
    k is reported once, the events stay contiguous."""
    session, _ = observer
    gateway = stack.gateway
    with processes(stack.learner("ml-lost")) as (learner,):
        wait_learners(session, ["ml-lost"])
        job_id = submit(session, LONGER, "t-lost-answer")
        try:
            caught = stop_with_a_report_waiting(session, job_id, gateway.pid, first_iteration=3)
            print(f"the progress report of iteration {caught} waits in the stopped gateway's socket")
            stack.kill_router()
        finally:
            os.kill(gateway.pid, signal.SIGCONT)
        stack.restart_router()
        assert wait_finished(session, job_id, timeout_s=60) in (JobState.PLACED, JobState.NOT_PLACED)
        log = stderr_text(learner)
    events = gw.job_events(session, job_id).events
    print(f"events: {[(e.kind, e.data.get('iteration')) for e in events]}\n--- learner:\n{log}")
    assert gateway.poll() is None and stack.gateway is gateway
    assert_same_as_local(session, job_id, local_longer)
    assert_one_claim(events, "ml-lost")
    assert_contiguous(events, local_longer)  # progress of iteration k once
    checkpoints = [e.data["iteration"] for e in events if e.kind == "checkpoint"]
    assert checkpoints == list(range(local_longer.result.iterations + 1)), checkpoints
    assert "progress was stored, its answer lost; not sent again" in log
    assert log.count("was stored, its answer lost") == 1
