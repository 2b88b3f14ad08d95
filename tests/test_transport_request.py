"""The request-one-reply client and the reply classifier without zenoh: a fake session and a fake clock."""

from __future__ import annotations

import pytest

from placectl.errors import BadMessageError, NotFoundError, RefusedError, RemoteError, WireCode
from placectl.schemas.encode import EncodeOptions
from placectl.schemas.messages import EncodeRequest
from placectl.schemas.wire import MessageTooLargeError, encode_error, encode_message
from placectl.transport.request import (
    NoReplyError,
    ReplyKind,
    RequestTimeoutError,
    UnansweredError,
    classify,
    is_error_envelope,
    request,
)

TIMEOUT_S = 5.0
MESSAGE = EncodeRequest(demo=b"abc", filename="d.csv", options=EncodeOptions())


class FakeBytes:
    def __init__(self, data: bytes) -> None:
        self._data = data

    def to_bytes(self) -> bytes:
        return self._data


class FakeSample:
    def __init__(self, data: bytes) -> None:
        self.payload = FakeBytes(data)


class FakeReply:
    def __init__(self, ok: bytes | None = None, err: bytes | None = None) -> None:
        self.ok = None if ok is None else FakeSample(ok)
        self.err = None if err is None else FakeSample(err)


class FakeClock:
    def __init__(self) -> None:
        self.now_s = 100.0

    def __call__(self) -> float:
        return self.now_s


class FakeSession:
    """``get`` yields the given replies, each after advancing the clock by its delay."""

    def __init__(self, clock: FakeClock, *replies: tuple[float, FakeReply], end_after_s: float = 0.0) -> None:
        self._clock, self._replies, self._end_after_s = clock, replies, end_after_s
        self.sent: list[tuple[str, bytes | None, float]] = []

    def get(self, key: str, *, payload: bytes | None, timeout: float):
        self.sent.append((key, payload, timeout))
        for delay_s, reply in self._replies:
            self._clock.now_s += delay_s
            yield reply
        self._clock.now_s += self._end_after_s


def ask(session: FakeSession, clock: FakeClock, **kwargs) -> EncodeRequest:
    return request(
        session,
        "place/test",
        b"payload",
        EncodeRequest,
        timeout_s=TIMEOUT_S,
        max_reply_bytes=kwargs.pop("max_reply_bytes", 1 << 20),
        peer="the tester",
        clock=clock,
        **kwargs,
    )


def test_an_ok_reply_is_decoded() -> None:
    clock = FakeClock()
    session = FakeSession(clock, (0.1, FakeReply(ok=encode_message(MESSAGE))))
    assert ask(session, clock) == MESSAGE
    assert session.sent == [("place/test", b"payload", TIMEOUT_S)]


def test_an_error_reply_is_its_remote_error_or_its_local_class() -> None:
    clock = FakeClock()
    refused = FakeReply(err=encode_error(RefusedError("busy")))
    with pytest.raises(RemoteError, match="^busy$") as info:
        ask(FakeSession(clock, (0.1, refused)), clock)
    assert info.value.code is WireCode.REFUSED
    with pytest.raises(RefusedError, match="^busy$"):
        ask(FakeSession(clock, (0.1, refused)), clock, local_errors=True)
    missing = FakeReply(err=encode_error(NotFoundError("no job x")))
    with pytest.raises(NotFoundError, match="no job x"):
        ask(FakeSession(clock, (0.1, missing)), clock, local_errors=True)


def test_an_error_envelope_at_the_deadline_is_still_the_services_error() -> None:
    clock = FakeClock()
    late = FakeReply(err=encode_error(RefusedError("busy")))
    with pytest.raises(RemoteError, match="busy"):
        ask(FakeSession(clock, (TIMEOUT_S, late)), clock)


def test_zenohs_own_timeout_reply_is_a_timeout_whatever_it_says() -> None:
    clock = FakeClock()
    for text in (b"Timeout", b"", b"anything else"):
        session = FakeSession(clock, (TIMEOUT_S, FakeReply(err=text)))
        with pytest.raises(RequestTimeoutError, match="the tester did not answer on place/test within 5 s"):
            ask(session, clock)
    with pytest.raises(RequestTimeoutError, match="^start one$"):
        ask(FakeSession(clock, (TIMEOUT_S + 1, FakeReply(err=b"Timeout"))), clock, unanswered="start one")


def test_no_reply_before_the_deadline_is_no_reply_and_after_it_a_timeout() -> None:
    clock = FakeClock()
    with pytest.raises(NoReplyError, match="nothing serves it"):
        ask(FakeSession(clock, end_after_s=0.01), clock)
    with pytest.raises(RequestTimeoutError):
        ask(FakeSession(clock, end_after_s=TIMEOUT_S), clock)
    assert issubclass(NoReplyError, UnansweredError) and issubclass(RequestTimeoutError, UnansweredError)


def test_an_envelope_less_error_reply_before_the_deadline_is_a_bad_message() -> None:
    clock = FakeClock()
    with pytest.raises(BadMessageError, match="not a msgpack message|not a placectl message"):
        ask(FakeSession(clock, (0.1, FakeReply(err=b"Timeout"))), clock)
    with pytest.raises(BadMessageError, match="the tester sent an error reply that carries no error envelope"):
        ask(FakeSession(clock, (0.1, FakeReply(err=encode_message(MESSAGE)))), clock)


def test_an_oversized_reply_is_too_large() -> None:
    clock = FakeClock()
    big = FakeReply(ok=encode_message(MESSAGE.model_copy(update={"demo": b"x" * 4096})))
    with pytest.raises(MessageTooLargeError):
        ask(FakeSession(clock, (0.1, big)), clock, max_reply_bytes=1024)


def test_classify_is_pure() -> None:
    envelope = encode_error(RefusedError("busy"))
    assert classify(True, b"", elapsed_s=0.0, timeout_s=1.0) is ReplyKind.OK
    assert classify(False, envelope, elapsed_s=9.0, timeout_s=1.0) is ReplyKind.ERROR
    assert classify(False, b"Timeout", elapsed_s=1.0, timeout_s=1.0) is ReplyKind.TIMEOUT
    assert classify(False, b"Timeout", elapsed_s=0.5, timeout_s=1.0) is ReplyKind.ERROR
    assert is_error_envelope(envelope) and not is_error_envelope(b"Timeout") and not is_error_envelope(b"\x90")
