"""The sim worker over real Zenoh: router and place-sim-worker as processes, plus an in-process service
with a stand-in evaluator for the queue and shutdown paths; settings and the worker id (no processes).

Kept short: a rollout costs 0.2-0.3 s of CPU, so requests carry at most 3 samples.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import msgpack
import numpy as np
import pytest
import zenoh
from stand_ins import sample_result
from zenoh_helpers import running, running_router, start_service, stop_process, wait_for_line, wait_until

from placectl.clients.workers import live_workers, rollout_remote, worker_info, workers_info
from placectl.errors import BadMessageError, OptionError, RemoteError, UnavailableError, WireCode
from placectl.schemas.encode import EncodeOptions, EncodeResult
from placectl.schemas.keys import worker_rollout_key
from placectl.schemas.messages import EncodeRequest
from placectl.schemas.problem import RolloutProblemModel, problem_digest
from placectl.schemas.rollout import RolloutReply, RolloutRequest, SampleResultModel
from placectl.schemas.scene import SceneModel
from placectl.schemas.wire import decode_message, encode_message
from placectl.settings_util import default_worker_id
from placectl.sim_worker.service import SimWorkerService
from placectl.sim_worker.settings import SimWorkerSettings, parse_settings
from placectl.transport.blas import limit_blas_threads
from placectl.transport.config import connect_session

WORKER_READY = "place-sim-worker serving"
WORKER_ID = "test-w1"
MAX_REQUEST_BYTES = 1024 * 1024
QUERY_TIMEOUT_S = 30.0


def worker_args(endpoint: str, config_path: Path, worker_id: str, *extra: str) -> list[str]:
    return [
        "-m",
        "placectl.sim_worker.service",
        "--connect",
        endpoint,
        "--config",
        str(config_path),
        "--worker-id",
        worker_id,
        *extra,
    ]


@pytest.fixture(scope="module")
def encoded() -> EncodeResult:
    """The clean generated demonstration, encoded (its own parameters place the part)."""
    from placectl.dmp.pipeline import encode_demo
    from placectl.dmp.synthetic import write_demo
    from placectl.sim.demo_gen import generate

    g = generate("clean", np.random.default_rng(0))
    return encode_demo(write_demo(g.t_s, g.pose, fmt="ur"), EncodeOptions())


def own_params(enc: EncodeResult) -> tuple[np.ndarray, np.ndarray]:
    """(n_seg, 6, n_basis) weights and (n_seg, 6) goals of the encoded sequence."""
    segs = enc.sequence.segments
    return np.stack([s.weights for s in segs]), np.stack([s.goal for s in segs])


def make_problem(enc: EncodeResult, scene: SceneModel | None = None) -> RolloutProblemModel:
    """The encoded demonstration as a rollout problem that learns everything (the pre-check's target: its end)."""
    n_seg, n_basis = len(enc.sequence.segments), enc.sequence.segments[0].weights.shape[1]
    return RolloutProblemModel(
        sequence=enc.sequence,
        demo=enc.demo,
        scene=scene or SceneModel(),
        target_end_pose=np.array(enc.demo.positions[-1]),
        learned_weights=np.ones((n_seg, 6, n_basis), dtype=bool),
        learned_goals=np.ones((n_seg, 6), dtype=bool),
    )


def make_request(
    enc: EncodeResult,
    weights: np.ndarray,
    goals: np.ndarray,
    scene: SceneModel | None = None,
    with_problem: bool = True,
    **kw: object,
) -> RolloutRequest:
    """Samples (B, n_seg, 6, n_basis), (B, n_seg, 6) as the learned parameters of make_problem's problem."""
    problem = make_problem(enc, scene)
    params = np.concatenate([weights.reshape(weights.shape[0], -1), goals.reshape(goals.shape[0], -1)], axis=1)
    return RolloutRequest(
        job_id="job-7",
        iteration=kw.pop("iteration", 0),
        first_sample=kw.pop("first_sample", 0),  # type: ignore[arg-type]
        problem_digest=problem_digest(problem),
        problem=problem if with_problem else None,
        params=params,
        **kw,
    )


def raw_query(session: zenoh.Session, key: str, payload: bytes | None) -> RolloutReply:
    replies = list(session.get(key, payload=payload, timeout=QUERY_TIMEOUT_S))
    assert len(replies) == 1, f"expected one reply, got {len(replies)}"
    reply = replies[0]
    if reply.ok is not None:
        return decode_message(reply.ok.payload.to_bytes(), RolloutReply, max_bytes=1 << 26)
    decode_message(reply.err.payload.to_bytes(), RolloutReply, max_bytes=1 << 20)
    raise AssertionError("error reply without an error envelope")


# ---------------------------------------------------------------- router + place-sim-worker processes


@pytest.fixture(scope="module")
def stack(zenoh_config_file: Path) -> Iterator[tuple[str, subprocess.Popen]]:
    """A router and a place-sim-worker (id test-w1, max request 1 MiB); both must exit 0 on SIGTERM."""
    with running_router(zenoh_config_file) as endpoint:
        args = worker_args(endpoint, zenoh_config_file, WORKER_ID)
        with running(args, WORKER_READY, env={"PLACE_MAX_REQUEST_BYTES": str(MAX_REQUEST_BYTES)}) as proc:
            yield endpoint, proc


@pytest.fixture(scope="module")
def client(stack: tuple[str, subprocess.Popen], zenoh_config_file: Path) -> Iterator[zenoh.Session]:
    session = connect_session([stack[0]], config_path=zenoh_config_file)
    try:
        wait_until(lambda: WORKER_ID in live_workers(session, timeout_s=1.0), "the worker's token became visible")
        yield session
    finally:
        session.close()


def assert_same(remote: SampleResultModel, local) -> None:  # local: samples.SampleResult
    from placectl.schemas.convert_sim import result_to_model

    assert (remote.placed, remote.executed, remote.reason) == (local.placed, local.executed, local.reason)
    assert (
        remote.cost == local.cost
        and remote.ik_fraction == local.ik_fraction
        and remote.peak_force_n == local.peak_force_n
    )
    assert np.array_equal(remote.pose_error, local.pose_error, equal_nan=True)
    assert np.array_equal(remote.segment_costs, local.segment_costs)
    local_model = result_to_model(local, remote.tool_pose is not None)
    assert msgpack.packb(remote.model_dump()) == msgpack.packb(local_model.model_dump())  # every bit, tool pose too


@pytest.mark.zenoh
def test_remote_results_equal_a_local_evaluator(client: zenoh.Session, encoded: EncodeResult) -> None:
    from placectl.schemas.convert_dmp import sequence_from_model
    from placectl.schemas.convert_sim import scene_config_from_model
    from placectl.sim.samples import SampleEvaluator

    W, G = own_params(encoded)
    rng = np.random.default_rng(1)
    weights = np.stack([W, W + rng.normal(0.0, 2.0, W.shape), W])
    goals = np.stack([G, G, G + 0.05])  # sample 2 ends 5 cm off: refused by the pre-check, not simulated
    seq = sequence_from_model(encoded.sequence)
    for scene, B in ((SceneModel(), 3), (SceneModel(jig_offset_m=(0.02, 0.0, 0.0)), 1)):
        req = make_request(
            encoded, weights[:B], goals[:B], scene=scene, include_trajectories=True, iteration=4, first_sample=6
        )
        reply = rollout_remote(client, WORKER_ID, req, QUERY_TIMEOUT_S)
        local = SampleEvaluator(scene_config_from_model(scene)).evaluate(
            seq, encoded.demo.positions, weights[:B], goals[:B]
        )
        assert (reply.job_id, reply.iteration, reply.first_sample, reply.worker_id) == ("job-7", 4, 6, WORKER_ID)
        assert len(reply.results) == B and reply.elapsed_s > 0
        for remote_result, local_result in zip(reply.results, local):
            assert_same(remote_result, local_result)
        if B == 3:
            assert reply.results[0].placed and reply.results[0].reason == ""  # the demo's own parameters place
            assert not reply.results[2].executed and reply.results[2].reason.startswith("not executed")


@pytest.mark.zenoh
def test_nan_parameters_give_a_failed_result_and_the_worker_answers_the_next(
    client: zenoh.Session, encoded: EncodeResult
) -> None:
    W, G = own_params(encoded)
    weights, goals = np.stack([W, W]), np.stack([G, G])
    weights[0, 1, 2, 3] = np.nan
    goals[1, 0, 0] = np.inf
    reply = rollout_remote(client, WORKER_ID, make_request(encoded, weights, goals), QUERY_TIMEOUT_S)
    for result in reply.results:
        assert not result.placed and not result.executed and result.reason == "parameters are not finite numbers"
        assert np.isfinite(result.cost) and result.tool_pose is None
    reply = rollout_remote(client, WORKER_ID, make_request(encoded, W[None], G[None]), QUERY_TIMEOUT_S)
    assert reply.results[0].placed


@pytest.mark.zenoh
def test_a_problem_is_sent_once_and_an_unknown_digest_is_answered_needs_problem(
    client: zenoh.Session, encoded: EncodeResult
) -> None:
    W, G = own_params(encoded)
    moved = SceneModel(jig_offset_m=(0.0, 0.004, 0.0))  # a problem this worker was never sent
    bare = make_request(encoded, W[None], G[None], scene=moved, with_problem=False)
    with pytest.raises(RemoteError, match=r"does not hold problem [0-9a-f]{16}\.\.\.: send the request again") as info:
        rollout_remote(client, WORKER_ID, bare, QUERY_TIMEOUT_S)
    assert info.value.code is WireCode.NEEDS_PROBLEM
    full = make_request(encoded, W[None], G[None], scene=moved)
    first = rollout_remote(client, WORKER_ID, full, QUERY_TIMEOUT_S).results[0]
    again = rollout_remote(client, WORKER_ID, bare, QUERY_TIMEOUT_S).results[0]  # held now: the digest is enough
    assert msgpack.packb(again.model_dump()) == msgpack.packb(first.model_dump())
    assert worker_info(client, WORKER_ID).problems >= 1


@pytest.mark.zenoh
def test_a_problem_under_another_problems_digest_is_refused(client: zenoh.Session, encoded: EncodeResult) -> None:
    W, G = own_params(encoded)
    req = make_request(encoded, W[None], G[None])
    other = make_request(encoded, W[None], G[None], scene=SceneModel(jig_offset_m=(0.001, 0.0, 0.0)))
    forged = req.model_copy(update={"problem_digest": other.problem_digest})
    with pytest.raises(
        RemoteError, match=f"problem sent under digest {other.problem_digest} has content of digest"
    ) as info:
        rollout_remote(client, WORKER_ID, forged, QUERY_TIMEOUT_S)
    assert info.value.code is WireCode.BAD_MESSAGE
    with pytest.raises(RemoteError, match="needs_problem|does not hold problem"):  # nothing was filed under it
        rollout_remote(client, WORKER_ID, other.model_copy(update={"problem": None}), QUERY_TIMEOUT_S)


@pytest.mark.zenoh
@pytest.mark.parametrize(
    ("payload", "message"),
    [
        (b"\xc1garbage", "not a msgpack message"),
        (b"", "truncated message"),
        (None, "truncated message"),
        (msgpack.packb({"v": 2, "type": "rollout_request", "body": {}}), "version 2 not supported: expected version 1"),
        (encode_message(EncodeRequest(demo=b"x")), "expected a 'rollout_request' message, got type 'encode_request'"),
        (
            msgpack.packb({"v": 1, "type": "rollout_request", "body": {"job_id": "j"}}),
            "invalid 'rollout_request' message",
        ),
    ],
)
def test_malformed_requests_are_bad_message_and_the_worker_lives_on(
    client: zenoh.Session, stack: tuple[str, subprocess.Popen], payload: bytes | None, message: str
) -> None:
    with pytest.raises(RemoteError, match=message) as info:
        raw_query(client, worker_rollout_key(WORKER_ID), payload)
    assert info.value.code is WireCode.BAD_MESSAGE
    assert stack[1].poll() is None and worker_info(client, WORKER_ID).worker_id == WORKER_ID


@pytest.mark.zenoh
def test_oversized_request_is_too_large(client: zenoh.Session) -> None:
    with pytest.raises(RemoteError, match=f"larger than this worker accepts: up to {MAX_REQUEST_BYTES} bytes") as info:
        raw_query(client, worker_rollout_key(WORKER_ID), b"\x00" * (MAX_REQUEST_BYTES + 1))
    assert info.value.code is WireCode.TOO_LARGE


@pytest.mark.zenoh
def test_info_reports_host_pid_and_counts(client: zenoh.Session, stack: tuple[str, subprocess.Popen]) -> None:
    info = worker_info(client, WORKER_ID)
    assert (info.worker_id, info.host, info.pid) == (WORKER_ID, socket.gethostname(), stack[1].pid)
    assert not info.busy and info.queued == 0 and info.max_queued == 2 and info.refused == 0
    assert 0 < info.started_at <= time.time()
    assert [i.worker_id for i in workers_info(client)] == [WORKER_ID]


@pytest.mark.zenoh
def test_token_disappears_after_sigterm(
    stack: tuple[str, subprocess.Popen], client: zenoh.Session, zenoh_config_file: Path
) -> None:
    proc = start_service(worker_args(stack[0], zenoh_config_file, "test-w2"))
    try:
        wait_for_line(proc, WORKER_READY)
        wait_until(lambda: "test-w2" in live_workers(client, timeout_s=1.0), "the second worker's token appeared")
        assert live_workers(client) == [WORKER_ID, "test-w2"]
        os.kill(proc.pid, signal.SIGTERM)
        assert proc.wait(timeout=10) == 0
        wait_until(lambda: live_workers(client, timeout_s=1.0) == [WORKER_ID], "the token went away", timeout_s=2.0)
        with pytest.raises(UnavailableError, match="worker test-w2 did not answer on place/worker/test-w2/info"):
            worker_info(client, "test-w2", timeout_s=1.0)
    finally:
        stop_process(proc)


@pytest.mark.zenoh
def test_absent_worker_is_unavailable_quickly(client: zenoh.Session, encoded: EncodeResult) -> None:
    W, G = own_params(encoded)
    t0 = time.monotonic()
    with pytest.raises(
        UnavailableError, match="worker nobody did not answer on place/worker/nobody/rollout within 10 s"
    ):
        rollout_remote(client, "nobody", make_request(encoded, W[None], G[None]), timeout_s=10)
    assert time.monotonic() - t0 < 5.0


@pytest.mark.zenoh
def test_worker_without_router_exits_unavailable(zenoh_config_file: Path) -> None:
    from zenoh_helpers import free_tcp_port

    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    proc = start_service(worker_args(endpoint, zenoh_config_file, "lonely", "--connect-timeout-s", "1"))
    try:
        assert proc.wait(timeout=20) == 4
        assert (
            f"place-sim-worker: error: cannot reach the Zenoh router at {endpoint}"
            in Path(proc.stderr_path).read_text()
        )
    finally:
        stop_process(proc)


# ---------------------------------------------------------------- in-process service, stand-in evaluator


@pytest.fixture
def service_session(stack: tuple[str, subprocess.Popen], zenoh_config_file: Path) -> Iterator[zenoh.Session]:
    session = connect_session([stack[0]], config_path=zenoh_config_file)
    try:
        yield session
    finally:
        session.close()


def fake_result() -> SampleResultModel:
    return sample_result(0.5, placed=True, peak_force_n=1.0)


def serve(session: zenoh.Session, client: zenoh.Session, worker_id: str, evaluate) -> SimWorkerService:
    """Start an in-process worker; return once the client sees its token (declared after its queryables)."""
    service = SimWorkerService(session, SimWorkerSettings(worker_id=worker_id), evaluate=evaluate)
    service.start()
    wait_until(lambda: worker_id in live_workers(client, timeout_s=1.0), "the in-process worker's token appeared")
    return service


@pytest.mark.zenoh
def test_full_queue_is_refused_at_once_and_info_shows_the_load(service_session, client, encoded) -> None:
    started, release = threading.Event(), threading.Event()

    def slow(req: RolloutRequest) -> list[SampleResultModel]:
        started.set()
        release.wait(QUERY_TIMEOUT_S)
        return [fake_result()] * req.n_samples

    W, G = own_params(encoded)
    payload = encode_message(make_request(encoded, W[None], G[None]))
    service = serve(service_session, client, "inproc-queue", slow)
    try:
        pending = [client.get(worker_rollout_key("inproc-queue"), payload=payload, timeout=QUERY_TIMEOUT_S)]
        assert started.wait(QUERY_TIMEOUT_S)
        pending += [
            client.get(worker_rollout_key("inproc-queue"), payload=payload, timeout=QUERY_TIMEOUT_S) for _ in range(2)
        ]
        wait_until(lambda: worker_info(client, "inproc-queue").queued == 2, "two requests waiting")
        t0 = time.monotonic()
        with pytest.raises(
            RemoteError, match=r"worker inproc-queue is busy \(1 request in progress, 2 waiting\)"
        ) as info:
            rollout_remote(client, "inproc-queue", make_request(encoded, W[None], G[None]), QUERY_TIMEOUT_S)
        assert info.value.code is WireCode.REFUSED and time.monotonic() - t0 < 2.0
        load = worker_info(client, "inproc-queue")
        assert load.busy and load.queued == 2 and load.refused == 1 and load.served == 0
        release.set()
        for replies in pending:
            replies = list(replies)
            assert len(replies) == 1 and replies[0].ok is not None
        wait_until(lambda: worker_info(client, "inproc-queue").served == 3, "three requests served")
    finally:
        release.set()
        service.stop()


@pytest.mark.zenoh
def test_evaluator_raising_is_internal_and_a_wrong_reply_is_caught(service_session, client, encoded, capfd) -> None:
    calls: list[int] = []

    def flaky(req: RolloutRequest) -> list[SampleResultModel]:
        calls.append(req.iteration)
        if req.iteration == 1:
            raise ZeroDivisionError("boom")
        return [fake_result()] * (req.n_samples + (req.iteration == 2))

    W, G = own_params(encoded)
    service = serve(service_session, client, "inproc-flaky", flaky)
    try:
        with pytest.raises(RemoteError, match="internal error: ZeroDivisionError: boom") as info:
            rollout_remote(
                client, "inproc-flaky", make_request(encoded, W[None], G[None], iteration=1), QUERY_TIMEOUT_S
            )
        assert info.value.code is WireCode.INTERNAL
        with pytest.raises(BadMessageError, match="worker inproc-flaky answered another batch"):
            rollout_remote(
                client, "inproc-flaky", make_request(encoded, W[None], G[None], iteration=2), QUERY_TIMEOUT_S
            )
        reply = rollout_remote(
            client, "inproc-flaky", make_request(encoded, W[None], G[None], iteration=3), QUERY_TIMEOUT_S
        )
        assert [msgpack.packb(r.model_dump()) for r in reply.results] == [msgpack.packb(fake_result().model_dump())]
        assert worker_info(client, "inproc-flaky").failed == 1
    finally:
        service.stop()
    assert calls == [1, 2, 3]
    assert "Traceback" in capfd.readouterr().err


@pytest.mark.zenoh
def test_stop_finishes_the_current_request_and_sends_waiting_ones_away(service_session, client, encoded) -> None:
    started, release = threading.Event(), threading.Event()

    def slow(req: RolloutRequest) -> list[SampleResultModel]:
        started.set()
        release.wait(QUERY_TIMEOUT_S)
        return [fake_result()]

    W, G = own_params(encoded)
    payload = encode_message(make_request(encoded, W[None], G[None]))
    service = serve(service_session, client, "inproc-stop", slow)
    try:
        first = client.get(worker_rollout_key("inproc-stop"), payload=payload, timeout=QUERY_TIMEOUT_S)
        assert started.wait(QUERY_TIMEOUT_S)
        second = client.get(worker_rollout_key("inproc-stop"), payload=payload, timeout=QUERY_TIMEOUT_S)
        wait_until(lambda: worker_info(client, "inproc-stop").queued == 1, "one request waiting")
        stopper = threading.Thread(target=service.stop)
        stopper.start()
        wait_until(lambda: "inproc-stop" not in live_workers(client, timeout_s=1.0), "the token went away")
        release.set()
        stopper.join(timeout=10)
        assert not stopper.is_alive()
        assert [r.ok is not None for r in first] == [True]
        (reply,) = list(second)
        with pytest.raises(RemoteError, match="shut down before simulating the request") as info:
            decode_message(reply.err.payload.to_bytes(), RolloutReply, max_bytes=1 << 20)
        assert info.value.code is WireCode.UNAVAILABLE
    finally:
        release.set()
        service.stop()


# ---------------------------------------------------------------- settings, worker id, BLAS threads (no processes)


@pytest.mark.parametrize(
    ("host", "pid", "expected"),
    [
        ("node1.lab.local", 42, "node1.lab.local-42"),
        ("my host/α*", 7, "my-host--7"),
        ("..x..y", 1, "x.y-1"),
        ("", 3, "worker-3"),
        ("h" * 100, 123456, "h" * 57 + "-123456"),
    ],
)
def test_default_worker_id_is_a_safe_key_chunk(host: str, pid: int, expected: str) -> None:
    assert default_worker_id(host, pid) == expected


def test_settings_flags_over_environment_over_defaults() -> None:
    env = {"PLACE_ZENOH_CONNECT": "tcp/a:1, tcp/b:2", "PLACE_WORKER_ID": "w-env", "PLACE_MAX_REQUEST_BYTES": "4096"}
    settings = parse_settings([], env)
    assert (
        settings.connect == ("tcp/a:1", "tcp/b:2")
        and settings.worker_id == "w-env"
        and settings.max_request_bytes == 4096
    )
    settings = parse_settings(["--worker-id", "w-flag", "--max-queued", "0"], env)
    assert settings.worker_id == "w-flag" and settings.max_queued == 0
    default = parse_settings([], {})
    assert (
        default.worker_id == default_worker_id()
        and default.max_request_bytes == 64 * 1024 * 1024
        and default.max_queued == 2
    )


def test_bad_settings_are_one_line_option_errors() -> None:
    with pytest.raises(
        OptionError, match=r"^setting --worker-id / PLACE_WORKER_ID: .*invalid worker id 'a/b': use 1-64 characters"
    ):
        parse_settings([], {"PLACE_WORKER_ID": "a/b"})
    with pytest.raises(OptionError, match="PLACE_MAX_REQUEST_BYTES"):
        parse_settings([], {"PLACE_MAX_REQUEST_BYTES": "10"})


def test_blas_threads_are_limited_unless_set() -> None:
    env = {"OMP_NUM_THREADS": "2"}
    limit_blas_threads(env, loaded=False)
    assert env == {"OMP_NUM_THREADS": "2", "OPENBLAS_NUM_THREADS": "1"}
    untouched: dict[str, str] = {}
    limit_blas_threads(untouched, loaded=True)  # numpy already loaded: too late, leave the environment alone
    assert untouched == {}


def test_worker_module_limits_blas_threads_before_numpy_loads() -> None:
    code = (
        "import os, placectl.sim_worker.service; "
        "print(os.environ['OPENBLAS_NUM_THREADS'], os.environ['OMP_NUM_THREADS'])"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.split() == ["1", "1"]
