"""The dispatcher's state machine on a fake clock: the failure matrix without processes, sleeps or zenoh.

Each test feeds DispatchCore events by hand (tokens, replies, closed queries, ticks at chosen times)
and checks what it asks to do: timeouts, late and duplicate replies, rests and their end, lost
answers, a worker leaving mid-request, all workers gone, abort. Milliseconds each.
"""

from __future__ import annotations

import heapq
import random

import pytest
from stand_ins import sample_result

from placectl.errors import NeedsProblemError, RefusedError, UnavailableError
from placectl.learner.dispatch_core import DispatchCore
from placectl.learner.dispatch_events import (
    Abort,
    AbortedError,
    Closed,
    DispatchRules,
    Done,
    Replied,
    ReplyKind,
    Requeued,
    Rested,
    Send,
    SendFailed,
    Tick,
    TokenChanged,
    Waiting,
    WorkersBack,
)
from placectl.learner.dispatch_state import WorkerState, free_heap, preference
from placectl.schemas.rollout import RolloutReply, SampleResultModel
from placectl.schemas.wire import encode_error, encode_message

JOB = "job-1"


def result(sample: int) -> SampleResultModel:
    """A stand-in result whose cost names its sample (so the order can be checked)."""
    return sample_result(float(sample))


def reply_to(send: Send, *, first: int | None = None) -> bytes:
    first = send.first if first is None else first
    results = [result(i) for i in range(first, first + send.count)]
    reply = RolloutReply(
        job_id=send.job_id,
        iteration=send.iteration,
        first_sample=first,
        worker_id=send.worker_id,
        results=results,
        elapsed_s=0.1,
    )
    return encode_message(reply)


class Bench:
    """A DispatchCore on a fake clock; every Send it asked for, and what else it said."""

    def __init__(self, workers: tuple[str, ...] = ("w-a", "w-b"), **rules: object) -> None:
        self.now_s = 100.0
        self.core = DispatchCore(DispatchRules(**rules), name="learner-1")
        self.sends: list[Send] = []
        self.actions: list = []
        for worker in workers:
            self.feed(TokenChanged(worker, True))

    def feed(self, event) -> list:
        actions = self.core.handle(event, self.now_s)
        if not isinstance(event, (Tick, SendFailed)):  # the adapter's _drain acts on nothing but Done
            assert not [a for a in actions if isinstance(a, Send)], (event, actions)
        self.sends += [a for a in actions if isinstance(a, Send)]
        self.actions += actions
        return actions

    def begin(self, n_samples: int, iteration: int = 0, digest: str = "") -> list:
        actions = self.core.begin(JOB, iteration, n_samples, self.now_s, digest)
        self.sends += [a for a in actions if isinstance(a, Send)]
        self.actions += actions
        return actions

    def at(self, now_s: float) -> list:
        self.now_s = now_s
        return self.feed(Tick())

    def answer(self, send: Send) -> list:
        return self.feed(Replied(send.rid, ReplyKind.OK, reply_to(send))) + self.feed(Closed(send.rid))

    def refuse(self, send: Send) -> list:
        payload = encode_error(RefusedError("queue full"))
        return self.feed(Replied(send.rid, ReplyKind.ERROR, payload)) + self.feed(Closed(send.rid))

    def lacks_problem(self, send: Send) -> list:
        payload = encode_error(NeedsProblemError(f"worker {send.worker_id} does not hold problem d..."))
        return self.feed(Replied(send.rid, ReplyKind.ERROR, payload)) + self.feed(Closed(send.rid))

    def to(self, worker_id: str) -> list[Send]:
        return [s for s in self.sends if s.worker_id == worker_id]


def done_of(actions: list) -> Done:
    done = [a for a in actions if isinstance(a, Done)]
    assert len(done) == 1, actions
    return done[0]


def costs(done: Done) -> list[float]:
    return [r.cost for r in done.results]


def test_a_generation_is_split_evenly_and_its_results_come_back_in_sample_order() -> None:
    bench = Bench()
    first = bench.begin(4)
    assert [(s.first, s.count) for s in first] == [(0, 2), (2, 2)]  # item_counts(4, 2, 8) = [2, 2]
    assert {s.worker_id for s in first} == {"w-a", "w-b"}
    assert all(s.deadline_s == 100.0 + 30.0 and s.timeout_s == 90.0 for s in first)
    assert bench.answer(first[1]) == []
    done = done_of(bench.answer(first[0]))
    assert costs(done) == [0.0, 1.0, 2.0, 3.0] and not bench.core.active and bench.core.open_requests == 0
    stats = bench.core.stats
    assert (stats.requests, stats.accepted, stats.samples, stats.redispatched) == (2, 2, 4, 0)
    assert stats.by_worker == {"w-a": 1, "w-b": 1}


def test_no_samples_is_done_at_once() -> None:
    assert Bench().begin(0) == [Done(())]


def test_at_most_max_in_flight_per_worker_and_the_next_item_when_one_closes() -> None:
    bench = Bench(workers=("w-a",), max_samples_per_request=2)
    sends = bench.begin(8)
    assert [(s.first, s.count) for s in sends] == [(0, 2), (2, 2)]  # 2 in flight, 2 items waiting
    assert bench.at(101.0) == []
    nxt = bench.answer(sends[0])
    assert [(s.first, s.count) for s in nxt] == []  # sends happen on the next tick
    assert [(s.first, s.count) for s in bench.at(101.0)] == [(4, 2)]


def test_equally_loaded_workers_are_taken_in_the_learners_own_order() -> None:
    workers = tuple(f"w-{i}" for i in range(5))
    bench = Bench(workers=workers)
    (send,) = bench.begin(1, iteration=7)
    assert send.worker_id == min(workers, key=lambda w: preference(f"learner-1/{JOB}/7", w))


def test_a_generation_fills_the_least_loaded_workers_first_round_after_round() -> None:
    workers = tuple(f"w-{i}" for i in range(5))
    bench = Bench(workers=workers, max_samples_per_request=1, max_in_flight_per_worker=2)
    sends = bench.begin(12, iteration=3)
    order = sorted(workers, key=lambda w: preference(f"learner-1/{JOB}/3", w))
    assert [s.worker_id for s in sends] == order + order  # one each, then a second each; 2 items wait
    assert [s.first for s in sends] == list(range(10))
    bench.answer(sends[7])
    assert [(s.worker_id, s.first) for s in bench.at(100.5)] == [(sends[7].worker_id, 10)]


def test_the_free_heap_pops_in_the_order_a_sort_before_every_send_gives() -> None:
    rng = random.Random(5)
    most = 3
    workers = [WorkerState(f"w-{i}", open=set(range(rng.randrange(4))), suspect=rng.random() < 0.2) for i in range(40)]
    heap, popped = free_heap(workers, most, lambda w: (preference("salt", w.worker_id),)), []
    by_id = {w.worker_id: w for w in workers}
    while heap:
        load, rank, wid = heapq.heappop(heap)  # (open requests, preference, id)
        free = [w for w in workers if not w.suspect and len(w.open) < most]
        assert wid == min(free, key=lambda w: (len(w.open), preference("salt", w.worker_id), w.worker_id)).worker_id
        by_id[wid].open.add(-len(popped) - 1)  # one more request in flight
        popped.append(wid)
        if load + 1 < most:
            heapq.heappush(heap, (load + 1, rank, wid))
    assert all(len(w.open) == most for w in workers if not w.suspect)  # every free slot was popped once


def brute_force_wake(core: DispatchCore, now_s: float) -> float | None:
    """next_wake_s as a scan of every request and worker defines it (what the heaps must give)."""
    wake = [r.deadline for r in core._requests.values() if core._hoped_for(r)]
    wake += [w.rest_until for w in core._workers.values() if w.alive and w.rest_until > now_s]
    if (wait := core._wait.next_wake_s()) is not None:
        wake.append(wait)
    if core._resend:
        wake.append(now_s)
    return min(wake) if wake else None


@pytest.mark.parametrize("seed", range(6))
def test_the_next_wake_and_the_timeouts_are_what_a_scan_of_every_request_gives(seed: int) -> None:
    """The deadline and rest heaps against a scan: random replies, errors, silences, closes, tokens and ticks."""
    rng = random.Random(seed)
    workers = tuple(f"w-{i}" for i in range(5))
    bench = Bench(workers, request_timeout_s=1.0, max_failures=2, rest_s=0.7, max_attempts=1000, max_sample_tries=1000)
    for generation in range(3):
        bench.begin(23, iteration=generation)
        answered: set[int] = set()
        for _ in range(400):
            if not bench.core.active:
                break
            open_sends = [s for s in bench.sends if s.rid in bench.core._requests and s.rid not in answered]
            roll = rng.random()
            if open_sends and roll < 0.45:
                send = rng.choice(open_sends)
                answered.add(send.rid)
                if rng.random() < 0.8:
                    bench.answer(send)
                else:
                    bench.refuse(send)
            elif open_sends and roll < 0.5:
                bench.feed(Closed(rng.choice(open_sends).rid))  # gone without a reply
            elif roll < 0.55:
                bench.feed(TokenChanged(rng.choice(workers), rng.random() < 0.6))
            else:
                bench.at(bench.now_s + rng.uniform(0.0, 0.6))
                overdue = [
                    r.rid
                    for r in bench.core._requests.values()
                    if bench.core._hoped_for(r) and r.deadline <= bench.now_s
                ]
                assert not overdue  # a tick times out every request past its deadline
            assert bench.core.next_wake_s(bench.now_s) == brute_force_wake(bench.core, bench.now_s)
        for w in workers:  # end the generation: every worker back, every open request answered
            bench.feed(TokenChanged(w, True))
        while bench.core.active:
            bench.at(bench.now_s + 1.5)
            for send in [s for s in bench.sends if s.rid in bench.core._requests and s.rid not in answered]:
                answered.add(send.rid)
                bench.answer(send)
                if not bench.core.active:
                    break
        assert bench.core.next_wake_s(bench.now_s) == brute_force_wake(bench.core, bench.now_s)
    stats = bench.core.stats
    assert stats.timeouts > 0 and stats.rests > 0 and stats.accepted > 0  # every path was taken


def test_a_timeout_sends_the_item_elsewhere_and_a_late_first_answer_still_counts() -> None:
    bench = Bench(request_timeout_s=5.0)
    (a, b) = bench.begin(2)  # one sample each (2 workers)
    assert bench.core.next_wake_s(bench.now_s) == 105.0  # the deadlines
    bench.answer(b)
    assert bench.at(104.9) == []
    again = bench.at(105.0)
    resent = [x for x in again if isinstance(x, Send)]
    assert len(resent) == 1 and resent[0].first == a.first and resent[0].worker_id == b.worker_id
    assert bench.core.stats.timeouts == 1 and bench.core.stats.redispatched == 1
    done = done_of(bench.answer(a))  # the hung worker answers first after all: taken
    assert costs(done) == [0.0, 1.0]
    assert bench.answer(resent[0]) == [] and bench.core.stats.duplicates == 1  # the re-sent one is dropped
    assert bench.core.stats.accepted == 2 and bench.core.stats.samples == 2  # nothing counted twice


def test_a_late_answer_after_the_resent_one_is_dropped_and_the_suspect_worker_gets_nothing_meanwhile() -> None:
    bench = Bench(request_timeout_s=5.0)
    sends = bench.begin(4)  # pairs: (0, 2) and (2, 2)
    slow = next(s for s in sends if s.first == 0)
    fast = next(s for s in sends if s.first == 2)
    bench.answer(fast)
    resent = [s for s in bench.at(105.0) if isinstance(s, Send)]
    assert [(s.first, s.worker_id) for s in resent] == [(0, fast.worker_id)]
    assert bench.at(106.0) == []  # the suspect worker takes nothing new while its query is open
    done = done_of(bench.answer(resent[0]))
    assert costs(done) == [0.0, 1.0, 2.0, 3.0]
    assert bench.answer(slow) == []  # its late answer: dropped, counted
    stats = bench.core.stats
    assert (stats.duplicates, stats.accepted, stats.samples, stats.timeouts) == (1, 2, 4, 1)


def test_a_second_reply_to_one_query_is_a_duplicate() -> None:
    bench = Bench(workers=("w-a",))
    (send,) = bench.begin(1)
    done_of(bench.feed(Replied(send.rid, ReplyKind.OK, reply_to(send))))
    assert bench.feed(Replied(send.rid, ReplyKind.OK, reply_to(send))) == []
    assert bench.core.stats.duplicates == 1 and bench.core.stats.accepted == 1


def test_repeated_failures_rest_a_worker_until_its_rest_ends() -> None:
    bench = Bench(workers=("w-a",), max_failures=2, rest_s=10.0, waiting_after_s=30.0)
    sends = bench.begin(2)  # one worker: one pair
    assert len(sends) == 1
    assert [type(a) for a in bench.refuse(sends[0])] == [Requeued]
    second = [s for s in bench.at(100.0) if isinstance(s, Send)]
    rested = bench.refuse(second[0])
    assert Rested("w-a", 110.0) in rested and bench.core.stats.rests == 1 and bench.core.stats.error_replies == 2
    assert bench.at(100.0) == [] and bench.core.next_wake_s(100.0) == 110.0  # resting: nothing sent
    assert bench.at(109.9) == []
    back = [s for s in bench.at(110.0) if isinstance(s, Send)]
    assert len(back) == 1 and back[0].first == 0  # the rest is over
    assert costs(done_of(bench.answer(back[0]))) == [0.0, 1.0]
    assert bench.core.stats.redispatched == 2


def test_a_success_resets_the_failure_count() -> None:
    bench = Bench(workers=("w-a",), max_failures=2, max_in_flight_per_worker=1)
    bench.begin(3)  # items of 2 and 1
    bench.refuse(bench.sends[-1])
    bench.at(100.0)
    bench.answer(bench.sends[-1])
    bench.at(100.0)
    bench.refuse(bench.sends[-1])  # one failure since the success: no rest
    assert bench.core.stats.rests == 0


def test_a_query_closed_with_no_reply_is_redone() -> None:
    bench = Bench()
    a, b = bench.begin(2)
    assert bench.feed(Closed(a.rid)) == [
        Requeued(a.first, a.count, f"worker {a.worker_id} closed the query with no reply (gone?)")
    ]
    redo = [s for s in bench.at(100.0) if isinstance(s, Send)]
    assert [s.first for s in redo] == [a.first]
    bench.answer(b)
    assert costs(done_of(bench.answer(redo[0]))) == [0.0, 1.0]
    assert bench.core.stats.no_reply == 1


def test_a_worker_leaving_mid_request_has_its_items_redone_at_once_and_its_close_counts_once() -> None:
    bench = Bench()
    a, b = bench.begin(2)
    gone = bench.feed(TokenChanged(a.worker_id, False))
    assert [type(x) for x in gone] == [Requeued]
    redo = [s for s in bench.at(100.001) if isinstance(s, Send)]
    assert [(s.first, s.worker_id) for s in redo] == [(a.first, b.worker_id)]  # no timeout waited for
    assert bench.feed(Closed(a.rid)) == []  # its query closes later: counted, not re-queued again
    bench.answer(b)
    assert costs(done_of(bench.answer(redo[0]))) == [0.0, 1.0]
    stats = bench.core.stats
    assert (stats.no_reply, stats.timeouts, stats.redispatched, stats.requests) == (1, 0, 1, 3)
    assert bench.core.alive_workers() == [b.worker_id]


def test_all_workers_gone_waits_for_them_as_long_as_it_takes_and_says_so() -> None:
    bench = Bench()  # the default rules: no bound on the wait
    a, b = bench.begin(2)
    bench.feed(TokenChanged("w-a", False))
    bench.feed(TokenChanged("w-b", False))
    assert bench.at(100.5) == [] and bench.core.next_wake_s(100.5) == 101.5  # waiting_after_s = 1 s
    assert bench.at(101.5) == [Waiting(100.5, 0)] and bench.core.waiting
    assert bench.at(100.0 + 86400.0) == [] and bench.core.next_wake_s(100.0 + 86400.0) is None  # said once
    bench.feed(TokenChanged("w-c", True))  # a worker scaled from zero
    back = bench.at(100.0 + 86401.0)
    assert back[-1] == WorkersBack(100.5) and not bench.core.waiting
    sends = [x for x in back if isinstance(x, Send)]
    assert {s.worker_id for s in sends} == {"w-c"} and sorted(s.first for s in sends) == [0, 1]
    for send in sends:
        bench.answer(send)
    assert bench.core.stats.waits == 1 and bench.core.stats.accepted == 2 and not bench.core.active


def test_a_bounded_wait_for_workers_is_unavailable_when_it_ends() -> None:
    bench = Bench(wait_for_workers_s=5.0)
    a, b = bench.begin(2)
    bench.feed(TokenChanged("w-a", False))
    bench.feed(TokenChanged("w-b", False))
    assert bench.at(100.5) == [] and bench.core.next_wake_s(100.5) == 101.5
    assert bench.at(101.5) == [Waiting(100.5, 0)] and bench.core.next_wake_s(101.5) == 105.5
    with pytest.raises(UnavailableError, match=r"iteration 0's 2 waiting requests for 5 s \(none alive\)"):
        bench.at(105.5)
    assert not bench.core.active and not bench.core.waiting


def test_a_worker_coming_back_within_the_wait_takes_the_items() -> None:
    bench = Bench(workers=("w-a",), wait_for_workers_s=5.0)
    (a,) = bench.begin(2)
    bench.feed(TokenChanged("w-a", False))
    bench.at(104.0)
    bench.feed(TokenChanged("w-c", True))
    (redo,) = [s for s in bench.at(104.5) if isinstance(s, Send)]
    assert redo.worker_id == "w-c"
    assert costs(done_of(bench.answer(redo))) == [0.0, 1.0]


def test_no_worker_at_all_and_resting_ones_are_told_apart() -> None:
    bench = Bench(workers=("w-a",), max_failures=1, rest_s=60.0, wait_for_workers_s=2.0)
    (a,) = bench.begin(1)
    bench.refuse(a)
    bench.at(101.0)
    with pytest.raises(UnavailableError, match=r"1 alive but resting after repeated failures"):
        bench.at(103.0)


def test_an_item_failing_everywhere_raises_its_last_error() -> None:
    bench = Bench(max_attempts=3, max_failures=100)
    bench.begin(1)
    with pytest.raises(
        UnavailableError, match=r"samples 0-0 failed on 3 attempts; the last: worker w-.: refused: queue full"
    ):
        for _ in range(3):
            bench.refuse(bench.sends[-1])
            bench.at(100.0)


def test_abort_gives_the_generation_up_and_its_answers_come_in_stale() -> None:
    bench = Bench()
    a, b = bench.begin(2)
    with pytest.raises(AbortedError, match="second signal"):
        bench.feed(Abort("second signal"))
    assert not bench.core.active
    assert bench.answer(a) == [] and bench.core.stats.stale == 1
    c, d = bench.begin(2, iteration=1)  # the next generation runs as usual
    bench.answer(c)
    assert costs(done_of(bench.answer(d))) == [0.0, 1.0]
    bench.answer(b)
    assert bench.core.stats.stale == 2 and bench.core.stats.accepted == 2


def test_bad_replies_and_zenoh_timeouts_are_redone() -> None:
    bench = Bench(workers=("w-a",))
    (a,) = bench.begin(2)
    wrong = bench.feed(Replied(a.rid, ReplyKind.OK, reply_to(a, first=1)))
    assert [type(x) for x in wrong] == [Requeued] and "answered another batch" in wrong[0].why
    bench.feed(Closed(a.rid))
    (b,) = [s for s in bench.at(100.0) if isinstance(s, Send)]
    late = bench.feed(Replied(b.rid, ReplyKind.TIMEOUT, b"Timeout"))
    assert late == [Requeued(0, 2, "worker w-a did not answer within 90 s (zenoh timeout)")]
    stats = bench.core.stats
    assert (stats.bad_replies, stats.error_replies, stats.accepted) == (1, 0, 0)


def test_a_send_zenoh_refused_goes_to_the_next_free_worker() -> None:
    bench = Bench()
    a, b = bench.begin(2)
    again = bench.feed(SendFailed(a.rid, "session closed"))
    (resent,) = [s for s in again if isinstance(s, Send)]
    assert resent.first == a.first and bench.core.stats.redispatched == 1
    bench.answer(b)
    assert costs(done_of(bench.answer(resent))) == [0.0, 1.0]


def test_the_rules_are_checked() -> None:
    with pytest.raises(ValueError, match="request_timeout_s > 0"):
        DispatchRules(request_timeout_s=0)
    assert DispatchRules(request_timeout_s=4.0).late_window_s == 8.0
    with pytest.raises(RuntimeError):
        bench = Bench()
        bench.begin(1)
        bench.begin(1)


DIGEST = "d" * 64


def test_the_problem_goes_with_the_first_request_to_each_worker_only() -> None:
    bench = Bench(max_in_flight_per_worker=1, max_samples_per_request=2)
    first = bench.begin(8, digest=DIGEST)  # items of 2: one in flight per worker
    assert sorted((s.worker_id, s.with_problem) for s in first) == [("w-a", True), ("w-b", True)]
    for send in first:
        bench.answer(send)
    later = [s for s in bench.at(100.0) if isinstance(s, Send)]
    assert len(later) == 2 and not any(s.with_problem for s in later)
    for send in later:
        bench.answer(send)
    bench.at(100.0)
    assert bench.core.stats.problems_sent == 2
    done_of(bench.actions)
    assert not any(s.with_problem for s in bench.begin(4, iteration=1, digest=DIGEST))  # the next generation too
    bench.core.abandon()
    assert all(s.with_problem for s in bench.begin(4, iteration=2, digest="e" * 64))  # another problem: sent


def test_needs_problem_resends_to_the_same_worker_with_the_problem_without_a_failure() -> None:
    bench = Bench(workers=("w-a",), max_failures=1, rest_s=60.0, max_attempts=1)
    (a,) = bench.begin(2, digest=DIGEST)
    assert a.with_problem
    bench.answer(a)
    done_of(bench.actions)
    (b,) = bench.begin(2, iteration=1, digest=DIGEST)
    assert not b.with_problem  # w-a was sent the problem
    assert bench.lacks_problem(b) == []  # a restarted worker, an evicted cache: nothing failed, nothing re-queued
    assert bench.core.next_wake_s(bench.now_s) == bench.now_s  # the re-send is due at the next tick
    (again,) = [s for s in bench.at(100.0) if isinstance(s, Send)]
    assert (again.worker_id, again.first, again.count, again.with_problem) == ("w-a", 0, 2, True)
    assert costs(done_of(bench.answer(again))) == [0.0, 1.0]
    stats = bench.core.stats
    assert (stats.needs_problem, stats.rests, stats.error_replies, stats.redispatched) == (1, 0, 0, 0)
    assert (stats.accepted, stats.samples, stats.duplicates, stats.problems_sent) == (2, 4, 0, 2)


def test_needs_problem_to_a_request_that_carried_the_problem_is_a_failure() -> None:
    bench = Bench(workers=("w-a", "w-b"), max_failures=1, rest_s=60.0)
    a, b = bench.begin(2, digest=DIGEST)
    assert a.with_problem and b.with_problem
    bench.answer(b)
    assert [type(x) for x in bench.lacks_problem(a)] == [Rested, Requeued]  # a broken worker: rested
    (redo,) = [s for s in bench.at(100.0) if isinstance(s, Send)]
    assert redo.worker_id == b.worker_id and not redo.with_problem  # b holds it
    done_of(bench.answer(redo))
    assert bench.core.stats.error_replies == 1 and bench.core.stats.needs_problem == 0


def test_a_worker_whose_token_comes_back_is_sent_the_problem_again() -> None:
    bench = Bench(workers=("w-a",))
    (a,) = bench.begin(2, digest=DIGEST)
    bench.answer(a)
    bench.feed(TokenChanged("w-a", False))
    bench.feed(TokenChanged("w-a", True))  # restarted: its cache is gone
    (b,) = bench.begin(2, iteration=1, digest=DIGEST)
    assert b.worker_id == "w-a" and b.with_problem


def test_needs_problem_from_a_worker_gone_meanwhile_goes_to_another() -> None:
    bench = Bench(workers=("w-a", "w-b"))
    first = bench.begin(4, digest=DIGEST)
    for send in first:
        bench.answer(send)
    a, b = bench.begin(4, iteration=1, digest=DIGEST)
    bench.lacks_problem(a)
    bench.feed(TokenChanged(a.worker_id, False))
    (redo,) = [s for s in bench.at(100.0) if isinstance(s, Send)]
    assert redo.worker_id == b.worker_id and redo.first == a.first and not redo.with_problem
    bench.answer(b)
    assert costs(done_of(bench.answer(redo))) == [0.0, 1.0, 2.0, 3.0]


def test_equally_loaded_workers_that_hold_the_problem_come_first() -> None:
    workers = tuple(f"w-{i}" for i in range(6))
    bench = Bench(workers=workers)
    (first,) = bench.begin(1, digest=DIGEST)  # iteration 0: one sample, one worker gets the problem
    done_of(bench.answer(first))
    holders = {first.worker_id}
    for iteration in range(1, 4):  # then 2 samples per generation: the holder and one more, every time the same
        sends = bench.begin(2, iteration=iteration, digest=DIGEST)
        assert first.worker_id in {s.worker_id for s in sends}
        holders |= {s.worker_id for s in sends}
        done_of([action for send in sends for action in bench.answer(send)])
    assert len(holders) == 2 and bench.core.stats.problems_sent == 2  # without the rule: a new worker each time
