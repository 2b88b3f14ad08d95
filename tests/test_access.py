"""Who may use the job system, with the production router (deploy/zenoh/: TLS, logins, access control).

The router, certificates, users file and client configs come from test_deploy_zenoh's helpers, with two
people, ``alice`` and ``bob``, added by deploy/zenoh/users.py; a real place-gateway runs as user
``gateway``. test_deploy_zenoh shows each user's allowed and denied key expressions against stand-in
queryables; here the issue's cases against the real gateway and the CLI: a client without credentials
cannot connect at all; the worker identity can neither cancel a job (its query gets no reply, the job
stays as it was, as the operator sees it) nor submit one; bob can neither see (list, status), watch,
cancel nor fetch (events, result, export) alice's job, on his own key (answered not_found, as a job that
does not exist) or on hers (the router drops his queries and subscriptions), and nothing changes for
alice; the operator sees and cancels it.
"""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import test_deploy_zenoh
import zenoh
from test_deploy_zenoh import DEMO, GATEWAY_READY, Deployment, running_deployment
from zenoh_helpers import running, service_env, wait_until

from placectl.clients import gateway as gw
from placectl.errors import ExitCode, NotFoundError, RefusedError, UnavailableError
from placectl.schemas.jobs import CancelRequest, JobState, ShowRequest, SubmitRequest
from placectl.schemas.keys import gateway_user_key
from placectl.schemas.wire import encode_message
from placectl.transport.config import connect_session

DENIED_WAIT_S = 1.0
PEOPLE = ("alice", "bob")

# test_deploy_zenoh's module fixture, used here by name (pytest finds fixtures in the module's namespace).
tls = test_deploy_zenoh.tls


@pytest.fixture(scope="module")
def deployment(tmp_path_factory: pytest.TempPathFactory, tls: Path) -> Iterator[Deployment]:
    """The production router with the people of PEOPLE added (deploy/zenoh/users.py)."""
    with running_deployment(tmp_path_factory.mktemp("access-deploy"), tls, PEOPLE) as dep:
        yield dep


def cli(
    deployment: Deployment, config: Path, password_file: Path | None, *args: str, user: str | None = None
) -> subprocess.CompletedProcess:
    """``placectl ARGS --config CONFIG`` with the password file in PLACE_ZENOH_PASSWORD_FILE (the CLI's only way)
    and, with ``user``, that login in PLACE_ZENOH_USER."""
    env = {} if password_file is None else {"PLACE_ZENOH_PASSWORD_FILE": str(password_file)}
    if user is not None:
        env["PLACE_ZENOH_USER"] = user
    return subprocess.run(
        [sys.executable, "-m", "placectl", *args, "--config", str(config)],
        env=service_env(env),
        capture_output=True,
        text=True,
        timeout=60,
    )


def one_error_line(proc: subprocess.CompletedProcess) -> str:
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert "Traceback" not in proc.stderr and len(lines) == 1 and lines[0].startswith("placectl: error: "), proc.stderr
    return lines[0]


@pytest.fixture(scope="module")
def gateway(deployment: Deployment, tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    args = [
        "-m",
        "placectl.gateway.service",
        "--config",
        str(deployment.config("client-gateway")),
        "--zenoh-password-file",
        str(deployment.password_file("gateway")),
        "--db",
        str(tmp_path_factory.mktemp("access") / "jobs.sqlite3"),
    ]
    with running(args, GATEWAY_READY):
        yield


@pytest.fixture(scope="module")
def operator(deployment: Deployment, gateway: None) -> Iterator[zenoh.Session]:
    session = deployment.client("operator")
    try:
        assert any(gw.gateways_alive(session, timeout_s=1.0) for _ in range(20)), "the operator never saw the gateway"
        yield session
    finally:
        session.close()


@pytest.mark.zenoh
def test_a_client_without_credentials_cannot_even_connect(
    deployment: Deployment, gateway: None, tmp_path: Path
) -> None:
    """The operator's file (TLS, the CA) without its user: the router refuses the session; the CLI says so in
    one line, exit 4."""
    lines = deployment.config("client-operator").read_text().splitlines(keepends=True)
    start = lines.index("    auth: {\n")
    end = lines.index("    },\n", start)
    anonymous = tmp_path / "anonymous.json5"
    anonymous.write_text("".join(lines[:start] + lines[end + 1 :]))
    assert "usrpwd" not in anonymous.read_text() and zenoh.Config.from_file(str(anonymous)) is not None
    proc = cli(deployment, anonymous, None, "submit", str(DEMO))
    assert proc.returncode == ExitCode.UNAVAILABLE, proc.stderr
    line = one_error_line(proc)
    assert "Zenoh router" in line and f"127.0.0.1:{deployment.port}" in line and "login" in line, line
    with pytest.raises(UnavailableError):
        connect_session(config_path=anonymous, connect_timeout_s=1.0)


@pytest.mark.zenoh
def test_the_worker_identity_can_neither_cancel_nor_submit(deployment: Deployment, operator: zenoh.Session) -> None:
    job_id = gw.submit_job(operator, DEMO.read_bytes(), client="operator", filename="demo_partial.csv").job_id
    before = (gw.show_job(operator, job_id), gw.job_events(operator, job_id).events)
    worker_config, worker_password = deployment.config("client-worker"), deployment.password_file("worker")
    # The CLI as the worker: one line, and not a crash or a silent success.
    for args in (("cancel", job_id), ("submit", str(DEMO))):
        proc = cli(deployment, worker_config, worker_password, *args)
        assert proc.returncode == ExitCode.UNAVAILABLE, (args, proc.stderr)
        line = one_error_line(proc)
        assert "user 'worker'" in line and "access control" in line, line
    # Underneath: the worker's queries reach no gateway queryable, so nothing answers them.
    intruder = deployment.client("worker")
    try:
        for op, request in (
            ("cancel", CancelRequest(job_id=job_id)),
            ("submit", SubmitRequest(demo=DEMO.read_bytes(), client="intruder")),
        ):
            for user in ("operator", "worker"):
                key = gateway_user_key(user, op)
                replies = intruder.get(key, payload=encode_message(request), timeout=DENIED_WAIT_S)
                assert [r for r in replies if r.ok is not None] == [], f"the gateway answered the worker's {key}"
        with pytest.raises(UnavailableError, match="no gateway answered on place/gateway/operator/cancel"):
            gw.cancel_job(intruder, job_id, timeout_s=DENIED_WAIT_S)
        with pytest.raises(UnavailableError, match="no gateway answered on place/gateway/intruder/submit"):
            gw.submit_job(intruder, DEMO.read_bytes(), client="intruder", timeout_s=DENIED_WAIT_S)
    finally:
        intruder.close()
    # The operator sees the job exactly as it was, and nothing submitted by the worker.
    assert (gw.show_job(operator, job_id), gw.job_events(operator, job_id).events) == before
    assert before[0].job.state is JobState.QUEUED
    assert gw.list_jobs(operator, client="intruder") == []
    assert gw.cancel_job(operator, job_id).cancelled  # the operator may


@pytest.fixture(scope="module")
def people(deployment: Deployment, operator: zenoh.Session) -> Iterator[dict[str, zenoh.Session]]:
    """A session of each person, logged in as itself (the gateway is up: ``operator`` waited for it)."""
    sessions = {name: deployment.user_client(name) for name in PEOPLE}
    try:
        for name, session in sessions.items():
            wait_until(lambda s=session: gw.gateways_alive(s, timeout_s=1.0), f"{name} seeing the gateway")
        yield sessions
    finally:
        for session in sessions.values():
            session.close()


class Seen:
    """The progress events a subscription received (on zenoh's thread)."""

    def __init__(self) -> None:
        self.kinds: list[str] = []
        self._lock = threading.Lock()

    def __call__(self, event) -> None:
        with self._lock:
            self.kinds.append(event.kind)

    def now(self) -> list[str]:
        with self._lock:
            return list(self.kinds)


@pytest.mark.zenoh
def test_another_user_can_neither_see_watch_cancel_nor_fetch_a_users_job(
    operator: zenoh.Session, people: dict[str, zenoh.Session]
) -> None:
    alice, bob = people["alice"], people["bob"]
    job_id = gw.submit_job(alice, DEMO.read_bytes(), client="alice", filename="alice.csv").job_id
    before = (gw.show_job(alice, job_id, user="alice"), gw.job_events(alice, job_id, user="alice").events)
    assert before[0].job.client == "alice" and before[0].job.state is JobState.QUEUED
    alice_seen, bob_seen, bob_any, bob_all = Seen(), Seen(), Seen(), []
    subscribers = [
        gw.subscribe_progress(alice, job_id, alice_seen, owner="alice"),
        gw.subscribe_progress(bob, job_id, bob_seen, owner="alice"),  # her key: the router refuses it
        gw.subscribe_progress(bob, job_id, bob_any),  # any owner: refused too (not within bob's own keys)
        bob.declare_subscriber("place/job/**", bob_all.append),
    ]
    try:
        # Bob on his own key: the gateway answers as for a job that does not exist.
        missing = "job-000000000000"
        with pytest.raises(NotFoundError) as nothing:
            gw.show_job(bob, missing, user="bob")
        for call in (gw.show_job, gw.job_events, gw.job_result, gw.cancel_job):
            with pytest.raises(NotFoundError) as info:
                call(bob, job_id, user="bob")
            assert str(info.value) == str(nothing.value).replace(missing, job_id), call.__name__
        assert job_id not in {j.job_id for j in gw.list_jobs(bob, user="bob")}
        assert gw.list_jobs(bob, user="bob", client="alice") == []
        # ... and a payload naming alice is refused, not stored under her name.
        with pytest.raises(RefusedError, match="says client 'alice' but was sent as user 'bob'"):
            gw.call(bob, "submit", SubmitRequest(demo=DEMO.read_bytes(), client="alice"), user="bob")
        # Bob on her key, or the operator's: the router drops his queries, no gateway ever sees them.
        for user in ("alice", "operator"):
            for call in (gw.show_job, gw.job_events, gw.job_result, gw.cancel_job):
                with pytest.raises(UnavailableError, match=f"no gateway answered on place/gateway/{user}/"):
                    call(bob, job_id, timeout_s=DENIED_WAIT_S, user=user)
            with pytest.raises(UnavailableError):
                gw.list_jobs(bob, user=user, timeout_s=DENIED_WAIT_S)
        replies = bob.get("place/gateway/*/show", payload=encode_message(ShowRequest(job_id=job_id)), timeout=1.0)
        assert [r for r in replies if r.ok is not None] == [], "a wildcard user reaches nothing either"
        # Nothing changed for alice.
        assert (gw.show_job(alice, job_id, user="alice"), gw.job_events(alice, job_id, user="alice").events) == before
        assert job_id in {j.job_id for j in gw.list_jobs(alice, user="alice")}
        # The operator sees it and cancels it; alice's watch gets the event, bob's none.
        assert {j.job_id: j.client for j in gw.list_jobs(operator)}[job_id] == "alice"
        assert gw.show_job(operator, job_id).job.client == "alice"
        assert gw.cancel_job(operator, job_id).cancelled
        wait_until(lambda: "cancelled" in alice_seen.now(), "alice's subscription receiving the cancellation")
        time.sleep(DENIED_WAIT_S)
        assert (bob_seen.now(), bob_any.now(), bob_all) == ([], [], []), "bob received some of alice's events"
        assert gw.show_job(alice, job_id, user="alice").job.state is JobState.CANCELLED
    finally:
        for subscriber in subscribers:
            subscriber.undeclare()


@pytest.mark.zenoh
def test_the_cli_of_another_user_says_not_found_and_the_operators_cli_sees_all(
    deployment: Deployment, people: dict[str, zenoh.Session]
) -> None:
    """Each person runs the CLI with the operator's client file and its own login (PLACE_ZENOH_USER)."""
    config = deployment.config("client-operator")

    def as_person(name: str, *args: str) -> subprocess.CompletedProcess:
        return cli(deployment, config, deployment.password_file(name), *args, user=name)

    submitted = as_person("alice", "submit", str(DEMO), "--json")
    assert submitted.returncode == 0, submitted.stderr
    job_id = json.loads(submitted.stdout)["job_id"]
    before = gw.show_job(people["alice"], job_id, user="alice")
    for args in (
        ("status", job_id),
        ("watch", job_id, "--timeout", "5"),
        ("cancel", job_id),
        ("result", job_id),
        ("export", job_id, "--format", "json"),
    ):
        proc = as_person("bob", *args)
        assert proc.returncode == ExitCode.NOT_FOUND, (args, proc.stderr)
        assert f"no job {job_id!r}" in one_error_line(proc), proc.stderr
    listed = as_person("bob", "list", "--json")
    assert listed.returncode == 0 and job_id not in listed.stdout, listed
    posing = as_person("bob", "status", job_id, "--user", "alice")
    assert posing.returncode == ExitCode.BAD_INPUT and "is not your Zenoh login 'bob'" in one_error_line(posing)
    assert gw.show_job(people["alice"], job_id, user="alice") == before, "nothing changed for alice"
    mine = as_person("alice", "status", job_id, "--json")
    assert mine.returncode == 0 and json.loads(mine.stdout)["job"]["client"] == "alice", mine.stderr
    everyone = cli(deployment, config, deployment.password_file("operator"), "list", "--json")
    assert everyone.returncode == 0 and job_id in {j["job_id"] for j in json.loads(everyone.stdout)}
    cancelled = cli(deployment, config, deployment.password_file("operator"), "cancel", job_id, "--json")
    assert cancelled.returncode == 0 and json.loads(cancelled.stdout)["cancelled"] is True, cancelled.stderr
    assert as_person("alice", "watch", job_id).returncode == ExitCode.JOB_CANCELLED
