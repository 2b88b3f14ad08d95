"""The Dispatcher's Zenoh shell (services/learner/dispatch.py) on a stand-in session: no router, no processes.

The stand-in answers each query at once from the calling thread, through the zenoh callback the
adapter passed (``handlers.Callback``), so what is checked is the adapter's own work: the tokens it
follows, the sends it executes, how it classifies replies, a refused send, an abort, the wait for
workers. The rules themselves are tested on a fake clock in test_dispatch_core.py.
"""

from __future__ import annotations

import json
import threading
from dataclasses import dataclass

import pytest
import zenoh
from stand_ins import sample_result
from zenoh_helpers import wait_until

import placectl.learner.dispatch as dispatch
from placectl.errors import NeedsProblemError, UnavailableError
from placectl.learner.dispatch import AbortedError, Dispatcher
from placectl.schemas.rollout import RolloutReply
from placectl.schemas.wire import encode_error, encode_message


@dataclass
class Payload:
    data: bytes

    def to_bytes(self) -> bytes:
        return self.data


@dataclass
class Sample:
    key_expr: str
    payload: Payload | None = None


@dataclass
class Token:
    key_expr: str
    kind: object


@dataclass
class Reply:
    ok: Sample | None = None
    err: Sample | None = None


class Handle:
    def undeclare(self) -> None:
        pass


class FakeSession:
    """Workers by id: "ok" answers, "refuse-send" makes ``get`` raise, "silent" closes with no reply,
    "timeout" answers with zenoh's own timeout reply once the query's timeout has passed on :meth:`clock`,
    "caching" holds the problems it was sent (``held``) and answers ``needs_problem`` for one it does not hold."""

    def __init__(self, workers: dict[str, str]) -> None:
        self.workers = workers
        self.sent: list[tuple[str, dict]] = []
        self.now_s = 0.0
        self.on_token = None
        self.held: dict[str, set[str]] = {worker: set() for worker in workers}

    def clock(self) -> float:
        return self.now_s

    def liveliness(self) -> FakeSession:
        return self

    def declare_subscriber(self, selector, callback, history=False) -> Handle:
        self.on_token = callback
        return Handle()

    def token(self, worker: str, mode: str) -> None:
        """A worker's token appears (as zenoh's subscriber would call back)."""
        self.workers[worker] = mode
        self.on_token(Token(f"place/alive/worker/{worker}", zenoh.SampleKind.PUT))

    def get(self, key, handler=None, payload=None, timeout=None, cancellation_token=None):
        if handler is None:  # the liveliness get at construction
            return [Reply(ok=Sample(f"place/alive/worker/{w}")) for w in self.workers]
        worker = key.split("/")[2]
        if self.workers[worker] == "refuse-send":
            raise RuntimeError("session closed")
        request = json.loads(payload)
        self.sent.append((worker, request))
        held = self.held.setdefault(worker, set())
        if request["with_problem"]:
            held.add(request["digest"])
        if self.workers[worker] == "caching" and request["digest"] not in held:
            lacks = encode_error(NeedsProblemError(f"worker {worker} does not hold problem {request['digest']}"))
            handler.callback(Reply(err=Sample(key, Payload(lacks))))
        elif self.workers[worker] in ("ok", "caching"):
            handler.callback(Reply(ok=Sample(key, Payload(answer(worker, request)))))
        elif self.workers[worker] == "timeout":
            self.now_s += timeout
            handler.callback(Reply(err=Sample(key, Payload(b"Timeout"))))
        handler.drop()
        return None


def answer(worker: str, request: dict) -> bytes:
    first, count = request["first"], request["count"]
    results = [sample_result(float(i)) for i in range(first, first + count)]
    reply = RolloutReply(
        job_id=request["job_id"],
        iteration=request["iteration"],
        first_sample=first,
        worker_id=worker,
        results=results,
        elapsed_s=0.0,
    )
    return encode_message(reply)


@pytest.fixture(autouse=True)
def json_requests(monkeypatch: pytest.MonkeyPatch) -> None:
    """Requests as small JSON (the factory below builds dicts, not RolloutRequests)."""
    monkeypatch.setattr(dispatch, "encode_message", lambda request: json.dumps(request).encode())


def factory(job_id: str, iteration: int, digest: str = ""):
    return lambda first, count, with_problem: {
        "job_id": job_id,
        "iteration": iteration,
        "first": first,
        "count": count,
        "with_problem": with_problem,
        "digest": digest,
    }


def run(dispatcher: Dispatcher, n: int, iteration: int = 0, **kwargs) -> list[float]:
    return [r.cost for r in dispatcher.evaluate("job-a", iteration, factory("job-a", iteration), n, **kwargs)]


def test_results_come_back_in_sample_order_from_the_workers_found_at_construction() -> None:
    session = FakeSession({"w-a": "ok", "w-b": "ok"})
    with Dispatcher(session, name="learner-1") as dispatcher:
        assert dispatcher.live_workers() == ["w-a", "w-b"]
        assert run(dispatcher, 8) == [float(i) for i in range(8)]
        stats = dispatcher.stats
        assert (stats.requests, stats.accepted, stats.samples) == (2, 2, 8)  # item_counts(8, 2, 8) = [4, 4]
        assert set(stats.by_worker) == {"w-a", "w-b"}
        assert dispatcher.settle(1.0)  # every query closed
        assert dispatcher.evaluate("job-a", 1, factory("job-a", 1), 0) == []


def test_a_request_is_encoded_once_per_item_however_often_it_is_sent() -> None:
    session = FakeSession({"w-a": "silent", "w-b": "ok"})
    built: list[tuple[int, int]] = []

    def counting(first: int, count: int, with_problem: bool) -> dict:
        built.append((first, count))
        return factory("job-a", 0)(first, count, with_problem)

    with Dispatcher(session, max_failures=1, rest_s=60.0) as dispatcher:
        results = dispatcher.evaluate("job-a", 0, counting, 2)
        assert [r.cost for r in results] == [0.0, 1.0]
    assert sorted(built) == [(0, 1), (1, 1)] and len(session.sent) >= 3  # re-sent, not rebuilt


def test_a_send_zenoh_refuses_is_redone_on_another_worker() -> None:
    session = FakeSession({"w-a": "refuse-send", "w-b": "ok"})
    with Dispatcher(session, max_failures=1, rest_s=60.0) as dispatcher:
        assert run(dispatcher, 4) == [0.0, 1.0, 2.0, 3.0]
        stats = dispatcher.stats
        assert stats.by_worker == {"w-b": 2} and stats.rests == 1 and stats.redispatched >= 1


def test_zenoh_timeout_replies_are_failures_and_an_item_failing_everywhere_raises() -> None:
    session = FakeSession({"w-a": "timeout"})
    with Dispatcher(session, max_attempts=3, max_failures=100, clock=session.clock) as dispatcher:
        with pytest.raises(UnavailableError, match=r"failed on 3 attempts; the last: .*\(zenoh timeout\)"):
            run(dispatcher, 1)
        assert dispatcher.stats.error_replies == 0  # zenoh's own timeout is not the worker's error reply


def test_should_abort_gives_the_generation_up_and_the_next_one_runs() -> None:
    session = FakeSession({"w-a": "silent"})
    with Dispatcher(session, max_failures=100, max_attempts=1000) as dispatcher:
        with pytest.raises(AbortedError, match="stopped while iteration 0 was being simulated"):
            run(dispatcher, 2, should_abort=lambda: True)
        session.workers["w-a"] = "ok"
        assert run(dispatcher, 2, iteration=1) == [0.0, 1.0]


def test_no_worker_is_unavailable_after_the_wait() -> None:
    none_alive = r"iteration 0's 1 waiting requests for 0.05 s \(none alive\)"
    with (
        Dispatcher(FakeSession({}), wait_for_workers_s=0.05) as dispatcher,
        pytest.raises(UnavailableError, match=none_alive),
    ):
        run(dispatcher, 2)


def test_a_closed_dispatcher_is_unavailable() -> None:
    dispatcher = Dispatcher(FakeSession({"w-a": "ok"}))
    dispatcher.close()
    dispatcher.close()  # twice is fine
    with pytest.raises(UnavailableError, match="closed"):
        run(dispatcher, 1)


def test_a_worker_lacking_the_problem_gets_the_same_request_again_with_it() -> None:
    session = FakeSession({"w-a": "caching"})
    digest = "d" * 64

    def generation(iteration: int) -> list[bool]:
        session.sent.clear()
        results = dispatcher.evaluate("job-a", iteration, factory("job-a", iteration, digest), 2, problem_digest=digest)
        assert [r.cost for r in results] == [0.0, 1.0]
        return [request["with_problem"] for _, request in session.sent]

    with Dispatcher(session, max_failures=1, max_attempts=1) as dispatcher:
        assert generation(0) == [True]  # the first request to w-a carries the problem
        assert generation(1) == [False]  # then the digest is enough
        session.held["w-a"].clear()  # it lost the problem (an eviction; a restart its token did not show)
        assert generation(2) == [False, True]  # needs_problem, then the same request with the problem
        stats = dispatcher.stats
        assert stats.needs_problem == 1 and stats.problems_sent == 2
        assert stats.rests == stats.error_replies == stats.redispatched == 0  # not a failure, not an attempt


def test_a_generation_without_workers_waits_says_so_and_goes_on_when_one_comes() -> None:
    session = FakeSession({})
    heard: list[float | None] = []
    out: dict = {}
    with Dispatcher(session, waiting_after_s=0.0) as dispatcher:

        def run_it() -> None:
            out["costs"] = run(dispatcher, 3, on_wait=heard.append)

        thread = threading.Thread(target=run_it, daemon=True)
        thread.start()
        wait_until(lambda: len(heard) == 1, "the wait was said")
        assert isinstance(heard[0], float) and dispatcher.waiting
        session.token("w-a", "ok")  # a worker joins (scaled from zero)
        thread.join(10)
        assert not thread.is_alive() and out["costs"] == [0.0, 1.0, 2.0]
        assert heard[1:] == [None] and not dispatcher.waiting and dispatcher.stats.waits == 1
