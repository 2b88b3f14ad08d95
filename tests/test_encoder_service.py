"""The encoder service over real Zenoh: router and place-encoder as processes; config and settings."""

from __future__ import annotations

import json
import math
import os
import signal
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import msgpack
import numpy as np
import pytest
import zenoh
from test_wire import make_result
from zenoh_helpers import (
    ENCODER_READY,
    encoder_args,
    free_tcp_port,
    running,
    running_router,
    start_router,
    start_service,
    stop_process,
)

from placectl.clients.encoder import encode_remote, encoders_alive
from placectl.encoder.service import ENVELOPE_OVERHEAD_BYTES, EncoderService
from placectl.encoder.settings import EncoderSettings, parse_settings
from placectl.errors import DemoError, InputError, OptionError, RemoteError, UnavailableError, WireCode
from placectl.router import parse_settings as parse_router_settings
from placectl.schemas.encode import EncodeOptions, EncodeResult
from placectl.schemas.keys import encoder_key
from placectl.schemas.messages import EncodeRequest
from placectl.schemas.wire import decode_message, encode_message
from placectl.transport.config import build_config, connect_session

MAX_DEMO_BYTES = 256 * 1024
QUERY_TIMEOUT_S = 30.0


def smooth_demo_csv(duration_s: float = 3.0, rate_hz: float = 125.0) -> bytes:
    """A UR-style CSV: a few cm of smooth motion around (0.4, -0.2, 0.3), tool pointing down."""
    t = np.arange(0.0, duration_s + 1e-9, 1.0 / rate_hz)
    u = np.clip((t - 0.5) / (duration_s - 1.0), 0.0, 1.0)
    s = 10 * u**3 - 15 * u**4 + 6 * u**5
    rows = ["timestamp,x,y,z,rx,ry,rz"]
    for ti, si in zip(t, s):
        rows.append(f"{ti:.4f},{0.4 + 0.04 * si:.6f},{-0.2 + 0.02 * si:.6f},{0.3 - 0.03 * si:.6f},{math.pi:.6f},0,0")
    return ("\n".join(rows) + "\n").encode()


def raw_query(session: zenoh.Session, payload: bytes | None) -> bytes:
    """Send raw bytes to the encoder; return the reply payload, or raise what decoding the error says."""
    replies = list(session.get(encoder_key(), payload=payload, timeout=QUERY_TIMEOUT_S))
    assert len(replies) == 1, f"expected one reply, got {len(replies)}"
    reply = replies[0]
    if reply.ok is not None:
        return reply.ok.payload.to_bytes()
    decode_message(reply.err.payload.to_bytes(), EncodeResult, max_bytes=1 << 20)
    raise AssertionError("error reply without an error envelope")


# ---------------------------------------------------------------- one router + one encoder process


@pytest.fixture(scope="module")
def stack(zenoh_config_file: Path) -> Iterator[tuple[str, object]]:
    """A router and a place-encoder (max demo 256 KiB) as processes; both must exit 0 on SIGTERM."""
    with running_router(zenoh_config_file) as endpoint:
        args = encoder_args(endpoint, zenoh_config_file)
        with running(args, ENCODER_READY, env={"PLACE_MAX_DEMO_BYTES": str(MAX_DEMO_BYTES)}) as proc:
            yield endpoint, proc


@pytest.fixture(scope="module")
def client(stack: tuple[str, object], zenoh_config_file: Path) -> Iterator[zenoh.Session]:
    session = connect_session([stack[0]], config_path=zenoh_config_file)
    try:
        deadline = time.monotonic() + 10.0
        while not encoders_alive(session, timeout_s=1.0):  # the ready line came before the router knew
            assert time.monotonic() < deadline, "the encoder process's token never became visible"
            time.sleep(0.01)
        yield session
    finally:
        session.close()


@pytest.mark.zenoh
def test_liveliness_token_announces_the_encoder(client: zenoh.Session) -> None:
    alive = encoders_alive(client)
    assert len(alive) == 1 and alive[0].startswith("place/alive/encoder/")


@pytest.mark.zenoh
def test_wrong_version_is_bad_message(client: zenoh.Session) -> None:
    payload = msgpack.packb({"v": 2, "type": "encode_request", "body": {}}, use_bin_type=True)
    with pytest.raises(RemoteError, match="version 2 not supported: expected version 1") as info:
        raw_query(client, payload)
    assert info.value.code is WireCode.BAD_MESSAGE


@pytest.mark.zenoh
@pytest.mark.parametrize("payload", [b"\xc1garbage", b"", None, b"\x93\x01\x02"])
def test_garbage_is_bad_message(client: zenoh.Session, payload: bytes | None) -> None:
    with pytest.raises(RemoteError) as info:
        raw_query(client, payload)
    assert info.value.code is WireCode.BAD_MESSAGE


@pytest.mark.zenoh
def test_oversized_request_is_too_large(client: zenoh.Session) -> None:
    demo = b"x" * (MAX_DEMO_BYTES + ENVELOPE_OVERHEAD_BYTES)
    with pytest.raises(
        RemoteError, match=f"larger than this encoder accepts: demo files up to {MAX_DEMO_BYTES} bytes"
    ) as info:
        encode_remote(client, demo, EncodeOptions(), "big.csv", QUERY_TIMEOUT_S)
    assert info.value.code is WireCode.TOO_LARGE


@pytest.mark.zenoh
def test_demo_over_the_limit_is_refused_by_encode_demo(client: zenoh.Session) -> None:
    with pytest.raises(RemoteError) as info:
        encode_remote(client, b"x" * (MAX_DEMO_BYTES + 1), EncodeOptions(), "big.csv", QUERY_TIMEOUT_S)
    assert info.value.code is WireCode.TOO_LARGE


@pytest.mark.zenoh
def test_bad_demo_is_bad_input_and_names_the_file(client: zenoh.Session) -> None:
    with pytest.raises(RemoteError, match=r"^mine\.csv") as info:
        encode_remote(client, b"timestamp,x\n0,1\n", EncodeOptions(), "mine.csv", QUERY_TIMEOUT_S)
    assert info.value.code is WireCode.BAD_INPUT


@pytest.mark.zenoh
def test_survives_a_bad_request_and_answers_the_next(client: zenoh.Session, stack: tuple[str, object]) -> None:
    with pytest.raises(RemoteError):
        raw_query(client, b"\xc1")
    with pytest.raises(RemoteError) as info:
        encode_remote(client, b"not a demo", EncodeOptions(), "next.csv", QUERY_TIMEOUT_S)
    assert info.value.code is WireCode.BAD_INPUT
    assert stack[1].poll() is None  # type: ignore[attr-defined]


@pytest.mark.zenoh
def test_remote_result_equals_local_encode(client: zenoh.Session) -> None:
    from placectl.dmp.pipeline import encode_demo

    data, options = smooth_demo_csv(), EncodeOptions(n_basis=10)
    try:
        local = encode_demo(data, options, source="smooth.csv")
    except NotImplementedError:
        pytest.skip("encode_demo is not implemented yet")
    remote = encode_remote(client, data, options, "smooth.csv", QUERY_TIMEOUT_S)
    assert remote.model_dump(mode="json") == local.model_dump(mode="json")  # shows where they differ
    assert encode_message(remote) == encode_message(local)  # and dtypes, shapes, bits


# ---------------------------------------------------------------- in-process service on its own router


@pytest.fixture
def session_pair(router: str, zenoh_config_file: Path) -> Iterator[tuple[zenoh.Session, zenoh.Session]]:
    """Two client sessions on a fresh router: (service side, client side)."""
    service_side = connect_session([router], config_path=zenoh_config_file)
    try:
        client_side = connect_session([router], config_path=zenoh_config_file)
        try:
            yield service_side, client_side
        finally:
            client_side.close()
    finally:
        service_side.close()


def serve(sessions: tuple[zenoh.Session, zenoh.Session], encode, **settings: int) -> EncoderService:
    """Start an in-process service on the first session; return once the second one sees its token.

    The token is declared after the queryable on the same link, so once it is visible the queryable
    is known to the router too (a query sent before that gets no reply at all).
    """
    service = EncoderService(sessions[0], EncoderSettings(max_demo_bytes=MAX_DEMO_BYTES, **settings), encode=encode)
    service.start()
    deadline = time.monotonic() + 10.0
    while not encoders_alive(sessions[1], timeout_s=1.0):
        assert time.monotonic() < deadline, "the in-process encoder's token never became visible"
        time.sleep(0.01)
    return service


@pytest.mark.zenoh
def test_encode_demo_raising_is_internal_and_the_service_keeps_serving(session_pair, capfd) -> None:
    service_side, client_side = session_pair
    calls: list[str] = []

    def flaky(data: bytes, options: EncodeOptions, *, source: str, max_bytes: int) -> EncodeResult:
        calls.append(source)
        if source == "boom.csv":
            raise ZeroDivisionError("boom")
        if source == "refused.csv":
            raise DemoError("no time column", source=source, line=1)
        return make_result()

    service = serve(session_pair, flaky)
    try:
        with pytest.raises(RemoteError, match="internal error: ZeroDivisionError: boom") as info:
            encode_remote(client_side, b"x", EncodeOptions(), "boom.csv", QUERY_TIMEOUT_S)
        assert info.value.code is WireCode.INTERNAL
        with pytest.raises(RemoteError, match=r"^refused\.csv:1: no time column") as info:
            encode_remote(client_side, b"x", EncodeOptions(), "refused.csv", QUERY_TIMEOUT_S)
        assert info.value.code is WireCode.BAD_INPUT
        result = encode_remote(client_side, b"x", EncodeOptions(), "fine.csv", QUERY_TIMEOUT_S)
        assert encode_message(result) == encode_message(make_result())
    finally:
        service.stop()
    assert calls == ["boom.csv", "refused.csv", "fine.csv"]
    assert "Traceback" in capfd.readouterr().err  # the unexpected error was logged, the DemoError not


@pytest.mark.zenoh
def test_full_queue_is_refused_at_once(session_pair) -> None:
    service_side, client_side = session_pair
    started, release = threading.Event(), threading.Event()

    def slow(data: bytes, options: EncodeOptions, *, source: str, max_bytes: int) -> EncodeResult:
        started.set()
        release.wait(QUERY_TIMEOUT_S)
        return make_result()

    service = serve(session_pair, slow, workers=1, max_queued=0)
    try:
        first = client_side.get(
            encoder_key(), payload=encode_message(EncodeRequest(demo=b"x")), timeout=QUERY_TIMEOUT_S
        )
        assert started.wait(QUERY_TIMEOUT_S)
        t0 = time.monotonic()
        with pytest.raises(RemoteError, match="busy") as info:
            encode_remote(client_side, b"x", EncodeOptions(), "second.csv", QUERY_TIMEOUT_S)
        assert info.value.code is WireCode.REFUSED and time.monotonic() - t0 < 2.0
        release.set()
        replies = list(first)
        assert len(replies) == 1 and replies[0].ok is not None
    finally:
        release.set()
        service.stop()


@pytest.mark.zenoh
def test_slow_encoder_times_out_as_unavailable(session_pair) -> None:
    service_side, client_side = session_pair
    release = threading.Event()
    service = serve(session_pair, lambda *a, **k: release.wait(QUERY_TIMEOUT_S) and make_result())
    try:
        t0 = time.monotonic()
        with pytest.raises(UnavailableError, match=r"no encoder service answered on place/encoder/encode within 0.5 s"):
            encode_remote(client_side, b"x", EncodeOptions(), "slow.csv", timeout_s=0.5)
        assert time.monotonic() - t0 < 3.0
    finally:
        release.set()
        service.stop()


@pytest.mark.zenoh
def test_no_encoder_is_unavailable_quickly(session_pair) -> None:
    t0 = time.monotonic()
    with pytest.raises(UnavailableError, match="no encoder service answered on place/encoder/encode within 10 s"):
        encode_remote(session_pair[1], b"x", EncodeOptions(), "a.csv", timeout_s=10)
    assert time.monotonic() - t0 < 5.0
    assert encoders_alive(session_pair[1], timeout_s=0.5) == []


# ---------------------------------------------------------------- unreachable router, process exits


@pytest.mark.zenoh
def test_unreachable_router_is_unavailable_quickly(zenoh_config_file: Path) -> None:
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    t0 = time.monotonic()
    with pytest.raises(UnavailableError) as info:
        connect_session([endpoint], config_path=zenoh_config_file)
    elapsed_s = time.monotonic() - t0
    assert elapsed_s < 5.0
    assert str(info.value) == (
        f"cannot reach the Zenoh router at {endpoint}: is `placectl up` or place-router running? "
        "set --connect or PLACE_ZENOH_CONNECT"
    )


@pytest.mark.zenoh
def test_encoder_without_router_exits_unavailable(zenoh_config_file: Path) -> None:
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    proc = start_service(encoder_args(endpoint, zenoh_config_file, "--connect-timeout-s", "1"))
    try:
        proc.wait(timeout=20)
        assert proc.returncode == 4
        assert (
            f"place-encoder: error: cannot reach the Zenoh router at {endpoint}" in Path(proc.stderr_path).read_text()
        )
    finally:
        stop_process(proc)


@pytest.mark.zenoh
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_router_stops_cleanly_on_signal(zenoh_config_file: Path, signum: int) -> None:
    proc, _ = start_router(zenoh_config_file)
    try:
        os.kill(proc.pid, signum)
        assert proc.wait(timeout=10) == 0
    finally:
        stop_process(proc)


@pytest.mark.zenoh
def test_router_refuses_a_busy_port(router: str) -> None:
    proc = start_service(["-m", "placectl.router", "--listen", router])
    try:
        assert proc.wait(timeout=20) == 4
        assert "cannot listen" in Path(proc.stderr_path).read_text()
    finally:
        stop_process(proc)


# ---------------------------------------------------------------- config and settings (no processes)


def _json(config: zenoh.Config, key: str) -> object:
    return json.loads(config.get_json(key))


def test_config_defaults_bound_the_connect_and_disable_multicast() -> None:
    config = build_config(connect=["tcp/127.0.0.1:7447"], connect_timeout_s=1.5)
    assert _json(config, "mode") == "client"
    assert _json(config, "scouting/multicast/enabled") is False
    assert _json(config, "transport/shared_memory/enabled") is False
    assert _json(config, "connect/timeout_ms") == 1500
    assert _json(config, "connect/exit_on_failure") is True


def test_config_file_may_enable_multicast_and_keeps_its_endpoints(tmp_path: Path) -> None:
    path = tmp_path / "z.json5"
    path.write_text(
        '{ scouting: { multicast: { enabled: true } }, connect: { endpoints: ["tcp/10.0.0.1:7447"], timeout_ms: 300 } }'
    )
    config = build_config(config_path=path)
    assert _json(config, "scouting/multicast/enabled") is True
    assert _json(config, "connect/endpoints") == ["tcp/10.0.0.1:7447"]
    assert _json(config, "connect/timeout_ms") == 300
    assert _json(build_config(config_path=path, connect=["tcp/127.0.0.1:1"]), "connect/endpoints") == [
        "tcp/127.0.0.1:1"
    ]


def test_router_config_listens_where_told() -> None:
    config = build_config(listen=["tcp/127.0.0.1:7999"], mode="router")
    assert _json(config, "mode") == "router" and _json(config, "listen/endpoints") == ["tcp/127.0.0.1:7999"]


@pytest.mark.parametrize(
    "kwargs", [{"connect": ["foo"]}, {"listen": ["tcp/"]}, {"mode": "boss"}, {"connect_timeout_s": 0}]
)
def test_bad_config_values_are_option_errors(kwargs: dict) -> None:
    with pytest.raises(OptionError):
        build_config(**kwargs)


def test_bad_config_files_are_input_errors(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="does not exist"):
        build_config(config_path=tmp_path / "missing.json5")
    (tmp_path / "bad.json5").write_text("{ modez: 1 }")
    with pytest.raises(InputError, match="not a valid zenoh config: .*unknown field `modez`"):
        build_config(config_path=tmp_path / "bad.json5")


def test_encoder_settings_flags_over_environment_over_defaults() -> None:
    env = {"PLACE_ZENOH_CONNECT": "tcp/a:1, tcp/b:2", "PLACE_MAX_DEMO_BYTES": "1000"}
    settings = parse_settings([], env)
    assert settings.connect == ("tcp/a:1", "tcp/b:2") and settings.max_demo_bytes == 1000
    settings = parse_settings(["--connect", "tcp/c:3", "--max-demo-bytes", "5"], env)
    assert settings.connect == ("tcp/c:3",) and settings.max_demo_bytes == 5
    default = parse_settings([], {})
    assert default.connect is None and default.max_demo_bytes == 64 * 1024 * 1024 and default.config is None


def test_bad_settings_are_one_line_option_errors() -> None:
    with pytest.raises(
        OptionError, match=r"^setting --max-demo-bytes / PLACE_MAX_DEMO_BYTES: .*greater than or equal to 1"
    ):
        parse_settings([], {"PLACE_MAX_DEMO_BYTES": "0"})
    with pytest.raises(OptionError, match="PLACE_ENCODER_WORKERS"):
        parse_settings([], {"PLACE_ENCODER_WORKERS": "many"})


def test_router_settings() -> None:
    assert (
        parse_router_settings([]).listen is None
    )  # the config file's endpoints, else tcp/127.0.0.1:7447 (build_config)
    assert parse_router_settings(["--listen", "tcp/127.0.0.1:1,tcp/127.0.0.1:2"]).listen == (
        "tcp/127.0.0.1:1",
        "tcp/127.0.0.1:2",
    )
