"""``placectl up`` as a user runs it: every service comes up, clients reach it, SIGTERM leaves nothing behind."""

from __future__ import annotations

import importlib.util
import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest
from zenoh_helpers import free_tcp_port, service_env

from placectl.errors import ExitCode

pytestmark = pytest.mark.zenoh

READY_TIMEOUT_S = 45.0
SERVICE_LINE = re.compile(r"^(?P<name>\S+)\s+PID (?P<pid>\d+)\s+(?P<module>\S+)")


def cli(*args: str, timeout: float = 30) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "placectl", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=service_env(),
        stdin=subprocess.DEVNULL,
    )


def alive(pid: int) -> bool:
    """The PID exists and runs placectl (not a reused PID, not a zombie)."""
    try:
        cmdline = Path(f"/proc/{pid}/cmdline").read_bytes()
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return b"placectl" in cmdline and state != "Z"


def log_tail(path: Path) -> str:
    return path.read_text(errors="replace")[-3000:] if path.exists() else "(no log)"


def wait_ready(proc: subprocess.Popen, stderr: Path, timeout_s: float = READY_TIMEOUT_S) -> None:
    deadline = time.monotonic() + timeout_s
    while "ready in" not in stderr.read_text():
        assert proc.poll() is None, f"placectl up exited with {proc.returncode}:\n{stderr.read_text()}"
        assert time.monotonic() < deadline, f"placectl up not ready within {timeout_s} s:\n{stderr.read_text()}"
        time.sleep(0.05)


def test_up_starts_every_service_serves_clients_and_stops_them_all_on_sigterm(tmp_path: Path) -> None:
    port, web_port = free_tcp_port(), free_tcp_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    out, err = tmp_path / "up.stdout", tmp_path / "up.stderr"
    argv = [
        sys.executable,
        "-m",
        "placectl",
        "up",
        "--workers",
        "1",
        "--listen",
        endpoint,
        "--db",
        str(tmp_path / "jobs.sqlite3"),
        "--run-dir",
        str(tmp_path / "run"),
        "--web-listen",
        f"127.0.0.1:{web_port}",
    ]
    t0 = time.monotonic()
    with open(out, "wb") as so, open(err, "wb") as se:
        up = subprocess.Popen(
            argv, stdout=so, stderr=se, env=service_env(), stdin=subprocess.DEVNULL, start_new_session=True
        )
    pids: dict[str, int] = {}
    try:
        wait_ready(up, err)
        print(f"placectl up ready after {time.monotonic() - t0:.1f} s (process start included)")
        for line in out.read_text().splitlines():
            m = SERVICE_LINE.match(line)
            assert m, f"not a service line: {line!r}"
            pids[m["name"]] = int(m["pid"])
        expected = {"router", "gateway", "encoder", "worker-1", "web"}
        if importlib.util.find_spec("placectl.learner.service") is not None:
            expected.add("learner")
        else:
            assert "no learner" in err.read_text()
        assert set(pids) == expected, out.read_text()
        dead = [name for name, pid in pids.items() if not alive(pid)]
        assert not dead, (
            f"{dead} not running: "
            + "".join(f"\n--- {name}.log:\n{log_tail(tmp_path / 'run' / f'{name}.log')}" for name in dead)
            + f"\n--- placectl up's stderr:\n{err.read_text()[-3000:]}"
        )
        for name in pids:
            assert (tmp_path / "run" / f"{name}.log").exists()

        workers = cli("workers", "--json", "--connect", endpoint)
        assert workers.returncode == 0, workers.stderr
        listed = json.loads(workers.stdout)
        assert len(listed) == 1 and listed[0]["answered"] and listed[0]["pid"] == pids["worker-1"], listed
        assert listed[0]["host"] == socket.gethostname()
        jobs = cli("list", "--json", "--connect", endpoint)
        assert jobs.returncode == 0 and json.loads(jobs.stdout) == [], jobs.stderr
        url = f"http://127.0.0.1:{web_port}/"
        assert f"the dashboard and web API (place-web) at {url}" in err.read_text()
        with urllib.request.urlopen(url + "healthz", timeout=10) as health:  # place-web reaches the gateway
            assert health.status == 200
        submitted = cli("submit", "placectl/examples/demo_noisy.csv", "--json", "--connect", endpoint)
        assert submitted.returncode == 0, submitted.stderr
        job_id = json.loads(submitted.stdout)["job_id"]
        with urllib.request.urlopen(url + "api/jobs", timeout=10) as listing:  # the web user is the CLI's user
            assert [j["job_id"] for j in json.load(listing)] == [job_id]

        busy = cli(
            "up",
            "--workers",
            "0",
            "--listen",
            endpoint,
            "--db",
            str(tmp_path / "other.sqlite3"),
            "--run-dir",
            str(tmp_path / "run2"),
            "--no-web",
        )
        lines = [line for line in busy.stderr.splitlines() if line.strip()]
        assert busy.returncode == ExitCode.UNAVAILABLE and len(lines) == 1 and "already in use" in lines[0], busy.stderr
        assert not (tmp_path / "run2").exists()

        t1 = time.monotonic()
        os.kill(up.pid, signal.SIGTERM)
        assert up.wait(timeout=40) == 0, err.read_text()
        print(f"placectl up stopped {len(pids)} services in {time.monotonic() - t1:.1f} s")
    finally:
        if up.poll() is None:
            os.kill(up.pid, signal.SIGKILL)
            up.wait()
        for pid in pids.values():  # never leave a service behind, even when the test failed
            if alive(pid):
                os.kill(pid, signal.SIGKILL)
    left = [name for name, pid in pids.items() if alive(pid)]
    assert not left, f"still running after SIGTERM: {left}\n{err.read_text()}"
    for name in pids:
        log = (tmp_path / "run" / f"{name}.log").read_text()
        assert "stopped" in log and "Traceback" not in log, f"{name}: {log}"
    assert "stopped" in err.read_text().splitlines()[-1]


def test_up_refuses_bad_options() -> None:
    cases = (
        (("--workers", "-1"), "--workers must be"),
        (("--listen", "nonsense"), "--listen"),
        (("--restart-burst", "-1"), "--restart-burst must be between 0 and 1000"),
        (("--restart-backoff-s", "40"), "--restart-backoff-s (40) must not exceed --restart-max-backoff-s (30)"),
        (("--web-listen", "nonsense"), "--web-listen must be HOST:PORT"),
        (("--web-listen", "127.0.0.1:99999"), "--web-listen must be HOST:PORT with a port 1-65535"),
    )
    for args, message in cases:
        proc = cli("up", *args)
        lines = [line for line in proc.stderr.splitlines() if line.strip()]
        assert proc.returncode == ExitCode.BAD_INPUT and len(lines) == 1 and message in lines[0], proc.stderr
