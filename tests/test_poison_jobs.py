"""Poison jobs: a job claimed more than PLACE_GATEWAY_MAX_CLAIMS times without progress fails with that reason.

Progress is a stored checkpoint (a learner stores one after every iteration). The store's rule runs on
SQLite with a clock that moves only when told (milliseconds); the last test shows it with real
processes: a router, a gateway, an encoder, learners SIGKILLed by PID each time one claims the poison
job, and a sim worker for the job queued beside it, which ends as ``run_job`` says it should.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest
import zenoh
from test_job_faults import (
    OPTIONS,
    Stack,
    assert_same_as_local,
    local_outcome,
    processes,
    submit,
    wait_finished,
)
from test_job_store import DEMO, FakeClock
from test_job_store import OPTIONS as STORE_OPTIONS
from zenoh_helpers import running_router, service_env, start_service, wait_until

from placectl.clients import gateway as gw
from placectl.errors import InputError
from placectl.gateway.settings import parse_settings
from placectl.gateway.store import JobStore
from placectl.schemas.jobs import JobState, ProgressEvent
from placectl.transport.config import connect_session

LEASE_S = 30.0


def poison_error(claims: int, max_claims: int = 3) -> str:
    return f"claimed {claims} times by learners that did not report progress (PLACE_GATEWAY_MAX_CLAIMS={max_claims})"


@pytest.fixture
def clock() -> FakeClock:
    return FakeClock()


@pytest.fixture
def store(tmp_path: Path, clock: FakeClock):
    with JobStore(tmp_path / "jobs.sqlite3", clock=clock) as s:
        yield s


def submit_one(store: JobStore, client: str = "alice") -> str:
    return store.submit(client=client, demo=DEMO, filename="demo.csv", options=STORE_OPTIONS).job_id


def claim_after_expiry(store: JobStore, clock: FakeClock, learner: str, max_claims: int = 3):
    clock.advance(LEASE_S + 1)  # the last holder died: its lease expired
    return store.claim(learner, LEASE_S, max_claims=max_claims)


def test_a_job_claimed_max_claims_times_without_a_checkpoint_fails_and_the_next_is_claimed(
    store: JobStore, clock: FakeClock
) -> None:
    poison, other = submit_one(store), submit_one(store, "bob")
    assert [store.claim("L1", LEASE_S).job_id] == [poison]
    for n, learner in enumerate(["L2", "L3"], start=2):
        got = claim_after_expiry(store, clock, learner)
        assert (got.job_id, got.claims) == (poison, n)
    store.progress(poison, "L3", {"waiting_for_workers_since": clock()})  # a note is no progress
    got = claim_after_expiry(store, clock, "L4")
    assert (got.job_id, got.claims) == (other, 1)  # the poison job failed; the one beside it is handed out
    shown = store.get(poison)
    assert (shown.job.state, shown.job.error, shown.job.claimed_by, shown.claims) == (
        JobState.FAILED,
        poison_error(4),
        None,
        4,
    )
    events = store.events(poison).events
    assert [e.kind for e in events] == [
        "submitted",
        "claimed",
        "requeued",
        "claimed",
        "requeued",
        "claimed",
        "progress",
        "requeued",
        "finished",
    ]
    assert events[-1].data == {
        "state": "failed",
        "error": poison_error(4),
        "claims": 4,
        "claims_without_progress": 4,
        "max_claims": 3,
    }
    result = store.result(poison)
    assert (result.state, result.error, result.summary["claims_without_progress"]) == (
        JobState.FAILED,
        poison_error(4),
        4,
    )
    assert store.get(other).job.state is JobState.RUNNING and store.claim("L5", LEASE_S) is None


def test_a_checkpoint_resets_the_count(store: JobStore, clock: FakeClock) -> None:
    job_id = submit_one(store)
    store.claim("L1", LEASE_S)
    claim_after_expiry(store, clock, "L2")
    store.checkpoint(job_id, "L2", 0, b"state-0")  # progress on the second claim
    for n, learner in enumerate(["L3", "L4", "L5"], start=3):  # three claims since the checkpoint: still handed out
        assert claim_after_expiry(store, clock, learner).claims == n
    assert claim_after_expiry(store, clock, "L6") is None  # a fourth since the checkpoint: failed
    shown = store.get(job_id)
    assert (shown.job.state, shown.job.error, shown.claims) == (JobState.FAILED, poison_error(4), 6)


def test_a_job_that_makes_progress_on_every_claim_is_never_failed(store: JobStore, clock: FakeClock) -> None:
    job_id = submit_one(store)
    for n in range(1, 8):
        got = store.claim(f"L{n}", LEASE_S, max_claims=1) if n == 1 else claim_after_expiry(store, clock, f"L{n}", 1)
        assert (got.job_id, got.claims) == (job_id, n)
        store.checkpoint(job_id, f"L{n}", n, b"state")
    assert store.get(job_id).job.state is JobState.RUNNING


def test_max_claims_one_fails_the_second_claim_and_a_requeue_sweep_does_not_fail_it(
    store: JobStore, clock: FakeClock
) -> None:
    job_id = submit_one(store)
    store.claim("L1", LEASE_S, max_claims=1)
    clock.advance(LEASE_S + 1)
    assert store.requeue_expired() == [job_id] and store.get(job_id).job.state is JobState.QUEUED
    assert store.claim("L2", LEASE_S, max_claims=1) is None
    assert store.get(job_id).job.error == poison_error(2, 1)


def test_the_setting_and_its_bounds() -> None:
    assert parse_settings([], {}).max_claims == 3
    assert parse_settings([], {"PLACE_GATEWAY_MAX_CLAIMS": "5"}).max_claims == 5
    assert parse_settings(["--max-claims", "2"], {}).max_claims == 2
    with pytest.raises(InputError, match="max_claims|max-claims|MAX_CLAIMS"):
        parse_settings([], {"PLACE_GATEWAY_MAX_CLAIMS": "0"})


def test_max_claims_out_of_range_is_refused(store: JobStore) -> None:
    with pytest.raises(InputError, match="max_claims 0: expected an integer from 1 to 1000"):
        store.claim("L1", LEASE_S, max_claims=0)


# ---------------------------------------------------------------- real processes

GATEWAY_LEASE_S = 2.0


def learner_spec(stack: Stack, learner_id: str) -> tuple[list[str], str]:
    args, ready = stack.learner(learner_id)
    i = args.index("--lease-s")
    args[i + 1] = f"{GATEWAY_LEASE_S:g}"
    return args, ready


def kill_on_claim(session: zenoh.Session, job_id: str, learner_id: str, proc: subprocess.Popen) -> threading.Event:
    """SIGKILL ``proc`` (by its PID) as soon as the job's "claimed" event by ``learner_id`` is published."""
    killed = threading.Event()

    def on_event(event: ProgressEvent) -> None:
        if event.kind == "claimed" and event.data.get("learner_id") == learner_id and not killed.is_set():
            os.kill(proc.pid, signal.SIGKILL)
            killed.set()

    killed.subscriber = gw.subscribe_progress(session, job_id, on_event)  # type: ignore[attr-defined]
    return killed


@pytest.mark.zenoh
def test_a_job_whose_learners_are_killed_on_every_claim_fails_and_the_job_beside_it_does_not(
    zenoh_config_file: Path, tmp_path: Path
) -> None:
    """Three learners one after the other (each once the job is requeued), each SIGKILLed by PID the moment
    it claims the poison job (no sim worker is up yet, so none of them can store a checkpoint before it
    dies). The fourth claim fails the job with the reason and takes the job queued after it, which then
    runs on a sim worker to run_job's result; ``placectl status`` shows the reason."""
    with running_router(zenoh_config_file) as endpoint:
        stack = Stack(endpoint, zenoh_config_file, tmp_path / "jobs.sqlite3")
        args, ready = stack.gateway_spec()
        args[args.index("--lease-s") + 1] = f"{GATEWAY_LEASE_S:g}"
        encoder = (["-m", "placectl.encoder.service", *stack.common()], "place-encoder serving")
        with processes((args, ready), encoder):
            session = connect_session([endpoint], config_path=zenoh_config_file)
            try:
                wait_until(lambda: gw.gateways_alive(session, timeout_s=1.0), "gateway up")
                poison, beside = submit(session, OPTIONS, "t-poison"), submit(session, OPTIONS, "t-beside")
                for n in range(1, 4):
                    learner_id = f"pl-{n}"
                    args, ready = learner_spec(stack, learner_id)
                    proc = start_service(args)
                    killed = kill_on_claim(session, poison, learner_id, proc)
                    try:
                        assert killed.wait(30.0), f"learner {learner_id} did not claim {poison}"
                    finally:
                        killed.subscriber.undeclare()
                    assert proc.wait(10.0) == -signal.SIGKILL
                    # its lease expires and the sweep requeues the job: the next learner takes it, not the other
                    wait_until(lambda: gw.show_job(session, poison).job.state is JobState.QUEUED, "requeued", 15.0)
                with processes(learner_spec(stack, "pl-4"), stack.worker("pw-1")):
                    assert wait_finished(session, poison, 30.0) is JobState.FAILED
                    assert wait_finished(session, beside, 60.0) in (JobState.PLACED, JobState.NOT_PLACED)
                shown = gw.show_job(session, poison)
                assert (shown.job.error, shown.claims) == (poison_error(4), 4)
                events = gw.job_events(session, poison).events
                claimed = [e.data["learner_id"] for e in events if e.kind == "claimed"]
                assert claimed == ["pl-1", "pl-2", "pl-3"] and not [e for e in events if e.kind == "checkpoint"]
                assert events[-1].kind == "finished" and events[-1].data["error"] == poison_error(4)
                other = gw.job_events(session, beside).events
                assert [e.data["learner_id"] for e in other if e.kind == "claimed"] == ["pl-4"]
                assert_same_as_local(session, beside, local_outcome(OPTIONS))
                status = subprocess.run(
                    [sys.executable, "-m", "placectl", "status", poison, "--connect", endpoint, "--user", "t-poison"],
                    capture_output=True,
                    text=True,
                    timeout=60,
                    env=service_env({"PLACE_ZENOH_CONFIG": str(zenoh_config_file)}),
                )
                assert status.returncode == 0 and poison_error(4) in status.stdout, (status.stdout, status.stderr)
            finally:
                session.close()
