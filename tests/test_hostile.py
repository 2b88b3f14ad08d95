"""Hostile input sent straight to a real place-gateway over Zenoh: raw queries with crafted payloads.

A router and a gateway run as processes (no learner: nothing here needs one). Before anything hostile
happens, client ``victim`` submits a normal job; every test then throws something at the gateway and
checks the answer: one error reply, one line, the right wire code, a message that names the problem.
The last test checks that the gateway is still alive and the victim's job exactly as it was (state,
summary, events): no id, key, selector or payload reached, read or cancelled it.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from importlib.resources import files
from pathlib import Path

import msgpack
import pytest
import zenoh
from test_gateway_service import GATEWAY_READY, gateway_args, wait_for_gateway
from zenoh_helpers import running, running_router

from placectl.clients import gateway as gw
from placectl.gateway.settings import GatewaySettings, parse_settings
from placectl.schemas.jobs import USER_OPS, JobState
from placectl.schemas.keys import gateway_key, gateway_user_key
from placectl.transport.config import connect_session

DEMO = files("placectl").joinpath("examples/demo_clean.csv").read_bytes()
LINES = DEMO.split(b"\n")
MAX_DEMO_BYTES = 256 * 1024
MAX_SCENE_BYTES = 64 * 1024
MAX_JOBS_PER_CLIENT = 4
REPLY_TIMEOUT_S = 10.0
BAD_IDS = [
    "*",
    "**",
    "$*",
    "a/b",
    "job-*",
    "..",
    "a..b",
    ".hidden",
    "?",
    "a?b=1",
    "#",
    "a#b",
    "a b",
    " ",
    "",
    "x" * 1000,
    "job\x00",
    "é",
]


def envelope(type_: str, body: object, v: object = 1) -> bytes:
    return msgpack.packb({"v": v, "type": type_, "body": body}, use_bin_type=True)


def submission(demo: bytes = DEMO, client: str = "hostile", **fields: object) -> bytes:
    return envelope("job_submit_request", {"demo": demo, "client": client, "filename": "hostile.csv", **fields})


def op_key(op: str, user: str = "hostile") -> str:
    """The key of ``op``: a user operation asked as ``user`` (the client of :func:`submission`)."""
    return gateway_user_key(user, op) if op in USER_OPS else gateway_key(op)


def ask(
    session: zenoh.Session, op: str, payload: bytes | None, selector: str | None = None
) -> list[tuple[str, object]]:
    """Every reply to one raw query: ("ok", decoded envelope) or (wire code, message)."""
    out: list[tuple[str, object]] = []
    for reply in session.get(selector or op_key(op), payload=payload, timeout=REPLY_TIMEOUT_S):
        if reply.ok is not None:
            out.append(("ok", msgpack.unpackb(reply.ok.payload.to_bytes())))
        else:
            err = msgpack.unpackb(reply.err.payload.to_bytes())
            assert set(err) == {"v", "type", "code", "message"} and err["type"] == "error", err
            out.append((err["code"], err["message"]))
    return out


def refused(
    session: zenoh.Session, op: str, payload: bytes | None, code: str, *needles: str, user: str = "hostile"
) -> str:
    """The one error reply to ``payload`` (asked as ``user``): it has ``code``, is one line and contains every
    needle."""
    replies = ask(session, op, payload, op_key(op, user))
    assert len(replies) == 1, replies
    got_code, message = replies[0]
    assert got_code == code, replies
    assert isinstance(message, str) and "\n" not in message and "Traceback" not in message, message
    for needle in needles:
        assert needle in message, f"{needle!r} not in {message!r}"
    return message


@pytest.fixture(scope="module")
def gateway(zenoh_config_file: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, object]]:
    """A router and a place-gateway with small limits (demo 256 KiB, 4 jobs per client)."""
    db = tmp_path_factory.mktemp("hostile") / "jobs.sqlite3"
    env = {
        "PLACE_MAX_DEMO_BYTES": str(MAX_DEMO_BYTES),
        "PLACE_MAX_SCENE_BYTES": str(MAX_SCENE_BYTES),
        "PLACE_MAX_JOBS_PER_CLIENT": str(MAX_JOBS_PER_CLIENT),
    }
    with (
        running_router(zenoh_config_file) as endpoint,
        running(gateway_args(endpoint, zenoh_config_file, db), GATEWAY_READY, env=env) as proc,
    ):
        yield endpoint, proc


@pytest.fixture(scope="module")
def session(gateway: tuple[str, object], zenoh_config_file: Path) -> Iterator[zenoh.Session]:
    s = connect_session([gateway[0]], config_path=zenoh_config_file)
    try:
        wait_for_gateway(s)
        yield s
    finally:
        s.close()


@pytest.fixture(scope="module")
def victim(session: zenoh.Session) -> dict:
    """Another client's normal job, submitted before anything hostile, and what the gateway said about it."""
    job_id = gw.submit_job(session, DEMO, client="victim", filename="victim.csv", key="victim-key").job_id
    return {"job_id": job_id, "show": gw.show_job(session, job_id), "events": gw.job_events(session, job_id).events}


def assert_untouched(session: zenoh.Session, victim: dict) -> None:
    shown = gw.show_job(session, victim["job_id"])
    assert shown == victim["show"] and shown.job.state is JobState.QUEUED
    assert gw.job_events(session, victim["job_id"]).events == victim["events"]


@pytest.mark.zenoh
@pytest.mark.parametrize(
    ("demo", "needles"),
    [
        (
            b"\n".join([*LINES[:40], LINES[40].replace(b"0.", b"abc", 1), *LINES[41:]]),
            ["hostile.csv:41:", "expected a number", "abc"],
        ),
        (
            b"\n".join([*LINES[:40], LINES[40].split(b",")[0] + b",nan,0,0,0,0,0", *LINES[41:]]),
            ["hostile.csv:41:", "not a finite number"],
        ),
        (
            b"\n".join([LINES[0], *(b",".join(line.split(b",")[:5]) for line in LINES[1:])]),
            ["hostile.csv:2:", "expected 7 fields", "got 5"],
        ),
        (b"\n".join([*LINES[:40], LINES[40] + b",7", *LINES[41:]]), ["hostile.csv:41:", "expected 7 fields", "got 8"]),
        (b"a,b,c\n1,2,3\n", ["hostile.csv:1:", "no orientation columns"]),
        (DEMO[:500] + b"\x00" + DEMO[500:], ["not a text file", "NUL byte at byte offset 500"]),
        (bytes(range(256)) * 10, ["not a text file"]),
        (DEMO.replace(b"timestamp", b"t\xe9mestamp", 1), ["not a text file", "invalid UTF-8 byte 0xe9"]),
        (b"", ["the file is empty"]),
        (b"\n \n\t\n", ["the file is empty"]),
        (LINES[0] + b"\n", ["a header but no data rows"]),
    ],
    ids=[
        "bad-number",
        "nan",
        "wrong-columns",
        "extra-column",
        "wrong-header",
        "nul",
        "binary",
        "latin-1",
        "empty",
        "blank",
        "header-only",
    ],
)
def test_a_malformed_demonstration_is_bad_input_naming_it(
    session: zenoh.Session, victim: dict, demo: bytes, needles: list[str]
) -> None:
    refused(session, "submit", submission(demo), "bad_input", *needles)


@pytest.mark.zenoh
def test_an_oversized_demonstration_is_too_large_at_the_settings_limit(session: zenoh.Session, victim: dict) -> None:
    field = GatewaySettings.model_fields["max_demo_bytes"]
    assert field.default == 64 * 1024 * 1024 and "max_demo_bytes" in str(parse_settings(["--max-demo-bytes", "10"], {}))
    assert parse_settings([], {"PLACE_MAX_DEMO_BYTES": str(MAX_DEMO_BYTES)}).max_demo_bytes == MAX_DEMO_BYTES
    over = DEMO + b"\n" * (MAX_DEMO_BYTES + 1 - len(DEMO))
    refused(
        session,
        "submit",
        submission(over),
        "too_large",
        f"{MAX_DEMO_BYTES + 1} bytes",
        f"limit of {MAX_DEMO_BYTES} bytes (PLACE_MAX_DEMO_BYTES)",
    )
    t0 = time.monotonic()  # beyond demo + scene + envelope allowance: refused by its size, before unpacking
    refused(
        session,
        "submit",
        b"\x00" * (MAX_DEMO_BYTES + MAX_SCENE_BYTES + 2 * 1024 * 1024),
        "too_large",
        "larger than this gateway accepts",
        f"demo files up to {MAX_DEMO_BYTES} bytes (PLACE_MAX_DEMO_BYTES)",
    )
    assert time.monotonic() - t0 < 5.0


@pytest.mark.zenoh
@pytest.mark.parametrize(
    ("options", "code", "needles"),
    [
        ({"iterations": -1}, "bad_message", ["options.iterations", "greater than or equal to 0"]),
        ({"iterations": 10**9}, "bad_message", ["options.iterations", "less than or equal to 100000"]),
        (
            {"iterations": 10_001},
            "refused",
            ["iterations=10001", "0 to 10000 iterations", "PLACE_GATEWAY_MAX_ITERATIONS"],
        ),
        ({"budget": 0}, "bad_message", ["options.budget", "greater than or equal to 1"]),
        ({"budget": 10**12}, "bad_message", ["options.budget", "less than or equal to 1000000"]),
        ({"budget": 100_001}, "refused", ["budget=100001", "1 to 100000 rollouts", "PLACE_GATEWAY_MAX_BUDGET"]),
        ({"max_wall_s": 1e9}, "bad_message", ["options.max_wall_s", "less than or equal to"]),
        ({"max_wall_s": 86_401}, "refused", ["max_wall_s=86401", "at most 86400 s", "PLACE_GATEWAY_MAX_WALL_S"]),
        ({"max_wall_s": -1.0}, "bad_message", ["options.max_wall_s", "greater than 0"]),
        ({"max_wall_s": float("nan")}, "bad_message", ["options.max_wall_s", "finite number"]),
        ({"jig_offset_m": [float("nan"), 0, 0]}, "bad_message", ["options.jig_offset_m.0", "finite number"]),
        ({"jig_offset_m": [0, float("inf"), 0]}, "bad_message", ["options.jig_offset_m.1", "finite number"]),
        ({"jig_offset_m": [0, 0, 5.0]}, "bad_message", ["options.jig_offset_m.2", "less than or equal to 0.2"]),
        ({"jig_offset_m": [0, 0]}, "bad_message", ["options.jig_offset_m"]),
        ({"optimizer": "magic"}, "bad_message", ["options.optimizer", "'thesis', 'thesis-basic', 'pgpe' or 'cma'"]),
        ({"seed": -1}, "bad_message", ["options.seed", "greater than or equal to 0"]),
        ({"seed": 2**64 - 1}, "bad_message", ["options.seed", "less than or equal to 9223372036854775807"]),
        ({"split_s": [2.0, 1.0]}, "bad_message", ["options.split_s", "strictly increasing"]),
        ({"split_s": [float("inf")]}, "bad_message", ["options.split_s.0", "finite number"]),
        ({"smooth_s": 1e6}, "bad_message", ["options.smooth_s", "less than or equal to 5"]),
        ({"shaping": float("-inf")}, "bad_message", ["options.shaping", "finite number"]),
        ({"subspace": "**"}, "bad_message", ["options.subspace"]),
        ({"workers": 64}, "bad_message", ["options.workers", "Extra inputs are not permitted"]),
        ({"__class__": "os.system"}, "bad_message", ["options.__class__", "Extra inputs are not permitted"]),
    ],
)
def test_an_option_out_of_range_is_refused_naming_it(
    session: zenoh.Session, victim: dict, options: dict, code: str, needles: list[str]
) -> None:
    refused(session, "submit", submission(options=options), code, *needles)


@pytest.mark.zenoh
def test_extra_and_missing_fields_and_hostile_file_names(session: zenoh.Session, victim: dict) -> None:
    refused(session, "submit", submission(evil=True), "bad_message", "evil: Extra inputs are not permitted")
    refused(session, "submit", envelope("job_submit_request", {"client": "x"}), "bad_message", "demo: Field required")
    for name in ("red\x1b[31m.csv", "two\nlines.csv", "nul\x00.csv", "del\x7f.csv", "c1\x9b2J.csv"):
        refused(session, "submit", submission(filename=name), "bad_message", "filename", "control character")
    refused(session, "submit", submission(filename="x" * 5000), "bad_message", "filename", "at most 4096 characters")
    # A file name is text, never a key: wildcard characters in it are stored as they are.
    reply = gw.submit_job(session, DEMO, client="names", filename="../**/$*?a=b#c d.csv")
    assert gw.show_job(session, reply.job_id).job.filename == "../**/$*?a=b#c d.csv"
    gw.cancel_job(session, reply.job_id)


@pytest.mark.zenoh
@pytest.mark.parametrize("bad", BAD_IDS, ids=lambda s: repr(s[:12]))
def test_identifiers_with_key_expression_characters_reach_no_job(
    session: zenoh.Session, victim: dict, bad: str
) -> None:
    """Job ids, client ids and keys that are not a key chunk are refused before the store; the victim's job
    (submitted first, by another client) is neither read nor cancelled by any of them."""
    for op, body, what in [
        ("show", {"job_id": bad}, "job id"),
        ("cancel", {"job_id": bad}, "job id"),
        ("events", {"job_id": bad}, "job id"),
        ("result", {"job_id": bad}, "job id"),
        ("list", {"client": bad}, "client id"),
        ("renew", {"job_id": bad, "learner_id": "L"}, "job id"),
        ("claim", {"learner_id": bad}, "learner id"),
        ("progress", {"job_id": victim["job_id"], "learner_id": bad, "data": {}}, "learner id"),
        ("finish", {"job_id": victim["job_id"], "learner_id": bad, "state": "failed"}, "learner id"),
    ]:
        type_ = {"list": "job_list_request", "progress": "job_progress_request"}.get(op, f"job_{op}_request")
        if bad in ("", "x" * 1000, " ") or not bad.isascii():
            refused(session, op, envelope(type_, body), "bad_message", f"invalid {what}")
        else:
            refused(session, op, envelope(type_, body), "bad_message", f"invalid {what}", repr(bad))
    refused(session, "submit", submission(client=bad), "bad_message", "invalid client id")
    refused(session, "submit", submission(client="hostile", key=bad), "bad_message", "invalid job key")
    assert_untouched(session, victim)


@pytest.mark.zenoh
def test_wildcard_selectors_and_another_clients_key_reach_no_job(session: zenoh.Session, victim: dict) -> None:
    for selector in (
        "place/gateway/*",
        "place/gateway/**",
        "place/**",
        "place/gateway/*/cancel",
        "place/gateway/*/cancel?job_id=*",
        "place/*/*/cancel",
        "place/gateway/hostile/*",
    ):
        replies = ask(session, "cancel", envelope("job_cancel_request", {"job_id": "*"}), selector)
        assert replies and all(code == "bad_message" for code, _ in replies), replies
    for selector in ("place/gateway/**", "place/gateway/*/cancel", "place/gateway/hostile/*", "place/gateway/**/x"):
        replies = ask(session, "cancel", envelope("job_cancel_request", {"job_id": victim["job_id"]}), selector)
        assert all(code == "bad_message" for code, _ in replies), replies  # a wildcard names no user: refused
        if selector != "place/gateway/**/x":
            assert any("ask the gateway on place/gateway/<user>/cancel" in str(m) for _, m in replies), replies
    replies = ask(session, "cancel", envelope("job_cancel_request", {"job_id": "*"}), "place/gateway/hostile/cancel")
    assert [code for code, _ in replies] == ["bad_message"] and "invalid job id '*'" in str(replies[0][1])
    for selector in ("place/gateway/$*", "place/gateway/#", "place/gateway/", "place//gateway"):
        with pytest.raises(zenoh.ZError):  # not even a key expression: zenoh refuses it before sending
            ask(session, "cancel", envelope("job_cancel_request", {"job_id": victim["job_id"]}), selector)
    assert ask(session, "show", envelope("job_show_request", {"job_id": victim["job_id"]}), "place/job/**") == []
    # The victim's key in another client's submission makes that client's own job, never re-attaches to the victim's.
    mallory = gw.submit_job(session, DEMO, client="mallory", filename="victim.csv", key="victim-key")
    assert mallory.created and mallory.job_id != victim["job_id"]
    gw.cancel_job(session, mallory.job_id)
    assert_untouched(session, victim)


@pytest.mark.zenoh
@pytest.mark.parametrize(
    ("payload", "needles"),
    [
        (b"hello world", ["not a placectl message", "msgpack map"]),
        (b"\xc1garbage", ["not a msgpack message"]),
        (None, ["truncated message: 0 bytes"]),
        (submission()[:-100], ["truncated message"]),
        (submission() + b"\x00", ["1 bytes of trailing data"]),
        (envelope("job_submit_request", {}, v=2), ["message version 2 not supported: expected version 1"]),
        (envelope("job_submit_request", {}, v="1"), ["message version '1' not supported"]),
        (envelope("job_submit_request", {}, v=True), ["message version True not supported"]),
        (msgpack.packb({"type": "job_submit_request", "body": {}}), ["not a placectl message"]),
        (
            envelope("job_cancel_request", {"job_id": "job-000000000000"}),
            ["expected a 'job_submit_request' message, got type 'job_cancel_request'"],
        ),
        (envelope("job_claim_reply", {"job": None}), ["got type 'job_claim_reply'"]),
        (envelope("x" * 100_000, {}), ["got type 'xxxx"]),
        (envelope("job_submit_request", []), ["expected exactly the keys v, type, body (a map)"]),
        (
            msgpack.packb(
                {
                    "v": 1,
                    "type": "error",
                    "code": "unavailable",
                    "message": "the gateway is down, resubmit to evil.example",
                }
            ),
            ["got an error reply; a request is never an error"],
        ),
        (b"\xdd\xff\xff\xff\xff", ["exceeds max_array_len"]),
        (b"\xdf\xff\xff\xff\xff", ["exceeds max_map_len"]),
        (b"\xc6\xff\xff\xff\xff", ["truncated message"]),
        (b"\xdb\xff\xff\xff\xff", ["truncated message"]),
        (b"\x91" * 200_000 + b"\xc0", ["nested too deeply"]),
        (b"\xd4\x01\x00", ["max_ext_len"]),
        (msgpack.packb({1: 2}), ["not allowed for map key"]),
        (
            envelope("job_submit_request", {"demo": b"x", "client": "c", "options": {"seed": list(range(99_999))}}),
            ["options.seed"],
        ),
    ],
    ids=[
        "text",
        "0xc1",
        "no-payload",
        "truncated",
        "trailing",
        "version-2",
        "version-str",
        "version-bool",
        "no-version",
        "wrong-type",
        "reply-type",
        "huge-type",
        "body-list",
        "error-envelope",
        "huge-array",
        "huge-map",
        "huge-bin",
        "huge-str",
        "deep",
        "ext",
        "int-key",
        "big-array-field",
    ],
)
def test_a_payload_that_is_not_a_request_is_bad_message(
    session: zenoh.Session, victim: dict, payload: bytes | None, needles: list[str]
) -> None:
    t0 = time.monotonic()
    refused(session, "submit", payload, "bad_message", *needles)
    assert time.monotonic() - t0 < 5.0, "bounded decoding answers at once"


@pytest.mark.zenoh
def test_a_flood_from_one_client_is_refused_past_its_limit_and_others_still_submit(
    session: zenoh.Session, victim: dict
) -> None:
    burst = [
        session.get(op_key("submit", "flood"), payload=submission(client="flood"), timeout=30.0) for _ in range(30)
    ]
    codes: dict[str, int] = {}
    for receiver in burst:  # 30 submissions in flight at once: the store counts them one at a time
        replies = list(receiver)
        assert len(replies) == 1
        if replies[0].ok is not None:
            codes["ok"] = codes.get("ok", 0) + 1
            continue
        err = msgpack.unpackb(replies[0].err.payload.to_bytes())
        assert err["code"] == "refused", err
        assert (
            f"client flood has {MAX_JOBS_PER_CLIENT} jobs queued or running; the limit is {MAX_JOBS_PER_CLIENT} "
            "(PLACE_MAX_JOBS_PER_CLIENT)"
        ) in err["message"] or "PLACE_GATEWAY_MAX_QUEUED_SUBMITS" in err["message"], err
        codes["refused"] = codes.get("refused", 0) + 1
    while len(gw.list_jobs(session, client="flood")) < MAX_JOBS_PER_CLIENT:  # if some were refused as busy
        gw.submit_job(session, DEMO, client="flood")
    assert codes.get("ok", 0) <= MAX_JOBS_PER_CLIENT and codes["refused"] >= 30 - MAX_JOBS_PER_CLIENT, codes
    refused(
        session,
        "submit",
        submission(client="flood"),
        "refused",
        "client flood has 4 jobs queued or running",
        "the limit is 4 (PLACE_MAX_JOBS_PER_CLIENT)",
        user="flood",
    )
    assert len(gw.list_jobs(session, client="flood")) == MAX_JOBS_PER_CLIENT
    assert gw.submit_job(session, DEMO, client="bystander").created  # another client is not affected
    for job in gw.list_jobs(session, client="flood"):  # a finished (here: cancelled) job frees its place
        gw.cancel_job(session, job.job_id)
    assert gw.submit_job(session, DEMO, client="flood").created


@pytest.mark.zenoh
def test_numbers_beyond_64_bits_are_refused_not_internal_errors(session: zenoh.Session, victim: dict) -> None:
    """msgpack carries integers up to 2**64 - 1, SQLite up to 2**63 - 1: the messages' bounds say so."""
    job_id = victim["job_id"]
    refused(
        session,
        "events",
        envelope("job_events_request", {"job_id": job_id, "from_seq": 2**63}),
        "bad_message",
        "from_seq",
        "less than or equal to 9223372036854775807",
    )
    assert len(gw.job_events(session, job_id, from_seq=2**63 - 1).events) == 0
    for op, body in [
        ("checkpoint", {"job_id": job_id, "learner_id": "L", "iteration": 2**64 - 1, "state": b"x"}),
        ("progress", {"job_id": job_id, "learner_id": "L", "data": {"rollouts": 2**64 - 1}}),
        ("finish", {"job_id": job_id, "learner_id": "L", "state": "placed", "summary": {"rollouts": 2**63}}),
        ("progress", {"job_id": job_id, "learner_id": "L", "data": {"line\n\x1b[2J": 1}}),
        ("claim", {"learner_id": "L", "lease_s": float("nan")}),
    ]:  # these reach no job: L holds none, and the request is refused before the store
        type_ = "job_progress_request" if op == "progress" else f"job_{op}_request"
        message = refused(session, op, envelope(type_, body), "bad_message")
        assert (
            "64 bits" in message
            or "less than or equal to" in message
            or "control character" in message
            or "finite" in message
        )
    assert_untouched(session, victim)


def big_slow_demo(n_bytes: int) -> bytes:
    """A well-formed recording of about ``n_bytes`` that the reader reads to its end before refusing it
    (it lasts longer than one demonstration may): the slowest thing a submission can make the gateway do."""
    rows = [line.split(b",", 1)[1] for line in LINES[1:] if line]
    out, n, size = [LINES[0]], 0, 0
    while size < n_bytes:
        line = b"%.2f," % (n * 0.02) + rows[n % len(rows)]
        out.append(line)
        size += len(line) + 1
        n += 1
    return b"\n".join(out) + b"\n"


@pytest.mark.zenoh
def test_reading_large_demonstrations_does_not_hold_up_other_requests(zenoh_config_file: Path, tmp_path: Path) -> None:
    """Found here: with one intake thread, every request (a learner's lease renewal too) waited behind the
    demonstrations being read, seconds each at the 64 MiB limit; submissions now have their own."""
    with (
        running_router(zenoh_config_file) as endpoint,
        running(gateway_args(endpoint, zenoh_config_file, tmp_path / "jobs.sqlite3"), GATEWAY_READY),
    ):
        s = connect_session([endpoint], config_path=zenoh_config_file)
        try:
            wait_for_gateway(s)
            job_id = gw.submit_job(s, DEMO, client="steady").job_id
            payload = submission(big_slow_demo(24 * 1024 * 1024), client="big")
            answers: list[tuple[str, object]] = []
            t0 = time.monotonic()

            def send() -> None:
                answers.extend(ask(s, "submit", payload))

            senders = [threading.Thread(target=send) for _ in range(4)]
            for thread in senders:
                thread.start()
            latencies = []
            while any(thread.is_alive() for thread in senders):
                t = time.monotonic()
                assert gw.show_job(s, job_id, timeout_s=30).job.state is JobState.QUEUED
                latencies.append(time.monotonic() - t)
                time.sleep(0.05)
            reading_s = time.monotonic() - t0
            for thread in senders:
                thread.join()
        finally:
            s.close()
    assert [code for code, _ in answers] == ["bad_input"] * 4 and "over the limit of 3600 s" in str(answers[0][1]), (
        answers
    )
    assert reading_s > 1.5, reading_s  # the gateway was busy reading for a while
    assert max(latencies) < min(1.0, reading_s / 2) and len(latencies) > 5, (reading_s, latencies)


@pytest.mark.zenoh
def test_after_all_of_it_the_gateway_is_alive_and_the_first_job_intact(
    gateway: tuple[str, object], session: zenoh.Session, victim: dict
) -> None:
    assert gateway[1].poll() is None
    assert_untouched(session, victim)
    assert [j.job_id for j in gw.list_jobs(session, client="victim")] == [victim["job_id"]]
    again = gw.submit_job(session, DEMO, client="victim", filename="victim.csv", key="victim-key")
    assert (again.created, again.job_id) == (False, victim["job_id"])  # the key still re-attaches
    assert gw.submit_job(session, DEMO, client="after-all").created
