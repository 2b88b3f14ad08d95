"""The gateway's job store on SQLite, without Zenoh: jobs, keys, events, leases, limits, restarts."""

from __future__ import annotations

import sqlite3
import threading
from pathlib import Path

import pytest

from placectl.errors import DemoTooLargeError, InputError, NotFoundError, OptionError, RefusedError
from placectl.gateway.store import JobStore, StoreLimits
from placectl.gateway.store_schema import SCHEMA_VERSION
from placectl.schemas.jobs import JobOptions, JobState

DEMO = b"timestamp,x,y,z,rx,ry,rz\n0,0.4,-0.2,0.3,3.14,0,0\n"
OPTIONS = JobOptions(optimizer="pgpe", iterations=20, seed=3)
LEASE_S = 30.0


class FakeClock:
    """Time that moves only when told."""

    def __init__(self, start_s: float = 1_700_000_000.0) -> None:
        self.now_s = start_s

    def __call__(self) -> float:
        return self.now_s

    def advance(self, dt_s: float) -> None:
        self.now_s += dt_s


@pytest.fixture
def clock() -> FakeClock:
    return FakeClock()


@pytest.fixture
def db(tmp_path: Path) -> Path:
    return tmp_path / "jobs.sqlite3"


@pytest.fixture
def store(db: Path, clock: FakeClock):
    with JobStore(db, clock=clock) as s:
        yield s


def submit(
    store: JobStore, client: str = "alice", key: str | None = None, demo: bytes = DEMO, options: JobOptions = OPTIONS
):
    return store.submit(client=client, demo=demo, filename="demo.csv", options=options, key=key)


def kinds(store: JobStore, job_id: str) -> list[str]:
    return [e.kind for e in store.events(job_id).events]


# ---------------------------------------------------------------- users


def test_submit_get_list(store: JobStore, clock: FakeClock) -> None:
    first = submit(store)
    clock.advance(1)
    second = submit(store, client="bob")
    assert first.created and first.state is JobState.QUEUED and first.job_id != second.job_id
    shown = store.get(first.job_id)
    assert shown.job.state is JobState.QUEUED and shown.job.client == "alice" and shown.options == OPTIONS
    assert shown.demo_bytes == len(DEMO) and shown.next_seq == 1 and shown.claims == 0
    assert store.demo(first.job_id) == DEMO
    assert [j.job_id for j in store.list()] == [second.job_id, first.job_id]  # newest first
    assert [j.job_id for j in store.list(client="alice")] == [first.job_id]
    assert store.list(state="running") == [] and len(store.list(limit=1)) == 1
    with pytest.raises(OptionError, match="expected one of queued, running, placed, not_placed, failed, cancelled"):
        store.list(state="done")
    with pytest.raises(NotFoundError, match="no job 'job-000000000000'"):
        store.get("job-000000000000")


def test_same_key_reattaches_and_other_clients_keys_are_separate(store: JobStore) -> None:
    job = submit(store, key="nightly-7")
    again = submit(store, key="nightly-7")
    assert (again.job_id, again.created) == (job.job_id, False)
    other = submit(store, client="bob", key="nightly-7")
    assert other.created and other.job_id != job.job_id
    assert len(store.list()) == 2 and kinds(store, job.job_id) == ["submitted"]  # nothing duplicated
    with pytest.raises(RefusedError, match="key 'nightly-7' of client 'alice' names job .* use a new key"):
        submit(store, key="nightly-7", options=JobOptions(seed=4))


def test_events_are_numbered_and_replayable_from_any_number(store: JobStore) -> None:
    job_id = submit(store).job_id
    for i in range(9):
        store.append_event(job_id, "progress", {"iteration": i})
    events = store.events(job_id).events
    assert [e.seq for e in events] == list(range(10)) and events[0].kind == "submitted"
    for from_seq in (0, 1, 5, 9, 10, 50):
        assert [e.seq for e in store.events(job_id, from_seq).events] == list(range(from_seq, 10))
    assert [e.seq for e in store.events(job_id, 3, limit=2).events] == [3, 4]
    assert store.events(job_id).next_seq == 10
    assert [e.seq for e in store.drain_events()] == list(range(10)) and store.drain_events() == []


def test_event_numbers_stay_unique_with_two_writers(db: Path) -> None:
    with JobStore(db) as s:
        job_id = submit(s).job_id
    errors: list[BaseException] = []

    def append_many() -> None:
        try:
            with JobStore(db) as s:
                for i in range(50):
                    s.append_event(job_id, "progress", {"i": i})
        except BaseException as err:  # noqa: BLE001 - reported below
            errors.append(err)

    threads = [threading.Thread(target=append_many) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    with JobStore(db) as s:
        assert [e.seq for e in s.events(job_id).events] == list(range(101))


def test_cancel_semantics(store: JobStore) -> None:
    queued, running, done = submit(store).job_id, submit(store).job_id, submit(store).job_id
    assert store.claim("L1", LEASE_S).job_id == queued  # oldest first: claim in submission order
    store.cancel(queued)
    assert store.claim("L1", LEASE_S).job_id == running
    assert store.claim("L1", LEASE_S).job_id == done
    store.finish(done, "L1", "not_placed", b"{}")
    reply = store.cancel(running)
    assert reply.cancelled and reply.state is JobState.CANCELLED and "was running" in reply.message
    renew = store.renew(running, "L1", LEASE_S)
    assert (renew.ok, renew.cancelled) == (False, True)
    with pytest.raises(RefusedError, match="was cancelled; stop working on it"):
        store.checkpoint(running, "L1", 1, b"s")
    finished = store.cancel(done)
    assert (
        not finished.cancelled
        and finished.state is JobState.NOT_PLACED
        and "already finished (not_placed)" in finished.message
    )
    again = store.cancel(queued)
    assert not again.cancelled and "already cancelled" in again.message
    assert kinds(store, queued) == ["submitted", "claimed", "cancelled"]
    assert store.result(queued).result is None and store.claim("L2", LEASE_S) is None


def test_per_client_limit(db: Path) -> None:
    with JobStore(db, limits=StoreLimits(max_jobs_per_client=2)) as store:
        a, _ = submit(store).job_id, submit(store)
        with pytest.raises(RefusedError) as info:
            submit(store)
        assert (
            str(info.value) == "client alice has 2 jobs queued or running; the limit is 2 (PLACE_MAX_JOBS_PER_CLIENT)"
        )
        submit(store, client="bob")  # others are not affected
        store.cancel(a)
        submit(store)  # a finished or cancelled job frees a place
        with pytest.raises(
            DemoTooLargeError, match=r"^big\.csv: file is 11 bytes, over the gateway's limit of 10 bytes"
        ):
            JobStore(db, limits=StoreLimits(max_demo_bytes=10)).submit(
                client="carol", demo=b"x" * 11, filename="big.csv", options=OPTIONS
            )


def test_the_default_limit_is_20(store: JobStore) -> None:
    for _ in range(20):
        submit(store)
    with pytest.raises(RefusedError, match="client alice has 20 jobs queued or running; the limit is 20 "):
        submit(store)


@pytest.mark.parametrize("bad", ["*", "**", "$*", "a/b", "..", "a..b", "job-1/../x", "", "a b", "x" * 65])
def test_bad_identifiers_are_refused_before_any_query(store: JobStore, bad: str) -> None:
    job_id = submit(store).job_id
    traced: list[str] = []
    store._conn.set_trace_callback(traced.append)
    for op in (
        lambda: store.get(bad),
        lambda: store.events(bad),
        lambda: store.cancel(bad),
        lambda: store.result(bad),
        lambda: store.append_event(bad, "progress"),
        lambda: store.claim(bad, LEASE_S),
        lambda: submit(store, client=bad),
        lambda: submit(store, key=bad),
        lambda: store.list(client=bad),
        lambda: store.renew(bad, "L1", LEASE_S),
        lambda: store.renew(job_id, bad, LEASE_S),
        lambda: store.progress(bad, "L1", {}),
        lambda: store.checkpoint(job_id, bad, 1, b""),
        lambda: store.finish(bad, "L1", "placed"),
        lambda: store.finish(job_id, bad, "placed"),
    ):
        with pytest.raises(InputError, match="A-Z a-z 0-9 _ - ."):
            op()
    assert traced == []  # not one SQL statement ran


# ---------------------------------------------------------------- learners


def test_two_learners_on_two_connections_never_share_a_job(db: Path) -> None:
    n_jobs = 20
    with JobStore(db) as s:
        for i in range(n_jobs):
            submit(s, client=f"c{i}")
    won: dict[str, list[str]] = {"L1": [], "L2": []}
    start = threading.Barrier(2)

    def claimer(learner: str) -> None:
        with JobStore(db) as s:
            start.wait()
            while (job := s.claim(learner, LEASE_S)) is not None:
                won[learner].append(job.job_id)

    threads = [threading.Thread(target=claimer, args=(name,)) for name in won]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    claimed = won["L1"] + won["L2"]
    assert len(claimed) == n_jobs and len(set(claimed)) == n_jobs  # each job once, by one learner
    with JobStore(db) as s:
        for job in s.list():
            assert job.state is JobState.RUNNING and job_id_owner(won, job.job_id) == job.claimed_by
            assert kinds(s, job.job_id) == ["submitted", "claimed"]


def job_id_owner(won: dict[str, list[str]], job_id: str) -> str:
    return next(learner for learner, ids in won.items() if job_id in ids)


def test_an_expired_lease_goes_to_another_learner_with_the_last_checkpoint(store: JobStore, clock: FakeClock) -> None:
    job_id = submit(store).job_id
    first = store.claim("L1", LEASE_S)
    assert first.checkpoint is None and first.claims == 1 and first.demo == DEMO and first.options == OPTIONS
    store.checkpoint(job_id, "L1", 4, b"state-4", {"rollouts": 40, "best_cost": 3.5})
    store.checkpoint(job_id, "L1", 5, b"state-5", {"rollouts": 50, "best_cost": 2.5})
    clock.advance(LEASE_S - 1)
    assert store.claim("L2", LEASE_S) is None  # still held
    assert store.renew(job_id, "L1", LEASE_S).ok
    clock.advance(LEASE_S + 1)  # L1 died: no renew
    second = store.claim("L2", LEASE_S)
    assert (second.job_id, second.checkpoint, second.checkpoint_iteration, second.claims) == (job_id, b"state-5", 5, 2)
    assert kinds(store, job_id) == ["submitted", "claimed", "checkpoint", "checkpoint", "requeued", "claimed"]
    shown = store.get(job_id)
    assert shown.job.claimed_by == "L2" and shown.job.rollouts == 50 and shown.job.best_cost == 2.5
    late = store.renew(job_id, "L1", LEASE_S)  # L1 comes back (it was only stopped)
    assert not late.ok and not late.cancelled and "held by learner L2, not L1" in late.message


def test_requeue_sweep_puts_expired_jobs_back_in_the_queue(store: JobStore, clock: FakeClock) -> None:
    job_id = submit(store).job_id
    store.claim("L1", LEASE_S)
    clock.advance(LEASE_S / 2)
    assert store.requeue_expired() == []
    clock.advance(LEASE_S)
    assert store.requeue_expired() == [job_id]
    shown = store.get(job_id)
    assert shown.job.state is JobState.QUEUED and shown.job.claimed_by is None
    assert store.claim("L3", LEASE_S).claims == 2
    assert kinds(store, job_id) == ["submitted", "claimed", "requeued", "claimed"]


def test_only_the_holder_may_report_checkpoint_and_finish(store: JobStore, clock: FakeClock) -> None:
    job_id = submit(store).job_id
    with pytest.raises(RefusedError, match="is queued"):
        store.checkpoint(job_id, "L1", 0, b"s")
    store.claim("L1", LEASE_S)
    for other in (
        lambda: store.checkpoint(job_id, "L2", 1, b"x"),
        lambda: store.progress(job_id, "L2", {"iteration": 1}),
        lambda: store.finish(job_id, "L2", "placed", b"r"),
    ):
        with pytest.raises(RefusedError, match="held by learner L1, not L2"):
            other()
    assert not store.renew(job_id, "L2", LEASE_S).ok
    store.progress(job_id, "L1", {"iteration": 3, "rollouts": 30, "placed": False})
    clock.advance(LEASE_S + 5)  # expired, but nobody took it: L1 still holds it
    ack = store.finish(job_id, "L1", "placed", b'{"learned": 1}', {"rollouts": 33, "first_placed_rollout": 31})
    result = store.result(job_id)
    assert (result.state, result.result, result.summary) == (
        JobState.PLACED,
        b'{"learned": 1}',
        {"rollouts": 33, "first_placed_rollout": 31},
    )
    job = store.get(job_id).job
    assert (job.placed, job.iterations, job.rollouts, job.first_placed_rollout) == (True, 3, 33, 31)
    assert store.events(job_id).events[-1].seq == ack.seq and store.events(job_id).events[-1].kind == "finished"
    with pytest.raises(RefusedError, match=r"already finished \(placed\)"):
        store.finish(job_id, "L1", "failed")
    with pytest.raises(InputError, match="expected one of placed, not_placed, failed"):
        store.finish(submit(store).job_id, "L1", "cancelled")


def test_a_retried_report_whose_answer_was_lost_is_stored_once(store: JobStore) -> None:
    job_id = submit(store).job_id
    store.claim("L1", LEASE_S)
    first = store.checkpoint(job_id, "L1", 0, b"s0", {"rollouts": 1})
    assert store.checkpoint(job_id, "L1", 0, b"s0", {"rollouts": 1}).seq == first.seq  # the retry
    report = {"iteration": 0, "rollouts": 1, "best_cost": 2.5}
    ack = store.progress(job_id, "L1", report)
    assert store.progress(job_id, "L1", dict(report)).seq == ack.seq
    store.checkpoint(job_id, "L1", 1, b"s1", {"rollouts": 3})
    assert store.progress(job_id, "L1", report).seq > ack.seq  # not right after it: a new report
    got = [
        (e.kind, e.data.get("iteration")) for e in store.events(job_id).events if e.kind in ("checkpoint", "progress")
    ]
    assert got == [("checkpoint", 0), ("progress", 0), ("checkpoint", 1), ("progress", 0)]
    end = store.finish(job_id, "L1", "placed", b"r", {"rollouts": 3})
    assert store.finish(job_id, "L1", "placed", b"r", {"rollouts": 3}).seq == end.seq  # the retry: one "finished"
    assert [e.kind for e in store.events(job_id).events].count("finished") == 1
    for other in (
        lambda: store.finish(job_id, "L1", "failed", error="x"),
        lambda: store.finish(job_id, "L2", "placed", b"r", {"rollouts": 3}),
    ):
        with pytest.raises(RefusedError, match=r"already finished \(placed\)"):
            other()


# ---------------------------------------------------------------- restart


def test_a_reopened_store_has_every_job_event_checkpoint_and_result(db: Path, clock: FakeClock) -> None:
    with JobStore(db, clock=clock) as s:
        done, running, queued = (submit(s, key=f"k{i}").job_id for i in range(3))
        s.claim("L1", LEASE_S)
        s.finish(done, "L1", "placed", b"result-bytes", {"rollouts": 12})
        s.claim("L1", LEASE_S)
        s.checkpoint(running, "L1", 7, b"\x00checkpoint\xff")
        before = {j: s.events(j).events for j in (done, running, queued)}
    with JobStore(db, clock=clock) as s:  # a "restart"
        assert {j: s.events(j).events for j in (done, running, queued)} == before
        assert s.result(done).result == b"result-bytes" and s.get(running).checkpoint_iteration == 7
        assert [s.get(j).job.state for j in (done, running, queued)] == [
            JobState.PLACED,
            JobState.RUNNING,
            JobState.QUEUED,
        ]
        assert submit(s, key="k2").job_id == queued  # the key still re-attaches
        assert s.extend_leases(LEASE_S) == 1
        clock.advance(LEASE_S + 1)
        resumed = s.claim("L2", LEASE_S)
        assert (resumed.job_id, resumed.checkpoint) == (running, b"\x00checkpoint\xff")
        assert s.events(running).events[-1].seq == len(before[running]) + 1  # numbering continues


def test_a_foreign_or_newer_database_is_refused(tmp_path: Path) -> None:
    other = tmp_path / "other.sqlite3"
    with sqlite3.connect(other) as conn:
        conn.execute("CREATE TABLE t (x)")
    with pytest.raises(InputError, match="has other tables"):
        JobStore(other)
    newer = tmp_path / "newer.sqlite3"
    JobStore(newer).close()
    with sqlite3.connect(newer) as conn:
        conn.execute("UPDATE schema_version SET version = ?", (SCHEMA_VERSION + 1,))
    with pytest.raises(
        InputError, match=f"has schema version {SCHEMA_VERSION + 1}; this placectl reads version {SCHEMA_VERSION}"
    ):
        JobStore(newer)
    (tmp_path / "junk.sqlite3").write_bytes(b"not a database at all" * 100)
    with pytest.raises(InputError, match="is not a usable SQLite database"):
        JobStore(tmp_path / "junk.sqlite3")
    with pytest.raises(InputError, match="directory .* does not exist"):
        JobStore(tmp_path / "missing" / "jobs.sqlite3")


def test_wal_mode_and_full_sync(store: JobStore) -> None:
    assert store._conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert store._conn.execute("PRAGMA synchronous").fetchone()[0] == 2  # FULL
