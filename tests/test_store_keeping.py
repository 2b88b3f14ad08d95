"""Keeping the job store, without Zenoh: durations, prune, backup, a full database (real SQLite files)."""

from __future__ import annotations

import json
import sqlite3
import threading
from pathlib import Path

import pytest

from placectl.cli.app import main as placectl
from placectl.durations import format_duration, parse_duration_s
from placectl.errors import ExitCode, NotFoundError, OptionError, RemoteError, WireCode
from placectl.gateway.backup import backup_database
from placectl.gateway.handlers import failure_reply
from placectl.gateway.prune import PRUNABLE_STATES, prunable_states
from placectl.gateway.settings import parse_settings
from placectl.gateway.store import JobStore, StoreLimits
from placectl.schemas.jobs import JobOptions, JobState, ShowReply
from placectl.schemas.wire import decode_message

DEMO = b"timestamp,x,y,z,rx,ry,rz\n0,0.4,-0.2,0.3,3.14,0,0\n"
OPTIONS = JobOptions(optimizer="pgpe", iterations=20, seed=3)
DAY_S = 86_400.0


class FakeClock:
    def __init__(self, start_s: float = 1_700_000_000.0) -> None:
        self.now_s = start_s

    def __call__(self) -> float:
        return self.now_s


def submit(store: JobStore, key: str | None = None, demo: bytes = DEMO, more: int = 0) -> str:
    from placectl.schemas.demo_files import DemoFile

    more_demos = [DemoFile(data=demo, filename=f"more-{i}.csv") for i in range(more)]
    return store.submit(
        client="alice", demo=demo, filename="d.csv", options=OPTIONS, key=key, more_demos=more_demos
    ).job_id


def run_to(store: JobStore, state: str, learner: str = "L1") -> str:
    """Claim the oldest queued job, checkpoint it, report progress and finish it in ``state``."""
    job = store.claim(learner, 30.0)
    store.checkpoint(job.job_id, learner, 1, b"state-1")
    store.progress(job.job_id, learner, {"iteration": 2})
    store.finish(job.job_id, learner, state, b'{"result": 1}', {"rollouts": 3})
    return job.job_id


def rows_of(db: Path, job_id: str) -> dict[str, int]:
    """How many rows of each table belong to ``job_id``."""
    with sqlite3.connect(db) as conn:
        return {
            t: conn.execute(f"SELECT COUNT(*) FROM {t} WHERE job_id = ?", (job_id,)).fetchone()[0]
            for t in ("jobs", "job_blobs", "job_demos", "events")
        }


@pytest.mark.parametrize(("text", "seconds"), [("30d", 30 * DAY_S), ("12h", 43_200), ("15m", 900), ("0s", 0)])
def test_durations_as_written(text: str, seconds: float) -> None:
    assert parse_duration_s(text, "--older-than") == seconds
    assert format_duration(seconds) == text


@pytest.mark.parametrize("bad", ["", "30", "d", "-1d", "1.5h", "3x", "1d2h", "99999999d"])
def test_a_bad_duration_is_one_line_naming_the_flag_and_the_forms(bad: str) -> None:
    with pytest.raises(OptionError, match=r"^--older-than .* expected a whole number and a unit s, m, h or d") as err:
        parse_duration_s(bad, "--older-than")
    assert "\n" not in str(err.value)


def test_retention_setting_is_off_by_default_and_refuses_bad_values() -> None:
    assert parse_settings([], {}).retention_s is None
    assert parse_settings([], {"PLACE_GATEWAY_RETENTION": "720h"}).retention == "30d"
    with pytest.raises(OptionError, match="PLACE_GATEWAY_RETENTION: .*'2 weeks' is not a duration"):
        parse_settings([], {"PLACE_GATEWAY_RETENTION": "2 weeks"})


def test_prune_removes_finished_jobs_older_than_the_cutoff_with_everything_theirs(tmp_path: Path) -> None:
    db, clock = tmp_path / "jobs.sqlite3", FakeClock()
    with JobStore(db, clock=clock) as store:
        old = [submit(store, key="old-key", more=2), submit(store), submit(store), submit(store)]
        run_to(store, "placed"), run_to(store, "not_placed"), run_to(store, "failed")
        store.cancel(old[3])
        clock.now_s += 2 * DAY_S
        queued, running, recent = submit(store), submit(store), submit(store)
        store.claim("L2", 30.0)  # takes `queued`, the oldest queued: it is running now
        store.claim("L3", 30.0)
        store.finish(running, "L3", "placed", b"r")  # ended now: younger than a day
        removed = store.prune(DAY_S)
        assert removed.as_dict() == {"jobs": 4, "events": 17, "demos": 6, "checkpoints": 3, "results": 3, "keys": 1}
        for job_id in old:
            assert rows_of(db, job_id) == {"jobs": 0, "job_blobs": 0, "job_demos": 0, "events": 0}
            with pytest.raises(NotFoundError):
                store.get(job_id)
        assert {j.job_id: j.state for j in store.list()} == {
            queued: JobState.RUNNING,
            running: JobState.PLACED,
            recent: JobState.QUEUED,
        }
        assert store.submit(client="alice", demo=DEMO, filename="d.csv", options=OPTIONS, key="old-key").created
        clock.now_s += 1
        assert store.prune(0).jobs == 1  # `running`, finished: the running and queued ones stay, even at 0 s
        assert {j.state for j in store.list()} == {JobState.RUNNING, JobState.QUEUED}
    with sqlite3.connect(db) as conn:
        assert conn.execute("PRAGMA foreign_key_check").fetchall() == []


def test_prune_by_state_and_its_refusals(tmp_path: Path) -> None:
    db, clock = tmp_path / "jobs.sqlite3", FakeClock()
    with JobStore(db, clock=clock) as store:
        submit(store), submit(store)
        placed, failed = run_to(store, "placed"), run_to(store, "failed")
        clock.now_s += 10
        assert store.prune(0, prunable_states(["failed"])).jobs == 1
        assert [j.job_id for j in store.list()] == [placed]
    assert prunable_states(None) == PRUNABLE_STATES
    for bad, why in (("running", "is not finished"), ("queued", "is not finished"), ("done", "is not a job state")):
        with pytest.raises(OptionError, match=f"^--state '{bad}' {why}.*expected one of placed, not_placed"):
            prunable_states([bad])
    assert failed != placed


def test_prune_while_another_connection_keeps_writing_loses_no_active_job(tmp_path: Path) -> None:
    """Two connections on one file, as `placectl prune` beside a running gateway: SQLite's lock serialises them."""
    db = tmp_path / "jobs.sqlite3"
    JobStore(db).close()
    active: set[str] = set()
    errors: list[BaseException] = []
    stop = threading.Event()

    def gateway_like() -> None:
        try:
            with JobStore(db, limits=StoreLimits(max_jobs_per_client=100)) as store:
                for i in range(60):
                    job_id = submit(store)
                    if i % 2:
                        active.add(job_id)  # stays queued
                    else:
                        store.claim("L", 30.0)
                        while (claimed := store.get(job_id).job).state is JobState.QUEUED:
                            store.claim("L", 30.0)
                        store.finish(job_id, "L", "placed", b"r")
                        assert claimed.claimed_by == "L"
        except BaseException as err:  # noqa: BLE001 - reported below
            errors.append(err)
        finally:
            stop.set()

    writer = threading.Thread(target=gateway_like)
    writer.start()
    removed = 0
    with JobStore(db) as pruner:
        while not stop.is_set():
            removed += pruner.prune(0).jobs
        removed += pruner.prune(0).jobs
    writer.join()
    assert not errors
    with JobStore(db) as store:
        left = {j.job_id: j.state for j in store.list(limit=1000)}
    assert removed == 30
    assert set(left) >= active and all(state is not JobState.PLACED for state in left.values())
    with sqlite3.connect(db) as conn:
        assert conn.execute("PRAGMA foreign_key_check").fetchall() == []
        orphans = conn.execute("SELECT COUNT(*) FROM events WHERE job_id NOT IN (SELECT job_id FROM jobs)").fetchone()
        assert orphans[0] == 0


def test_backup_while_a_writer_runs_is_consistent_and_a_store_on_the_copy_serves_it(tmp_path: Path) -> None:
    db, copy = tmp_path / "jobs.sqlite3", tmp_path / "copy.sqlite3"
    with JobStore(db) as store:
        for _ in range(5):
            submit(store)
            run_to(store, "placed")
    stop, errors = threading.Event(), []

    def writer() -> None:
        try:
            with JobStore(db) as store:
                while not stop.is_set():
                    submit(store, demo=DEMO * 200)
                    run_to(store, "not_placed")
        except BaseException as err:  # noqa: BLE001 - reported below
            errors.append(err)

    thread = threading.Thread(target=writer)
    thread.start()
    try:
        infos = [backup_database(db, copy, force=True) for _ in range(5)]
    finally:
        stop.set()
        thread.join()
    assert not errors and all(info.jobs >= 5 for info in infos)
    with JobStore(copy) as restored, JobStore(db) as original:
        jobs = restored.list(limit=1000)
        assert len(jobs) == infos[-1].jobs
        for job in jobs:  # every job whole: its events numbered 0.. without a gap, its blobs, its result
            events = restored.events(job.job_id)
            assert [e.seq for e in events.events] == list(range(events.next_seq))
            assert restored.demo(job.job_id) == original.demo(job.job_id)
            if job.state in (JobState.PLACED, JobState.NOT_PLACED):
                assert events.events[-1].kind == "finished"
                assert restored.result(job.job_id) == original.result(job.job_id)
                assert events.events == original.events(job.job_id).events
    with sqlite3.connect(copy) as conn:
        assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"  # the store on it switched it back


def test_backup_refusals_and_force(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    db, copy = tmp_path / "jobs.sqlite3", tmp_path / "copy.sqlite3"
    with JobStore(db) as store:
        submit(store)
    assert placectl(["backup", str(copy), "--db", str(db)]) == 0
    assert "backed up 1 jobs (1 events)" in capsys.readouterr().out
    assert placectl(["backup", str(copy), "--db", str(db)]) == ExitCode.BAD_INPUT
    assert capsys.readouterr().err == (
        f"placectl: error: backup FILE {str(copy)!r} exists: give a new file name, or --force to replace it\n"
    )
    Path(f"{copy}-wal").write_bytes(b"a stale WAL of another database")
    assert placectl(["backup", str(copy), "--db", str(db), "--force", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["jobs"] == 1 and not Path(f"{copy}-wal").exists()
    assert placectl(["backup", str(tmp_path / "b"), "--db", str(tmp_path / "none.sqlite3")]) == ExitCode.NOT_FOUND
    assert "does not exist: give --db the file the gateway uses" in capsys.readouterr().err
    (tmp_path / "other.sqlite3").write_bytes(b"not a database at all" * 100)
    assert placectl(["backup", str(tmp_path / "b"), "--db", str(tmp_path / "other.sqlite3")]) == ExitCode.BAD_INPUT
    assert "is not a placectl job database" in capsys.readouterr().err
    assert placectl(["backup", str(db), "--db", str(db), "--force"]) == ExitCode.BAD_INPUT
    assert "is the database itself" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir() if "partial" in p.name) == []


def test_prune_command_prints_counts_and_refuses_bad_flags(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    db = tmp_path / "jobs.sqlite3"
    with JobStore(db) as store:
        submit(store), submit(store)
        run_to(store, "placed")
    assert placectl(["prune", "--older-than", "0s", "--db", str(db), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["removed"] == {"jobs": 1, "events": 5, "demos": 1, "checkpoints": 1, "results": 1, "keys": 0}
    assert out["kept"] == {"queued": 1}
    assert placectl(["prune", "--older-than", "0s", "--db", str(db)]) == 0
    assert capsys.readouterr().out.startswith("removed 0 jobs (0 events, 0 demos,")
    for flags, line in (
        (["--older-than", "soon"], "placectl: error: --older-than 'soon' is not a duration: expected a whole number"),
        (["--older-than", "1d", "--state", "running"], "placectl: error: --state 'running' is not finished"),
    ):
        assert placectl(["prune", *flags, "--db", str(db)]) == ExitCode.BAD_INPUT
        err = capsys.readouterr().err
        assert err.startswith(line) and err.count("\n") == 1
    assert placectl(["prune", "--older-than", "1d", "--db", str(tmp_path / "new.sqlite3")]) == ExitCode.NOT_FOUND
    assert not (tmp_path / "new.sqlite3").exists()  # never created


def test_a_full_database_refuses_new_jobs_keeps_the_accepted_ones_and_takes_writes_again_after_a_prune(
    tmp_path: Path,
) -> None:
    """SQLITE_FULL for real: the connection's max_page_count (PLACE_GATEWAY_MAX_DB_BYTES), as a full disk gives it."""
    db, big = tmp_path / "jobs.sqlite3", DEMO * 2000  # ~100 kB a job
    with JobStore(db) as store:
        done = submit(store, demo=big)
        run_to(store, "placed")
    limits, clock = StoreLimits(max_db_bytes=db.stat().st_size + 400_000), FakeClock(2e9)  # long after `done`
    with JobStore(db, limits=limits, clock=clock) as store:
        accepted = [done]
        with pytest.raises(sqlite3.OperationalError) as full:
            while True:
                accepted.append(submit(store, demo=big))
        assert 3 <= len(accepted) <= 6
        with pytest.raises(RemoteError) as refusal:
            decode_message(failure_reply("submit", full.value), ShowReply, max_bytes=1 << 20)
        assert refusal.value.code is WireCode.STORE_UNWRITABLE and refusal.value.exit_code == ExitCode.STORE_UNWRITABLE
        assert "job database is full" in str(refusal.value) and "jobs already accepted are kept" in str(refusal.value)
        assert [j.job_id for j in store.list()] == accepted[::-1]
        assert all(store.demo(job_id) == big for job_id in accepted)
        assert store.result(done).result == b'{"result": 1}'
        assert [e.kind for e in store.events(done).events][-1] == "finished"
        assert store.prune(DAY_S).jobs == 1
        accepted.append(submit(store, demo=big))  # the freed pages take the next job
        assert [j.job_id for j in store.list()] == accepted[:0:-1]


def test_a_limited_prune_removes_the_jobs_that_ended_first(tmp_path: Path) -> None:
    """The gateway's retention prunes in batches (RETENTION_BATCH_JOBS) so that requests are answered between."""
    db, clock = tmp_path / "jobs.sqlite3", FakeClock()
    with JobStore(db, clock=clock) as store:
        ended = []
        for _ in range(5):
            submit(store)
            ended.append(run_to(store, "placed"))
            clock.now_s += 1
        assert store.prune(0, limit=2).jobs == 2
        assert sorted(j.job_id for j in store.list()) == sorted(ended[2:])
        assert store.prune(0, limit=10).jobs == 3
