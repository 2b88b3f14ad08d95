"""Faults under a running job: router, gateway, encoder, sim workers and learners as real processes.

A job's result (best cost, rollouts, best theta, history, the learned sequence) depends only on the
demonstration, the options and the seed, never on how many sim workers ran it or what happened to them
and to the gateway on the way: 1 or 3 workers, a worker SIGKILLed or SIGSTOPped mid-job (its late answers
dropped), two learners sharing the workers, the gateway SIGKILLed and restarted on the same database.
Every job is the thesis optimiser with the switches off on the partial demonstration with a small
budget and a seed whose samples all pass the pre-check (every one is simulated on a worker), and is
compared with ``run_job`` locally. Learners run with a 3 s lease (the gateway too: a restart extends
running leases by that much) and a 10 s request timeout, 1 s where a hung worker must be noticed.

Two tests check what the learner does while the gateway is down: it retries the progress reports and
checkpoints of the outage (learning waits meanwhile), so the stored events stay contiguous, and it
retries the finish, so the job is not done again by a second claim.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path

import pytest
import zenoh
from zenoh_helpers import running_router, start_service, stderr_text, stop_process, wait_for_line, wait_until

from placectl.clients import gateway as gw
from placectl.learner.dispatch_core import DispatchCore
from placectl.learner.dispatch_events import Closed, Replied, ReplyKind, Send, TokenChanged
from placectl.schemas.jobs import JobOptions, JobState, ProgressEvent
from placectl.transport.config import connect_session

DEMO = files("placectl").joinpath("examples/demo_partial.csv").read_bytes()
SWITCHES_OFF = {"smooth_s": None, "jig_frame": False, "known_target": False, "shaping": 0.0, "keep_going": True}
# 1 + 5 iterations x 2 rollouts; with these seeds every sample passes the pre-check and is simulated (~0.1 s)
OPTIONS = JobOptions(optimizer="thesis", budget=11, seed=18, **SWITCHES_OFF)
OTHER = JobOptions(optimizer="thesis", budget=11, seed=40, **SWITCHES_OFF)
LONGER = JobOptions(
    optimizer="thesis", budget=21, seed=18, **SWITCHES_OFF
)  # 1 + 10 x 2 (9 simulated pairs): outlives a gateway restart
FINISHED = (JobState.PLACED, JobState.NOT_PLACED, JobState.FAILED, JobState.CANCELLED)
GATEWAY_READY = "place-gateway serving"
WORKER_READY = "place-sim-worker serving"
LEARNER_READY = "claiming jobs"
LEASE_S = 3.0
REQUEST_TIMEOUT_S = 1.0  # the SIGSTOP case; the dispatcher keeps the query open 2 x as long again for late answers
DEFAULT_REQUEST_TIMEOUT_S = 10.0
GATEWAY_DOWN_S = 3.0  # longest the gateway stays dead (until the learner shows it noticed)

Spec = tuple[list[str], str]


@dataclass
class Stack:
    """The router's endpoint, the zenoh config, the job database, and the gateway process (replaceable)."""

    endpoint: str
    config: Path
    db: Path
    gateway: subprocess.Popen | None = None

    def common(self) -> list[str]:
        return ["--connect", self.endpoint, "--config", str(self.config)]

    def gateway_spec(self) -> Spec:
        return [
            "-m",
            "placectl.gateway.service",
            *self.common(),
            "--db",
            str(self.db),
            "--lease-s",
            f"{LEASE_S:g}",
        ], GATEWAY_READY

    def start_gateway(self) -> subprocess.Popen:
        args, ready = self.gateway_spec()
        self.gateway = start_service(args)
        wait_for_line(self.gateway, ready)
        return self.gateway

    def worker(self, worker_id: str) -> Spec:
        return ["-m", "placectl.sim_worker.service", *self.common(), "--worker-id", worker_id], WORKER_READY

    def learner(self, learner_id: str, request_timeout_s: float = DEFAULT_REQUEST_TIMEOUT_S) -> Spec:
        return [
            "-m",
            "placectl.learner.service",
            *self.common(),
            "--learner-id",
            learner_id,
            "--poll-s",
            "0.2",
            "--lease-s",
            f"{LEASE_S:g}",
            "--request-timeout-s",
            f"{request_timeout_s:g}",
        ], LEARNER_READY


@contextlib.contextmanager
def processes(*specs: Spec) -> Iterator[list[subprocess.Popen]]:
    """Start every process at once, wait for each ready line; stop them all (last first). A process the
    test killed is only reported; a stopped (SIGSTOP) one is continued first; the others must exit 0."""
    procs: list[subprocess.Popen] = []
    codes = []
    try:
        for args, _ in specs:
            procs.append(start_service(args))
        for proc, (_, ready) in zip(procs, specs):
            wait_for_line(proc, ready)
        yield procs
    finally:
        for proc in reversed(procs):
            if proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(proc.pid, signal.SIGCONT)
                codes.append((proc.args, stop_process(proc)))
            else:
                print(f"--- stderr of {proc.args} (exit {proc.returncode}):\n{stderr_text(proc)}")
    assert all(code == 0 for _, code in codes), f"not every process exited 0 on SIGTERM: {codes}"


@pytest.fixture(scope="module")
def stack(zenoh_config_file: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Stack]:
    """Router, gateway and encoder for the module; each test starts its own sim workers and learners."""
    db = tmp_path_factory.mktemp("faults") / "jobs.sqlite3"
    with running_router(zenoh_config_file) as endpoint:
        s = Stack(endpoint, zenoh_config_file, db)
        with processes(
            s.gateway_spec(), (["-m", "placectl.encoder.service", *s.common()], "place-encoder serving")
        ) as (gateway, _):
            s.gateway = gateway
            try:
                yield s
            finally:
                if s.gateway is not gateway and s.gateway.poll() is None:  # restarted by a test: stop that one
                    assert stop_process(s.gateway) == 0


@pytest.fixture(scope="module")
def session(stack: Stack) -> Iterator[zenoh.Session]:
    from placectl.clients.encoder import encoders_alive

    s = connect_session([stack.endpoint], config_path=stack.config)
    try:
        wait_until(
            lambda: gw.gateways_alive(s, timeout_s=1.0) and encoders_alive(s, timeout_s=1.0), "gateway and encoder up"
        )
        yield s
    finally:
        s.close()


def local_outcome(options: JobOptions):
    from placectl.search.job import run_job, spec_from_options

    return run_job(DEMO, spec_from_options(options), source="demo_partial.csv")


@pytest.fixture(scope="module")
def local():
    """``run_job`` of OPTIONS in this process: what every fault-free and faulty run of it must give."""
    return local_outcome(OPTIONS)


def wait_workers(session: zenoh.Session, worker_ids: list[str]) -> None:
    from placectl.clients.workers import live_workers

    wait_until(
        lambda: live_workers(session, timeout_s=1.0) == sorted(worker_ids), f"exactly the workers {worker_ids} up"
    )


def served(session: zenoh.Session, worker_ids: list[str]) -> dict[str, int]:
    from placectl.clients.workers import worker_info

    return {w: worker_info(session, w).served for w in worker_ids}


def submit(session: zenoh.Session, options: JobOptions, client: str) -> str:
    return gw.submit_job(session, DEMO, client=client, filename="demo_partial.csv", options=options).job_id


def wait_finished(session: zenoh.Session, job_id: str, timeout_s: float = 60.0) -> JobState:
    return wait_until(
        lambda: (s := gw.show_job(session, job_id).job.state) in FINISHED and s, f"job {job_id} finished", timeout_s
    )


def wait_iteration(session: zenoh.Session, job_id: str, iteration: int, timeout_s: float = 30.0) -> int:
    """Wait until the job reported ``iteration`` (or a later one); the iteration reported."""
    return wait_until(
        lambda: (i := gw.show_job(session, job_id).job.iterations) >= iteration and i or None,
        f"job {job_id} reported iteration {iteration}",
        timeout_s,
        every_s=0.01,
    )


def catch_busy(session: zenoh.Session, worker_ids: list[str], job_id: str, timeout_s: float = 15.0) -> str:
    """Poll the workers until one of them is simulating; its id. (A job keeps to the workers that hold its
    problem, so which of them gets a generation's items is the dispatcher's choice, not the test's.)"""
    from placectl.clients.workers import worker_info

    busy: list[str] = []

    def one_busy() -> bool:
        busy[:] = [w for w in worker_ids if worker_info(session, w).busy]
        return bool(busy)

    try:
        wait_until(one_busy, f"one of {worker_ids} simulating", timeout_s, 0.002)
    except AssertionError:
        raise AssertionError(
            f"none of {worker_ids} was seen simulating for job {job_id} within {timeout_s} s "
            f"(job {gw.show_job(session, job_id).job.state.value})"
        ) from None
    return busy[0]


def first_worker_of(learner_id: str, job_id: str, worker_ids: list[str], iteration: int) -> str:
    """The worker a learner's dispatcher gives ``iteration``'s first request of a thesis job (1 sample at
    iteration 0, then pairs), every earlier generation answered: its own state machine on a fake clock.
    (Equally idle workers are taken those that hold the job's problem first, then in the learner's order,
    dispatch_state.preference salted with learner, job and iteration.)"""
    from stand_ins import sample_result

    from placectl.schemas.rollout import RolloutReply
    from placectl.schemas.wire import encode_message

    core = DispatchCore(name=learner_id)
    for worker_id in worker_ids:
        core.handle(TokenChanged(worker_id, True), 0.0)
    for it in range(iteration + 1):
        sends = [a for a in core.begin(job_id, it, 1 if it == 0 else 2, 0.0, "d" * 64) if isinstance(a, Send)]
        if it == iteration:
            return sends[0].worker_id
        for send in sends:
            results = [sample_result(0.0)] * send.count
            reply = RolloutReply(
                job_id=job_id,
                iteration=it,
                first_sample=send.first,
                worker_id=send.worker_id,
                results=results,
                elapsed_s=0.0,
            )
            core.handle(Replied(send.rid, ReplyKind.OK, encode_message(reply)), 0.0)
            core.handle(Closed(send.rid), 0.0)
    raise AssertionError("unreachable")


def progress_of(events: list[ProgressEvent]) -> list[dict]:
    """The iterations' progress reports (not the reports that the job waits for workers, which have no iteration)."""
    return [e.data for e in events if e.kind == "progress" and "iteration" in e.data]


def assert_same_as_local(session: zenoh.Session, job_id: str, local) -> dict:
    """The job's stored result is ``local``'s (run_job), bit for bit; its result document."""
    from placectl.schemas.convert_dmp import sequence_to_model
    from placectl.search.job import progress_dict

    reply = gw.job_result(session, job_id)
    assert reply.state in (JobState.PLACED, JobState.NOT_PLACED), (reply.state, reply.error)
    doc = json.loads(reply.result)
    r, summary = local.result, doc["summary"]
    assert reply.state is (JobState.PLACED if local.learned_rollout.placed else JobState.NOT_PLACED)
    assert (summary["best_cost"], summary["rollouts"], summary["iterations"]) == (r.best_cost, r.rollouts, r.iterations)
    assert (summary["first_placed_rollout"], summary["stopped_because"]) == (r.first_placed_rollout, r.stopped_because)
    assert summary["placed"] == local.learned_rollout.placed and summary["evaluator"] == "remote"
    assert doc["best_theta"] == [float(v) for v in r.best_theta]  # bit for bit
    assert doc["learned"] == json.loads(sequence_to_model(local.learned).model_dump_json())
    assert doc["history"] == json.loads(json.dumps([progress_dict(p) for p in r.history]))
    assert reply.summary["rollouts"] == r.rollouts
    return doc


def assert_one_claim(events: list[ProgressEvent], learner_id: str | None = None) -> str:
    """Claimed once, never requeued; every progress report, checkpoint and the finish from that learner. Its id."""
    claims = [e.data["learner_id"] for e in events if e.kind == "claimed"]
    assert len(claims) == 1 and not [e for e in events if e.kind == "requeued"], [(e.kind, e.data) for e in events]
    holder = claims[0]
    assert learner_id in (None, holder)
    assert {p["learner_id"] for p in progress_of(events)} == {holder}
    finished = [e.data for e in events if e.kind == "finished"]
    assert len(finished) == 1 and finished[0]["learner_id"] == holder and finished[0]["claims"] == 1
    return holder


def assert_contiguous(events: list[ProgressEvent], local) -> None:
    """Event numbers 0, 1, ...; one progress report per iteration 0 .. n, in order, each as run_job's history."""
    assert [e.seq for e in events] == list(range(len(events)))
    progress = progress_of(events)
    history = local.result.history
    assert (
        [p["iteration"] for p in progress] == [h.iteration for h in history] == list(range(local.result.iterations + 1))
    )
    assert [(p["rollouts"], p["best_cost"]) for p in progress] == [(h.rollouts, h.best_cost) for h in history]


def served_total(session: zenoh.Session, worker_ids: list[str]) -> int:
    return sum(served(session, worker_ids).values())


def signal_at(
    session: zenoh.Session, job_id: str, kind: str, iteration: int, pid: int, signum: int, timeout_s: float = 30.0
) -> None:
    """Send ``signum`` to ``pid`` at the job's ``kind`` event of ``iteration``; return once it was sent.
    Sent on zenoh's thread (one syscall): the fault lands before the learner's next step."""
    sent = threading.Event()

    def on_event(event: ProgressEvent) -> None:
        if event.kind == kind and event.data.get("iteration") == iteration and not sent.is_set():
            os.kill(pid, signum)
            sent.set()

    subscriber = gw.subscribe_progress(session, job_id, on_event)
    try:
        assert sent.wait(timeout_s), f"no {kind} event of iteration {iteration} within {timeout_s} s"
    finally:
        subscriber.undeclare()


# ---------------------------------------------------------------- 1. the number of workers does not matter


@pytest.mark.zenoh
def test_one_worker_and_three_workers_give_the_result_of_run_job(stack: Stack, session: zenoh.Session, local) -> None:
    """1 worker: each iteration's pair is one request of 2 samples; 3 workers: one request per sample,
    two at once. Same job, same seed: the same result document, equal to run_job's."""
    ids = ["fw-1", "fw-2", "fw-3"]
    with processes(stack.worker("fw-1"), stack.learner("fl-1")):
        wait_workers(session, ids[:1])
        one = submit(session, OPTIONS, "t-one")
        assert wait_finished(session, one) in (JobState.PLACED, JobState.NOT_PLACED)
        alone = served(session, ids[:1])["fw-1"]
        with processes(stack.worker("fw-2"), stack.worker("fw-3")):
            wait_workers(session, ids)
            before = served(session, ids)
            three = submit(session, OPTIONS, "t-three")
            assert wait_finished(session, three) in (JobState.PLACED, JobState.NOT_PLACED)
            after = served(session, ids)
    doc_one, doc_three = assert_same_as_local(session, one, local), assert_same_as_local(session, three, local)
    assert {k: v for k, v in doc_one.items() if k != "job_id"} == {k: v for k, v in doc_three.items() if k != "job_id"}
    events_one, events_three = gw.job_events(session, one).events, gw.job_events(session, three).events
    for events in (events_one, events_three):
        assert_one_claim(events, "fl-1")
        assert_contiguous(events, local)
    assert {p["live_workers"] for p in progress_of(events_one)} == {1}
    assert {p["live_workers"] for p in progress_of(events_three)} == {3}
    per_worker = {w: after[w] - before[w] for w in ids}
    print(f"requests served: {alone} for the 1-worker job, {per_worker} for the 3-worker job")
    assert alone == local.result.iterations + 1  # iteration 0 and one pair per iteration (no final re-simulation)
    assert sum(per_worker.values()) == local.result.rollouts  # one request per sample, nothing after the search
    assert len([w for w in ids if per_worker[w]]) >= 2


# ---------------------------------------------------------------- 2. a worker SIGKILLed mid-job


@pytest.mark.zenoh
def test_a_sim_worker_sigkilled_mid_job_leaves_the_result_unchanged(
    stack: Stack, session: zenoh.Session, local
) -> None:
    """A worker is killed while it simulates (caught busy); its query closes with no reply and the sample
    goes to another worker; the job ends as if nothing had happened."""
    ids = ["fw-0", "fw-1", "fw-2"]
    with processes(*(stack.worker(w) for w in ids), stack.learner("fl-2")) as procs:
        workers = dict(zip(ids, procs))
        wait_workers(session, ids)
        job_id = submit(session, OPTIONS, "t-kill")
        wait_iteration(session, job_id, 2)
        victim = catch_busy(session, ids, job_id)
        doomed = workers[victim]
        os.kill(doomed.pid, signal.SIGKILL)
        at_kill = gw.show_job(session, job_id).job
        assert doomed.wait(10) == -signal.SIGKILL
        assert wait_finished(session, job_id) in (JobState.PLACED, JobState.NOT_PLACED)
    print(f"{victim} SIGKILLed while simulating, after iteration {at_kill.iterations} ({at_kill.state.value})")
    assert at_kill.state is JobState.RUNNING and at_kill.iterations < local.result.iterations
    assert_same_as_local(session, job_id, local)
    events = gw.job_events(session, job_id).events
    assert_one_claim(events, "fl-2")
    assert_contiguous(events, local)
    live = [p["live_workers"] for p in progress_of(events)]
    assert live[0] == 3 and live[-1] == 2, f"live workers per iteration: {live}"  # went on without the victim


# ---------------------------------------------------------------- 3. a worker SIGSTOPped, then SIGCONTed


@pytest.mark.zenoh
def test_a_sim_worker_sigstopped_mid_job_times_out_and_its_late_answer_is_dropped(
    stack: Stack, session: zenoh.Session, local
) -> None:
    """The worker that gets iteration 3's first request (the dispatcher's order among idle workers:
    first_worker_of) is stopped at the checkpoint of
    iteration 2, before iteration 3 is sent: after the 1 s request timeout that sample goes to another
    worker and iteration 3 completes. Then it is continued; it simulates the sample and answers while its query is still
    open: the answer is dropped (the sample was taken), so nothing is counted twice and the result is
    unchanged. The learner does not expose its dispatcher's counters: the late answer is seen in the
    workers' served counts (one more than the job took), the drop in the rollouts."""
    ids = ["fw-0", "fw-1", "fw-2"]
    learner_spec = stack.learner("fl-3", REQUEST_TIMEOUT_S)
    with processes(*(stack.worker(w) for w in ids), learner_spec) as (*workers, learner):
        wait_workers(session, ids)
        before = served_total(session, ids)
        job_id = submit(session, OPTIONS, "t-stop")
        first = first_worker_of("fl-3", job_id, ids, 3)  # takes iteration 3's first item
        hung = workers[ids.index(first)]
        signal_at(session, job_id, "checkpoint", 2, hung.pid, signal.SIGSTOP)
        t_stop = time.monotonic()
        try:
            wait_iteration(session, job_id, 3, timeout_s=15)  # done without the stopped worker
            waited_s = time.monotonic() - t_stop
        finally:
            os.kill(hung.pid, signal.SIGCONT)
        assert wait_finished(session, job_id) in (JobState.PLACED, JobState.NOT_PLACED)
        wait_until(
            lambda: served_total(session, ids) - before >= local.result.rollouts + 1,
            "the stopped worker's late answer",
            10,
        )
        time.sleep(0.3)  # not a wait for something: time for an answer that must not come (asserted: extra == 1)
        extra = (
            served_total(session, ids) - before - local.result.rollouts
        )  # one request per sample (no final re-simulation)
        log = stderr_text(learner)
    print(
        f"{first} SIGSTOPped at the checkpoint of iteration 2, SIGCONTed {waited_s:.2f} s later; {extra} answer(s) "
        "more than taken"
    )
    assert REQUEST_TIMEOUT_S <= waited_s < REQUEST_TIMEOUT_S * 3, (
        "timed out, then continued within the query's late window"
    )
    assert extra == 1, f"exactly {first}'s late answer was computed beyond what the job took"
    assert_same_as_local(session, job_id, local)
    events = gw.job_events(session, job_id).events
    assert_one_claim(events, "fl-3")
    assert_contiguous(events, local)  # rollouts 1, 3, 5, ...: the late answer was not counted
    at = {e.data["iteration"]: e.at for e in events if e.kind == "progress"}
    assert at[3] - at[2] >= REQUEST_TIMEOUT_S, "iteration 3 waited for the request timeout"
    assert {p["live_workers"] for p in progress_of(events)} == {3}  # only the timeout saw it: its token stayed
    assert "Traceback" not in log and "failed" not in log


# ---------------------------------------------------------------- 4. two learners share the workers


@pytest.mark.zenoh
def test_two_learners_run_two_jobs_at_once_on_the_same_workers(stack: Stack, session: zenoh.Session, local) -> None:
    from placectl.schemas.keys import tokens_selector

    ids = ["fw-1", "fw-2"]
    with processes(*(stack.worker(w) for w in ids), stack.learner("fl-a"), stack.learner("fl-b")):
        wait_workers(session, ids)
        wait_until(
            lambda: len([r for r in session.liveliness().get(tokens_selector("learner"), timeout=1.0) if r.ok]) == 2,
            "both learners' tokens",
        )
        first, second = submit(session, OPTIONS, "t-two"), submit(session, OTHER, "t-two")
        other = local_outcome(OTHER)  # meanwhile
        for job_id in (first, second):
            assert wait_finished(session, job_id) in (JobState.PLACED, JobState.NOT_PLACED)
    assert_same_as_local(session, first, local)
    assert_same_as_local(session, second, other)
    events = {job_id: gw.job_events(session, job_id).events for job_id in (first, second)}
    holders = {job_id: assert_one_claim(evs) for job_id, evs in events.items()}
    assert sorted(holders.values()) == ["fl-a", "fl-b"], holders  # one job each
    assert_contiguous(events[first], local)
    assert_contiguous(events[second], other)
    claimed_at = {j: next(e.at for e in evs if e.kind == "claimed") for j, evs in events.items()}
    finished_at = {j: next(e.at for e in evs if e.kind == "finished") for j, evs in events.items()}
    assert max(claimed_at.values()) < min(finished_at.values()), "the two jobs ran at the same time"


# ---------------------------------------------------------------- 5. the gateway SIGKILLed and restarted


@dataclass
class Outage:
    job_id: str
    local: object  # run_job's outcome of the job's options
    killed_at: int  # the iteration whose progress event killed the gateway


def gateway_outage(
    stack: Stack,
    session: zenoh.Session,
    options: JobOptions,
    local,
    killed_at: int,
    worker_ids: list[str],
    learner_id: str,
    noticed: str,
) -> Outage:
    """Run a job; SIGKILL the gateway at the job's progress event of ``killed_at``; start it again on the
    same database once the learner logged ``noticed`` (at most GATEWAY_DOWN_S later); wait for the end."""
    with processes(*(stack.worker(w) for w in worker_ids), stack.learner(learner_id)) as (*_, learner):
        wait_workers(session, worker_ids)
        job_id = submit(session, options, "t-gateway")
        dead = stack.gateway
        signal_at(session, job_id, "progress", killed_at, dead.pid, signal.SIGKILL)
        t_kill = time.monotonic()
        assert dead.wait(10) == -signal.SIGKILL
        with contextlib.suppress(AssertionError):  # a learner that waits for the gateway may say nothing
            wait_until(
                lambda: noticed in stderr_text(learner), f"the learner logs {noticed!r}", GATEWAY_DOWN_S, every_s=0.005
            )
        stack.start_gateway()
        down_s = time.monotonic() - t_kill
        state = wait_finished(session, job_id, timeout_s=60)
        log = stderr_text(learner)
    print(
        f"gateway SIGKILLed at the progress of iteration {killed_at}, serving again {down_s:.2f} s later; job "
        f"{state.value}"
    )
    print(f"--- learner {learner_id}:\n{log}")
    return Outage(job_id, local, killed_at)


@pytest.fixture(scope="module")
def outage_mid_job(stack: Stack, session: zenoh.Session) -> Outage:
    """LONGER on one worker (a pair per request, ~0.2 s an iteration); the gateway dies at iteration 1 and
    is back once the learner noticed, with 8 or so iterations to go."""
    return gateway_outage(stack, session, LONGER, local_outcome(LONGER), 1, ["fw-1"], "fl-5", "not stored")


@pytest.mark.zenoh
def test_the_gateway_sigkilled_mid_job_and_restarted_the_job_finishes_with_the_same_result(
    session: zenoh.Session, outage_mid_job: Outage
) -> None:
    o = outage_mid_job
    assert_same_as_local(session, o.job_id, o.local)
    events = gw.job_events(session, o.job_id).events
    assert_one_claim(events, "fl-5")  # the learner kept its lease through the outage and finished the job itself
    assert [e.seq for e in events] == list(range(len(events)))
    progress = [p["iteration"] for p in progress_of(events)]
    assert progress[: o.killed_at + 1] == list(range(o.killed_at + 1))  # stored before the kill
    assert progress[-1] == o.local.result.iterations  # the learner reached the new gateway before the end
    assert progress == sorted(set(progress))  # in order, none twice


@pytest.mark.zenoh
def test_the_gateway_sigkilled_mid_job_and_restarted_the_job_s_progress_events_are_contiguous(
    session: zenoh.Session, outage_mid_job: Outage
) -> None:
    assert_contiguous(gw.job_events(session, outage_mid_job.job_id).events, outage_mid_job.local)


@pytest.fixture(scope="module")
def outage_at_the_end(stack: Stack, session: zenoh.Session, local) -> Outage:
    """OPTIONS on two workers; the gateway dies at the progress of the last iteration, just before the
    learner finishes the job; back once the learner noticed."""
    return gateway_outage(
        stack, session, OPTIONS, local, local.result.iterations, ["fw-1", "fw-2"], "fl-6", "could not store its end"
    )


@pytest.mark.zenoh
def test_the_gateway_down_when_the_job_ends_the_job_still_finishes_with_the_same_result(
    session: zenoh.Session, outage_at_the_end: Outage
) -> None:
    o = outage_at_the_end
    assert_same_as_local(session, o.job_id, o.local)
    assert_contiguous(
        gw.job_events(session, o.job_id).events, o.local
    )  # every progress report was stored before the kill


@pytest.mark.zenoh
def test_the_gateway_down_when_the_job_ends_the_learner_stores_the_end_itself(
    session: zenoh.Session, outage_at_the_end: Outage
) -> None:
    assert_one_claim(gw.job_events(session, outage_at_the_end.job_id).events, "fl-6")


# ---------------------------------------------------------------- 6. no sim worker: the job waits for one


def placectl(stack: Stack, *args: str) -> subprocess.CompletedProcess:
    argv = [sys.executable, "-m", "placectl", *args, "--connect", stack.endpoint, "--config", str(stack.config)]
    return subprocess.run(argv, capture_output=True, text=True, timeout=60)


@pytest.mark.zenoh
def test_a_job_without_sim_workers_waits_shows_it_and_completes_when_one_starts(
    stack: Stack, session: zenoh.Session, local
) -> None:
    """No worker at all (as a fleet scaled to zero): the learner claims the job and its iteration 0 waits,
    with no bound but the job's wall-time limit; ``placectl status`` and ``watch`` say since when. The first
    worker to start takes it, and the job ends as run_job's."""
    with processes(stack.learner("fl-wait")):
        wait_workers(session, [])
        job_id = submit(session, OPTIONS, "t-wait")
        since = wait_until(
            lambda: gw.show_job(session, job_id).job.waiting_for_workers_since, "the job shows it waits for workers"
        )
        job = gw.show_job(session, job_id).job
        assert job.state is JobState.RUNNING and job.iterations == 0 and job.claimed_by == "fl-wait"
        status = placectl(stack, "status", job_id, "--user", "t-wait")
        assert status.returncode == 0 and "waiting for sim workers since" in status.stdout, status
        watched = placectl(stack, "watch", job_id, "--timeout", "1", "--user", "t-wait")
        assert watched.returncode == 5 and "iteration 0 waiting for sim workers since" in watched.stderr, watched
        listed = placectl(stack, "list", "--user", "t-wait")
        assert f"{job_id} waiting" in " ".join(listed.stdout.split()), listed.stdout
        with processes(stack.worker("fw-late")):
            assert wait_finished(session, job_id) in (JobState.PLACED, JobState.NOT_PLACED)
    assert_same_as_local(session, job_id, local)
    assert gw.show_job(session, job_id).job.waiting_for_workers_since is None
    events = gw.job_events(session, job_id).events
    notes = [e.data for e in events if e.kind == "progress" and "waiting_for_workers_since" in e.data]
    assert [n["waiting_for_workers_since"] for n in notes] == [since, None]  # the wait said, then its end
    assert notes[0]["waiting_iteration"] == notes[1]["waiting_iteration"] == 0 and notes[0]["live_workers"] == 0
    reports = [e.data for e in events if e.kind == "progress" and e.data not in notes]
    assert [r["iteration"] for r in reports] == list(range(local.result.iterations + 1))


@pytest.mark.zenoh
def test_a_job_whose_workers_are_gone_ends_at_its_wall_time_limit_with_the_iterations_before(
    stack: Stack, session: zenoh.Session, local
) -> None:
    """Its only worker is SIGKILLed at the checkpoint of iteration 1: iteration 2 waits until the job's
    wall-time limit passes, and the job ends with the state of that checkpoint (the best of iterations 0-1),
    as a job stopped by its wall time does; a job whose wall time passes before anything was simulated fails;
    a waiting job that is cancelled stops waiting (its learner takes the next job)."""
    options = OPTIONS.model_copy(update={"max_wall_s": 4.0})
    with processes(stack.worker("fw-wall"), stack.learner("fl-wall")) as (worker, learner):
        wait_workers(session, ["fw-wall"])
        job_id = submit(session, options, "t-wall")
        signal_at(session, job_id, "checkpoint", 1, worker.pid, signal.SIGKILL)
        assert wait_finished(session, job_id) in (JobState.PLACED, JobState.NOT_PLACED)
        waiting = submit(session, OPTIONS, "t-wall")  # the gateway's wall-time limit: a day
        wait_until(lambda: gw.show_job(session, waiting).job.waiting_for_workers_since, "the job waits for workers")
        gw.cancel_job(session, waiting)
        nothing = submit(session, options.model_copy(update={"seed": 41}), "t-wall")
        assert wait_finished(session, nothing) is JobState.FAILED  # the learner left the cancelled job
        log = stderr_text(learner)
    assert f"job {waiting} left unfinished" in log and gw.show_job(session, waiting).job.state is JobState.CANCELLED
    summary = json.loads(gw.job_result(session, job_id).result)["summary"]
    assert summary["iterations"] == 1 and summary["rollouts"] == 3
    assert summary["stopped_because"] == "wall-time limit of 4 s (reached while iteration 2 waited for sim workers)"
    assert [h.best_cost for h in local.result.history[:2]][-1] == summary["best_cost"]
    assert "no sim worker came within the job's wall-time limit of 4 s" in gw.show_job(session, nothing).job.error
