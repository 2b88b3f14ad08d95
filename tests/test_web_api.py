"""place-web against real processes: a router, a gateway, a learner, a sim worker and place-web (uvicorn on a
free 127.0.0.1 port) started as processes and stopped by PID; requests with httpx (and raw sockets where
the test needs bytes httpx would not send: a lying Content-Length, a stalled reader).

One job (the bundled demo_noisy.csv) runs to its end and is checked through every route: SSE replay from 0,
Last-Event-ID resume and live to the end, result, export of each format. A second, long job is cancelled.
Bad input: non-CSV and binary uploads, an oversized body (Content-Length and chunked), malformed options,
unknown and invalid job ids, a stalled SSE client, a flood from one client, a missing token.
"""

from __future__ import annotations

import asyncio
import json
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from zenoh_helpers import (
    encoder_args,
    free_tcp_port,
    running,
    running_router,
    start_service,
    stop_process,
    wait_for_line,
)

from placectl.transport.config import connect_session
from placectl.web.link import GatewayLink
from placectl.web.stream import EventStream, SSEResponse

pytestmark = pytest.mark.zenoh

DEMO = Path(__file__).resolve().parents[1] / "placectl" / "examples" / "demo_noisy.csv"
MAX_DEMO_BYTES = 400_000  # the gateway's and place-web's PLACE_MAX_DEMO_BYTES here (the demo is ~122 kB)
WEB_READY = "place-web serving"
TOKEN = "test-token-0123456789abcdef"
QUICK = {"iterations": 20, "seed": 3}


class Web:
    def __init__(self, base: str, port: int) -> None:
        self.base, self.port = base, port
        self.http = httpx.Client(base_url=base, timeout=60)

    def submit(self, options: dict | str | None = QUICK, data: bytes | None = None, name: str = "demo.csv"):
        files = {"demo": (name, DEMO.read_bytes() if data is None else data, "text/csv")}
        form = {} if options is None else {"options": options if isinstance(options, str) else json.dumps(options)}
        return self.http.post("/api/jobs", files=files, data=form)

    def events(self, job_id: str, headers: dict | None = None, first: threading.Event | None = None) -> list[dict]:
        """Every SSE event of the stream until the server ends it: [{id, event, data}]; ``first`` is set once
        the first event came (the stream is open and replaying)."""
        with httpx.Client(base_url=self.base, timeout=60) as http:
            return self._events(http, job_id, headers, first)

    def _events(self, http: httpx.Client, job_id: str, headers: dict | None, first: threading.Event | None):
        out, cur = [], {}
        with http.stream("GET", f"/api/jobs/{job_id}/events", headers=headers or {}) as resp:
            assert resp.status_code == 200 and resp.headers["content-type"].startswith("text/event-stream")
            for line in resp.iter_lines():
                if not line:
                    if "event" in cur:
                        out.append(cur)
                        if first is not None:
                            first.set()
                    cur = {}
                elif not line.startswith(":"):
                    field, _, value = line.partition(": ")
                    cur[field] = value
        return out


def web_args(endpoint: str, config: Path, port: int, *extra: str) -> list[str]:
    return [
        "-m",
        "placectl.web.service",
        "--listen",
        f"127.0.0.1:{port}",
        "--connect",
        endpoint,
        "--config",
        str(config),
        *extra,
    ]


@pytest.fixture(scope="module")
def stack(zenoh_config_file: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, Path]]:
    tmp = tmp_path_factory.mktemp("web")
    limits = {"PLACE_MAX_DEMO_BYTES": str(MAX_DEMO_BYTES)}
    with running_router(zenoh_config_file) as endpoint:
        conn = ["--connect", endpoint, "--config", str(zenoh_config_file)]
        gateway = ["-m", "placectl.gateway.service", *conn, "--db", str(tmp / "jobs.sqlite3")]
        worker = ["-m", "placectl.sim_worker.service", *conn]
        learner = ["-m", "placectl.learner.service", *conn]
        with (
            running(gateway, "place-gateway serving", limits),
            running(encoder_args(endpoint, zenoh_config_file), "place-encoder serving"),
            running(worker, "place-sim-worker serving"),
            running(learner, "claiming jobs"),
        ):
            yield endpoint, zenoh_config_file


@pytest.fixture(scope="module")
def web(stack: tuple[str, Path]) -> Iterator[Web]:
    endpoint, config = stack
    port = free_tcp_port()
    with running(web_args(endpoint, config, port), WEB_READY, {"PLACE_MAX_DEMO_BYTES": str(MAX_DEMO_BYTES)}):
        w = Web(f"http://127.0.0.1:{port}", port)
        yield w
        w.http.close()


@pytest.fixture(scope="module")
def done_job(web: Web) -> tuple[str, list[dict]]:
    """The bundled demo submitted and followed live over SSE (opened at once) to its end."""
    t0 = time.monotonic()
    resp = web.submit()
    submitted_s = time.monotonic() - t0
    assert resp.status_code == 201, resp.text
    job_id = resp.json()["job_id"]
    first = threading.Event()
    watch = threading.Thread(target=lambda: (first.wait(30), print(f"first SSE event {time.monotonic() - t0:.3f} s")))
    watch.start()
    events = web.events(job_id, first=first)
    watch.join()
    print(f"POST /api/jobs {submitted_s:.3f} s; the job to its last SSE event {time.monotonic() - t0:.1f} s")
    return job_id, events


def test_a_job_runs_to_its_end_over_sse(done_job: tuple[str, list[dict]]) -> None:
    job_id, events = done_job
    assert [int(e["id"]) for e in events] == list(range(len(events)))
    assert events[0]["event"] == "submitted" and events[-1]["event"] == "finished"
    assert all(json.loads(e["data"])["job_id"] == job_id for e in events)
    assert json.loads(events[-1]["data"])["data"]["state"] == "placed"


def test_replay_from_zero_and_resume_after_last_event_id(web: Web, done_job: tuple[str, list[dict]]) -> None:
    job_id, live = done_job
    assert [e["id"] for e in web.events(job_id)] == [e["id"] for e in live]
    resumed = web.events(job_id, {"Last-Event-ID": "1"})
    assert [int(e["id"]) for e in resumed] == list(range(2, len(live)))
    assert web.http.get(f"/api/jobs/{job_id}/events", headers={"Last-Event-ID": "x"}).status_code == 400


def test_show_list_result_and_every_export(web: Web, done_job: tuple[str, list[dict]]) -> None:
    job_id, _ = done_job
    shown = web.http.get(f"/api/jobs/{job_id}").json()
    assert shown["job"]["state"] == "placed" and shown["job"]["client"] == "web" and shown["options"]["seed"] == 3
    assert job_id in [j["job_id"] for j in web.http.get("/api/jobs").json()]
    result = web.http.get(f"/api/jobs/{job_id}/result").json()
    assert result["state"] == "placed" and isinstance(result["result"], dict)
    script = web.http.get(f"/api/jobs/{job_id}/export", params={"format": "urscript"})
    assert script.status_code == 200 and "servoj(" in script.text and job_id in script.headers["content-disposition"]
    csv = web.http.get(f"/api/jobs/{job_id}/export", params={"format": "joints-csv"})
    assert (
        csv.status_code == 200
        and csv.headers["content-type"].startswith("text/csv")
        and len(csv.text.splitlines()) > 10
    )
    doc = web.http.get(f"/api/jobs/{job_id}/export", params={"format": "json"})
    assert doc.status_code == 200 and isinstance(json.loads(doc.text), dict)
    assert web.http.get(f"/api/jobs/{job_id}/export", params={"format": "pdf"}).status_code == 422


def test_the_pages_and_their_assets_are_served_with_no_build_step(web: Web, done_job: tuple[str, list[dict]]) -> None:
    job_id, _ = done_job
    pages = {"/": "Submit a demonstration", f"/jobs/{job_id}": "jobPage()", "/workers": "Sim workers"}
    for path, text in pages.items():
        page = web.http.get(path)
        assert page.status_code == 200 and page.headers["content-type"].startswith("text/html"), path
        assert text in page.text, path
        for asset in ("/static/style.css", "/static/pages.js"):
            assert f'"{asset}"' in page.text, (path, asset)
    for asset, media in (("pages.js", "javascript"), ("charts.js", "javascript"), ("style.css", "text/css")):
        got = web.http.get(f"/static/{asset}")
        assert got.status_code == 200 and media in got.headers["content-type"] and len(got.content) > 500, asset
    assert web.http.get("/jobs/a..b").status_code == 400
    assert web.http.get("/static/missing.js").status_code == 404


def test_a_finished_job_s_trajectories_per_dof(web: Web, done_job: tuple[str, list[dict]]) -> None:
    job_id, _ = done_job
    tr = web.http.get(f"/api/jobs/{job_id}/trajectories").json()
    n, dofs = len(tr["t_s"]), tr["dofs"]
    assert dofs == ["x", "y", "z", "roll", "pitch", "yaw"] and tr["units"][:3] == ["m", "m", "m"], tr["dofs"]
    assert 100 < n <= 401 and all(b > a for a, b in zip(tr["t_s"], tr["t_s"][1:], strict=False))  # thinned
    for name in ("initial", "learned"):
        assert len(tr[name]) == n and all(len(row) == len(dofs) for row in tr[name]), name
    assert len(tr["demo"]) == n and all(len(row) == len(dofs) for row in tr["demo"])  # the job's demo_pose
    # the encoded demonstration starts where the demonstration does (the DMPs' x0), to a millimetre
    assert all(abs(a - b) < 1e-3 for a, b in zip(tr["initial"][0][:3], tr["demo"][0][:3], strict=True))
    assert tr["robustness"] is None  # a nominal job
    assert web.http.get("/api/jobs/job-000000000000/trajectories").status_code == 404


def test_cancel_a_job_live_on_its_open_stream(web: Web, done_job) -> None:
    """The stream is open (its replay came) before the cancel: the cancelled event reaches it live. (The job
    may still be queued: the learner may not have claimed it yet.)"""
    resp = web.submit({"iterations": 5000, "keep_going": True, "seed": 4})
    assert resp.status_code == 201, resp.text
    job_id = resp.json()["job_id"]
    assert web.http.get(f"/api/jobs/{job_id}/export", params={"format": "json"}).status_code == 404  # not finished
    first, got = threading.Event(), []
    follower = threading.Thread(target=lambda: got.extend(web.events(job_id, first=first)), daemon=True)
    follower.start()
    assert first.wait(30), "the stream sent no event"
    cancelled = web.http.post(f"/api/jobs/{job_id}/cancel").json()
    assert cancelled["cancelled"] is True and cancelled["state"] == "cancelled"
    follower.join(30)
    assert not follower.is_alive() and got[-1]["event"] == "cancelled"
    assert [int(e["id"]) for e in got] == list(range(len(got)))


def test_workers_healthz_and_openapi(web: Web) -> None:
    workers = web.http.get("/api/workers").json()
    assert len(workers) == 1 and workers[0]["answered"] is True
    assert web.http.get("/healthz").status_code == 200
    took_s = []
    for _ in range(20):
        t0 = time.monotonic()
        assert web.http.get("/api/jobs").status_code == 200
        took_s.append(time.monotonic() - t0)
    print(f"GET /api/jobs (a gateway round trip): median {sorted(took_s)[10] * 1000:.1f} ms of 20")
    paths = web.http.get("/openapi.json").json()["paths"]
    for path in (
        "/api/jobs",
        "/api/jobs/{job_id}",
        "/api/jobs/{job_id}/cancel",
        "/api/jobs/{job_id}/events",
        "/api/jobs/{job_id}/result",
        "/api/jobs/{job_id}/export",
        "/api/workers",
        "/healthz",
    ):
        assert path in paths, path
    assert "multipart/form-data" in paths["/api/jobs"]["post"]["requestBody"]["content"]


def _one_line_4xx(resp: httpx.Response, status: int) -> str:
    assert resp.status_code == status, (resp.status_code, resp.text)
    message = resp.json()["message"]
    assert "\n" not in message and "Traceback" not in message
    return message


def test_bad_uploads_and_options_get_one_line_4xx(web: Web) -> None:
    _one_line_4xx(web.submit(data=b"hello, this is not a demonstration\n"), 400)
    _one_line_4xx(web.submit(data=bytes(range(256)) * 64, name="photo.jpg"), 400)
    assert "iterations" in _one_line_4xx(web.submit({"iterations": -1}), 422)
    assert "options" in _one_line_4xx(web.submit("{not json"), 422)
    assert "demo" in _one_line_4xx(web.http.post("/api/jobs", data={"options": "{}"}), 400)
    assert "multipart" in _one_line_4xx(web.http.post("/api/jobs", content=b"x"), 400)


def _raw(port: int, head: bytes, body_chunks: list[bytes] = ()) -> bytes:
    """Send a request's bytes (stopping quietly when the server closes) and read the response's start."""
    with socket.create_connection(("127.0.0.1", port), timeout=20) as sock:
        sock.sendall(head)
        try:
            for chunk in body_chunks:
                sock.sendall(chunk)
        except OSError:
            pass
        return sock.recv(65536)


def test_an_oversized_upload_is_refused_before_it_is_read(web: Web) -> None:
    boundary = b"b0undary"
    head = (
        b"POST /api/jobs HTTP/1.1\r\nHost: x\r\nContent-Type: multipart/form-data; boundary="
        + boundary
        + b"\r\nContent-Length: 1000000000\r\n\r\n"
    )
    assert _raw(web.port, head).startswith(b"HTTP/1.1 413")  # no body sent at all: refused on the header
    chunked = head.replace(b"Content-Length: 1000000000", b"Transfer-Encoding: chunked")
    part = b"--" + boundary + b'\r\nContent-Disposition: form-data; name="demo"; filename="big.csv"\r\n\r\n'
    filler = b"1,2,3,4,5,6,7\n" * 4096
    chunks = [b"%x\r\n%s\r\n" % (len(c), c) for c in [part] + [filler] * 20]  # ~1.1 MB, no Content-Length
    assert _raw(web.port, chunked, chunks).startswith(b"HTTP/1.1 413")
    assert web.http.get("/healthz").status_code == 200  # nothing else disturbed


def test_unknown_and_invalid_job_ids(web: Web) -> None:
    assert "job-0123456789abcdef" in _one_line_4xx(web.http.get("/api/jobs/job-0123456789abcdef"), 404)
    _one_line_4xx(web.http.get("/api/jobs/job-0123456789abcdef/events"), 404)
    _one_line_4xx(web.http.post("/api/jobs/job-0123456789abcdef/cancel"), 404)
    _one_line_4xx(web.http.get("/api/jobs/bad..id/result"), 400)


def test_a_stalled_sse_client_disturbs_no_other(web: Web) -> None:
    """A client that asks for a running job's events and never reads; others follow their jobs to the end."""
    resp = web.submit({"iterations": 20, "seed": 5})
    job_id = resp.json()["job_id"]
    stalled = socket.socket()
    stalled.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1024)
    stalled.connect(("127.0.0.1", web.port))
    stalled.sendall(f"GET /api/jobs/{job_id}/events HTTP/1.1\r\nHost: x\r\n\r\n".encode())
    try:
        events = web.events(job_id)
        assert events[-1]["event"] == "finished"
        assert web.http.get("/healthz").status_code == 200
    finally:
        stalled.close()


def test_token_and_flood_on_a_guarded_server(stack: tuple[str, Path], tmp_path: Path) -> None:
    endpoint, config = stack
    token_file = tmp_path / "token"
    token_file.write_text(TOKEN + "\n")
    port = free_tcp_port()
    args = web_args(endpoint, config, port, "--token-file", str(token_file), "--rate-per-s", "2", "--burst", "10")
    with running(args, WEB_READY):
        base = f"http://127.0.0.1:{port}"
        auth = {"Authorization": f"Bearer {TOKEN}"}
        assert httpx.get(f"{base}/api/jobs").status_code == 401
        assert httpx.get(f"{base}/api/jobs", headers={"Authorization": "Bearer wrong"}).status_code == 401
        assert httpx.get(f"{base}/healthz").status_code == 200
        assert httpx.get(f"{base}/api/jobs", headers=auth).status_code == 200
        # the pages: a browser trades the token for a SameSite=Strict, HttpOnly cookie at /login (from its own
        # address: its own token bucket)
        with httpx.Client(base_url=base, transport=httpx.HTTPTransport(local_address="127.0.0.3")) as anon:
            page = anon.get("/", headers={"Accept": "text/html"})
            assert page.status_code == 303 and page.headers["location"] == "/login"
            assert anon.get("/login").status_code == 200
            assert anon.post("/login", data={"token": "wrong"}).status_code == 401
            assert anon.post("/login", content=b"token=" + b"x" * 10_000).status_code == 413
            anon.cookies = {"place_web_token": "wrong"}
            assert anon.get("/api/jobs").status_code == 401
            anon.cookies = {}
            login = anon.post("/login", data={"token": TOKEN})
            cookie = login.headers["set-cookie"]
            assert login.status_code == 303 and "httponly" in cookie.lower() and "samesite=strict" in cookie.lower()
            anon.cookies = login.cookies
            home = anon.get("/")
            assert home.status_code == 200 and "Submit a demonstration" in home.text
            assert anon.get("/api/jobs").status_code == 200
        flood = httpx.Client(base_url=base, headers=auth, transport=httpx.HTTPTransport(local_address="127.0.0.2"))
        codes = [flood.get("/openapi.json") for _ in range(30)]
        shed = [r for r in codes if r.status_code == 429]
        assert len(shed) >= 15 and int(shed[0].headers["retry-after"]) >= 1
        assert httpx.get(f"{base}/api/jobs", headers=auth).status_code == 200  # another client is served meanwhile
        flood.close()


def test_a_non_loopback_listen_without_a_token_is_refused(stack: tuple[str, Path]) -> None:
    endpoint, config = stack
    proc = start_service(["-m", "placectl.web.service", "--listen", "0.0.0.0:1", "--connect", endpoint])
    proc.wait(timeout=30)
    with pytest.raises(RuntimeError):
        wait_for_line(proc, WEB_READY, timeout_s=0.1)
    assert stop_process(proc) == 3


def test_a_stalled_sse_client_is_dropped_after_the_send_timeout(stack: tuple[str, Path], done_job) -> None:
    """The stall is a fake: an ASGI ``send`` that never completes after the first event, as uvicorn's send
    waits when a client's TCP window is full (causing that for real needs ~100 kB of unread events, more
    than a test job makes). The stream, its subscription, the link and the gateway are real."""
    endpoint, config = stack
    session = connect_session([endpoint], config_path=config)
    try:
        link = GatewayLink(session, "web", 10.0)

        async def scenario():
            stream = EventStream(link, "web", done_job[0], 0, max_buffered=8, poll_s=5.0)
            await stream.open()
            sent: list[dict] = []

            async def send(message: dict) -> None:
                sent.append(message)
                if len(sent) >= 2:  # the headers and one event went out; then the window is full
                    await asyncio.Event().wait()

            async def receive() -> dict:
                await asyncio.Event().wait()
                return {}

            await asyncio.wait_for(SSEResponse(stream, send_timeout_s=0.3)({"type": "http"}, receive, send), 20)
            return sent, stream

        sent, stream = asyncio.run(scenario())
    finally:
        session.close()
    assert len(sent) == 2 and sent[1]["body"].startswith(b"id: 0\n")
    assert stream._sub is None  # unsubscribed: nothing of it is left behind


def test_without_a_gateway_healthz_and_the_routes_say_503(router: str, zenoh_config_file: Path) -> None:
    """A router with no gateway behind it: healthz is 503, a request is 503 with the client library's line."""
    port = free_tcp_port()
    args = web_args(router, zenoh_config_file, port, "--gateway-timeout-s", "0.5")
    with running(args, WEB_READY):
        base = f"http://127.0.0.1:{port}"
        health = httpx.get(f"{base}/healthz", timeout=30)
        assert health.status_code == 503 and health.json()["ok"] is False
        assert "gateway" in _one_line_4xx(httpx.get(f"{base}/api/jobs", timeout=30), 503)
