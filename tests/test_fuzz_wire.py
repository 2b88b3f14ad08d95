"""Property-based wire fuzzing over Zenoh: a real router, place-gateway, place-encoder and place-sim-worker as
processes (tests/fuzz_stack.py); the keys they serve and the message type of each are discovered, not
listed (tests/fuzz_wire_client.py); the cases are tests/fuzz_mutate.py's, made from a real exchange.

Properties: every query is answered within fuzz_wire_client.REPLY_TIMEOUT_S (no key of placectl drops a
query by design, so a missing answer is a hang) with one reply, an ok reply of the key's reply type or an
error envelope with a known code that is not ``internal``; after every BATCH cases each process still
runs and answers a good request; at the end each exits 0 on SIGTERM. Every served key is covered: it
takes a message type that has valid examples, or reads no payload.

The learner serves no key: it reads the gateway's and the workers' replies (those readers are fuzzed in
process, test_fuzz_in_process.py) and liveliness tokens (no payload). Here a place-learner also runs a
job while a hostile sim worker in this process (a fake: no real worker can be made to send garbage)
declares a worker's token and rollout key and answers every request with the next of a fixed list of
fuzz cases of the real worker's RolloutReply, as an ok or an error reply in turn. The job must end with
exactly the result of ``run_job`` (every result came from the real worker), the learner still running,
with no traceback in its log.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh
from fuzz_check import FAILURES, Tally
from fuzz_corpus import RESEAL
from fuzz_mutate import Case, cases
from fuzz_stack import Stack, fuzz_stack
from fuzz_wire_client import SCENARIOS, Served, Wire
from hypothesis import HealthCheck, given, settings
from test_learner_service import (
    DEMO,
    SWITCHES_OFF,
    assert_same_as_local,
    learner,
    local_outcome,
    processes,
    wait_finished,
)
from zenoh_helpers import stderr_text, wait_until

from placectl.clients import gateway as gw
from placectl.clients.workers import live_workers
from placectl.schemas.jobs import GATEWAY_OPS, JobOptions, JobState
from placectl.schemas.keys import token_key, worker_rollout_key
from placectl.schemas.messages import MESSAGE_TYPES
from placectl.schemas.wire import message_type_of

BATCH = 20
MIN_PER_KEY = 8
EXAMPLES = {"gateway": 80, "encoder": 40, "worker": 50}
FUZZ = settings(deadline=None, derandomize=True, database=None, suppress_health_check=list(HealthCheck))


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Stack]:
    with fuzz_stack(Path(tmp_path_factory.mktemp("fuzz-wire"))) as stack:
        yield stack


@pytest.fixture(scope="module")
def wire(stack: Stack) -> Wire:
    return Wire(stack.session, stack.procs)


HOSTILE = "hostile-w"
N_CASES = 120


def hostile_replies(wire: Wire) -> list[Case]:
    """N_CASES fuzz cases of a worker's reply, drawn once (deterministic)."""
    out: list[Case] = []

    @settings(
        max_examples=N_CASES, deadline=None, derandomize=True, database=None, suppress_health_check=list(HealthCheck)
    )
    @given(case=cases(wire.corpus.examples("rollout_reply"), RESEAL))
    def collect(case: Case) -> None:
        out.append(case)

    collect()
    return out


class HostileWorker:
    """A fake sim worker on ``session``: a token and a rollout key that answer with ``replies`` in turn."""

    def __init__(self, session: zenoh.Session, replies: list[Case]) -> None:
        self._replies, self._lock, self.asked = replies, threading.Lock(), 0
        self._key = worker_rollout_key(HOSTILE)
        self._queryable = session.declare_queryable(self._key, self._answer)
        self._token = session.liveliness().declare_token(token_key("worker", HOSTILE))

    def _answer(self, query: zenoh.Query) -> None:
        with self._lock:
            n, self.asked = self.asked, self.asked + 1
        case = self._replies[n % len(self._replies)]
        if n % 2:
            query.reply_err(case.payload)
        else:
            query.reply(self._key, case.payload)
        query.drop()

    def close(self) -> None:
        self._token.undeclare()
        self._queryable.undeclare()


@pytest.mark.zenoh
def test_a_hostile_worker_changes_nothing_in_the_learner_s_job(wire: Wire, stack: Stack) -> None:
    """First in this module: the learner claims the oldest queued job, and fuzzed submissions queue more."""
    hostile = HostileWorker(stack.session, hostile_replies(wire))
    try:
        wait_until(lambda: HOSTILE in live_workers(stack.session, timeout_s=1.0), "the hostile worker's token")
        options = JobOptions(optimizer="thesis", budget=9, seed=4, **SWITCHES_OFF)
        # a worker that failed 3 times in a row rests (default 10 s; 1 s here, to ask the hostile one more often).
        # With no rest (--rest-s 0) its instant answers exhaust a sample's 10 attempts: the job fails (docs/fuzzing.md)
        flags = ("--rest-s", "1", "--samples-per-request", "1")
        spec = learner(stack.endpoint, stack.config, "fuzz-learner-1", *flags)
        with processes(spec) as (proc,):
            job_id = gw.submit_job(stack.session, DEMO, client="t-fuzz", filename="demo_partial.csv", options=options)
            local = local_outcome(options)
            assert wait_finished(stack.session, job_id.job_id, timeout_s=120.0) is JobState.NOT_PLACED
            assert proc.poll() is None, "the learner died"
            log = stderr_text(proc)
        assert_same_as_local(stack.session, job_id.job_id, local)
        assert "Traceback" not in log, log
        assert hostile.asked >= 3, f"the hostile worker was asked only {hostile.asked} times"
        print(f"the hostile worker answered {hostile.asked} requests")
    finally:
        hostile.close()


@pytest.mark.zenoh
def test_every_served_key_is_discovered_and_covered(wire: Wire) -> None:
    """Every queryable under place/ takes a message type with valid examples, or reads no payload; the
    gateway's keys are one per operation of GATEWAY_OPS, each taking that operation's request."""
    assert {s.role for s in wire.served} == set(SCENARIOS), wire.served
    for served in wire.served:
        assert served.request_type != "?", f"{served.key} did not say which message type it takes"
        if served.request_type is not None:
            assert served.request_type in MESSAGE_TYPES, served
            assert wire.corpus.examples(served.request_type), f"{served.key} ({served.request_type}) has no example"
        assert served.reply_type in MESSAGE_TYPES, f"{served.key} never answered a good request: {served}"
    gateway_types = sorted(s.request_type for s in wire.of("gateway"))
    assert gateway_types == sorted(message_type_of(req) for req, _ in GATEWAY_OPS.values())
    assert any(s.request_type is None for s in wire.of("worker")), "the worker's info key was not found"


@pytest.mark.zenoh
@pytest.mark.parametrize("role", sorted(EXAMPLES))
def test_every_case_over_the_wire_is_answered_and_the_service_lives_on(wire: Wire, role: str) -> None:
    tally = Tally(role)
    served = wire.of(role)

    def fuzz_key(target: Served) -> None:
        @settings(FUZZ, max_examples=max(MIN_PER_KEY, EXAMPLES[role] // len(served)))
        @given(case=cases(wire.corpus.examples(target.request_type or ""), RESEAL))
        def fuzz(case: Case) -> None:
            answer = wire.send(target, case.payload, tally, case.kind, case.what)
            assert answer not in FAILURES, tally.failures[-1]
            if tally.cases % BATCH == 0:
                assert not (why := wire.alive(role)), why

        fuzz()

    for target in served:  # each key its share: hypothesis's draws of an index favour the first ones
        fuzz_key(target)
    assert not (why := wire.alive(role)), why
    assert tally.cases >= EXAMPLES[role] * 0.9 and tally.failed == 0, tally.summary()
    assert set(tally.keys) == {s.key for s in served}, f"keys never fuzzed: {tally.keys}"
    print(tally.summary())
