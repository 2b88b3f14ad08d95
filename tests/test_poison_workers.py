"""Poison samples with real processes: sim workers that die or hang on one sample, a job that goes on.

Every worker runs with the test-only fault switch PLACE_WORKER_FAULT_TEST (services/sim_worker/
fault_test.py): a rollout that crashes its worker's process or never ends cannot be made on demand with
a real scene, so each worker SIGKILLs itself (``kill@2/1``) or blocks its simulation thread for good
(``hang@2/1``) when a request carries sample 1 of iteration 2. Four workers: the sample is tried on
three, then given up as a failed rollout; the fourth runs the rest of the job, whose result is
``run_job``'s with that one sample given the failed rollout's result (the same whichever workers tried it).
"""

from __future__ import annotations

import contextlib
import os
import signal
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh
from test_job_faults import (
    DEMO,
    OPTIONS,
    Stack,
    assert_same_as_local,
    processes,
    progress_of,
    submit,
    wait_finished,
    wait_workers,
)
from zenoh_helpers import running_router, start_service, stop_process, wait_for_line, wait_until

from placectl.clients import gateway as gw
from placectl.dmp.pipeline import encode_demos
from placectl.learner.failed_rollout import failed_result
from placectl.learner.remote_eval import problem_models
from placectl.schemas.jobs import JobState
from placectl.search.job import (
    JobOutcome,
    encode_options_of,
    make_evaluator,
    new_run,
    problem_of,
    spec_from_options,
    with_params,
)
from placectl.transport.config import connect_session

POISON_ITERATION, POISON_SAMPLE = 2, 1
WORKERS = ["pw-0", "pw-1", "pw-2", "pw-3"]


def poisoned_local(options):
    """``run_job`` of ``options`` with sample 1 of iteration 2 given the result of a sample given up."""
    spec = spec_from_options(options)
    encoded = encode_demos([(DEMO, "demo_partial.csv")], encode_options_of(spec))
    problem = problem_of(encoded, spec)
    run = new_run(problem, spec)
    evaluate = make_evaluator(problem, spec.workers)
    failed = failed_result(problem_models(problem, getattr(run.optimizer, "active", None)).core, 3)
    calls = []

    def poisoned(weights, goals, worlds=None):
        results = list(evaluate(weights, goals, worlds))
        if len(calls) == POISON_ITERATION:
            results[POISON_SAMPLE] = failed
        calls.append(len(results))
        return results

    try:
        result = run.run(poisoned)
    finally:
        evaluate.close()
    learned = with_params(problem.sequence, run.layout, result.best_theta)
    return JobOutcome(problem, problem.sequence, learned, result, result.best_result, None, encoded.fit)


@pytest.fixture(scope="module")
def local():
    return poisoned_local(OPTIONS)


@contextlib.contextmanager
def stack_of(zenoh_config_file: Path, db: Path) -> Iterator[tuple[Stack, zenoh.Session]]:
    with running_router(zenoh_config_file) as endpoint:
        stack = Stack(endpoint, zenoh_config_file, db)
        encoder = (["-m", "placectl.encoder.service", *stack.common()], "place-encoder serving")
        with processes(stack.gateway_spec(), encoder):
            session = connect_session([endpoint], config_path=zenoh_config_file)
            try:
                wait_until(lambda: gw.gateways_alive(session, timeout_s=1.0), "gateway up")
                yield stack, session
            finally:
                session.close()


def faulty_workers(stack: Stack, fault: str) -> list:
    env = {"PLACE_WORKER_FAULT_TEST": f"{fault}@{POISON_ITERATION}/{POISON_SAMPLE}"}
    procs = [start_service(stack.worker(w)[0], env=env) for w in WORKERS]
    for proc in procs:
        wait_for_line(proc, "TEST FAULTS ON")
    return procs


def check_the_job(session: zenoh.Session, job_id: str, local) -> tuple[list[str], str]:
    """The job ended as ``local`` says; its iteration-2 progress names the three tries: their workers, the text."""
    try:
        assert wait_finished(session, job_id, 90.0) in (JobState.PLACED, JobState.NOT_PLACED)
    except AssertionError:
        print([(e.kind, e.data) for e in gw.job_events(session, job_id).events])
        raise
    assert_same_as_local(session, job_id, local)
    progress = {p["iteration"]: p for p in progress_of(gw.job_events(session, job_id).events)}
    assert [i for i, p in progress.items() if "failed_samples" in p] == [POISON_ITERATION]
    note = progress[POISON_ITERATION]
    assert note["failed_samples"] == 1 and note["failed_samples_tries"].startswith(f"sample {POISON_SAMPLE}: ")
    tried = [w for w in WORKERS if f"{w}: worker {w} " in note["failed_samples_tries"]]
    assert len(tried) == 3, note["failed_samples_tries"]
    return tried, note["failed_samples_tries"]


@pytest.mark.zenoh
def test_a_sample_that_kills_every_worker_it_reaches_is_tried_on_three_and_the_job_finishes(
    zenoh_config_file: Path, tmp_path: Path, local
) -> None:
    with stack_of(zenoh_config_file, tmp_path / "jobs.sqlite3") as (stack, session):
        workers = faulty_workers(stack, "kill")
        try:
            wait_workers(session, WORKERS)
            with processes(stack.learner("pl-kill")) as (learner,):
                job_id = submit(session, OPTIONS, "t-kill")
                tried, _ = check_the_job(session, job_id, local)
            dead = [w for w, p in zip(WORKERS, workers) if p.poll() is not None]
            assert sorted(dead) == sorted(tried)  # the three it was sent to killed themselves; the fourth ran on
            assert all(workers[WORKERS.index(w)].returncode == -signal.SIGKILL for w in dead)
        finally:
            for proc in workers:
                if proc.poll() is None:
                    assert stop_process(proc) == 0


@pytest.mark.zenoh
def test_a_sample_that_hangs_every_worker_it_reaches_is_given_up_after_three_rollout_timeouts(
    zenoh_config_file: Path, tmp_path: Path, local
) -> None:
    """The learner's rollout wall limit 3 s (PLACE_LEARNER_ROLLOUT_TIMEOUT_S): each hung worker is noticed
    after it, and gets nothing more from the learner (its token stays up)."""
    with stack_of(zenoh_config_file, tmp_path / "jobs.sqlite3") as (stack, session):
        workers = faulty_workers(stack, "hang")
        try:
            wait_workers(session, WORKERS)
            args, ready = stack.learner("pl-hang")
            with processes(([*args, "--rollout-timeout-s", "3"], ready)):
                job_id = submit(session, OPTIONS, "t-hang")
                _, tries = check_the_job(session, job_id, local)
            assert all(p.poll() is None for p in workers)  # hung, not dead
            assert tries.count("gave no answer within 3 s (hung or too slow)") == 3, tries
        finally:
            for proc in workers:  # the hung ones cannot stop cleanly: their thread never ends
                with contextlib.suppress(ProcessLookupError):
                    os.kill(proc.pid, signal.SIGKILL)
                proc.wait(10.0)
