"""Start and stop real placectl processes (router, services) for tests.

Processes run as ``sys.executable -m <module>`` (the interpreter running the tests, so no PATH or
console-script install is needed) in a new session, with stderr captured to a temp file whose path
is ``proc.stderr_path``. :func:`stop_process` stops one process by its PID (SIGTERM, then SIGKILL
after a timeout) and prints its stderr, which pytest shows when a test fails. PLACE_* and ZENOH_*
variables of the calling environment are not inherited. Multicast scouting is off: placectl's config
builder turns it off, and :func:`write_zenoh_config` writes a json5 file that says so explicitly.

:func:`start_router` / :func:`running_router` start a place-router on a free port (retrying when the
port was taken meanwhile); :func:`running` starts any service and waits for its ready line.
"""

from __future__ import annotations

import contextlib
import os
import random
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path

READY_TIMEOUT_S = 30.0
STOP_TIMEOUT_S = 10.0
ROUTER_READY = "place-router listening on"
ENCODER_READY = "place-encoder serving"
TEST_ZENOH_CONFIG = """{
  // placectl tests: no multicast discovery, explicit endpoints only
  scouting: { multicast: { enabled: false } },
}
"""


LOWEST_TEST_PORT = 10000


def ephemeral_ports() -> tuple[int, int]:
    """The kernel's range of ephemeral ports (Linux: /proc/sys/net/ipv4/ip_local_port_range)."""
    try:
        low, high = Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split()
        return int(low), int(high)
    except (OSError, ValueError):
        return 32768, 60999


def free_tcp_port() -> int:
    """A TCP port on 127.0.0.1 that is free now, drawn at random below the kernel's ephemeral range.

    A port the kernel hands out for ``bind(0)`` is one it also hands to outgoing connections as their
    local port, and the suite makes hundreds (every zenoh session): such a port, free a moment ago, can be
    taken before the caller's service binds it (seen: ``placectl up``'s web port). Below the range only
    another test drawing the same port takes it (1 in about 20,000). Falls back to ``bind(0)`` where the
    range starts too low to leave room."""
    low, _ = ephemeral_ports()
    rng = random.SystemRandom()
    for _ in range(100 if low - LOWEST_TEST_PORT >= 1000 else 0):
        port = rng.randrange(LOWEST_TEST_PORT, low)
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
            try:
                sock.bind(("127.0.0.1", port))
            except OSError:
                continue
            return port
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def write_zenoh_config(path: Path) -> Path:
    """A json5 zenoh config for tests (multicast scouting off)."""
    path.write_text(TEST_ZENOH_CONFIG, encoding="utf-8")
    return path


def service_env(extra: Mapping[str, str] | None = None) -> dict[str, str]:
    """The test process's environment without PLACE_* / ZENOH_* settings, plus ``extra``."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PLACE_", "ZENOH_"))}
    env["PYTHONUNBUFFERED"] = "1"
    env.update(extra or {})
    return env


def start_service(args: Sequence[str], env: Mapping[str, str] | None = None) -> subprocess.Popen:
    """Run ``sys.executable *args`` in its own session; stderr goes to ``proc.stderr_path``."""
    fd, stderr_path = tempfile.mkstemp(prefix="placectl-test-", suffix=".stderr")
    with os.fdopen(fd, "wb") as stderr_file:
        proc = subprocess.Popen(
            [sys.executable, *args],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=stderr_file,
            env=service_env(env),
            start_new_session=True,
        )
    proc.stderr_path = stderr_path  # type: ignore[attr-defined]
    return proc


def stderr_text(proc: subprocess.Popen) -> str:
    """What the process has written to stderr so far."""
    return Path(proc.stderr_path).read_text(encoding="utf-8", errors="replace")  # type: ignore[attr-defined]


def wait_for_line(proc: subprocess.Popen, text: str, timeout_s: float = READY_TIMEOUT_S) -> None:
    """Wait until ``text`` appears in the process's stderr; fail if it exits or the time runs out."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if text in stderr_text(proc):
            return
        if proc.poll() is not None:
            raise RuntimeError(f"{proc.args} exited with {proc.returncode} before {text!r}:\n{stderr_text(proc)}")
        time.sleep(0.02)
    raise TimeoutError(f"{proc.args} did not print {text!r} within {timeout_s} s:\n{stderr_text(proc)}")


def stop_process(proc: subprocess.Popen, timeout_s: float = STOP_TIMEOUT_S) -> int:
    """SIGTERM the PID, SIGKILL after ``timeout_s``; print its stderr; return its exit code."""
    if proc.poll() is None:
        with contextlib.suppress(ProcessLookupError):
            os.kill(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.kill(proc.pid, signal.SIGKILL)
            proc.wait(timeout=timeout_s)
            print(f"--- {proc.args}: did not stop on SIGTERM within {timeout_s} s, killed")
    print(f"--- stderr of {proc.args} (exit {proc.returncode}):\n{stderr_text(proc)}")
    with contextlib.suppress(OSError):
        os.unlink(proc.stderr_path)  # type: ignore[attr-defined]
    return int(proc.returncode)


@contextlib.contextmanager
def running(
    args: Sequence[str], ready_line: str, env: Mapping[str, str] | None = None, *, expect_exit: int | None = 0
) -> Iterator[subprocess.Popen]:
    """Start a process, wait for its ready line, yield it, stop it (even on failure)."""
    proc = start_service(args, env)
    try:
        wait_for_line(proc, ready_line)
        yield proc
    finally:
        code = stop_process(proc)
    if expect_exit is not None:
        assert code == expect_exit, f"{args} exited with {code}, expected {expect_exit}"


def start_router(config_path: Path | None = None, attempts: int = 5) -> tuple[subprocess.Popen, str]:
    """Start a place-router on a free port of 127.0.0.1 and wait until it listens: (process, endpoint).

    A port found free can still be taken before the router binds it (another test drawing the same one,
    free_tcp_port): then it starts again on another port.
    """
    for attempt in range(attempts):
        endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
        args = ["-m", "placectl.router", "--listen", endpoint]
        if config_path is not None:
            args += ["--config", str(config_path)]
        proc = start_service(args)
        try:
            wait_for_line(proc, f"{ROUTER_READY} {endpoint}")
            return proc, endpoint
        except RuntimeError:
            stop_process(proc)
            if attempt + 1 == attempts or "Address already in use" not in str(sys.exc_info()[1]):
                raise
        except BaseException:
            stop_process(proc)
            raise
    raise AssertionError("unreachable")


@contextlib.contextmanager
def running_router(config_path: Path | None = None) -> Iterator[str]:
    """A place-router for the duration of the block; yields its endpoint; must exit 0 on SIGTERM."""
    proc, endpoint = start_router(config_path)
    try:
        yield endpoint
    finally:
        code = stop_process(proc)
    assert code == 0, f"place-router exited with {code} after SIGTERM, expected 0"


def encoder_args(endpoint: str, config_path: Path | None = None, *extra: str) -> list[str]:
    """Command line of a place-encoder connected to ``endpoint``."""
    args = ["-m", "placectl.encoder.service", "--connect", endpoint, *extra]
    if config_path is not None:
        args += ["--config", str(config_path)]
    return args


def wait_until(
    predicate: Callable[[], object],
    what: str,
    timeout_s: float = 30.0,
    every_s: float = 0.02,
    detail: Callable[[], object] | None = None,
):
    """Poll ``predicate`` every ``every_s`` until it returns something true (returned); an AssertionError
    naming ``what`` (and ``detail()``: what was seen instead) after ``timeout_s`` (a test failure; callers
    that may wait in vain suppress it)."""
    deadline = time.monotonic() + timeout_s
    while not (value := predicate()):
        if time.monotonic() >= deadline:
            seen = "" if detail is None else f" (seen: {detail()!r})"
            raise AssertionError(f"{what} within {timeout_s} s{seen}")
        time.sleep(every_s)
    return value
