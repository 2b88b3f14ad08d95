"""``placectl submit | list | status | watch | cancel | result | workers`` against real processes.

A router, a place-gateway (temp database) and a place-encoder run as processes for the module. Without a
learner jobs stay queued: submission, re-attaching by key, listing, cancelling, refusals and unreachable
services are checked that way. A stand-in learner in this process (the gateway's claim / progress /
finish protocol, no simulation) drives jobs to each outcome so that ``watch`` is checked on replayed and
live events and on its exit codes. The real place-learner (with a sim worker) is used only when
``placectl.learner.service`` can be imported; otherwise that test is skipped and says why.
"""

from __future__ import annotations

import importlib.util
import json
import re
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh
from zenoh_helpers import encoder_args, free_tcp_port, running, running_router, service_env, start_service, stop_process

from placectl.clients import gateway as gw
from placectl.errors import ExitCode
from placectl.schemas.jobs import JobState
from placectl.transport.config import connect_session

pytestmark = pytest.mark.zenoh

EXAMPLES = Path(__file__).resolve().parents[1] / "placectl" / "examples"
GATEWAY_READY = "place-gateway serving"
WORKER_READY = "place-sim-worker serving"
CLIENT = "t-cli"
JOB_ID = re.compile(r"^job-[0-9a-f]+$")
LEARNER_MISSING = "placectl.learner.service is not importable yet (the learner service is being written); skipped"


class Stack:
    def __init__(self, endpoint: str, config: Path, tmp: Path) -> None:
        self.endpoint, self.config, self.tmp = endpoint, config, tmp

    def flags(self) -> list[str]:
        return ["--connect", self.endpoint, "--config", str(self.config)]

    def env(self) -> dict[str, str]:
        return service_env({"PLACE_CLIENT_ID": CLIENT, "MPLBACKEND": "Agg"})

    def cli(self, *args: str, connect: bool = True, timeout: float = 60) -> subprocess.CompletedProcess:
        argv = [sys.executable, "-m", "placectl", *args, *(self.flags() if connect else [])]
        return subprocess.run(argv, capture_output=True, text=True, timeout=timeout, env=self.env())

    def popen(self, *args: str, out: Path) -> subprocess.Popen:
        """The CLI in the background, stdout to ``out``.stdout and stderr to ``out``.stderr."""
        argv = [sys.executable, "-m", "placectl", *args, *self.flags()]
        with open(f"{out}.stdout", "wb") as so, open(f"{out}.stderr", "wb") as se:
            return subprocess.Popen(argv, stdout=so, stderr=se, env=self.env(), stdin=subprocess.DEVNULL)


@pytest.fixture(scope="module")
def stack(zenoh_config_file: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Stack]:
    tmp = tmp_path_factory.mktemp("cli-jobs")
    with running_router(zenoh_config_file) as endpoint:
        gateway = [
            "-m",
            "placectl.gateway.service",
            "--connect",
            endpoint,
            "--config",
            str(zenoh_config_file),
            "--db",
            str(tmp / "jobs.sqlite3"),
        ]
        with (
            running(gateway, GATEWAY_READY),
            running(encoder_args(endpoint, zenoh_config_file), "place-encoder serving"),
        ):
            s = Stack(endpoint, zenoh_config_file, tmp)
            session = connect_session([endpoint], config_path=zenoh_config_file)
            try:
                deadline = time.monotonic() + 10
                while not gw.gateways_alive(session, timeout_s=1.0):
                    assert time.monotonic() < deadline, "the gateway's token never became visible"
                    time.sleep(0.02)
            finally:
                session.close()
            yield s


@pytest.fixture(scope="module")
def session(stack: Stack) -> Iterator[zenoh.Session]:
    s = connect_session([stack.endpoint], config_path=stack.config)
    try:
        yield s
    finally:
        s.close()


def one_line(text: str) -> str:
    lines = [line for line in text.splitlines() if line.strip()]
    assert len(lines) == 1, f"expected one line, got {lines!r}"
    assert "Traceback" not in text
    return lines[0]


def cancel_queued(session: zenoh.Session) -> None:
    """Leave no queued job behind for a learner to pick first."""
    for job in gw.list_jobs(session, state=JobState.QUEUED, limit=1000):
        gw.cancel_job(session, job.job_id)


# ---------------------------------------------------------------- without a learner


def test_submit_prints_the_job_id(stack: Stack) -> None:
    t0 = time.monotonic()
    proc = stack.cli("submit", str(EXAMPLES / "demo_clean.csv"), "--iterations", "3")
    assert proc.returncode == 0, proc.stderr
    assert JOB_ID.match(proc.stdout.strip()) and proc.stdout.count("\n") == 1, proc.stdout
    print(f"submit round trip (CLI process) {time.monotonic() - t0:.2f} s")


def test_a_resubmission_with_the_same_key_re_attaches(stack: Stack) -> None:
    demo = str(EXAMPLES / "demo_clean.csv")
    first = stack.cli("submit", demo, "--key", "same-key", "--seed", "7", "--json")
    again = stack.cli("submit", demo, "--key", "same-key", "--seed", "7", "--json")
    assert first.returncode == 0 and again.returncode == 0, first.stderr + again.stderr
    a, b = json.loads(first.stdout), json.loads(again.stdout)
    assert a["created"] is True and b["created"] is False and a["job_id"] == b["job_id"] and b["state"] == "queued"
    assert "re-attached" in again.stderr
    other = stack.cli("submit", demo, "--key", "same-key", "--seed", "8")  # same key, other options: refused
    assert other.returncode == ExitCode.REFUSED and "same-key" in one_line(other.stderr)


def test_on_the_open_router_each_user_sees_its_own_jobs_and_the_operator_all(
    stack: Stack, session: zenoh.Session
) -> None:
    """No logins (the local default): the CLI asks as PLACE_CLIENT_ID (t-cli here) or ``--user``; the gateway
    answers each user about its own jobs only, ``--user operator`` about all. Nothing stops anyone from
    naming any user here: that is what the production router's access control adds (test_access.py)."""
    job_id = stack.cli("submit", str(EXAMPLES / "demo_clean.csv"), "--iterations", "3").stdout.strip()
    assert JOB_ID.match(job_id) and gw.show_job(session, job_id).job.client == CLIENT
    listed = stack.cli("list", "--json", "--user", "t-other")
    assert listed.returncode == 0 and job_id not in listed.stdout, listed.stdout
    for command in ("status", "cancel"):  # watch, result, export alike: tests/test_access.py
        other = stack.cli(command, job_id, "--user", "t-other")
        assert other.returncode == ExitCode.NOT_FOUND, (command, other.stderr)
        assert f"no job {job_id!r}" in one_line(other.stderr), other.stderr
    assert gw.show_job(session, job_id).job.state is JobState.QUEUED, "nothing changed for its owner"
    everyone = json.loads(stack.cli("list", "--json", "--user", "operator").stdout)
    assert job_id in {j["job_id"] for j in everyone}
    cancelled = stack.cli("cancel", job_id, "--user", "operator", "--json")
    assert cancelled.returncode == 0 and json.loads(cancelled.stdout)["cancelled"] is True, cancelled.stderr
    assert gw.show_job(session, job_id).job.state is JobState.CANCELLED


def test_list_and_status_in_json(stack: Stack, session: zenoh.Session) -> None:
    job_id = gw.submit_job(
        session, (EXAMPLES / "demo_clean.csv").read_bytes(), client=CLIENT, filename="demo_clean.csv"
    ).job_id
    listed = stack.cli("list", "--json")
    assert listed.returncode == 0, listed.stderr
    jobs = {j["job_id"]: j for j in json.loads(listed.stdout)}
    assert jobs[job_id]["state"] == "queued" and jobs[job_id]["client"] == CLIENT
    shown = stack.cli("status", job_id, "--json")
    assert shown.returncode == 0, shown.stderr
    status = json.loads(shown.stdout)
    assert status["job"]["job_id"] == job_id and status["job"]["state"] == "queued"
    assert status["options"]["optimizer"] == "cma" and status["next_seq"] == 1
    human = stack.cli("status", job_id)
    assert human.returncode == 0 and job_id in human.stdout and "queued" in human.stdout


def test_cancel_a_queued_job_then_watch_exits_12(stack: Stack, session: zenoh.Session) -> None:
    job_id = gw.submit_job(
        session, (EXAMPLES / "demo_clean.csv").read_bytes(), client=CLIENT, filename="demo_clean.csv"
    ).job_id
    cancelled = stack.cli("cancel", job_id, "--json")
    assert cancelled.returncode == 0, cancelled.stderr
    reply = json.loads(cancelled.stdout)
    assert (reply["job_id"], reply["cancelled"], reply["state"]) == (job_id, True, "cancelled")
    assert gw.show_job(session, job_id).job.state is JobState.CANCELLED
    watched = stack.cli("watch", job_id, "--json")
    assert watched.returncode == ExitCode.JOB_CANCELLED, watched.stderr
    out = json.loads(watched.stdout)
    assert out["state"] == "cancelled" and out["placed"] is False
    assert "0 submitted" in watched.stderr and "1 cancelled" in watched.stderr  # replayed from event 0
    no_result = stack.cli("result", job_id, "--json")
    assert no_result.returncode == 0 and json.loads(no_result.stdout)["result"] is None


def test_a_malformed_demonstration_is_refused_with_the_readers_line(stack: Stack, tmp_path: Path) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n3,4\n")
    proc = stack.cli("submit", str(bad))
    assert proc.returncode == ExitCode.BAD_INPUT
    assert f"{bad}:" in one_line(proc.stderr) and "orientation" in proc.stderr and proc.stdout == ""
    missing = stack.cli("submit", str(tmp_path / "missing.csv"))
    assert missing.returncode == ExitCode.BAD_INPUT and "no such file" in one_line(missing.stderr)


BAD_OPTIONS = [
    (("--optimizer", "magic"), "--optimizer must be one of"),
    (("--jig-offset", "nan,0,0"), "finite"),
    (("--split", "3,2"), "strictly increasing"),
    (("--key", "a b"), "invalid job key"),
]


def run_all(stack: Stack, commands: list[list[str]]) -> list[tuple[int, str, str]]:
    """Run CLI commands side by side (each is a ~1 s Python start): [(exit code, stdout, stderr)]."""
    procs = [
        subprocess.Popen(
            [sys.executable, "-m", "placectl", *c],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=stack.env(),
            stdin=subprocess.DEVNULL,
        )
        for c in commands
    ]
    results = []
    for p in procs:
        out, err = p.communicate(timeout=60)
        results.append((p.returncode, out, err))
    return results


def test_bad_options_are_refused_before_anything_is_sent(stack: Stack) -> None:
    nowhere = ["--connect", "tcp/127.0.0.1:1"]  # had it tried to send, this would be exit 4
    demo = str(EXAMPLES / "demo_clean.csv")
    results = run_all(stack, [["submit", demo, *args, *nowhere] for args, _ in BAD_OPTIONS])
    for (args, message), (code, out, err) in zip(BAD_OPTIONS, results):
        assert code == ExitCode.BAD_INPUT and message in one_line(err) and out == "", (args, code, err)


def test_no_router_or_no_gateway_is_one_line_and_exit_4(stack: Stack, zenoh_config_file: Path) -> None:
    nowhere = ["--connect", f"tcp/127.0.0.1:{free_tcp_port()}", "--config", str(zenoh_config_file)]
    t0 = time.monotonic()
    proc = stack.cli("list", *nowhere, connect=False)
    took = time.monotonic() - t0
    assert proc.returncode == ExitCode.UNAVAILABLE and "cannot reach the Zenoh router" in one_line(proc.stderr)
    assert took < 8, f"took {took:.1f} s"
    commands = [["submit", str(EXAMPLES / "demo_clean.csv")], ["watch", "job-1"], ["workers"]]
    for c, (code, out, err) in zip(commands, run_all(stack, [[*c, *nowhere] for c in commands])):
        assert code == ExitCode.UNAVAILABLE and "cannot reach the Zenoh router" in one_line(err) and out == "", (c, err)
    with running_router(zenoh_config_file) as bare:  # a router, but no gateway on it
        proc = stack.cli("status", "job-1", "--connect", bare, "--config", str(zenoh_config_file), connect=False)
    assert proc.returncode == ExitCode.UNAVAILABLE and "no gateway is running" in one_line(proc.stderr)


# ---------------------------------------------------------------- a stand-in learner drives the outcomes


def wait_for_text(path: str, text: str, proc: subprocess.Popen, timeout_s: float = 20) -> None:
    deadline = time.monotonic() + timeout_s
    while text not in Path(path).read_text():
        assert proc.poll() is None, f"exited {proc.returncode} before {text!r}: {Path(path).read_text()}"
        assert time.monotonic() < deadline, f"no {text!r} within {timeout_s} s: {Path(path).read_text()}"
        time.sleep(0.02)


def dmp_result() -> dict:
    from placectl.dmp.pipeline import encode_demo
    from placectl.schemas.encode import EncodeOptions

    seq = json.loads(
        encode_demo((EXAMPLES / "demo_clean.csv").read_bytes(), EncodeOptions()).sequence.model_dump_json()
    )
    history = [{"iteration": i, "best_cost": 5.0 - i, "current_cost": 6.0 - i, "rollouts": 2 * i + 2} for i in range(3)]
    return {"learned": seq, "initial": seq, "history": history, "format": "a result format this CLI does not know"}


@pytest.mark.parametrize(
    "final, code", [("placed", 0), ("not_placed", ExitCode.NOT_PLACED), ("failed", ExitCode.JOB_FAILED)]
)
def test_watch_replays_then_follows_and_exits_with_the_outcome(
    stack: Stack, session: zenoh.Session, tmp_path: Path, final: str, code: int
) -> None:
    result = json.dumps(dmp_result()).encode() if final == "placed" else b""
    cancel_queued(session)
    job_id = gw.submit_job(
        session, (EXAMPLES / "demo_clean.csv").read_bytes(), client=CLIENT, filename="demo_clean.csv"
    ).job_id
    claimed = gw.claim_job(session, "stand-in")
    assert claimed is not None and claimed.job_id == job_id
    for i in range(2):  # before the watcher starts: it must replay these
        gw.report_progress(
            session, job_id, "stand-in", {"iteration": i, "rollouts": 2 * i + 2, "best_cost": 5.0 - i, "placed": False}
        )
    watcher = stack.popen("watch", job_id, "--json", out=tmp_path / "watch")
    try:
        wait_for_text(f"{tmp_path}/watch.stderr", "iteration 1", watcher)
        gw.report_progress(
            session, job_id, "stand-in", {"iteration": 2, "rollouts": 6, "best_cost": 3.0, "placed": final == "placed"}
        )
        summary = {"placed": final == "placed", "best_cost": 3.0, "iterations": 2, "rollouts": 6}
        gw.finish_job(
            session,
            job_id,
            "stand-in",
            final,
            result=result,
            summary=summary,
            error="the simulation diverged" if final == "failed" else None,
        )
        assert watcher.wait(timeout=30) == code
    finally:
        if watcher.poll() is None:
            watcher.kill()
    err = Path(f"{tmp_path}/watch.stderr").read_text()
    out = json.loads(Path(f"{tmp_path}/watch.stdout").read_text())
    assert out["job_id"] == job_id and out["state"] == final and out["placed"] is (final == "placed")
    assert out["best_cost"] == 3.0 and out["iterations"] == 2 and out["rollouts"] == 6
    for i in range(3):  # every progress event shown once, in order (replayed 0-1, live 2)
        assert len(re.findall(rf"iteration {i}\b", err)) == 1, err
    assert (
        err.index("iteration 0") < err.index("iteration 1") < err.index("iteration 2") < err.index(f"finished: {final}")
    )
    if final == "placed":
        got = stack.cli("result", job_id, "--out", str(tmp_path / "out"), "--json")
        assert got.returncode == 0, got.stderr
        files = set(json.loads(got.stdout)["files"])
        assert {
            "result.json",
            "summary.json",
            "learned.json",
            "initial.json",
            "history.json",
            "cost.png",
            "trajectory.json",
            "trajectories.png",
        } <= files, files
        assert json.loads((tmp_path / "out" / "result.json").read_text())["format"].startswith("a result format")
    if final == "failed":
        assert out["error"] == "the simulation diverged"


# ---------------------------------------------------------------- the real learner


def test_submit_wait_places_the_partial_demonstration_with_a_learner(stack: Stack, session: zenoh.Session) -> None:
    if importlib.util.find_spec("placectl.learner.service") is None:
        pytest.skip(LEARNER_MISSING)
    cancel_queued(session)
    env = {"PLACE_ZENOH_CONNECT": stack.endpoint, "PLACE_ZENOH_CONFIG": str(stack.config)}
    worker = ["-m", "placectl.sim_worker.service", "--connect", stack.endpoint, "--config", str(stack.config)]
    with running(worker, WORKER_READY):
        learner = start_service(["-m", "placectl.learner.service"], env)
        try:
            t0 = time.monotonic()
            proc = stack.cli("submit", str(EXAMPLES / "demo_partial.csv"), "--wait", "--json", "--timeout", "45")
            print(f"submit --wait with a learner: {time.monotonic() - t0:.1f} s")
        finally:
            code = stop_process(learner)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["state"] == "placed" and out["placed"] is True and out["rollouts"] >= 1, out
    assert {"job_id", "best_cost", "iterations", "rollouts"} <= out.keys()
    assert code == 0, f"place-learner exited with {code} on SIGTERM"
