"""Who may use the job system, with the production router (deploy/zenoh/: TLS, logins, access control).

The router, certificates, users file and client configs come from test_deploy_zenoh's helpers; a real
place-gateway runs as user ``gateway``. test_deploy_zenoh shows each user's allowed and denied key
expressions against stand-in queryables; here the issue's cases against the real gateway and the CLI:
a client without credentials cannot connect at all, and the worker identity can neither cancel a job
(its query gets no reply, the job stays as it was, as the operator sees it) nor submit one.
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
import test_deploy_zenoh
import zenoh
from test_deploy_zenoh import DEMO, GATEWAY_READY, Deployment
from zenoh_helpers import running, service_env

from placectl.clients import gateway as gw
from placectl.errors import ExitCode, UnavailableError
from placectl.schemas.jobs import CancelRequest, JobState, SubmitRequest
from placectl.schemas.keys import gateway_key
from placectl.schemas.wire import encode_message
from placectl.transport.config import connect_session

DENIED_WAIT_S = 1.0

# test_deploy_zenoh's module fixtures, used here by name (pytest finds fixtures in the module's namespace).
deployment = test_deploy_zenoh.deployment
tls = test_deploy_zenoh.tls


def cli(deployment: Deployment, config: Path, password_file: Path | None, *args: str) -> subprocess.CompletedProcess:
    """``placectl ARGS --config CONFIG`` with the password file in PLACE_ZENOH_PASSWORD_FILE (the CLI's only way)."""
    env = {} if password_file is None else {"PLACE_ZENOH_PASSWORD_FILE": str(password_file)}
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
    job_id = gw.submit_job(operator, DEMO.read_bytes(), client="ops", filename="demo_partial.csv").job_id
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
            replies = intruder.get(gateway_key(op), payload=encode_message(request), timeout=DENIED_WAIT_S)
            assert [r for r in replies if r.ok is not None] == [], f"the gateway answered the worker's {op}"
        with pytest.raises(UnavailableError, match="no gateway answered on place/gateway/cancel"):
            gw.cancel_job(intruder, job_id, timeout_s=DENIED_WAIT_S)
        with pytest.raises(UnavailableError, match="no gateway answered on place/gateway/submit"):
            gw.submit_job(intruder, DEMO.read_bytes(), client="intruder", timeout_s=DENIED_WAIT_S)
    finally:
        intruder.close()
    # The operator sees the job exactly as it was, and nothing submitted by the worker.
    assert (gw.show_job(operator, job_id), gw.job_events(operator, job_id).events) == before
    assert before[0].job.state is JobState.QUEUED
    assert gw.list_jobs(operator, client="intruder") == []
    assert gw.cancel_job(operator, job_id).cancelled  # the operator may
