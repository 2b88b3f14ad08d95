"""The gateway over real Zenoh: router and place-gateway as processes, on a SQLite file in a temp dir."""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Iterator
from importlib.resources import files
from pathlib import Path

import msgpack
import pytest
import zenoh
from zenoh_helpers import (
    ROUTER_READY,
    running,
    running_router,
    start_router,
    start_service,
    stderr_text,
    stop_process,
    wait_for_line,
)

from placectl.clients import gateway as gw
from placectl.errors import InputError, NotFoundError, RefusedError, RemoteError, UnavailableError, WireCode
from placectl.gateway.settings import parse_settings
from placectl.schemas import keys
from placectl.schemas.jobs import USER_OPS, JobOptions, JobState, ProgressEvent, ShowReply, ShowRequest
from placectl.schemas.keys import OPERATOR, gateway_key, gateway_user_key
from placectl.schemas.wire import decode_message, encode_message
from placectl.transport.config import connect_session

GATEWAY_READY = "place-gateway serving"
MAX_DEMO_BYTES = 512 * 1024
MAX_SCENE_BYTES = 64 * 1024
DEMO = files("placectl").joinpath("examples/demo_clean.csv").read_bytes()
QUERY_TIMEOUT_S = 10.0


def gateway_args(endpoint: str, config_path: Path, db: Path, *extra: str) -> list[str]:
    return [
        "-m",
        "placectl.gateway.service",
        "--connect",
        endpoint,
        "--config",
        str(config_path),
        "--db",
        str(db),
        *extra,
    ]


def wait_for_gateway(session: zenoh.Session, timeout_s: float = 10.0) -> None:
    """The ready line comes before the router knows the queryables: wait for the token (declared last)."""
    deadline = time.monotonic() + timeout_s
    while not gw.gateways_alive(session, timeout_s=1.0):
        assert time.monotonic() < deadline, "the gateway's token never became visible"
        time.sleep(0.01)


def raw_query(session: zenoh.Session, op: str, payload: bytes | None) -> bytes:
    """Send raw bytes to one gateway operation; the ok payload, or raise what its error reply says."""
    key = gateway_user_key(OPERATOR, op) if op in USER_OPS else gateway_key(op)
    replies = list(session.get(key, payload=payload, timeout=QUERY_TIMEOUT_S))
    assert len(replies) == 1, f"expected one reply, got {len(replies)}"
    if replies[0].ok is not None:
        return replies[0].ok.payload.to_bytes()
    decode_message(replies[0].err.payload.to_bytes(), ShowReply, max_bytes=1 << 20)
    raise AssertionError("error reply without an error envelope")


@pytest.fixture(scope="module")
def stack(zenoh_config_file: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, object]]:
    """A router and a place-gateway (max demo 512 KiB) as processes; both must exit 0 on SIGTERM."""
    db = tmp_path_factory.mktemp("gateway") / "jobs.sqlite3"
    with running_router(zenoh_config_file) as endpoint:
        env = {"PLACE_MAX_DEMO_BYTES": str(MAX_DEMO_BYTES), "PLACE_MAX_SCENE_BYTES": str(MAX_SCENE_BYTES)}
        with running(gateway_args(endpoint, zenoh_config_file, db), GATEWAY_READY, env=env) as proc:
            yield endpoint, proc


@pytest.fixture(scope="module")
def session(stack: tuple[str, object], zenoh_config_file: Path) -> Iterator[zenoh.Session]:
    s = connect_session([stack[0]], config_path=zenoh_config_file)
    try:
        wait_for_gateway(s)
        yield s
    finally:
        s.close()


@pytest.mark.zenoh
def test_submit_show_list(session: zenoh.Session) -> None:
    options = JobOptions(optimizer="pgpe", iterations=10, seed=5, jig_offset_m=(0.01, 0.0, 0.0))
    reply = gw.submit_job(session, DEMO, client="t-submit", filename="demo_clean.csv", options=options)
    assert reply.created and reply.state is JobState.QUEUED and reply.job_id.startswith("job-")
    shown = gw.show_job(session, reply.job_id)
    assert shown.options == options.model_copy(
        update={"max_wall_s": 86400.0}
    )  # a wall time left None: the gateway's maximum
    assert shown.demo_bytes == len(DEMO) and shown.job.filename == "demo_clean.csv"
    assert [j.job_id for j in gw.list_jobs(session, client="t-submit")] == [reply.job_id]
    with pytest.raises(NotFoundError, match="no job 'job-000000000000'"):
        gw.show_job(session, "job-000000000000")


@pytest.mark.zenoh
def test_resubmission_with_the_same_key_reattaches(session: zenoh.Session) -> None:
    first = gw.submit_job(session, DEMO, client="t-key", key="run-1")
    again = gw.submit_job(session, DEMO, client="t-key", key="run-1")
    assert first.created and not again.created and again.job_id == first.job_id
    assert len(gw.list_jobs(session, client="t-key")) == 1
    with pytest.raises(RefusedError, match="use a new key"):
        gw.submit_job(session, DEMO, client="t-key", key="run-1", options=JobOptions(seed=9))


@pytest.mark.zenoh
def test_cancel(session: zenoh.Session) -> None:
    job_id = gw.submit_job(session, DEMO, client="t-cancel").job_id
    reply = gw.cancel_job(session, job_id)
    assert reply.cancelled and reply.state is JobState.CANCELLED
    again = gw.cancel_job(session, job_id)
    assert not again.cancelled and "already cancelled" in again.message
    assert [j.state for j in gw.list_jobs(session, client="t-cancel", state="cancelled")] == [JobState.CANCELLED]


@pytest.mark.zenoh
def test_a_malformed_demo_is_bad_input_naming_the_line(session: zenoh.Session) -> None:
    lines = DEMO.split(b"\n")
    broken = b"\n".join(lines[:30] + [b"0.3,1,2"] + lines[31:])
    with pytest.raises(InputError, match=r"^mine\.csv:31: expected 7 fields") as info:
        gw.submit_job(session, broken, client="t-bad", filename="mine.csv")
    assert info.value.exit_code == 3
    fields = lines[30].split(b",")
    fields[1] = b"1.3"  # the UR5 judges the reach at submission too (its IK, as encode does)
    far = b"\n".join(lines[:30] + [b",".join(fields)] + lines[31:])
    with pytest.raises(
        InputError, match=r"^mine\.csv:31: pose \(x, y, z, rx, ry, rz\) = \(1\.3, .* out of the UR5's reach"
    ):
        gw.submit_job(session, far, client="t-bad", filename="mine.csv")
    with pytest.raises(RemoteError, match="larger than this gateway accepts: demo files up to 524288") as too_big:
        gw.submit_job(session, b"x" * (MAX_DEMO_BYTES + 2 * 1024 * 1024), client="t-bad", filename="big.csv")
    assert too_big.value.code is WireCode.TOO_LARGE
    assert gw.list_jobs(session, client="t-bad") == []


@pytest.mark.zenoh
def test_a_broken_or_oversized_scene_is_refused_at_submission_and_no_job_is_kept(session: zenoh.Session) -> None:
    from placectl.scenes.bundle import read_bundle
    from placectl.scenes.description import bundled_path
    from placectl.schemas.convert_scene import bundle_to_model

    cover = bundle_to_model(read_bundle(bundled_path("cover")))
    broken = cover.model_copy(update={"document": cover.document.replace(b"force_bound: 100", b"force_bound: -5")})
    with pytest.raises(InputError, match=r"scene\.yaml: field force_bound: value -5: Input should be greater than 0"):
        gw.submit_job(session, DEMO, client="t-scene", options=JobOptions(scene=broken))
    sunk = cover.model_copy(update={"document": cover.document.replace(b"pos: [0, 0, 0.003]", b"pos: [0, 0, 0.0015]")})
    with pytest.raises(
        InputError, match=r"field placed\.pose: the part collides with the fixture there \(part plate 1\.50 mm into"
    ) as into:  # the full check runs
        gw.submit_job(session, DEMO, client="t-scene", options=JobOptions(scene=sunk))
    assert into.value.exit_code == 3
    files = [*cover.files, cover.files[0].model_copy(update={"name": "padding.xml", "data": b" " * MAX_SCENE_BYTES})]
    with pytest.raises(RemoteError, match=r"over the gateway's limit of 65536 bytes \(PLACE_MAX_SCENE_BYTES\)") as big:
        gw.submit_job(
            session, DEMO, client="t-scene", options=JobOptions(scene=cover.model_copy(update={"files": files}))
        )
    assert big.value.code is WireCode.TOO_LARGE and big.value.exit_code == 3
    assert gw.list_jobs(session, client="t-scene") == []
    reply = gw.submit_job(session, DEMO, client="t-scene", options=JobOptions(scene=cover))  # the good one is kept
    assert gw.show_job(session, reply.job_id).options.scene == cover


@pytest.mark.zenoh
def test_claim_checkpoint_and_events_live_and_replayed(session: zenoh.Session) -> None:
    job_id = gw.submit_job(session, DEMO, client="t-learn", filename="demo_clean.csv").job_id
    live: list[ProgressEvent] = []
    got_finish = threading.Event()

    def on_event(event: ProgressEvent) -> None:
        live.append(event)
        if event.kind == "finished":
            got_finish.set()

    subscriber = gw.subscribe_progress(session, job_id, on_event)
    try:
        time.sleep(0.2)  # the subscription reaches the router
        claimed = claim_until(session, "learner-a", job_id, lease_s=20)
        assert claimed.demo == DEMO and claimed.checkpoint is None and claimed.claims == 1
        assert gw.renew_lease(session, job_id, "learner-a").ok
        with pytest.raises(RefusedError, match="held by learner learner-a, not learner-b"):
            gw.save_checkpoint(session, job_id, "learner-b", 1, b"nope")
        ack = gw.save_checkpoint(session, job_id, "learner-a", 3, b"\x01state\x00", {"rollouts": 30, "best_cost": 1.5})
        gw.report_progress(session, job_id, "learner-a", {"iteration": 4, "rollouts": 40})
        gw.finish_job(session, job_id, "learner-a", "placed", b'{"dmps": []}', {"rollouts": 41})
        assert got_finish.wait(5.0), "the finished event was not published"
    finally:
        subscriber.undeclare()
    replay = gw.job_events(session, job_id)
    assert [e.kind for e in replay.events] == ["submitted", "claimed", "checkpoint", "progress", "finished"]
    assert [e.seq for e in replay.events] == [0, 1, 2, 3, 4] and replay.next_seq == 5 and ack.seq == 2
    assert [e.seq for e in gw.job_events(session, job_id, from_seq=2).events] == [2, 3, 4]
    assert [e.seq for e in live] == [1, 2, 3, 4] and live == replay.events[1:]  # the same events, live
    result = gw.job_result(session, job_id)
    assert (result.state, result.result) == (JobState.PLACED, b'{"dmps": []}')
    assert gw.show_job(session, job_id).job.rollouts == 41


def claim_until(session: zenoh.Session, learner_id: str, job_id: str, lease_s: float):
    """Claim until ``job_id`` comes (earlier tests may have left queued jobs, handed out oldest first)."""
    while (claimed := gw.claim_job(session, learner_id, lease_s=lease_s)) is not None:
        if claimed.job_id == job_id:
            return claimed
    raise AssertionError(f"job {job_id} was never handed out")


@pytest.mark.zenoh
def test_a_job_whose_learner_died_is_picked_up_again_from_its_checkpoint(session: zenoh.Session) -> None:
    job_id = gw.submit_job(session, DEMO, client="t-requeue").job_id
    claim_until(session, "learner-dies", job_id, lease_s=0.5)
    gw.save_checkpoint(session, job_id, "learner-dies", 6, b"iteration-6")
    deadline = time.monotonic() + 5.0
    while gw.show_job(session, job_id).job.state is not JobState.QUEUED:  # the gateway's sweep runs every second
        assert time.monotonic() < deadline, "the expired lease was not requeued"
        time.sleep(0.1)
    resumed = claim_until(session, "learner-next", job_id, lease_s=20)
    assert (resumed.checkpoint, resumed.checkpoint_iteration, resumed.claims) == (b"iteration-6", 6, 2)
    assert [e.kind for e in gw.job_events(session, job_id).events] == [
        "submitted",
        "claimed",
        "checkpoint",
        "requeued",
        "claimed",
    ]
    assert not gw.renew_lease(session, job_id, "learner-dies").ok


@pytest.mark.zenoh
@pytest.mark.parametrize(
    "payload", [b"\xc1garbage", b"", None, msgpack.packb({"v": 2, "type": "job_show_request", "body": {}})]
)
def test_garbage_and_wrong_versions_are_bad_message(session: zenoh.Session, stack, payload: bytes | None) -> None:
    for op in ("submit", "show", "claim", "checkpoint"):
        with pytest.raises(RemoteError) as info:
            raw_query(session, op, payload)
        assert info.value.code is WireCode.BAD_MESSAGE
    assert stack[1].poll() is None
    assert gw.list_jobs(session, limit=1) is not None  # still answering


@pytest.mark.zenoh
def test_a_wildcard_job_id_never_reaches_the_store(session: zenoh.Session) -> None:
    for bad in ("*", "**", "$*", "a/b", ".."):
        with pytest.raises(InputError, match="A-Z a-z 0-9 _ - ."):
            gw.show_job(session, bad)  # refused locally
        forged = encode_message(ShowRequest.model_construct(job_id=bad))  # a client that skips the check
        with pytest.raises(RemoteError, match="invalid job id") as info:
            raw_query(session, "show", forged)
        assert info.value.code is WireCode.BAD_MESSAGE


@pytest.mark.zenoh
def test_no_gateway_is_unavailable(router: str, zenoh_config_file: Path) -> None:
    s = connect_session([router], config_path=zenoh_config_file)
    try:
        t0 = time.monotonic()
        with pytest.raises(
            UnavailableError,
            match=r"^no gateway answered on place/gateway/nobody/submit within 1 s: is `placectl up` running\?$",
        ):
            gw.submit_job(s, DEMO, client="nobody", timeout_s=1)
        assert time.monotonic() - t0 < 3.0
    finally:
        s.close()


@pytest.mark.zenoh
def test_sigkill_and_restart_on_the_same_db_keeps_jobs_and_events(
    router: str, zenoh_config_file: Path, tmp_path: Path
) -> None:
    db = tmp_path / "jobs.sqlite3"
    s = connect_session([router], config_path=zenoh_config_file)
    proc = start_service(gateway_args(router, zenoh_config_file, db))
    try:
        wait_for_line(proc, GATEWAY_READY)
        wait_for_gateway(s)
        jobs = [gw.submit_job(s, DEMO, client="t-restart", key=f"k{i}").job_id for i in range(3)]
        claimed = gw.claim_job(s, "learner-r", lease_s=60)
        gw.save_checkpoint(s, claimed.job_id, "learner-r", 2, b"resume-here")
        before = {j: gw.job_events(s, j).events for j in jobs}
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        stop_process(proc)
        proc = start_service(gateway_args(router, zenoh_config_file, db))
        wait_for_line(proc, GATEWAY_READY)
        assert "(2 queued, 1 running)" in Path(proc.stderr_path).read_text()
        wait_for_gateway(s)
        assert {j: gw.job_events(s, j).events for j in jobs} == before
        assert gw.submit_job(s, DEMO, client="t-restart", key="k1").job_id == jobs[1]  # the key still re-attaches
        assert gw.renew_lease(s, claimed.job_id, "learner-r").ok  # the learner keeps its job across the restart
        assert gw.show_job(s, claimed.job_id).checkpoint_iteration == 2
    finally:
        stop_process(proc)
        s.close()


@pytest.mark.zenoh
def test_a_bad_db_path_exits_with_a_usage_message(router: str, zenoh_config_file: Path, tmp_path: Path) -> None:
    proc = start_service(gateway_args(router, zenoh_config_file, tmp_path / "missing" / "jobs.sqlite3"))
    try:
        assert proc.wait(timeout=20) == 3
        assert "place-gateway: error: job database" in Path(proc.stderr_path).read_text()
    finally:
        stop_process(proc)


def test_settings_flags_over_environment_over_defaults() -> None:
    default = parse_settings([], {})
    assert (default.db, default.lease_s, default.max_jobs_per_client) == (Path("placectl-jobs.sqlite3"), 30.0, 20)
    env = {"PLACE_GATEWAY_DB": "/tmp/x.sqlite3", "PLACE_MAX_JOBS_PER_CLIENT": "5", "PLACE_GATEWAY_LEASE_S": "12"}
    settings = parse_settings(["--db", "/tmp/y.sqlite3"], env)
    assert (settings.db, settings.max_jobs_per_client, settings.lease_s) == (Path("/tmp/y.sqlite3"), 5, 12.0)
    with pytest.raises(Exception, match="PLACE_GATEWAY_LEASE_S"):
        parse_settings([], {"PLACE_GATEWAY_LEASE_S": "0"})


def test_gateway_keys() -> None:
    assert keys.token_key("gateway", "abc") == "place/alive/gateway/abc"
    assert keys.gateway_selector() == "place/gateway/**" and keys.jobs_progress_selector() == "place/job/*/*/progress"
    assert keys.gateway_users_selector("list") == "place/gateway/*/list"
    with pytest.raises(InputError):
        keys.token_key("gateway", "**")
    for key in (
        keys.gateway_selector(),
        keys.tokens_selector("gateway"),
        keys.jobs_progress_selector(),
        keys.gateway_users_selector("show"),
        keys.job_progress_selector("job-1"),
        keys.token_key("gateway", "z.1"),
    ):
        assert str(zenoh.KeyExpr(key)) == key


@pytest.mark.zenoh
def test_a_submission_of_three_files_through_a_real_gateway_keeps_all_three(session: zenoh.Session) -> None:
    noisy = files("placectl").joinpath("examples/demo_noisy.csv").read_bytes()
    partial = files("placectl").joinpath("examples/demo_partial.csv").read_bytes()
    more = [(noisy, "b.csv"), (DEMO, "c.csv")]
    job_id = gw.submit_job(session, DEMO, client="t-multi", filename="a.csv", more_demos=more).job_id
    claimed = claim_until(session, "learner-multi", job_id, lease_s=20)
    assert (claimed.demo, claimed.filename) == (DEMO, "a.csv")
    assert [(m.data, m.filename) for m in claimed.more_demos] == more
    with pytest.raises(InputError, match=r"^p\.csv: ends .* from where a\.csv ends") as info:
        gw.submit_job(session, DEMO, client="t-multi", filename="a.csv", more_demos=[(partial, "p.csv")])
    assert info.value.exit_code == 3
    with pytest.raises(InputError, match=r"^b\.csv:1: no orientation columns") as bad:
        gw.submit_job(
            session, DEMO, client="t-multi", filename="a.csv", more_demos=[(b"timestamp,x\n0,1,2\n", "b.csv")]
        )
    assert bad.value.exit_code == 3
    five = [(DEMO, f"{i}.csv") for i in range(4)]
    assert 5 * len(DEMO) > MAX_DEMO_BYTES
    with pytest.raises(RemoteError, match=r"the 5 files are \d+ bytes, over the gateway's limit") as big:
        gw.submit_job(session, DEMO, client="t-multi", filename="a.csv", more_demos=five)
    assert big.value.code is WireCode.TOO_LARGE
    assert [j.job_id for j in gw.list_jobs(session, client="t-multi")] == [job_id]


@pytest.mark.zenoh
def test_a_router_outage_longer_than_a_lease_takes_no_job_from_its_learner(
    zenoh_config_file: Path, tmp_path: Path
) -> None:
    """router_contact.py: while the router is gone nobody can renew, so nothing is requeued; once it is
    back every running job's lease lasts the gateway's --lease-s more (30 s here) and the learner keeps it."""
    router, endpoint = start_router(zenoh_config_file)
    router_args = ["-m", "placectl.router", "--listen", endpoint, "--config", str(zenoh_config_file)]
    proc = start_service(gateway_args(endpoint, zenoh_config_file, tmp_path / "jobs.sqlite3", "--lease-s", "30"))
    s = connect_session([endpoint], config_path=zenoh_config_file)
    try:
        wait_for_line(proc, GATEWAY_READY)
        wait_for_gateway(s)
        job_id = gw.submit_job(s, DEMO, client="t-outage").job_id
        assert gw.claim_job(s, "learner-o", lease_s=1.0).job_id == job_id
        os.kill(router.pid, signal.SIGKILL)
        router.wait(timeout=10)
        time.sleep(3.0)  # three leases long: the gateway's sweep ran twice meanwhile
        router = start_service(router_args)
        wait_for_line(router, f"{ROUTER_READY} {endpoint}")
        wait_for_gateway(s, timeout_s=30.0)
        assert gw.renew_lease(s, job_id, "learner-o", lease_s=1.0).ok
        kinds = [e.kind for e in gw.job_events(s, job_id).events]
        assert kinds == ["submitted", "claimed"], kinds
        assert "the router is back; 1 running job(s) keep their learners for 30 s more" in stderr_text(proc)
    finally:
        s.close()
        stop_process(proc)
        stop_process(router)
