"""``placectl up`` looks after its services: real ``placectl up`` processes, a real router, real jobs.

1. One ``placectl up`` (2 sim workers) for the module; an undisturbed job first, then for each kind of
   service (sim worker, encoder, gateway, learner, router) the same job (same demonstration, options and
   seed) with that service SIGKILLed by PID during it: at the job's progress report of iteration 2 (the
   encoder: at its claim, when the learner is about to ask for the encoding). Each job ends with the
   undisturbed job's result, bit for bit (best cost, best parameters, the learned sequence, the history),
   and ``up`` restarted the killed service: it says so (``worker-1 (PID n) exited (SIGKILL); restart 1 in
   0.5 s``), its log holds both runs, and its state file shows it running again under a new PID with one
   restart more. The router's restart restarts nothing else: every service reconnects by itself.
2. A service that keeps dying is given up on: a second ``up`` (1 worker, ``--restart-burst 1``,
   ``--token-grace-s 2``). Its worker is SIGSTOPped and the router SIGKILLed: the router is restarted, the
   other services reconnect, the stopped worker cannot, and 2 s later ``up`` SIGKILLs it (token watchdog)
   and restarts it; SIGKILLed again, it is given up on and ``up`` runs on; ``placectl workers`` and
   ``placectl status`` of a job (waiting: there is no worker left) say that worker-1 is down; then the
   gateway, given up on the same way, takes everything down: exit 4 and one line saying why.

Jobs run with 3 s leases (PLACE_GATEWAY_LEASE_S, PLACE_LEARNER_LEASE_S, passed through ``up`` to its
children): the job of a SIGKILLed learner is claimed by its restarted successor 3 s later.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest
import zenoh
from test_job_faults import DEMO, FINISHED, OPTIONS
from test_up import alive
from zenoh_helpers import free_tcp_port, service_env, wait_until

from placectl.clients import gateway as gw
from placectl.errors import ExitCode, PlaceError
from placectl.schemas.jobs import JobState, ProgressEvent

pytestmark = pytest.mark.zenoh

READY_TIMEOUT_S = 60.0
JOB_TIMEOUT_S = 60.0
FAST_JOBS = {"PLACE_GATEWAY_LEASE_S": "3", "PLACE_LEARNER_LEASE_S": "3", "PLACE_LEARNER_POLL_S": "0.2"}
READY_LINE = {
    "router": "place-router listening on",
    "gateway": "place-gateway serving",
    "encoder": "place-encoder serving",
    "worker": "place-sim-worker serving",
    "learner": "claiming jobs",
}
PID_IN_LINE = re.compile(r"\(PID (\d+)\)|PID (\d+)\)")


@dataclass
class Up:
    """A running ``placectl up``: its process, endpoint, run dir and stderr; every child PID it reported."""

    proc: subprocess.Popen
    endpoint: str
    run_dir: Path
    stderr: Path
    pids: set[int] = field(default_factory=set)

    def err(self) -> str:
        return self.stderr.read_text(encoding="utf-8", errors="replace")

    def state(self) -> dict[str, dict]:
        """The state file's services by name (the file is replaced whole: never half written)."""
        doc = json.loads((self.run_dir / "up.json").read_text())
        services = {s["name"]: s for s in doc["services"]}
        self.pids.update(s["pid"] for s in services.values() if s["pid"])
        return services

    def cli(self, *args: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            [sys.executable, "-m", "placectl", *args, "--connect", self.endpoint],
            capture_output=True,
            text=True,
            timeout=60,
            env=service_env({"PLACE_UP_RUN_DIR": str(self.run_dir)}),
            stdin=subprocess.DEVNULL,
        )


@contextlib.contextmanager
def placectl_up(tmp: Path, *args: str) -> Iterator[Up]:
    """``placectl up --workers ... ARGS`` on a free port, until ready; SIGTERM after (leftovers SIGKILLed by PID)."""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    run_dir, stderr = tmp / "run", tmp / "up.stderr"
    argv = [sys.executable, "-m", "placectl", "up", "--listen", endpoint, "--db", str(tmp / "jobs.sqlite3"), "--no-web"]
    argv += ["--run-dir", str(run_dir), *args]
    with open(tmp / "up.stdout", "wb") as so, open(stderr, "wb") as se:
        proc = subprocess.Popen(
            argv, stdout=so, stderr=se, env=service_env(FAST_JOBS), stdin=subprocess.DEVNULL, start_new_session=True
        )
    up = Up(proc, endpoint, run_dir, stderr)
    try:
        deadline = time.monotonic() + READY_TIMEOUT_S
        while "ready in" not in up.err():
            assert proc.poll() is None, f"placectl up exited with {proc.returncode}:\n{up.err()}"
            assert time.monotonic() < deadline, f"placectl up not ready within {READY_TIMEOUT_S} s:\n{up.err()}"
            time.sleep(0.05)
        up.state()
        yield up
    finally:
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGTERM)
            try:
                proc.wait(timeout=40)
            except subprocess.TimeoutExpired:
                os.kill(proc.pid, signal.SIGKILL)
                proc.wait()
        up.pids.update(int(a or b) for a, b in PID_IN_LINE.findall(up.err()))
        for pid in up.pids:  # never leave a service behind, even when the test failed
            if alive(pid):
                os.kill(pid, signal.SIGKILL)
        print(f"--- placectl up's stderr (exit {proc.returncode}):\n{up.err()}")


@pytest.fixture(scope="module")
def up(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Up]:
    with placectl_up(tmp_path_factory.mktemp("up_restarts"), "--workers", "2") as running:
        yield running


@pytest.fixture(scope="module")
def session(up: Up) -> Iterator[zenoh.Session]:
    from placectl.transport.config import connect_session

    s = connect_session([up.endpoint])
    try:
        yield s
    finally:
        s.close()


def patiently(ask: Callable[[], object]) -> object:
    """``ask()``, None while the router or the gateway is being restarted (their errors are PlaceErrors)."""
    try:
        return ask()
    except PlaceError:
        return None


def run_job(session: zenoh.Session, client: str, kill: Callable[[ProgressEvent], bool] | None = None) -> str:
    """Submit OPTIONS' job; ``kill(event)`` on each of its live events until it returns True; wait for the end."""
    done = threading.Event()

    def on_event(event: ProgressEvent) -> None:
        if kill is not None and not done.is_set() and kill(event):
            done.set()

    job_id = gw.submit_job(session, DEMO, client=client, filename="demo_partial.csv", options=OPTIONS).job_id
    subscriber = gw.subscribe_progress(session, job_id, on_event)
    try:
        wait_until(
            lambda: (
                (shown := patiently(lambda: gw.show_job(session, job_id, timeout_s=2.0)))
                and shown.job.state in FINISHED
            ),
            f"job {job_id} finished",
            JOB_TIMEOUT_S,
            every_s=0.1,
        )
    finally:
        subscriber.undeclare()
    assert kill is None or done.is_set(), "the job ended before the kill"
    return job_id


def result_of(session: zenoh.Session, job_id: str) -> dict:
    """What must not depend on faults: the outcome, best cost and parameters, the learned sequence, the history."""
    reply = gw.job_result(session, job_id)
    assert reply.state in (JobState.PLACED, JobState.NOT_PLACED), (reply.state, reply.error)
    doc = json.loads(reply.result)
    summary = {k: doc["summary"][k] for k in ("best_cost", "rollouts", "iterations", "placed", "first_placed_rollout")}
    return {"state": reply.state, "summary": summary, **{k: doc[k] for k in ("best_theta", "learned", "history")}}


@pytest.fixture(scope="module")
def undisturbed(up: Up, session: zenoh.Session) -> dict:
    t0 = time.monotonic()
    job_id = run_job(session, "t-calm")
    print(f"the undisturbed job took {time.monotonic() - t0:.1f} s")
    return result_of(session, job_id)


def kill_at(kind: str, pid: int) -> Callable[[ProgressEvent], bool]:
    """SIGKILL ``pid`` at the job's claim (the encoder) or its progress report of iteration 2 (the others)."""

    def maybe(event: ProgressEvent) -> bool:
        due = (
            event.kind == "claimed"
            if kind == "encoder"
            else (event.kind, event.data.get("iteration")) == ("progress", 2)
        )
        if due:
            os.kill(pid, signal.SIGKILL)
        return due

    return maybe


@pytest.mark.parametrize("name", ["worker-1", "encoder", "gateway", "learner", "router"])
def test_a_service_sigkilled_during_a_job_is_restarted_and_the_job_ends_as_an_undisturbed_one(
    up: Up, session: zenoh.Session, undisturbed: dict, name: str
) -> None:
    before = up.state()
    victim = before[name]
    assert victim["state"] == "running", before
    t0 = time.monotonic()
    job_id = run_job(session, f"t-kill-{name}", kill_at(victim["kind"], victim["pid"]))
    job_s = time.monotonic() - t0
    assert result_of(session, job_id) == undisturbed  # bit for bit: floats compared exactly

    back = wait_until(
        lambda: (s := up.state()[name])["state"] == "running" and s["pid"] != victim["pid"] and s,
        f"{name} running again",
        30,
        every_s=0.1,
    )
    assert back["restarts"] == victim["restarts"] + 1 and back["last_exit"] == "SIGKILL", back
    said = f"{name} (PID {victim['pid']}) exited (SIGKILL); restart {back['restarts']} in 0.5 s"
    assert said in up.err(), up.err()
    assert f"{name} restarted (restart {back['restarts']}, PID {back['pid']})" in up.err()
    ready = READY_LINE[victim["kind"]]
    # the restarted service writes its ready line on its own time (up's readiness is its token or port)
    log = wait_until(lambda: (text := Path(back["log"]).read_text()).count(ready) >= 2 and text, "its ready line", 10)
    assert log.count(f"placectl up: {said}") == 1 and log.count(ready) == 2, log  # both runs, one log
    assert log.index(ready) < log.index(said) < log.rindex(ready), log
    others = {n: (s["pid"], s["restarts"]) for n, s in up.state().items() if n != name}
    assert others == {n: (s["pid"], s["restarts"]) for n, s in before.items() if n != name}, "restarted no other"
    events = gw.job_events(session, job_id).events
    claims = [e for e in events if e.kind == "claimed"]
    assert len(claims) == (2 if name == "learner" else 1), [(e.kind, e.data) for e in events]
    if name == "encoder":  # the job above may have been encoded before the kill: a new job needs the new encoder
        assert result_of(session, run_job(session, "t-after-encoder")) == undisturbed
    ready = re.search(rf"{name} \(PID {back['pid']}\) is ready again, ([0-9.]+) s after its start", up.err())
    print(
        f"{name} SIGKILLed during job {job_id}: the job took {job_s:.1f} s; {name} back as PID {back['pid']}, "
        f"ready {ready[1] if ready else '?'} s after its restart"
    )


def test_a_service_that_keeps_dying_is_given_up_on_and_workers_and_status_say_so(tmp_path: Path) -> None:
    """Its first death is the token watchdog's: the worker SIGSTOPped, the router SIGKILLed and restarted,
    every other service reconnects, the stopped one cannot: 2 s later up SIGKILLs it, and restarts it."""
    flags = ["--restart-backoff-s", "1", "--restart-burst", "1", "--restart-window-s", "600", "--token-grace-s", "2"]
    with placectl_up(tmp_path, "--workers", "1", *flags) as up:

        def kill_twice(name: str) -> None:
            first = up.state()[name]
            os.kill(first["pid"], signal.SIGKILL)
            wait_until(lambda: up.state()[name]["state"] == "restarting", f"{name} restarting", 10, every_s=0.02)
            second = wait_until(
                lambda: (s := up.state()[name])["pid"] != first["pid"] and s["state"] in ("starting", "running") and s,
                f"{name} restarted",
                10,
                every_s=0.05,
            )
            os.kill(second["pid"], signal.SIGKILL)

        before = up.state()
        stopped = before["worker-1"]["pid"]
        os.kill(stopped, signal.SIGSTOP)
        os.kill(before["router"]["pid"], signal.SIGKILL)
        said = f"worker-1 (PID {stopped}) runs but its liveliness token has been gone for 2 s while the router is up"
        wait_until(lambda: said in up.err(), "the stopped worker killed by up", 30, every_s=0.05)
        after = wait_until(
            lambda: (s := up.state())["worker-1"]["pid"] != stopped and s["router"]["state"] == "running" and s,
            "worker-1 restarted",
            10,
            every_s=0.05,
        )
        assert (after["worker-1"]["restarts"], after["router"]["restarts"]) == (1, 1), after
        assert f"worker-1 (PID {stopped}) exited (SIGKILL); restart 1 in 1 s" in up.err()
        assert {n: after[n]["pid"] for n in ("gateway", "encoder", "learner")} == {
            n: before[n]["pid"] for n in ("gateway", "encoder", "learner")
        }, "the others reconnected by themselves"
        os.kill(after["worker-1"]["pid"], signal.SIGKILL)
        wait_until(lambda: up.state()["worker-1"]["state"] == "gave up", "worker-1 given up on", 10, every_s=0.05)
        assert "giving up on worker-1 (running without it" in up.err(), up.err()
        workers = up.cli("workers")
        assert workers.returncode == 0, workers.stderr
        down = [line for line in workers.stdout.splitlines() if line.startswith("placectl up:")]
        assert down == [
            f"placectl up: worker-1: down: gave up on it after 1 restart(s) (last exit: SIGKILL); "
            f"log {up.run_dir / 'worker-1.log'}"
        ], workers.stdout

        from placectl.transport.config import connect_session

        session = connect_session([up.endpoint])
        try:
            job_id = gw.submit_job(session, DEMO, client="t-stuck", filename="demo_partial.csv", options=OPTIONS).job_id
            status = up.cli("status", job_id, "--user", "t-stuck")  # the job is user t-stuck's
            assert status.returncode == 0 and down[0] in status.stdout.splitlines(), status.stdout
            as_json = up.cli("status", job_id, "--json", "--user", "t-stuck")
            assert as_json.returncode == 0 and json.loads(as_json.stdout)["job"]["job_id"] == job_id
            assert down[0] in as_json.stderr.splitlines(), as_json.stderr  # data on stdout, the note on stderr
        finally:
            session.close()

        kill_twice("gateway")
        assert up.proc.wait(timeout=40) == ExitCode.UNAVAILABLE, up.err()
        last = up.err().strip().splitlines()[-1]
        assert last.startswith("placectl: error: gave up on gateway: it exited (SIGKILL) again after 1 restart(s)"), (
            last
        )
        assert not (up.run_dir / "up.json").exists()
        assert not [pid for pid in up.pids if alive(pid)], "a service outlived up"
