"""The production Zenoh configuration (deploy/zenoh/) over real processes: TLS, logins, access control.

Throwaway certificates come from deploy/zenoh/make-dev-certs.sh; the production json5 files are
copied with their /etc/placectl paths pointed at tmp files and the router's port at a free one on
127.0.0.1 (every other line as checked in). A place-router started with the router copy (no
--listen) and a place-sim-worker started with the worker copy and a password file; then each role
logs in with its own copy and password and may do what its code does, and no more.
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
import zenoh
from zenoh_helpers import (
    free_tcp_port,
    running,
    service_env,
    start_service,
    stderr_text,
    stop_process,
    wait_for_line,
    wait_until,
)

from placectl.clients.gateway import list_jobs
from placectl.clients.workers import live_workers, worker_info, workers_info
from placectl.errors import InputError, OptionError, UnavailableError
from placectl.settings import ZENOH_LOGIN_ENV
from placectl.transport.config import build_config, check_users_file, connect_session, read_password_file

ROOT = Path(__file__).resolve().parents[1]
DEPLOY = ROOT / "deploy" / "zenoh"
MAKE_CERTS = DEPLOY / "make-dev-certs.sh"
USERS_SCRIPT = DEPLOY / "users.py"
ROLES = ("gateway", "encoder", "learner", "worker", "operator", "web")
ROUTER_READY = "place-router listening on"
WORKER_READY = "place-sim-worker serving"
GATEWAY_READY = "place-gateway serving"
ENCODER_READY = "place-encoder serving"
LEARNER_READY = "claiming jobs"
WEB_READY = "place-web serving"
DEMO = ROOT / "placectl" / "examples" / "demo_partial.csv"
# test_job_faults' small job: 1 + 5 iterations x 2 rollouts, every sample simulated on a worker (no shaping)
JOB_FLAGS = (
    "--optimizer",
    "thesis",
    "--budget",
    "11",
    "--seed",
    "18",
    "--smooth",
    "0",
    "--no-jig-frame",
    "--no-known-target",
    "--shaping",
    "0",
    "--keep-going",
)
WORKER_ID = "w-prod"
DENIED_WAIT_S = 1.0  # how long a denied query or publication gets to (not) arrive

# The file-path contract other deployments mount (Docker, Kubernetes, systemd).
ETC_TLS = "/etc/placectl/tls/"
ETC_USERS = "/etc/placectl/secrets/zenoh-users.txt"
ROUTER_LISTEN = "tls/0.0.0.0:7447"
CLIENT_CONNECT = "tls/placectl-router:7447"


def _json(config: zenoh.Config, key: str) -> object:
    return json.loads(config.get_json(key))


def make_certs(out: Path, *names: str) -> Path:
    subprocess.run(["sh", str(MAKE_CERTS), str(out), *names], check=True, capture_output=True, timeout=60)
    return out


@dataclass
class Deployment:
    """Copies of the production files for one test router, and each role's password file."""

    dir: Path
    tls: Path
    port: int
    passwords: dict[str, str]

    @property
    def endpoint(self) -> str:
        return f"tls/127.0.0.1:{self.port}"

    def config(self, name: str) -> Path:
        return self.dir / f"{name}.json5"

    def password_file(self, role: str) -> Path:
        return self.dir / f"{role}-password"

    def client(self, role: str, **kwargs) -> zenoh.Session:
        return connect_session(
            config_path=self.config(f"client-{role}"),
            password_file=self.password_file(role),
            connect_timeout_s=5.0,
            **kwargs,
        )

    def user_client(self, name: str) -> zenoh.Session:
        """A person's session: the operator's client file with the person's own login (PLACE_ZENOH_USER's way)."""
        return connect_session(
            config_path=self.config("client-operator"),
            password_file=self.password_file(name),
            user=name,
            connect_timeout_s=5.0,
        )


def write_deployment(
    dir: Path, tls: Path, port: int, users: tuple[str, ...] = (), web_users: tuple[str, ...] = ()
) -> Deployment:
    """The production files with /etc/placectl paths and the port replaced (checked to be there); each of
    ``users`` (people) added with deploy/zenoh/users.py, its password in ``<name>-password``; those of
    ``web_users`` with ``--web`` (place-web may act as them)."""
    dir.mkdir(parents=True, exist_ok=True)
    passwords = {role: secrets.token_urlsafe(18) for role in ROLES}
    (dir / "users.txt").write_text("".join(f"{role}:{pw}\n" for role, pw in passwords.items()))
    for role, pw in passwords.items():
        (dir / f"{role}-password").write_text(pw + "\n")
    for source in sorted(DEPLOY.glob("*.json5")):
        text = source.read_text()
        assert ETC_TLS + "ca.crt" in text, f"{source.name} does not name {ETC_TLS}ca.crt"
        text = text.replace(ETC_TLS, f"{tls}/")
        if source.name == "router.json5":
            assert ROUTER_LISTEN in text and ETC_USERS in text
            text = text.replace(ROUTER_LISTEN, f"tls/127.0.0.1:{port}").replace(ETC_USERS, str(dir / "users.txt"))
        else:
            assert CLIENT_CONNECT in text, f"{source.name} does not connect to {CLIENT_CONNECT}"
            text = text.replace(CLIENT_CONNECT, f"tls/127.0.0.1:{port}")
        code = "\n".join(line for line in text.splitlines() if not line.strip().startswith("//"))
        assert "/etc/placectl" not in code, f"{source.name}: a path outside the contract"
        (dir / source.name).write_text(text)
    for name in users:
        users_file, password_file = dir / "users.txt", dir / f"{name}-password"
        args = ["add", name, *(["--web"] if name in web_users else []), "--router", str(dir / "router.json5")]
        args += ["--users-file", str(users_file), "--password-file", str(password_file)]
        subprocess.run([sys.executable, str(USERS_SCRIPT), *args], check=True, capture_output=True, timeout=30)
        passwords[name] = read_password_file(password_file)
    return Deployment(dir, tls, port, passwords)


@pytest.fixture(scope="module")
def tls(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_certs(tmp_path_factory.mktemp("tls"), "placectl-router", "localhost", "127.0.0.1")


@pytest.fixture(scope="module")
def deployment(tmp_path_factory: pytest.TempPathFactory, tls: Path) -> Iterator[Deployment]:
    """A place-router from the production router.json5 (its own listen endpoint, no --listen)."""
    with running_deployment(tmp_path_factory.mktemp("deploy"), tls) as dep:
        yield dep


@contextlib.contextmanager
def running_deployment(
    base: Path, tls: Path, users: tuple[str, ...] = (), web_users: tuple[str, ...] = ()
) -> Iterator[Deployment]:
    """The production files (with ``users`` added, ``web_users`` with --web) under ``base`` and a place-router
    running them."""
    for attempt in range(5):
        dep = write_deployment(base / f"try{attempt}", tls, free_tcp_port(), users, web_users)
        proc = start_service(["-m", "placectl.router", "--config", str(dep.config("router"))])
        try:
            wait_for_line(proc, f"{ROUTER_READY} {dep.endpoint}")
        except RuntimeError:
            stop_process(proc)
            if attempt == 4 or "Address already in use" not in str(sys.exc_info()[1]):
                raise
            continue
        except BaseException:
            stop_process(proc)
            raise
        try:
            yield dep
        finally:
            assert stop_process(proc) == 0
        return


@pytest.fixture(scope="module")
def worker(deployment: Deployment) -> Iterator[str]:
    """A place-sim-worker logged in as user worker with the production client config."""
    args = [
        "-m",
        "placectl.sim_worker.service",
        "--config",
        str(deployment.config("client-worker")),
        "--zenoh-password-file",
        str(deployment.password_file("worker")),
        "--worker-id",
        WORKER_ID,
    ]
    with running(args, WORKER_READY):
        yield WORKER_ID


def replies(session: zenoh.Session, selector: str, timeout_s: float = DENIED_WAIT_S) -> list[str]:
    return [str(r.ok.key_expr) for r in session.get(selector, timeout=timeout_s) if r.ok is not None]


def one_line_error(text: str, prog: str) -> str:
    lines = [line for line in text.splitlines() if line.strip()]
    assert "Traceback" not in text, text
    errors = [line for line in lines if line.startswith(f"{prog}: error: ")]
    assert len(errors) == 1, text
    return errors[0]


# ---------------------------------------------------------------- the files (no processes)


def test_every_deploy_config_parses_and_keeps_the_path_contract() -> None:
    names = sorted(p.name for p in DEPLOY.glob("*.json5"))
    assert names == sorted(["router.json5", *(f"client-{role}.json5" for role in ROLES)])
    for name in names:
        config = zenoh.Config.from_file(str(DEPLOY / name))
        assert _json(config, "scouting/multicast/enabled") is False
        assert _json(config, "transport/link/tls/root_ca_certificate") == "/etc/placectl/tls/ca.crt"
        assert _json(config, "transport/link/protocols") == ["tls"]
    router = zenoh.Config.from_file(str(DEPLOY / "router.json5"))
    assert _json(router, "mode") == "router" and _json(router, "listen/endpoints") == [ROUTER_LISTEN]
    assert _json(router, "transport/link/tls/listen_certificate") == "/etc/placectl/tls/router.crt"
    assert _json(router, "transport/link/tls/listen_private_key") == "/etc/placectl/tls/router.key"
    assert _json(router, "transport/auth/usrpwd/dictionary_file") == ETC_USERS
    acl = _json(router, "access_control")
    assert acl["enabled"] is True and acl["default_permission"] == "deny"
    assert sorted(u for s in acl["subjects"] for u in s["usernames"]) == sorted(ROLES)
    rule_ids = {r["id"] for r in acl["rules"]}
    assert {r for p in acl["policies"] for r in p["rules"]} == rule_ids, "every rule is used, every used rule exists"
    for role in ROLES:
        client = zenoh.Config.from_file(str(DEPLOY / f"client-{role}.json5"))
        assert _json(client, "mode") == "client" and _json(client, "connect/endpoints") == [CLIENT_CONNECT]
        assert _json(client, "transport/auth/usrpwd/user") == role
        assert _json(client, "transport/auth/usrpwd/password") == "", "no secret in a checked-in file"
        assert _json(client, "transport/link/tls/verify_name_on_connect") is True


def test_users_script_adds_and_removes_a_person_and_refuses_what_it_must(tmp_path: Path) -> None:
    """deploy/zenoh/users.py on a copy of router.json5: a person's rules, subject and policy in, and out again
    to the byte; its login in the users file, its password in a 0600 file; one line (exit 2) for a refusal."""
    router, users, password = tmp_path / "router.json5", tmp_path / "users.txt", tmp_path / "carol-password"
    router.write_text((DEPLOY / "router.json5").read_text())
    users.write_text("operator:x\n")

    def run(*args: str) -> subprocess.CompletedProcess:
        argv = [sys.executable, str(USERS_SCRIPT), *args, "--router", str(router)]
        return subprocess.run(argv, capture_output=True, text=True, timeout=30)

    assert run("add", "carol", "--users-file", str(users), "--password-file", str(password)).returncode == 0
    acl = _json(zenoh.Config.from_file(str(router)), "access_control")
    rules = {r["id"]: r for r in acl["rules"]}
    assert rules["user-carol-ask"]["key_exprs"] == ["place/gateway/carol/*", "place/job/carol/*/progress"]
    assert rules["user-carol-ask"]["flows"] == ["ingress"] and rules["user-carol-receive"]["flows"] == ["egress"]
    assert [s["usernames"] for s in acl["subjects"] if s["id"] == "user-carol"] == [["carol"]]
    policy = next(p for p in acl["policies"] if p["id"] == "user-carol")
    assert set(policy["rules"]) <= set(rules) and policy["subjects"] == ["user-carol"]
    assert run("list").stdout.split() == ["carol"]
    assert check_users_file(users) == ["operator", "carol"]
    assert (password.stat().st_mode & 0o777) == 0o600 and read_password_file(password) in users.read_text()
    for args, message in (
        (("add", "carol"), "already in the router config"),
        (("add", "operator"), "operator's login"),
        (("add", "web"), "a service's or the operator's login"),
        (("add", "a/b"), "invalid user name"),
        (("add", "dave", "--users-file", str(users)), "together"),
        (("remove", "erin"), "not in the router config"),
    ):
        proc = run(*args)
        assert proc.returncode == 2 and proc.stderr.startswith("users.py: error: ") and message in proc.stderr, proc
    # place-web may act as carol: one more policy of carol's rules for the web subject, and out again
    assert run("grant-web", "carol").returncode == 0
    acl = _json(zenoh.Config.from_file(str(router)), "access_control")
    web_policy = next(p for p in acl["policies"] if p["id"] == "web-as-carol")
    assert web_policy == {"id": "web-as-carol", "subjects": ["webs"], "rules": ["user-carol-ask", "user-carol-receive"]}
    assert run("list").stdout.split() == ["carol", "(web)"]
    for args, message in (
        (("grant-web", "carol"), "already act as"),
        (("grant-web", "erin"), "not in the router config"),
        (("revoke-web", "erin"), "nothing to revoke"),
    ):
        proc = run(*args)
        assert proc.returncode == 2 and proc.stderr.startswith("users.py: error: ") and message in proc.stderr, proc
    with_web = router.read_text()
    assert run("revoke-web", "carol").returncode == 0 and "web-as-carol" not in router.read_text()
    assert run("grant-web", "carol").returncode == 0 and router.read_text() == with_web
    assert run("remove", "carol", "--users-file", str(users)).returncode == 0
    assert router.read_text() == (DEPLOY / "router.json5").read_text() and check_users_file(users) == ["operator"]
    assert run("add", "dave", "--web").returncode == 0 and run("list").stdout.split() == ["dave", "(web)"]


def test_build_config_keeps_the_files_tls_login_and_endpoints(tmp_path: Path, tls: Path) -> None:
    dep = write_deployment(tmp_path, tls, 7447)
    config = build_config(config_path=dep.config("client-worker"), password_file=dep.password_file("worker"))
    assert _json(config, "connect/endpoints") == ["tls/127.0.0.1:7447"]
    assert _json(config, "transport/link/tls/root_ca_certificate") == f"{tls}/ca.crt"
    assert _json(config, "transport/link/tls/verify_name_on_connect") is True
    assert _json(config, "transport/auth/usrpwd") == {
        "user": "worker",
        "password": dep.passwords["worker"],
        "dictionary_file": None,
    }
    assert (
        _json(config, "scouting/multicast/enabled") is False
        and _json(config, "transport/shared_memory/enabled") is False
    )
    overridden = build_config(
        config_path=dep.config("client-worker"),
        password_file=dep.password_file("learner"),
        user="learner",
        connect=["tls/10.0.0.9:7447"],
    )
    assert _json(overridden, "connect/endpoints") == ["tls/10.0.0.9:7447"]
    assert _json(overridden, "transport/auth/usrpwd/user") == "learner"
    router = build_config(mode="router", config_path=dep.config("router"))
    assert _json(router, "listen/endpoints") == ["tls/127.0.0.1:7447"], "the file's listen endpoints, not our default"
    assert _json(router, "transport/auth/usrpwd/dictionary_file") == str(dep.dir / "users.txt")
    assert _json(router, "access_control/enabled") is True
    assert _json(build_config(mode="router"), "listen/endpoints") == ["tcp/127.0.0.1:7447"]


def test_bad_login_files_are_one_line_errors(tmp_path: Path, tls: Path) -> None:
    dep = write_deployment(tmp_path / "d", tls, 7447)
    worker_config = dep.config("client-worker")
    with pytest.raises(InputError, match="password file .* does not exist"):
        build_config(config_path=worker_config, password_file=tmp_path / "missing")
    with pytest.raises(InputError, match="is not a file"):
        build_config(config_path=worker_config, password_file=tmp_path)
    (tmp_path / "empty").write_text("\n")
    with pytest.raises(InputError, match="is empty"):
        build_config(config_path=worker_config, password_file=tmp_path / "empty")
    (tmp_path / "two").write_text("a\nb\n")
    with pytest.raises(InputError, match="more than one line"):
        read_password_file(tmp_path / "two")
    if os.geteuid() != 0:  # root reads any file
        (tmp_path / "locked").write_text("pw")
        (tmp_path / "locked").chmod(0)
        with pytest.raises(InputError, match="cannot read"):
            read_password_file(tmp_path / "locked")
    with pytest.raises(OptionError, match="user 'worker' has no password"):
        build_config(config_path=worker_config)
    with pytest.raises(OptionError, match="needs a user name"):
        build_config(password_file=dep.password_file("worker"))
    with pytest.raises(OptionError, match="invalid Zenoh user name"):
        build_config(user="a:b", password_file=dep.password_file("worker"))
    (tmp_path / "no-ca.json5").write_text(
        worker_config.read_text().replace(f"{tls}/ca.crt", f"{tmp_path}/missing/ca.crt")
    )
    with pytest.raises(
        InputError, match=r"missing/ca.crt' \(transport/link/tls/root_ca_certificate in .*\) does not exist"
    ):
        build_config(config_path=tmp_path / "no-ca.json5", password_file=dep.password_file("worker"))
    assert check_users_file(dep.dir / "users.txt") == list(ROLES)
    for content, message in (
        ("# users\nworker:x\n", "line 1: expected user:password"),
        ("worker:\n", "line 1: empty password"),
        ("worker:a\n\nworker:b\n", "line 3: user 'worker' listed twice"),
        ("\n", "lists no user"),
    ):
        (tmp_path / "users.txt").write_text(content)
        with pytest.raises(InputError, match=message):
            check_users_file(tmp_path / "users.txt")
    assert set(ZENOH_LOGIN_ENV.values()) == {"PLACE_ZENOH_USER", "PLACE_ZENOH_PASSWORD_FILE"}


def test_every_service_takes_the_login_settings() -> None:
    from placectl.encoder.settings import parse_settings as encoder
    from placectl.gateway.settings import parse_settings as gateway
    from placectl.learner.settings import parse_settings as learner
    from placectl.sim_worker.settings import parse_settings as sim_worker

    env = {"PLACE_ZENOH_USER": "from-env", "PLACE_ZENOH_PASSWORD_FILE": "/run/secrets/pw"}
    for parse in (encoder, gateway, learner, sim_worker):
        assert (parse([], env).zenoh_user, str(parse([], env).zenoh_password_file)) == ("from-env", "/run/secrets/pw")
        flags = parse(["--zenoh-user", "worker", "--zenoh-password-file", "pw.txt"], env)
        assert (flags.zenoh_user, str(flags.zenoh_password_file)) == ("worker", "pw.txt")
        assert parse([], {}).zenoh_user is None and parse([], {}).zenoh_password_file is None
        with pytest.raises(OptionError, match="--zenoh-user / PLACE_ZENOH_USER"):
            parse(["--zenoh-user", "two words"], {})


@pytest.mark.zenoh
def test_router_with_a_bad_file_exits_with_one_line(tmp_path: Path, tls: Path) -> None:
    dep = write_deployment(tmp_path, tls, free_tcp_port())
    cases = [
        ("# the users\nworker:x\n", None, "line 1: expected user:password"),
        (None, "router.crt", "router.crt' (transport/link/tls/listen_certificate"),
    ]
    for users, remove, message in cases:
        config = dep.config("router")
        if users is not None:
            (dep.dir / "users.txt").write_text(users)
        if remove is not None:
            config = tmp_path / "router-no-cert.json5"
            config.write_text(dep.config("router").read_text().replace(f"{tls}/{remove}", f"{tmp_path}/{remove}"))
            (dep.dir / "users.txt").write_text("worker:x\n")
        proc = start_service(["-m", "placectl.router", "--config", str(config)])
        try:
            assert proc.wait(timeout=30) == 3
            assert message in one_line_error(stderr_text(proc), "place-router")
        finally:
            stop_process(proc)


# ---------------------------------------------------------------- a router and a worker with the production files


@pytest.mark.zenoh
def test_worker_registers_and_a_learner_sees_it(deployment: Deployment, worker: str) -> None:
    session = deployment.client("learner")
    try:
        wait_until(lambda: worker in live_workers(session, timeout_s=1.0), "the worker's token seen by the learner")
        assert worker_info(session, worker, timeout_s=5.0).worker_id == worker
        assert [info.worker_id for info in workers_info(session, timeout_s=2.0)] == [worker]
        seen: list[str] = []
        sub = session.liveliness().declare_subscriber(
            "place/alive/worker/*", lambda s: seen.append(str(s.key_expr)), history=True
        )
        wait_until(
            lambda: f"place/alive/worker/{worker}" in seen, "the learner's liveliness subscriber (the dispatcher's)"
        )
        sub.undeclare()
    finally:
        session.close()


@pytest.mark.zenoh
def test_worker_user_may_do_nothing_else(deployment: Deployment, worker: str) -> None:
    # Two worker-user sessions: one poses as services, one asks (a session's own queryables answer it
    # locally, without the router).
    gateway, learner, operator, intruder, impostor = (
        deployment.client(r) for r in ("gateway", "learner", "operator", "worker", "worker")
    )
    entities = []
    try:

        def answer(q: zenoh.Query) -> None:
            q.reply(q.key_expr, b"ok")
            q.drop()

        # A stand-in gateway (user gateway) serves two operations; the worker user impersonates a third.
        entities += [
            gateway.declare_queryable(key, answer)
            for key in ("place/gateway/claim", "place/gateway/job_events", "place/gateway/*/list")
        ]
        entities.append(impostor.declare_queryable("place/gateway/finish", answer))
        entities.append(impostor.declare_queryable("place/encoder/encode", answer))
        received: list[bytes] = []
        lock = threading.Lock()

        def on_progress(sample: zenoh.Sample) -> None:
            with lock:
                received.append(sample.payload.to_bytes())

        entities.append(operator.declare_subscriber("place/job/ops/x/progress", on_progress))
        # Allowed (the controls): the learner claims, the operator lists, the gateway's progress arrives.
        wait_until(
            lambda: replies(learner, "place/gateway/claim") == ["place/gateway/claim"], "the learner's claim answered"
        )
        assert replies(operator, "place/gateway/operator/list") == ["place/gateway/operator/list"]
        assert replies(learner, "place/gateway/job_events") == ["place/gateway/job_events"], "its job's events"
        wait_until(
            lambda: (gateway.put("place/job/ops/x/progress", b"from-gateway"), received)[1] != [],
            "the gateway's progress",
        )
        # Denied: the worker user asks the gateway, publishes progress, serves what is not its own, looks around.
        assert replies(intruder, "place/gateway/**") == []
        assert replies(intruder, "place/gateway/claim") == []
        assert replies(intruder, f"place/worker/{worker}/info") == [], "workers do not query each other"
        assert [r for r in intruder.liveliness().get("place/alive/**", timeout=DENIED_WAIT_S) if r.ok is not None] == []
        assert replies(learner, "place/gateway/finish") == [], "a worker cannot pose as the gateway"
        assert replies(learner, "place/encoder/encode") == [], "nor as the encoder"
        assert replies(learner, "place/gateway/operator/list") == [], "the learner may not use the user operations"
        assert replies(learner, "place/gateway/learner/list") == [], "not even on a key of its own name"
        assert replies(intruder, "place/gateway/worker/list") == []
        assert replies(operator, "place/gateway/alice/list") == [], "the operator asks on its own key only"
        assert replies(operator, "place/gateway/claim") == [], "the operator may not claim jobs"
        with lock:
            received.clear()
        intruder.put("place/job/ops/x/progress", b"from-worker")
        learner.put("place/job/ops/x/progress", b"from-learner")
        time.sleep(DENIED_WAIT_S)
        gateway.put("place/job/ops/x/progress", b"after")
        wait_until(lambda: b"after" in received, "the gateway's later progress")
        with lock:
            assert received == [b"after"], received
    finally:
        for entity in entities:
            entity.undeclare()
        for session in (gateway, learner, operator, intruder, impostor):
            session.close()


@pytest.mark.zenoh
def test_web_user_may_use_its_own_keys_only(deployment: Deployment, worker: str) -> None:
    """place-web's login (client-web.json5): it asks the gateway on place/gateway/web/<op>, follows
    place/job/web/<job>/progress and sees the workers and their self-reports (GET /api/workers); it gets
    nothing of another user's keys, the operator's or the learners' operations, and cannot pose as the gateway."""
    gateway, learner, operator, web = (deployment.client(r) for r in ("gateway", "learner", "operator", "web"))
    entities = []
    got: list[tuple[str, bytes]] = []
    seen_by_operator: list[bytes] = []
    lock = threading.Lock()

    def answer(q: zenoh.Query) -> None:
        q.reply(q.key_expr, b"ok")
        q.drop()

    def on_web(sample: zenoh.Sample) -> None:
        with lock:
            got.append((str(sample.key_expr), sample.payload.to_bytes()))

    def on_operator(sample: zenoh.Sample) -> None:
        with lock:
            seen_by_operator.append(sample.payload.to_bytes())

    try:
        # A stand-in gateway (user gateway) serves every user's list and the learners' claim.
        entities += [gateway.declare_queryable(k, answer) for k in ("place/gateway/*/list", "place/gateway/claim")]
        # place-web poses as the gateway for an operation nobody else serves.
        entities.append(web.declare_queryable("place/gateway/finish", answer))
        for key in ("place/job/web/j1/progress", "place/job/alice/j1/progress", "place/job/*/j1/progress"):
            entities.append(web.declare_subscriber(key, on_web))
        entities.append(operator.declare_subscriber("place/job/*/*/progress", on_operator))
        # Allowed: its own gateway key, the workers' tokens and self-reports, its own jobs' events.
        wait_until(
            lambda: replies(web, "place/gateway/web/list") == ["place/gateway/web/list"], "web's own list answered"
        )
        wait_until(lambda: live_workers(web, timeout_s=1.0) == [worker], "the worker's token seen by web")
        assert [info.worker_id for info in workers_info(web, timeout_s=2.0)] == [worker]
        own = ("place/job/web/j1/progress", b"web-1")
        wait_until(lambda: (gateway.put(*own), own in got)[1], "the gateway's progress on web's job")
        # Denied: another user's, the operator's and the learners' keys; wildcards beyond its own.
        assert replies(web, "place/gateway/alice/list") == [], "another user's gateway key"
        assert replies(web, "place/gateway/operator/list") == [], "the operator's (who sees every job)"
        assert replies(web, "place/gateway/claim") == [], "a learner operation"
        assert replies(web, "place/gateway/*/list") == [], "every user's at once"
        assert replies(learner, "place/gateway/claim") == ["place/gateway/claim"], "the control: claims are served"
        assert replies(learner, "place/gateway/finish") == [], "web cannot pose as the gateway"
        with lock:
            got.clear()
            seen_by_operator.clear()
        gateway.put("place/job/alice/j1/progress", b"alice-1")
        web.put("place/job/web/j1/progress", b"forged")
        time.sleep(DENIED_WAIT_S)
        gateway.put("place/job/web/j1/progress", b"web-2")
        wait_until(lambda: b"web-2" in seen_by_operator and b"web-2" in [p for _, p in got], "the later progress")
        with lock:
            assert {p for _, p in got} <= {b"web-2", b"forged"}, got  # its own forgery reaches only itself
            assert b"alice-1" not in [p for _, p in got], "another user's events"
            assert b"forged" not in seen_by_operator, "web cannot publish progress"
    finally:
        for entity in entities:
            entity.undeclare()
        for session in (gateway, learner, operator, web):
            session.close()


@pytest.mark.zenoh
def test_place_web_runs_as_user_web_with_the_production_files(
    deployment: Deployment, worker: str, tmp_path: Path
) -> None:
    """The real place-web with client-web.json5 and its password, in front of the real gateway (its own file):
    /healthz, the workers, a submission, its live events (the SSE poll is 60 s: only the subscription to
    place/job/web/<id>/progress can bring the cancel in time) and the operator seeing the job as web's."""
    httpx = pytest.importorskip("httpx", reason="httpx is in the test extra: scripts/setup.sh test")
    from web_helpers import EventKinds

    token = secrets.token_hex(16)
    (tmp_path / "web-token").write_text(token + "\n")
    port = free_tcp_port()
    gateway_args = ["-m", "placectl.gateway.service", "--config", str(deployment.config("client-gateway"))]
    gateway_args += ["--zenoh-password-file", str(deployment.password_file("gateway"))]
    gateway_args += ["--db", str(tmp_path / "jobs.sqlite3")]
    web_args = ["-m", "placectl.web.service", "--config", str(deployment.config("client-web"))]
    web_env = {
        "PLACE_ZENOH_USER": "web",
        "PLACE_ZENOH_PASSWORD_FILE": str(deployment.password_file("web")),
        "PLACE_WEB_LISTEN": f"127.0.0.1:{port}",
        "PLACE_WEB_TOKEN_FILE": str(tmp_path / "web-token"),
        "PLACE_WEB_SSE_POLL_S": "60",
    }
    auth = {"Authorization": f"Bearer {token}"}
    with (
        running(gateway_args, GATEWAY_READY),
        running(web_args, WEB_READY, web_env),
        httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=30) as http,
    ):
        health = http.get("/healthz")
        assert health.status_code == 200 and health.json() == {"ok": True, "user": "web"}, health.text
        assert http.get("/api/jobs").status_code == 401, "the token is required"
        rows = http.get("/api/workers", headers=auth).json()
        assert [(r["worker_id"], r["answered"]) for r in rows] == [(worker, True)], rows
        files = {"demo": ("demo.csv", DEMO.read_bytes(), "text/csv")}
        submitted = http.post("/api/jobs", files=files, data={"options": json.dumps({"seed": 3})}, headers=auth)
        assert submitted.status_code == 201, submitted.text
        job_id = submitted.json()["job_id"]
        assert job_id in [j["job_id"] for j in http.get("/api/jobs", headers=auth).json()]
        stream = EventKinds(str(http.base_url), f"/api/jobs/{job_id}/events", auth).start()
        assert stream.opened.wait(20), "the replay of the job's events"
        cancelled = http.post(f"/api/jobs/{job_id}/cancel", headers=auth)
        assert cancelled.status_code == 200, cancelled.text
        assert stream.ended(20) and len(stream.kinds) >= 2, f"the stream ended with the live cancel: {stream.kinds}"
        operator = deployment.client("operator")
        try:
            (job,) = [j for j in list_jobs(operator, timeout_s=5.0) if j.job_id == job_id]
        finally:
            operator.close()
        assert job.client == "web" and job.state == "cancelled", job


@pytest.mark.zenoh
def test_wrong_password_is_refused_in_one_line(deployment: Deployment, tmp_path: Path) -> None:
    wrong = tmp_path / "wrong-password"
    wrong.write_text("not-the-password\n")
    t0 = time.monotonic()
    with pytest.raises(UnavailableError) as info:
        connect_session(config_path=deployment.config("client-worker"), password_file=wrong, connect_timeout_s=1.0)
    assert time.monotonic() - t0 < 5.0
    message = str(info.value)
    assert "\n" not in message and "authentication failed for user 'worker'" in message, message
    with pytest.raises(UnavailableError, match="authentication failed for user 'learner'"):
        connect_session(
            config_path=deployment.config("client-worker"),
            password_file=deployment.password_file("worker"),
            user="learner",
            connect_timeout_s=1.0,
        )  # a real password, of another user
    # A service with it exits non-zero with one line and no traceback.
    proc = start_service(
        [
            "-m",
            "placectl.encoder.service",
            "--config",
            str(deployment.config("client-encoder")),
            "--connect-timeout-s",
            "1",
        ],
        env={ZENOH_LOGIN_ENV["zenoh_password_file"]: str(wrong)},
    )
    try:
        assert proc.wait(timeout=30) == 4
        line = one_line_error(stderr_text(proc), "place-encoder")
        assert "authentication failed for user 'encoder'" in line, line
    finally:
        stop_process(proc)
    # A missing password file: one line too, before any connection.
    proc = start_service(
        [
            "-m",
            "placectl.encoder.service",
            "--config",
            str(deployment.config("client-encoder")),
            "--zenoh-password-file",
            str(tmp_path / "missing"),
        ]
    )
    try:
        assert proc.wait(timeout=30) == 3
        assert "password file" in one_line_error(stderr_text(proc), "place-encoder")
    finally:
        stop_process(proc)


@pytest.mark.zenoh
def test_no_tls_no_session(deployment: Deployment, tmp_path: Path) -> None:
    path = tmp_path / "plain.json5"  # plain TCP to the TLS port, with the right user and password
    path.write_text('{ transport: { auth: { usrpwd: { user: "worker", password: "" } } } }')
    with pytest.raises(UnavailableError) as info:
        connect_session(
            [f"tcp/127.0.0.1:{deployment.port}"],
            config_path=path,
            password_file=deployment.password_file("worker"),
            connect_timeout_s=1.0,
        )
    assert "speaks TLS" in str(info.value), str(info.value)
    with pytest.raises(
        UnavailableError, match="this config allows only tls links"
    ):  # the production file refuses tcp/ itself
        connect_session(
            [f"tcp/127.0.0.1:{deployment.port}"],
            config_path=deployment.config("client-worker"),
            password_file=deployment.password_file("worker"),
            connect_timeout_s=1.0,
        )
    # TLS with a CA that did not sign the router's certificate.
    other = make_certs(tmp_path / "other-ca", "localhost")
    text = deployment.config("client-worker").read_text().replace(f"{deployment.tls}/ca.crt", f"{other}/ca.crt")
    (tmp_path / "other-ca.json5").write_text(text)
    with pytest.raises(
        UnavailableError, match="TLS with the Zenoh router at .* failed: its certificate is not accepted"
    ):
        connect_session(
            config_path=tmp_path / "other-ca.json5",
            password_file=deployment.password_file("worker"),
            connect_timeout_s=1.0,
        )


@pytest.mark.zenoh
def test_a_job_end_to_end_with_the_production_files(deployment: Deployment, worker: str, tmp_path: Path) -> None:
    """Gateway, encoder and learner each with its own file and password; the operator submits with the CLI
    and waits; the rollouts run on the worker (its served count grows)."""

    def service(module: str, role: str, *extra: str) -> list[str]:
        return [
            "-m",
            module,
            "--config",
            str(deployment.config(f"client-{role}")),
            "--zenoh-password-file",
            str(deployment.password_file(role)),
            *extra,
        ]

    env = {
        "PLACE_ZENOH_CONFIG": str(deployment.config("client-operator")),
        "PLACE_ZENOH_PASSWORD_FILE": str(deployment.password_file("operator")),
    }

    def cli(*args: str, extra_env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
        return subprocess.run(
            [sys.executable, "-m", "placectl", *args],
            env=service_env({**env, **(extra_env or {})}),
            capture_output=True,
            text=True,
            timeout=120,
        )

    with contextlib.ExitStack() as stack:
        stack.enter_context(
            running(
                service("placectl.gateway.service", "gateway", "--db", str(tmp_path / "jobs.sqlite3")), GATEWAY_READY
            )
        )
        stack.enter_context(running(service("placectl.encoder.service", "encoder"), ENCODER_READY))
        stack.enter_context(
            running(
                service("placectl.learner.service", "learner", "--poll-s", "0.2", "--unsupported", "fail"),
                LEARNER_READY,
            )
        )
        listed = cli("list", "--json")
        assert listed.returncode == 0 and json.loads(listed.stdout) is not None, listed.stderr
        shown = cli("workers", "--json")
        assert shown.returncode == 0 and worker in shown.stdout, shown.stderr
        learner = deployment.client("learner")
        try:
            served_before = worker_info(learner, worker).served
            job = cli("submit", str(DEMO), "--wait", "--json", *JOB_FLAGS)
            assert job.returncode in (0, 10), job.stderr  # placed or not placed: the job ran to its end
            assert worker_info(learner, worker).served > served_before, "the rollouts ran on the sim worker"
        finally:
            learner.close()
        refused = cli("list", extra_env={"PLACE_ZENOH_PASSWORD_FILE": str(deployment.password_file("worker"))})
        assert refused.returncode == 4 and "authentication failed for user 'operator'" in refused.stderr, refused.stderr
        assert "Traceback" not in refused.stderr
