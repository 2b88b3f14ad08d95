"""Poison samples in the dispatcher's state machine, on a fake clock: a rollout that kills or hangs its worker.

A sample whose worker dies (its token goes, or its query closes with no reply) or hangs past the
request's deadline (``rollout_timeout_s`` per rollout it waits for) is tried on at most two other
workers, then given up as a FailedSample; the samples beside it come back, and which samples fail
does not depend on the number of workers, their order, or how many requests each runs at once.
Milliseconds: every worker here is a few lines of the test (:class:`Farm`).
"""

from __future__ import annotations

import io
import itertools

import pytest
from test_dispatch_core import Bench, reply_to

from placectl.cli.progress_view import ProgressView
from placectl.learner.dispatch_events import Closed, Done, FailedSample, Replied, ReplyKind, Send, TokenChanged
from placectl.schemas.jobs import ProgressEvent

KILL, HANG = "kill", "hang"


class Farm:
    """Workers the test plays: each answers its requests at once, except that a request carrying a poison
    sample kills its worker (its queries closed with no reply, its token gone ``token_lag_s`` later: a
    request sent to it meanwhile closes at once; it restarts ``restart_s`` after that under the same id) or
    hangs it (no answer, ever, and nothing else from it)."""

    def __init__(self, bench: Bench, poison: dict[int, str], restart_s: float = 0.5, token_lag_s: float = 0.0) -> None:
        self.bench, self.poison, self.restart_s, self.token_lag_s = bench, poison, restart_s, token_lag_s
        self.seen = 0
        self.tried: dict[int, list[str]] = {}  # poison sample -> the live workers it was sent to
        self.restarts: list[tuple[float, str]] = []
        self.token_losses: list[tuple[float, str]] = []
        self.dead: set[str] = set()  # killed, token not gone yet (zenoh closes the queries first)
        self.hung: set[str] = set()

    def step(self) -> Done | None:
        """Act on the sends since the last step, then tick; the Done if it came."""
        bench, done = self.bench, None
        while self.seen < len(bench.sends):
            send = bench.sends[self.seen]
            self.seen += 1
            done = self._act(send) or done
        for at, worker in [r for r in self.token_losses if r[0] <= bench.now_s]:
            self.token_losses.remove((at, worker))
            self.dead.discard(worker)
            done = first_done(bench.feed(TokenChanged(worker, False))) or done
            self.restarts.append((bench.now_s + self.restart_s, worker))
        for at, worker in [r for r in self.restarts if r[0] <= bench.now_s]:
            self.restarts.remove((at, worker))
            bench.feed(TokenChanged(worker, True))
        wake = bench.core.next_wake_s(bench.now_s) if bench.core.active else None
        bench.now_s = max(bench.now_s + 0.01, min(wake or bench.now_s + 0.25, bench.now_s + 0.25))
        if bench.core.active:
            done = first_done(bench.at(bench.now_s)) or done
        return done

    def _act(self, send: Send) -> Done | None:
        bench = self.bench
        faults = {s: self.poison[s] for s in range(send.first, send.first + send.count) if s in self.poison}
        if send.worker_id in self.dead:
            return first_done(bench.feed(Closed(send.rid)))  # dead: the query closes with no reply
        for s in faults:
            self.tried.setdefault(s, []).append(send.worker_id)
        if send.worker_id in self.hung:
            return None  # a hung worker answers nothing
        if HANG in faults.values():
            self.hung.add(send.worker_id)
            return None
        if KILL in faults.values():
            if self.token_lag_s > 0:
                self.dead.add(send.worker_id)
                self.token_losses.append((bench.now_s + self.token_lag_s, send.worker_id))
                return first_done(bench.feed(Closed(send.rid)))  # giving the last sample up may end the generation
            said = bench.feed(TokenChanged(send.worker_id, False)) + bench.feed(Closed(send.rid))
            self.restarts.append((bench.now_s + self.restart_s, send.worker_id))
            return first_done(said)
        return first_done(bench.feed(Replied(send.rid, ReplyKind.OK, reply_to(send))) + bench.feed(Closed(send.rid)))

    def run(self, max_steps: int = 10_000) -> Done:
        for _ in range(max_steps):
            if (done := self.step()) is not None:
                return done
        raise AssertionError(f"no Done after {max_steps} steps: {self.bench.core.stats}")


def first_done(actions: list) -> Done | None:
    return next((a for a in actions if isinstance(a, Done)), None)


def outcome(done: Done) -> list[object]:
    """Each sample's cost, or "failed" (a FailedSample's tries name workers: not part of the outcome)."""
    return ["failed" if isinstance(r, FailedSample) else r.cost for r in done.results]


def workers(n: int) -> tuple[str, ...]:
    return tuple(f"w-{i}" for i in range(n))


def test_a_sample_that_kills_its_worker_is_tried_on_three_workers_then_failed_and_the_others_come_back() -> None:
    bench = Bench(workers=workers(4), rollout_timeout_s=2.0)
    farm = Farm(bench, {5: KILL}, restart_s=60.0)  # the killed workers stay down through the generation
    bench.begin(8)  # 4 items of 2 samples
    done = farm.run()
    assert outcome(done) == [0.0, 1.0, 2.0, 3.0, 4.0, "failed", 6.0, 7.0]
    failed = done.results[5]
    assert failed.sample == 5 and len(failed.tries) == 3 and len(set(farm.tried[5])) == 3
    assert all("went away" in t or "no reply" in t for t in failed.tries), failed.tries
    stats = bench.core.stats
    assert (stats.failed_samples, stats.struck) == (1, 3) and stats.isolated >= 2
    assert len(bench.core.alive_workers()) == 1 and not bench.core.active


def test_a_sample_that_hangs_its_worker_fails_after_three_rollout_timeouts_and_hung_workers_get_nothing_more() -> None:
    bench = Bench(workers=workers(4), rollout_timeout_s=2.0, request_timeout_s=30.0)
    farm = Farm(bench, {0: HANG})
    bench.begin(4)  # one sample per worker
    done = farm.run()
    assert outcome(done) == ["failed", 1.0, 2.0, 3.0]
    assert len(set(farm.tried[0])) == 3 and all("no answer within 2 s" in t for t in done.results[0].tries)
    assert bench.core.stats.timeouts == 3
    # the three hung workers stay out of the next generation: everything goes to the fourth
    healthy = next(w for w in workers(4) if w not in farm.hung)
    farm.poison = {}
    bench.begin(3, iteration=1)
    assert outcome(farm.run()) == [0.0, 1.0, 2.0]
    assert {s.worker_id for s in bench.sends[-3:]} == {healthy}


def test_an_item_struck_once_is_sent_again_whole() -> None:
    """One death may be anyone's (another request on that worker, an outside kill): no isolation yet."""
    bench = Bench(workers=workers(2))
    a, b = bench.begin(4)  # two items of 2
    bench.feed(TokenChanged(a.worker_id, False))
    again = [s for s in bench.at(100.1) if isinstance(s, Send)]
    assert [(s.first, s.count) for s in again] == [(a.first, 2)] and bench.core.stats.isolated == 0


@pytest.mark.parametrize(("fault", "token_lag_s"), [(KILL, 0.0), (KILL, 0.3), (HANG, 0.0)])
def test_which_samples_fail_does_not_depend_on_the_workers(fault: str, token_lag_s: float) -> None:
    """Poison samples 3 and 10 of 16 (kill, or hang), 1 to 6 workers (killed ones restart, their token gone
    at once or 0.3 s after their queries closed; hung ones stay hung: enough are started for the hangs),
    1 or 2 requests in flight per worker, 1 to 8 samples a request: always the same outcome, the two
    poison samples failed after 3 tries each (on at most 3 live workers), every other one its result."""
    expected = [float(i) for i in range(16)]
    expected[3] = expected[10] = "failed"
    for n_workers, in_flight, per_request in itertools.product(range(1, 7), (1, 2), (1, 3, 8)):
        if fault == HANG and n_workers < 6:
            continue  # each hang takes a worker for good: 2 poison samples x 3 tries need 6 (and more to go on)
        n = n_workers + (1 if fault == HANG else 0)
        bench = Bench(
            workers=workers(n),
            rollout_timeout_s=1.0,
            request_timeout_s=30.0,
            max_in_flight_per_worker=in_flight,
            max_samples_per_request=per_request,
            max_failures=100,
        )
        farm = Farm(bench, {3: fault, 10: fault}, token_lag_s=token_lag_s)
        bench.begin(16)
        done = farm.run()
        case = (n, in_flight, per_request)
        assert outcome(done) == expected, case
        assert [len(done.results[s].tries) for s in (3, 10)] == [3, 3], case
        # on at most 3 live workers each (fewer when a try was another's death on the worker it shared)
        assert all(1 <= len(farm.tried[s]) <= 3 for s in (3, 10)), (case, farm.tried)


def test_a_split_items_late_answer_fills_its_samples() -> None:
    """A worker that passed its deadline (hung or slow) answers after all: the answer is the item's, still
    taken for the samples not done since (results do not depend on who computed them)."""
    bench = Bench(workers=("w-a", "w-b"), rollout_timeout_s=1.0, request_timeout_s=30.0, max_samples_per_request=2)
    (a, b) = bench.begin(4)
    bench.answer(b)
    bench.at(100.0 + 2.0)  # a's deadline: 2 samples x 1 s: struck once, sent again whole to w-b
    (again,) = [s for s in bench.sends if s.rid > b.rid]
    assert (again.first, again.count, again.worker_id) == (a.first, 2, b.worker_id)
    bench.at(100.0 + 4.0)  # w-b passes its deadline too: struck twice, split into samples 0 and 1
    assert bench.core.stats.isolated == 2 and bench.core.stats.timeouts == 2
    done = first_done(bench.answer(a))  # the first one answers late after all: both samples taken
    assert done is not None and [r.cost for r in done.results] == [0.0, 1.0, 2.0, 3.0]


def test_the_deadline_is_rollout_timeout_s_per_rollout_waited_for_at_most_request_timeout_s() -> None:
    bench = Bench(workers=("w-a",), rollout_timeout_s=1.5, request_timeout_s=8.0, max_samples_per_request=3)
    first, second = bench.begin(6)  # one worker, two requests of 3 in flight
    assert first.deadline_s == 100.0 + 4.5  # 3 rollouts x 1.5 s
    assert second.deadline_s == 100.0 + 8.0  # behind the first: 6 x 1.5 s = 9 s, capped at request_timeout_s
    assert Bench(workers=("w-a",)).begin(1)[0].deadline_s == 100.0 + 30.0  # no rollout_timeout_s: request_timeout_s


def test_a_hung_worker_that_answers_late_is_used_again() -> None:
    bench = Bench(workers=("w-a", "w-b"), rollout_timeout_s=1.0, request_timeout_s=30.0)
    a, b = bench.begin(2)
    bench.answer(b)
    bench.at(101.0)  # a's deadline: its worker is hung; the sample goes to the other
    (again,) = [s for s in bench.sends if s.rid > b.rid]
    assert again.worker_id == b.worker_id
    assert bench.at(101.5) == [] and bench.core.next_wake_s(101.5) == 102.0  # nothing for the hung worker
    bench.feed(Replied(a.rid, ReplyKind.OK, reply_to(a)))  # it answers after all: alive, taken
    bench.feed(Closed(a.rid))
    assert not bench.core.active  # that answer completed the generation
    sends = [s for s in bench.begin(2, iteration=1) if isinstance(s, Send)]
    assert a.worker_id in {s.worker_id for s in sends}  # usable again (w-b still holds the re-sent request)


def test_watch_shows_the_samples_given_up() -> None:
    out = io.StringIO()
    view = ProgressView("job-1", stream=out)
    tries = "sample 1: w-a: worker w-a went away, w-b: worker w-b went away, w-c: worker w-c went away"
    data = {"iteration": 2, "rollouts": 5, "best_cost": 1000.0, "failed_samples": 1, "failed_samples_tries": tries}
    view.event(ProgressEvent(job_id="job-1", seq=7, kind="progress", at=0.0, data=data))
    assert f"   7 iteration 2: 1 sample(s) given up as failed rollouts ({tries})" in out.getvalue()
