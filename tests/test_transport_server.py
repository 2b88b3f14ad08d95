"""The queued-queryable server without zenoh: fake queries fed to :class:`QueuedServer`."""

from __future__ import annotations

import threading

import pytest

from placectl.errors import RemoteError, WireCode
from placectl.schemas.encode import EncodeResult
from placectl.schemas.wire import decode_message
from placectl.transport.server import QueuedServer, busy_error, send_reply, unavailable_error

WAIT_S = 10.0


class FakePayload:
    def __init__(self, data: bytes) -> None:
        self._data = data

    def to_bytes(self) -> bytes:
        return self._data


class FakeQuery:
    """Records its one reply; ``done`` is set when it is dropped."""

    def __init__(self, data: bytes | None = b"x", *, fail_reply: bool = False) -> None:
        self.payload = None if data is None else FakePayload(data)
        self.replies: list[tuple[str, str | None, bytes]] = []
        self.done = threading.Event()
        self._fail = fail_reply

    def reply(self, key_expr: str, payload: bytes) -> None:
        if self._fail:
            raise RuntimeError("the querier is gone")
        self.replies.append(("ok", key_expr, payload))

    def reply_err(self, payload: bytes) -> None:
        if self._fail:
            raise RuntimeError("the querier is gone")
        self.replies.append(("err", None, payload))

    def drop(self) -> None:
        self.done.set()

    def wait(self) -> FakeQuery:
        assert self.done.wait(WAIT_S), "the query was never dropped"
        return self

    def error_code(self) -> WireCode:
        ((kind, _, payload),) = self.replies
        assert kind == "err"
        with pytest.raises(RemoteError) as info:
            decode_message(payload, EncodeResult, max_bytes=1 << 16)
        return info.value.code


def make_server(threads: int = 1, capacity: int = 2, **kwargs) -> QueuedServer:
    return QueuedServer(
        "test",
        threads=threads,
        capacity=capacity,
        busy=busy_error("busy"),
        closing=unavailable_error("closing"),
        **kwargs,
    )


class Gate:
    """A handler that blocks until released; records the payloads it saw."""

    def __init__(self) -> None:
        self.started = threading.Semaphore(0)
        self.release = threading.Event()
        self.seen: list[bytes] = []

    def __call__(self, payload: bytes) -> tuple[bool, bytes]:
        self.seen.append(payload)
        self.started.release()
        assert self.release.wait(WAIT_S)
        return True, payload.upper()


def test_replies_on_the_key_and_drops_each_query() -> None:
    server = make_server()
    server.start()
    try:
        q = FakeQuery(b"abc")
        server.offer(q, "k/1", lambda p: (True, p[::-1]))
        assert q.wait().replies == [("ok", "k/1", b"cba")]
        empty = FakeQuery(None)
        server.offer(empty, "k/1", lambda p: (False, b"no:" + p))
        assert empty.wait().replies == [("err", None, b"no:")]
        stats = server.stats()
        assert (stats.served, stats.failed, stats.refused, stats.in_progress, stats.waiting) == (1, 1, 0, 0, 0)
    finally:
        server.stop(WAIT_S)


def test_full_queue_is_refused_at_once_and_a_slot_frees_when_answered() -> None:
    gate = Gate()
    server = make_server(threads=1, capacity=2)
    server.start()
    try:
        first, second, third = FakeQuery(b"a"), FakeQuery(b"b"), FakeQuery(b"c")
        server.offer(first, "k", gate)
        assert gate.started.acquire(timeout=WAIT_S)
        server.offer(second, "k", gate)
        server.offer(third, "k", gate)  # 1 in progress + 1 waiting: full
        assert third.done.is_set() and third.error_code() is WireCode.REFUSED
        stats = server.stats()
        assert (stats.in_progress, stats.waiting, stats.refused) == (1, 1, 1)
        gate.release.set()
        assert first.wait().replies == [("ok", "k", b"A")] and second.wait().replies == [("ok", "k", b"B")]
        again = FakeQuery(b"d")
        server.offer(again, "k", gate)
        assert again.wait().replies == [("ok", "k", b"D")]
    finally:
        gate.release.set()
        server.stop(WAIT_S)


def test_n_threads_serve_n_queries_at_once() -> None:
    gate = Gate()
    server = make_server(threads=3, capacity=3)
    server.start()
    try:
        queries = [FakeQuery(bytes([97 + i])) for i in range(3)]
        for q in queries:
            server.offer(q, "k", gate)
        for _ in queries:  # all three handlers run before any is released
            assert gate.started.acquire(timeout=WAIT_S)
        assert server.stats().in_progress == 3
        gate.release.set()
        assert sorted(q.wait().replies[0][2] for q in queries) == [b"A", b"B", b"C"]
    finally:
        gate.release.set()
        server.stop(WAIT_S)


def test_a_raising_handler_is_internal_and_a_failing_reply_does_not_kill_the_thread(capfd) -> None:
    server = make_server()
    server.start()
    try:
        boom = FakeQuery()
        server.offer(boom, "k", lambda p: 1 / 0)
        assert boom.wait().error_code() is WireCode.INTERNAL
        gone = FakeQuery(fail_reply=True)
        server.offer(gone, "k", lambda p: (True, p))
        gone.wait()
        after = FakeQuery(b"z")
        server.offer(after, "k", lambda p: (True, p))
        assert after.wait().replies == [("ok", "k", b"z")]
    finally:
        server.stop(WAIT_S)
    err = capfd.readouterr().err
    assert "ZeroDivisionError" in err and "the querier is gone" in err


def test_after_close_new_queries_are_unavailable_and_queued_ones_are_served() -> None:
    gate = Gate()
    server = make_server(threads=1, capacity=3)
    server.start()
    first, queued = FakeQuery(b"a"), FakeQuery(b"b")
    server.offer(first, "k", gate)
    assert gate.started.acquire(timeout=WAIT_S)
    server.offer(queued, "k", gate)
    server.close()
    late = FakeQuery()
    server.offer(late, "k", gate)
    assert late.done.is_set() and late.error_code() is WireCode.UNAVAILABLE
    gate.release.set()
    server.stop(WAIT_S)
    assert first.wait().replies == [("ok", "k", b"A")] and queued.wait().replies == [("ok", "k", b"B")]


def test_stopped_answers_the_waiting_queries_instead_of_serving_them() -> None:
    gate = Gate()
    server = make_server(threads=1, capacity=3, stopped=unavailable_error("stopped before serving"))
    server.start()
    first, waiting = FakeQuery(b"a"), FakeQuery(b"b")
    server.offer(first, "k", gate)
    assert gate.started.acquire(timeout=WAIT_S)
    server.offer(waiting, "k", gate)
    server.close()
    gate.release.set()
    server.stop(WAIT_S)
    assert first.wait().replies == [("ok", "k", b"A")]
    assert waiting.wait().error_code() is WireCode.UNAVAILABLE
    assert gate.seen == [b"a"]


def test_closing_queries_are_unavailable_at_once() -> None:
    server = make_server()
    server.start()
    server.stop(WAIT_S)
    q = FakeQuery()
    server.offer(q, "k", lambda p: (True, p))
    assert q.done.is_set() and q.error_code() is WireCode.UNAVAILABLE


def test_send_reply_always_drops() -> None:
    q = FakeQuery(fail_reply=True)
    send_reply(q, "k", True, b"x")
    assert q.done.is_set() and q.replies == []
