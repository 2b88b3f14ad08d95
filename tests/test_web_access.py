"""Each place-web visitor sees the jobs they may see in the CLI, behind the production router (deploy/zenoh/).

The router, certificates and client files come from test_deploy_zenoh's helpers with three people added
by deploy/zenoh/users.py: ``alice`` and ``bob`` with ``--web`` (place-web, logged in as ``web``, may use
their keys), ``carol`` without. A real place-gateway (user ``gateway``) and a real place-web (user ``web``,
client-web.json5) run; place-web's token file names one token per person (visitors.py). No learner runs,
so jobs stay queued and nothing changes them but the people. Alice's dashboard lists exactly what her CLI
lists, and she submits, watches live and cancels; bob's gets not_found (404) for her job on every route,
the same answer as for a job that does not exist, and nothing changes for her; carol's requests never reach
the gateway (the router drops place-web's queries on her keys): 503, one line.
"""

from __future__ import annotations

import json
import secrets
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
import test_deploy_zenoh
import zenoh
from test_deploy_zenoh import DEMO, GATEWAY_READY, WEB_READY, Deployment, running_deployment
from web_helpers import EventKinds
from zenoh_helpers import free_tcp_port, running

from placectl.clients import gateway as gw
from placectl.schemas.jobs import JobState

pytestmark = pytest.mark.zenoh

PEOPLE = ("alice", "bob", "carol")
WEB_PEOPLE = ("alice", "bob")
tls = test_deploy_zenoh.tls  # test_deploy_zenoh's module fixture, used here by name


@pytest.fixture(scope="module")
def deployment(tmp_path_factory: pytest.TempPathFactory, tls: Path) -> Iterator[Deployment]:
    with running_deployment(tmp_path_factory.mktemp("web-access"), tls, PEOPLE, WEB_PEOPLE) as dep:
        yield dep


@pytest.fixture(scope="module")
def tokens() -> dict[str, str]:
    return {name: secrets.token_hex(16) for name in PEOPLE}


@pytest.fixture(scope="module")
def web(deployment: Deployment, tokens: dict[str, str], tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """The gateway and place-web as their production logins; place-web's base URL."""
    tmp = tmp_path_factory.mktemp("web-access-run")
    token_file = tmp / "tokens"
    token_file.write_text("# place-web's visitors: USER TOKEN\n" + "".join(f"{u} {t}\n" for u, t in tokens.items()))
    gateway = ["-m", "placectl.gateway.service", "--config", str(deployment.config("client-gateway"))]
    gateway += ["--zenoh-password-file", str(deployment.password_file("gateway")), "--db", str(tmp / "jobs.sqlite3")]
    port = free_tcp_port()
    env = {
        "PLACE_ZENOH_USER": "web",
        "PLACE_ZENOH_PASSWORD_FILE": str(deployment.password_file("web")),
        "PLACE_WEB_LISTEN": f"127.0.0.1:{port}",
        "PLACE_WEB_TOKEN_FILE": str(token_file),
        "PLACE_WEB_GATEWAY_TIMEOUT_S": "2",
        "PLACE_WEB_SSE_POLL_S": "60",  # only the live subscription can bring events in time
    }
    with (
        running(gateway, GATEWAY_READY),
        running(["-m", "placectl.web.service", "--config", str(deployment.config("client-web"))], WEB_READY, env),
    ):
        yield f"http://127.0.0.1:{port}"


@pytest.fixture(scope="module")
def alice_cli(deployment: Deployment, web: str) -> Iterator[zenoh.Session]:
    """Alice's own Zenoh session, as her CLI has it (her login)."""
    session = deployment.user_client("alice")
    try:
        yield session
    finally:
        session.close()


def client(base: str, token: str) -> httpx.Client:
    return httpx.Client(base_url=base, headers={"Authorization": f"Bearer {token}"}, timeout=30)


def submit(http: httpx.Client) -> str:
    files = {"demo": ("demo.csv", DEMO.read_bytes(), "text/csv")}
    resp = http.post("/api/jobs", files=files, data={"options": json.dumps({"seed": 3})})
    assert resp.status_code == 201, resp.text
    return resp.json()["job_id"]


def test_each_visitor_sees_what_their_cli_sees_and_nobody_elses_job(
    web: str, tokens: dict[str, str], alice_cli: zenoh.Session
) -> None:
    with client(web, tokens["alice"]) as alice, client(web, tokens["bob"]) as bob:
        assert alice.get("/api/me").json() == {"user": "alice"} and bob.get("/api/me").json() == {"user": "bob"}
        job_id = submit(alice)
        by_cli = gw.submit_job(alice_cli, DEMO.read_bytes(), client="alice", filename="cli.csv").job_id
        shown = alice.get(f"/api/jobs/{job_id}").json()
        assert shown["job"]["client"] == "alice" and shown["job"]["state"] == "queued", shown
        # her dashboard lists exactly what her CLI lists (the job she submitted there included)
        on_web = {j["job_id"] for j in alice.get("/api/jobs").json()}
        assert on_web == {j.job_id for j in gw.list_jobs(alice_cli, user="alice")} == {job_id, by_cli}
        before = gw.job_events(alice_cli, job_id, user="alice").events

        # bob: her job is as absent as one that never existed, on every route
        missing = "job-000000000000"
        nothing = bob.get(f"/api/jobs/{missing}")
        assert nothing.status_code == 404, nothing.text
        assert bob.get("/api/jobs").json() == []
        for method, path in (
            ("GET", ""),
            ("POST", "/cancel"),
            ("GET", "/events"),
            ("GET", "/result"),
            ("GET", "/export?format=urscript"),
            ("GET", "/trajectories"),
            ("GET", "/video"),
        ):
            resp = bob.request(method, f"/api/jobs/{job_id}{path}")
            assert resp.status_code == 404, (path, resp.status_code, resp.text)
            assert resp.json()["message"] == nothing.json()["message"].replace(missing, job_id), path
        assert gw.job_events(alice_cli, job_id, user="alice").events == before, "nothing changed for alice"

        # alice watches her job live and cancels it: the stream ends with the cancellation
        stream = EventKinds(web, f"/api/jobs/{job_id}/events", {"Authorization": f"Bearer {tokens['alice']}"})
        assert stream.start().opened.wait(20), "the replay of alice's job"
        assert alice.post(f"/api/jobs/{job_id}/cancel").json()["cancelled"] is True
        assert stream.ended(20) and stream.kinds[-1] == "cancelled", stream.kinds
        assert gw.show_job(alice_cli, job_id, user="alice").job.state is JobState.CANCELLED


def test_a_visitor_place_web_may_not_act_as_is_stopped_by_the_router(web: str, tokens: dict[str, str]) -> None:
    """carol has a token but no ``--web``: the router drops place-web's queries on place/gateway/carol/*."""
    with client(web, tokens["carol"]) as carol:
        resp = carol.get("/api/jobs")
        assert resp.status_code == 503, resp.text
        message = resp.json()["message"]
        assert "\n" not in message and "no gateway answered on place/gateway/carol/list" in message, message
        files = {"demo": ("demo.csv", DEMO.read_bytes(), "text/csv")}
        assert carol.post("/api/jobs", files=files).status_code == 503
    with client(web, tokens["bob"]) as bob:
        assert bob.get("/api/jobs").status_code == 200, "place-web serves the others meanwhile"


def test_the_login_cookie_carries_the_visitor_too(web: str, tokens: dict[str, str]) -> None:
    with httpx.Client(base_url=web, timeout=30) as browser:
        assert browser.post("/login", data={"token": "not-anyones-token-at-all"}).status_code == 401
        login = browser.post("/login", data={"token": tokens["bob"]})
        assert login.status_code == 303, login.text
        browser.cookies = login.cookies
        assert browser.get("/api/me").json() == {"user": "bob"}
        assert browser.get("/api/jobs").json() == []  # bob's (none), not alice's
