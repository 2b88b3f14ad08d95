"""Keeping the job store with real processes: a backup taken while a whole stack runs jobs, a gateway on
the copy; a full database and a read-only one under a real gateway; the gateway's own retention."""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from load_driver import DEMO, SEEDS, running_stack, small_options, wait_ready
from test_gateway_service import GATEWAY_READY, gateway_args, wait_for_gateway
from zenoh_helpers import running, service_env, stderr_text, wait_until

from placectl.clients import gateway as gw
from placectl.errors import ExitCode, NotFoundError, StoreUnwritableError, WireCode
from placectl.gateway.store import JobStore
from placectl.schemas.jobs import JobState
from placectl.transport.config import connect_session

FINISHED = (JobState.PLACED, JobState.NOT_PLACED, JobState.FAILED, JobState.CANCELLED)
CLIENT = "keeper"


def placectl(*args: str, timeout_s: float = 60.0) -> subprocess.CompletedProcess:
    """``placectl ARGS`` as a user runs it: a process, without the caller's PLACE_* settings."""
    return subprocess.run(
        [sys.executable, "-m", "placectl", *args], capture_output=True, text=True, timeout=timeout_s, env=service_env()
    )


def everything(session, job_id: str) -> tuple:
    """What a gateway serves of one job: its show, every event, its result."""
    return gw.show_job(session, job_id), gw.job_events(session, job_id).events, gw.job_result(session, job_id)


def learn_one(session, job_id: str, learner: str = "test-learner") -> None:
    """The test as a learner: claim ``job_id`` (the oldest queued), checkpoint, finish it placed."""
    claimed = gw.claim_job(session, learner, lease_s=30)
    assert claimed is not None and claimed.job_id == job_id
    gw.save_checkpoint(session, job_id, learner, 1, b"state-1")
    gw.finish_job(session, job_id, learner, "placed", b'{"dmps": []}', {"rollouts": 3})


@pytest.mark.zenoh
def test_a_backup_taken_while_jobs_run_is_served_whole_by_a_gateway_on_the_copy(
    zenoh_config_file: Path, tmp_path: Path, router: str
) -> None:
    db, copy = tmp_path / "jobs.sqlite3", tmp_path / "backup.sqlite3"
    with running_stack(zenoh_config_file, db, learners=1, workers=1, poll_s=0.2) as stack:
        session = connect_session([stack.endpoint], config_path=stack.config)
        try:
            wait_ready(session, stack)
            jobs = [
                gw.submit_job(session, DEMO, client=CLIENT, options=small_options(SEEDS[i % 5]), key=f"k{i}").job_id
                for i in range(6)
            ]
            wait_until(
                lambda: any(j.state in FINISHED for j in gw.list_jobs(session, client=CLIENT)), "a first job ended", 120
            )
            done = placectl("backup", str(copy), "--db", str(db))  # while the stack works through the rest
            assert done.returncode == 0, done.stderr
            assert done.stdout.startswith("backed up 6 jobs (")
            original = {job_id: everything(session, job_id) for job_id in jobs}  # the rest still running
        finally:
            session.close()
    with JobStore(copy) as store:  # what the copy holds, read directly
        held = {j.job_id: j for j in store.list()}
        held_events = {job_id: store.events(job_id).events for job_id in held}
    assert set(held) == set(jobs)
    ended = [j for j, s in held.items() if s.state in FINISHED]
    print("the copy's jobs:", sorted(s.state.value for s in held.values()))
    assert ended and len(ended) < len(jobs), f"the copy should be taken mid-run: {[s.state for s in held.values()]}"
    with running(gateway_args(router, zenoh_config_file, copy), GATEWAY_READY):
        session = connect_session([router], config_path=zenoh_config_file)
        try:
            wait_for_gateway(session)
            assert {j.job_id for j in gw.list_jobs(session, client=CLIENT)} == set(jobs)
            for job_id in jobs:
                show, events, result = everything(session, job_id)
                assert events == held_events[job_id] and show.job.state is held[job_id].state
                assert [e.seq for e in events] == list(range(show.next_seq))
                if job_id in ended:  # an ended job is in the copy exactly as the running gateway serves it
                    assert (show, events, result) == original[job_id]
                else:
                    assert events == original[job_id][1][: len(events)]
        finally:
            session.close()


@pytest.mark.zenoh
def test_a_full_database_refuses_submissions_with_exit_13_loses_nothing_and_takes_jobs_again_after_a_prune(
    router: str, zenoh_config_file: Path, tmp_path: Path
) -> None:
    """Full for real: the gateway's PLACE_GATEWAY_MAX_DB_BYTES sets SQLite's max_page_count, and the write past
    it fails with SQLITE_FULL as on a full disk."""
    db, demo_file = tmp_path / "jobs.sqlite3", tmp_path / "demo.csv"
    demo_file.write_bytes(DEMO)
    env = {"PLACE_GATEWAY_MAX_DB_BYTES": str(700_000)}
    with running(gateway_args(router, zenoh_config_file, db), GATEWAY_READY, env=env) as proc:
        session = connect_session([router], config_path=zenoh_config_file)
        try:
            wait_for_gateway(session)
            accepted = [gw.submit_job(session, DEMO, client=CLIENT).job_id]
            learn_one(session, accepted[0])
            with pytest.raises(StoreUnwritableError) as refused:
                for _ in range(20):
                    accepted.append(gw.submit_job(session, DEMO, client=CLIENT, timeout_s=30).job_id)
            assert 2 <= len(accepted) < 20
            assert "job database is full" in str(refused.value) and refused.value.exit_code == 13
            cli = placectl(
                "submit", str(demo_file), "--client", CLIENT, "--connect", router, "--config", str(zenoh_config_file)
            )
            assert cli.returncode == ExitCode.STORE_UNWRITABLE == 13
            assert (
                cli.stderr.startswith("placectl: error: the gateway's job database is full")
                and cli.stderr.count("\n") == 1
            )
            assert [j.job_id for j in gw.list_jobs(session, client=CLIENT)] == accepted[::-1]  # nothing lost
            for job_id in accepted:
                assert gw.job_events(session, job_id).events[0].kind == "submitted"
            assert gw.job_result(session, accepted[0]).result == b'{"dmps": []}'
            assert proc.poll() is None and "job database is full: submit refused" in stderr_text(proc)
            pruned = placectl("prune", "--older-than", "0s", "--db", str(db), "--json")  # beside the running gateway
            assert pruned.returncode == 0, pruned.stderr
            assert '"jobs": 1' in pruned.stdout
            again = gw.submit_job(session, DEMO, client=CLIENT)  # the freed pages take the next job
            assert again.created
            assert len(gw.list_jobs(session, client=CLIENT)) == len(accepted)
        finally:
            session.close()


def read_only_mounts() -> bool:
    """Whether this process may make a private mount namespace with a read-only bind mount (root, CAP_SYS_ADMIN)."""
    if shutil.which("unshare") is None:
        return False
    probe = subprocess.run(["unshare", "-m", "mount", "--bind", "-o", "ro", "/", "/"], capture_output=True)
    return probe.returncode == 0


@pytest.mark.zenoh
@pytest.mark.skipif(not read_only_mounts(), reason="needs unshare -m and mount (root or CAP_SYS_ADMIN)")
def test_a_gateway_on_a_read_only_file_system_serves_every_job_and_refuses_writes(
    router: str, zenoh_config_file: Path, tmp_path: Path
) -> None:
    """Read-only for real: the database's directory is bind-mounted read-only in the gateway's own mount
    namespace (`unshare -m`), as a read-only volume or a disk the kernel remounted read-only."""
    ro_dir = tmp_path / "ro"
    ro_dir.mkdir()
    db = ro_dir / "jobs.sqlite3"
    with JobStore(db) as store:
        kept = [store.submit(client=CLIENT, demo=DEMO, filename="d.csv", options=small_options(7)).job_id for _ in "ab"]
        store.claim("L1", 30.0)
        store.finish(kept[0], "L1", "placed", b"the result")
    gateway = " ".join(gateway_args(router, zenoh_config_file, db))
    launcher = (
        "import os, sys; os.execvp('unshare', ['unshare', '-m', 'sh', '-c', "
        f"'mount --bind -o ro {ro_dir} {ro_dir} && exec {sys.executable} {gateway}'])"
    )
    with running(["-c", launcher], GATEWAY_READY) as proc:
        assert "READ-ONLY: every write is refused" in stderr_text(proc)
        session = connect_session([router], config_path=zenoh_config_file)
        try:
            wait_for_gateway(session)
            assert [j.job_id for j in gw.list_jobs(session, client=CLIENT)] == kept[::-1]
            assert gw.job_result(session, kept[0]).result == b"the result"
            assert [e.kind for e in gw.job_events(session, kept[0]).events] == ["submitted", "claimed", "finished"]
            with pytest.raises(StoreUnwritableError, match="job database is read-only .*submit refused") as refused:
                gw.submit_job(session, DEMO, client=CLIENT)
            assert refused.value.wire_code is WireCode.STORE_UNWRITABLE
            with pytest.raises(StoreUnwritableError):
                gw.cancel_job(session, kept[1])
            assert gw.show_job(session, kept[1]).job.state is JobState.QUEUED and proc.poll() is None
        finally:
            session.close()
    with JobStore(db) as store:
        assert [j.job_id for j in store.list()] == kept[::-1]


@pytest.mark.zenoh
def test_the_gateway_s_retention_removes_ended_jobs_on_its_own_and_logs_it(
    router: str, zenoh_config_file: Path, tmp_path: Path
) -> None:
    db = tmp_path / "jobs.sqlite3"
    env = {"PLACE_GATEWAY_RETENTION": "0s", "PLACE_GATEWAY_PRUNE_EVERY_S": "0.2"}
    with running(gateway_args(router, zenoh_config_file, db), GATEWAY_READY, env=env) as proc:
        assert "; retention 0s)" in stderr_text(proc)
        session = connect_session([router], config_path=zenoh_config_file)
        try:
            wait_for_gateway(session)
            done, running_job, queued = (gw.submit_job(session, DEMO, client=CLIENT).job_id for _ in range(3))
            learn_one(session, done)
            assert gw.claim_job(session, "other-learner", lease_s=60).job_id == running_job

            def pruned() -> bool:
                try:
                    gw.show_job(session, done)
                except NotFoundError:
                    return True
                return False

            wait_until(pruned, "the ended job pruned", 20)
            wait_until(lambda: "retention 0s: removed 1 job (" in stderr_text(proc), "the prune logged", 5)
            time.sleep(0.5)  # several more prunes: they never touch a running or queued job
            assert {j.job_id: j.state for j in gw.list_jobs(session, client=CLIENT)} == {
                running_job: JobState.RUNNING,
                queued: JobState.QUEUED,
            }
        finally:
            session.close()
