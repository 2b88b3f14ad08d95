"""The learner fuzzed on what it listens to: a sim worker's replies. The learner serves no key; it reads the
gateway's and the workers' replies (their readers are fuzzed in process, test_fuzz_in_process.py) and
liveliness tokens (no payload).

A real router, gateway, encoder, sim worker and place-learner as processes (tests/fuzz_stack.py), and in
this process a hostile sim worker: a fake, since no real worker can be made to send garbage. It declares
a worker's liveliness token and rollout key and answers every request with the next of a fixed list of
fuzz cases (tests/fuzz_mutate.py, from the real worker's RolloutReply), as an ok reply or an error reply
in turn. Properties: the job ends with exactly the result of ``run_job`` on the same options (the
learner kept no garbage: every result came from the real worker), the learner still runs and logged no
traceback, and the hostile worker was asked many times.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh
from fuzz_corpus import RESEAL
from fuzz_mutate import Case, cases
from fuzz_stack import fuzz_stack
from fuzz_wire_client import Wire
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
from placectl.schemas.jobs import JobOptions, JobState
from placectl.schemas.keys import token_key, worker_rollout_key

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


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator:
    with fuzz_stack(Path(tmp_path_factory.mktemp("fuzz-learner"))) as stack:
        yield stack


@pytest.mark.zenoh
def test_a_hostile_worker_changes_nothing_in_the_learner_s_job(stack) -> None:
    wire = Wire(stack.session, stack.procs)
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
