"""The learner's gateway protocol (services/learner/gateway_link.py) against a stand-in gateway.

No zenoh and no waiting: the stand-in keeps the job's events as the store does and fails calls as
scripted (the gateway away, a call stored but its answer lost, a refusal); the link's clock and sleep
are a fake clock that moves only when the link sleeps.
"""

from __future__ import annotations

import threading
import time

import pytest

from placectl.errors import RefusedError, UnavailableError
from placectl.learner.gateway_link import GatewayLink
from placectl.learner.lease import Lease
from placectl.schemas.jobs import EventsReply, JobAck, JobState, ProgressEvent

JOB, ME = "job-1", "learner-1"


class FakeGateway:
    """The gateway's learner operations on one job's event list. ``script`` lists what the next calls do:
    "ok", "away" (UnavailableError, nothing stored), "lost" (stored, then UnavailableError: the answer
    lost), "refused" (RefusedError); calls past the script are "ok"."""

    def __init__(self, *script: str, state: JobState = JobState.RUNNING, claims: int = 1) -> None:
        self.script, self.state = list(script), state
        self.events: list[ProgressEvent] = []
        self.calls: list[str] = []
        self.append("claimed", {"learner_id": ME, "claims": claims})

    def append(self, kind: str, data: dict) -> int:
        seq = len(self.events)
        self.events.append(ProgressEvent(job_id=JOB, seq=seq, kind=kind, at=0.0, data=data))
        return seq

    def _store(self, op: str, kind: str, data: dict) -> JobAck:
        self.calls.append(op)
        what = self.script.pop(0) if self.script else "ok"
        if what == "away":
            raise UnavailableError("no gateway answered")
        if what == "refused":
            raise RefusedError("job job-1 is not yours")
        seq = self.append(kind, data)
        if what == "lost":
            raise UnavailableError("the answer was lost")
        return JobAck(job_id=JOB, seq=seq)

    def save_checkpoint(self, session, job_id, learner_id, iteration, state, progress=None, timeout_s=60.0):
        return self._store("checkpoint", "checkpoint", {**(progress or {}), "iteration": iteration})

    def report_progress(self, session, job_id, learner_id, data, timeout_s=5.0):
        return self._store("progress", "progress", data)

    def finish_job(self, session, job_id, learner_id, state, result=b"", summary=None, error=None):
        return self._store("finish", "finished", {"state": state})

    def learner_job_events(self, session, job_id, from_seq=0, max_events=1000, timeout_s=5.0):
        self.calls.append("events")
        events = self.events[from_seq : from_seq + max_events]
        return EventsReply(job_id=job_id, events=events, next_seq=len(self.events), state=self.state)

    def claim_job(self, session, learner_id, lease_s=None, timeout_s=30.0):
        self.calls.append("claim")
        return None


class FakeClock:
    def __init__(self) -> None:
        self.now_s = 0.0
        self.slept: list[float] = []

    def __call__(self) -> float:
        return self.now_s

    def sleep(self, seconds: float) -> None:
        self.slept.append(seconds)
        self.now_s += seconds


def link_to(gateway: FakeGateway, clock: FakeClock | None = None, **kwargs) -> GatewayLink:
    clock = clock or FakeClock()
    return GatewayLink(None, ME, ops=gateway, clock=clock, sleep=clock.sleep, **kwargs)


def lease() -> Lease:
    return Lease(None, JOB, ME, 30.0)  # never started: only its lost flag and give_up are used


def test_reports_are_stored_in_turn_and_each_remembers_the_last_stored_event() -> None:
    gateway = FakeGateway()
    reports = link_to(gateway).reports(lease(), claims=1)
    assert reports.checkpoint(0, b"state", {"rollouts": 1}) == 1
    assert reports.progress(0, {"iteration": 0}) == 2 and reports.acked == 2
    assert gateway.calls == ["checkpoint", "progress"]


def test_while_the_gateway_is_away_a_report_is_retried_every_retry_s() -> None:
    gateway, clock = FakeGateway("away", "away", "away"), FakeClock()
    reports = link_to(gateway, clock, retry_s=0.5).reports(lease(), claims=1)
    t0 = time.perf_counter()
    assert reports.progress(3, {"iteration": 3}) == 1
    assert time.perf_counter() - t0 < 0.5  # the fake clock: no real waiting
    assert clock.slept == [0.5, 0.5, 0.5]
    assert [e.kind for e in gateway.events] == ["claimed", "progress"]  # stored once


def test_a_report_stored_with_its_answer_lost_is_not_sent_again() -> None:
    gateway = FakeGateway("lost")
    reports = link_to(gateway).reports(lease(), claims=1)
    assert reports.checkpoint(4, b"state", {}) == 1
    assert gateway.calls == ["checkpoint", "events"]  # asked, found, not sent again
    assert [e.kind for e in gateway.events] == ["claimed", "checkpoint"]


def test_the_search_for_a_lost_answer_looks_only_after_this_claims_last_stored_event() -> None:
    gateway = FakeGateway()
    reports = link_to(gateway).reports(lease(), claims=1)
    reports.progress(5, {"iteration": 5})
    gateway.script = ["away"]
    assert reports.progress(5, {"iteration": 5}) == 2  # the same iteration again, after a stored one: sent
    assert [e.kind for e in gateway.events] == ["claimed", "progress", "progress"]


def test_another_claims_events_are_not_taken_for_ours() -> None:
    gateway = FakeGateway("lost", claims=1)
    gateway.append("claimed", {"learner_id": "learner-2", "claims": 2})
    link = link_to(gateway)
    assert link.stored(JOB, 1, None, "checkpoint", 0) is None
    gateway.append("checkpoint", {"iteration": 0})  # learner-2's
    assert link.stored(JOB, 1, None, "checkpoint", 0) is None
    assert link.stored(JOB, 2, None, "checkpoint", 0) is None  # claim 2 is not this learner's
    gateway.append("claimed", {"learner_id": ME, "claims": 3})
    seq = gateway.append("checkpoint", {"iteration": 0})
    assert link.stored(JOB, 3, None, "checkpoint", 0) == seq


def test_the_retries_give_up_after_patience_s_and_the_report_is_not_stored() -> None:
    gateway, clock = FakeGateway(*["away"] * 100), FakeClock()
    the_lease = lease()
    reports = link_to(gateway, clock, retry_s=1.0, patience_s=5.0).reports(the_lease, claims=1)
    assert reports.progress(0, {}) is None and reports.acked is None
    assert clock.now_s == 6.0 and not the_lease.lost.is_set()


def test_a_stop_signal_or_a_lost_lease_ends_the_retries() -> None:
    stop = threading.Event()
    gateway, clock = FakeGateway(*["away"] * 100), FakeClock()
    link = link_to(gateway, clock, stop=stop)
    stop.set()
    with pytest.raises(UnavailableError):
        link.until_stored(JOB, "progress", lambda: gateway.report_progress(None, JOB, ME, {}))
    assert clock.slept == []
    lost = lease()
    lost.give_up("taken")
    with pytest.raises(UnavailableError):
        link_to(gateway, clock).until_stored(JOB, "x", lambda: gateway.report_progress(None, JOB, ME, {}), lost)


def test_a_refusal_of_a_cancelled_job_is_a_cancel_and_of_a_taken_one_a_lost_lease() -> None:
    for state, cancelled in ((JobState.CANCELLED, True), (JobState.RUNNING, False), (JobState.QUEUED, False)):
        gateway, the_lease = FakeGateway("refused", state=state), lease()
        assert link_to(gateway).reports(the_lease, claims=1).checkpoint(2, b"s", {}) is None
        assert the_lease.lost.is_set() and the_lease.cancelled is cancelled
        assert the_lease.message == "job job-1 is not yours"  # the refusal's text is passed on, never read


def test_a_cancel_cannot_be_told_when_the_gateway_does_not_answer() -> None:
    class Unreachable(FakeGateway):
        def learner_job_events(self, *args, **kwargs):
            raise UnavailableError("away")

    assert link_to(Unreachable()).is_cancelled(JOB) is False


def test_an_end_is_stored_through_an_outage_and_a_lost_answer_is_logged_not_raised(capsys) -> None:
    gateway = FakeGateway("away", "away")
    link_to(gateway).finish(JOB, "placed", b"{}", {"placed": True})
    assert [e.kind for e in gateway.events] == ["claimed", "finished"]
    refused = FakeGateway("refused")
    link_to(refused).finish(JOB, "failed", error="boom")
    assert "could not store its end (failed)" in capsys.readouterr().err


def test_claim_asks_the_gateway() -> None:
    gateway = FakeGateway()
    assert link_to(gateway).claim(30.0) is None and gateway.calls == ["claim"]
