"""place-learner over real Zenoh: router, gateway, encoder, two sim workers and learners as processes.

A job submitted to the gateway must finish with exactly what ``run_job`` gives for the same demonstration
and options (the partial demonstration, switches off, a small budget), also when its learner is
SIGKILLed mid-job and another one resumes it from the checkpoint. Cancelled and failing jobs do not stop
a learner. Settings and the checkpoint format are checked without processes.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import signal
import threading
from collections.abc import Iterator
from importlib.resources import files
from pathlib import Path

import pytest
import zenoh
from zenoh_helpers import running_router, start_service, stderr_text, stop_process, wait_for_line, wait_until

from placectl.clients import gateway as gw
from placectl.errors import OptionError
from placectl.learner.settings import parse_settings
from placectl.schemas.jobs import JobOptions, JobState, ProgressEvent
from placectl.schemas.keys import token_key
from placectl.transport.config import connect_session

DEMO = files("placectl").joinpath("examples/demo_partial.csv").read_bytes()
SWITCHES_OFF = {"smooth_s": None, "jig_frame": False, "known_target": False, "shaping": 0.0, "keep_going": True}
FINISHED = (JobState.PLACED, JobState.NOT_PLACED, JobState.FAILED, JobState.CANCELLED)
LEARNER_READY = "claiming jobs"


@contextlib.contextmanager
def processes(*specs: tuple[list[str], str]) -> Iterator[list]:
    """Start every process at once, then wait for each ready line; stop them all (last first)."""
    procs, codes = [], []
    try:
        for args, _ in specs:
            procs.append(start_service(args))
        for proc, (_, ready) in zip(procs, specs):
            wait_for_line(proc, ready)
        yield procs
    finally:
        for proc in reversed(procs):
            if proc.poll() is None:
                codes.append((proc.args, stop_process(proc)))
            else:
                print(f"--- stderr of {proc.args} (exit {proc.returncode}):\n{stderr_text(proc)}")
    assert all(code == 0 for _, code in codes), f"not every process exited 0 on SIGTERM: {codes}"


def common(endpoint: str, config: Path) -> list[str]:
    return ["--connect", endpoint, "--config", str(config)]


def learner(endpoint: str, config: Path, learner_id: str, *extra: str) -> tuple[list[str], str]:
    return [
        "-m",
        "placectl.learner.service",
        *common(endpoint, config),
        "--learner-id",
        learner_id,
        "--poll-s",
        "0.2",
        "--request-timeout-s",
        "20",
        *extra,
    ], LEARNER_READY


@pytest.fixture(scope="module")
def stack(zenoh_config_file: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """Router, gateway, encoder and two sim workers; yields the router's endpoint."""
    db = tmp_path_factory.mktemp("learner") / "jobs.sqlite3"
    with running_router(zenoh_config_file) as endpoint:
        c = common(endpoint, zenoh_config_file)
        with processes(
            (["-m", "placectl.gateway.service", *c, "--db", str(db)], "place-gateway serving"),
            (["-m", "placectl.encoder.service", *c], "place-encoder serving"),
            (["-m", "placectl.sim_worker.service", *c, "--worker-id", "lw-1"], "place-sim-worker serving"),
            (["-m", "placectl.sim_worker.service", *c, "--worker-id", "lw-2"], "place-sim-worker serving"),
        ):
            yield endpoint


@pytest.fixture(scope="module")
def session(stack: str, zenoh_config_file: Path) -> Iterator[zenoh.Session]:
    from placectl.clients.encoder import encoders_alive
    from placectl.clients.workers import live_workers

    s = connect_session([stack], config_path=zenoh_config_file)
    try:
        wait_until(
            lambda: gw.gateways_alive(s, timeout_s=1.0) and encoders_alive(s, timeout_s=1.0), "gateway and encoder up"
        )
        wait_until(lambda: live_workers(s, timeout_s=1.0) == ["lw-1", "lw-2"], "both workers up")
        yield s
    finally:
        s.close()


def local_outcome(options: JobOptions):
    from placectl.search.job import run_job, spec_from_options

    return run_job(DEMO, spec_from_options(options), source="demo_partial.csv")


def wait_finished(session: zenoh.Session, job_id: str, timeout_s: float = 60.0) -> JobState:
    return wait_until(
        lambda: (s := gw.show_job(session, job_id).job.state) in FINISHED and s, f"job {job_id} finished", timeout_s
    )


def assert_same_as_local(session: zenoh.Session, job_id: str, local) -> dict:
    from placectl.schemas.convert_dmp import sequence_to_model
    from placectl.search.job import progress_dict

    reply = gw.job_result(session, job_id)
    doc = json.loads(reply.result)
    r = local.result
    summary = doc["summary"]
    assert reply.state is (JobState.PLACED if local.learned_rollout.placed else JobState.NOT_PLACED)
    assert (summary["best_cost"], summary["rollouts"], summary["iterations"]) == (r.best_cost, r.rollouts, r.iterations)
    assert (summary["first_placed_rollout"], summary["stopped_because"]) == (r.first_placed_rollout, r.stopped_because)
    assert summary["placed"] == local.learned_rollout.placed and summary["evaluator"] == "remote"
    assert doc["best_theta"] == [float(v) for v in r.best_theta]  # bit for bit
    assert doc["learned"] == json.loads(sequence_to_model(local.learned).model_dump_json())
    assert doc["initial"] == json.loads(sequence_to_model(local.initial).model_dump_json())
    assert doc["history"] == json.loads(json.dumps([progress_dict(p) for p in r.history]))
    assert reply.summary["rollouts"] == r.rollouts
    return doc


@pytest.mark.zenoh
def test_a_submitted_job_finishes_with_the_result_of_run_job(
    stack: str, session: zenoh.Session, zenoh_config_file: Path
) -> None:
    from placectl.schemas.keys import tokens_selector

    options = JobOptions(optimizer="thesis", budget=9, seed=4, **SWITCHES_OFF)
    with processes(learner(stack, zenoh_config_file, "learner-1")):
        wait_until(
            lambda: (
                [
                    str(r.ok.key_expr)
                    for r in session.liveliness().get(tokens_selector("learner"), timeout=1.0)
                    if r.ok is not None
                ]
                == [token_key("learner", "learner-1")]
            ),
            "the learner's token",
        )
        job_id = gw.submit_job(session, DEMO, client="t-learn", filename="demo_partial.csv", options=options).job_id
        local = local_outcome(options)
        assert wait_finished(session, job_id) is JobState.NOT_PLACED
    assert_same_as_local(session, job_id, local)
    events = gw.job_events(session, job_id).events
    progress = [e.data for e in events if e.kind == "progress"]
    checkpoints = [e.data for e in events if e.kind == "checkpoint"]
    assert (
        [p["iteration"] for p in progress] == [c["iteration"] for c in checkpoints] == list(range(5))
    )  # 1 + 4 x 2 rollouts
    last = progress[-1]
    assert (
        last["rollouts"] == 9
        and last["live_workers"] == 2
        and last["rollouts_per_s"] > 0
        and last["evaluator"] == "remote"
    )
    assert {"best_cost", "current_cost", "placed", "sigma_weights", "sigma_goals", "executed"} <= last.keys()
    assert gw.show_job(session, job_id).job.claimed_by == "learner-1"


@pytest.mark.zenoh
@pytest.mark.parametrize(
    ("signum", "optimizer", "budget"),
    [
        (signal.SIGKILL, "cma", 41),  # 1 + 4 iterations of 10
        (signal.SIGTERM, "cma", 41),
        (signal.SIGTERM, "pgpe", 41),
        (signal.SIGTERM, "thesis", 9),  # 1 + 4 iterations of 2
        (signal.SIGTERM, "thesis-basic", 9),
    ],
    ids=["SIGKILL-cma", "SIGTERM-cma", "SIGTERM-pgpe", "SIGTERM-thesis", "SIGTERM-thesis-basic"],
)
def test_a_stopped_learner_s_job_resumes_from_its_checkpoint_with_the_same_result(
    stack: str, session: zenoh.Session, zenoh_config_file: Path, signum: int, optimizer: str, budget: int
) -> None:
    """SIGKILL: dead mid-iteration. SIGTERM: it ends the iteration, checkpoints it and exits 0, leaving the
    job claimed. Either way the next learner claims it once the 3 s lease expired and resumes it from the
    checkpoint (msgpack of typed fields), for every optimiser, and the job ends as an uninterrupted run."""
    options = JobOptions(optimizer=optimizer, budget=budget, seed=11, **SWITCHES_OFF)
    checkpointed = threading.Event()
    with processes(learner(stack, zenoh_config_file, "learner-dies", "--lease-s", "3")) as (doomed,):
        job_id = gw.submit_job(session, DEMO, client="t-resume", options=options).job_id

        def on_event(event: ProgressEvent) -> None:
            if event.kind == "checkpoint" and event.data.get("iteration") == 1:
                os.kill(doomed.pid, signum)  # at once: one syscall, fine on zenoh's thread
                checkpointed.set()

        sub = gw.subscribe_progress(session, job_id, on_event)
        try:
            assert checkpointed.wait(60), "no checkpoint of iteration 1"
        finally:
            sub.undeclare()
        assert doomed.wait(10) == (-signal.SIGKILL if signum == signal.SIGKILL else 0)
        if signum == signal.SIGTERM:
            assert "left unfinished: stop signal" in stderr_text(doomed)
    assert gw.show_job(session, job_id).job.state is JobState.RUNNING  # still held by the dead learner
    local = local_outcome(options)
    with processes(learner(stack, zenoh_config_file, "learner-next", "--lease-s", "3")):
        assert wait_finished(session, job_id) is JobState.NOT_PLACED
    doc = assert_same_as_local(session, job_id, local)
    assert doc["summary"]["claims"] == 2 and doc["summary"]["learner_id"] == "learner-next"
    resumed_from = doc["summary"]["resumed_from"]
    assert resumed_from is not None and resumed_from >= 1
    kinds = [(e.kind, e.data.get("learner_id")) for e in gw.job_events(session, job_id).events]
    assert ("requeued", "learner-dies") in kinds and kinds.count(("claimed", "learner-next")) == 1
    again = [
        e.data["iteration"]
        for e in gw.job_events(session, job_id).events
        if e.kind == "progress" and e.data.get("learner_id") == "learner-next"
    ]
    assert again[0] == resumed_from + 1  # went on after the checkpoint, not from the start


@pytest.mark.zenoh
def test_cancelled_and_failing_jobs_do_not_stop_the_learner_and_shaped_ones_run_on_the_workers(
    stack: str, session: zenoh.Session, zenoh_config_file: Path
) -> None:
    """A cancelled job is left cancelled, a failing one is finished ``failed`` with one line, and a job with
    the default switches (placement shaping, carried by the rollout request) runs on the sim workers with
    the same result as locally."""
    long = JobOptions(optimizer="thesis", budget=10_000, iterations=10_000, **SWITCHES_OFF)
    with processes(learner(stack, zenoh_config_file, "learner-c", "--lease-s", "3")) as (proc,):
        cancelled = gw.submit_job(session, DEMO, client="t-cancel", options=long).job_id
        wait_until(lambda: gw.show_job(session, cancelled).checkpoint_iteration, "the long job checkpointed")
        assert gw.cancel_job(session, cancelled).cancelled
        broken = gw.submit_job(
            session, DEMO, client="t-cancel", options=JobOptions(split_s=[1000.0], **SWITCHES_OFF)
        ).job_id
        assert wait_finished(session, broken) is JobState.FAILED
        error = gw.job_result(session, broken).error
        assert error and "\n" not in error and "split" in error.lower()
        shaped = JobOptions(optimizer="thesis", budget=3)
        shaped_id = gw.submit_job(session, DEMO, client="t-cancel", options=shaped).job_id
        local = local_outcome(shaped)
        wait_finished(session, shaped_id)
        assert proc.poll() is None
        assert "left unfinished: job " + cancelled + " was cancelled" in stderr_text(proc)
        assert f"job {shaped_id}: simulated in this learner" not in stderr_text(proc)
    assert gw.show_job(session, cancelled).job.state is JobState.CANCELLED
    doc = json.loads(gw.job_result(session, shaped_id).result)
    assert doc["summary"]["evaluator"] != "local"
    assert (doc["summary"]["best_cost"], doc["summary"]["placed"]) == (
        local.result.best_cost,
        local.learned_rollout.placed,
    )
    assert doc["best_theta"] == [float(v) for v in local.result.best_theta]


# ---------------------------------------------------------------- no processes


def test_settings_flags_over_environment_over_defaults() -> None:
    env = {"PLACE_LEARNER_ID": "l-env", "PLACE_LEARNER_LEASE_S": "12", "PLACE_LEARNER_CHECKPOINT_KEY": "s3cret"}
    s = parse_settings(["--lease-s", "3", "--unsupported", "fail"], env)
    assert (s.learner_id, s.lease_s, s.unsupported, s.key_bytes()) == ("l-env", 3.0, "fail", b"s3cret")
    assert "s3cret" not in repr(s)
    d = parse_settings([], {})
    assert (d.lease_s, d.max_in_flight, d.max_failures, d.rest_s, d.unsupported, d.key_bytes()) == (
        30.0,
        2,
        3,
        10.0,
        "local",
        None,
    )
    with pytest.raises(OptionError, match="PLACE_LEARNER_ID"):
        parse_settings([], {"PLACE_LEARNER_ID": "a/b"})
    assert token_key("learner", "l-1") == "place/alive/learner/l-1"


def test_learner_module_limits_blas_threads_before_numpy_loads() -> None:
    import subprocess
    import sys

    code = (
        "import os, placectl.learner.service; print(os.environ['OPENBLAS_NUM_THREADS'], os.environ['OMP_NUM_THREADS'])"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.split() == ["1", "1"]


def test_checkpoints_are_versioned_and_signed_when_a_key_is_set() -> None:
    import pickle

    from placectl.search.checkpoint import MAGIC, VERSION, CheckpointError, dumps, loads

    state = {"format": 1, "x": [1.5, 2]}
    assert loads(dumps(state)) == state
    signed = dumps(state, b"k")
    assert loads(signed, b"k") == state
    with pytest.raises(CheckpointError, match="signature does not match"):
        loads(signed, b"other")
    with pytest.raises(CheckpointError, match="not signed"):
        loads(dumps(state), b"k")
    with pytest.raises(CheckpointError, match="no PLCKPT header"):
        loads(b"junk")

    class Evil:
        def __reduce__(self):
            return (os.system, ("true",))

    evil = pickle.dumps(Evil())  # a pickle is never read: not even with a good digest
    head = MAGIC + bytes([VERSION, 0])
    with pytest.raises(CheckpointError, match="digest does not match"):
        loads(head + bytes(32) + evil)
    with pytest.raises(CheckpointError, match="not msgpack|must be a map"):
        loads(head + hashlib.sha256(head + evil).digest() + evil)
