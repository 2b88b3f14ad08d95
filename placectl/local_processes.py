"""The pieces of ``placectl up`` that concern one child process: its endpoint, a free port, the Linux
parent-death signal, and :class:`Service` (a child and the liveliness token that says it is ready).

Parent-death signal without ``preexec_fn`` (which is not safe once ``up`` runs zenoh's threads, and
``up`` spawns the services after it has opened its session to the router): on Linux each child is
started as ``python -m placectl.local_processes <up's pid> <module> [args]``, which asks Linux to
SIGTERM it when ``up`` dies (PR_SET_PDEATHSIG), exits if ``up`` is already gone, and then runs
``<module>`` as ``python -m <module>`` would, in the same process (same PID).
"""

from __future__ import annotations

import ctypes
import errno
import os
import re
import runpy
import signal
import socket
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from placectl.errors import OptionError, UnavailableError

_ENDPOINT = re.compile(r"^(?P<proto>[a-z0-9]+)/(?P<host>\[[0-9a-fA-F:.]+\]|[^:/\[\]]+):(?P<port>\d{1,5})$")
_PR_SET_PDEATHSIG = 1
UP_MARK = "placectl up: "  # how the lines up appends to a service's log begin
LAUNCHER = "placectl.local_processes"  # python -m LAUNCHER <parent pid> <module> [args]


def connect_endpoint(listen: str) -> str:
    """The endpoint the services connect to for a router listening on ``listen``; OptionError if malformed.

    A wildcard address (0.0.0.0, [::]) is reached through the loopback address."""
    m = _ENDPOINT.match(listen.strip())
    if m is None:
        raise OptionError(f"--listen {listen!r}: expected <protocol>/<address>:<port>, e.g. tcp/127.0.0.1:7447")
    port = int(m["port"])
    if not 1 <= port <= 65535:
        raise OptionError(f"--listen {listen!r}: the port must be between 1 and 65535 (the services must know it)")
    host = {"0.0.0.0": "127.0.0.1", "[::]": "[::1]"}.get(m["host"], m["host"])
    return f"{m['proto']}/{host}:{port}"


def check_port_free(listen: str) -> None:
    """UnavailableError (exit 4) if a TCP ``listen`` endpoint's port is already taken on this machine."""
    m = _ENDPOINT.match(listen.strip())
    if m is None or m["proto"] != "tcp":
        return  # other transports: the router's own error will tell
    check_tcp_port_free(
        m["host"].strip("[]"),
        int(m["port"]),
        what=listen,
        busy="(another `placectl up` or place-router?); stop it, or choose a free port with --listen "
        "tcp/127.0.0.1:<port>",
        other="choose another address with --listen",
    )


def check_tcp_port_free(host: str, port: int, *, what: str, busy: str, other: str) -> None:
    """UnavailableError (exit 4) naming ``what`` if (host, port) cannot be bound: ``busy`` says what to do when
    the port is in use, ``other`` on any other error."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as the router binds: TIME_WAIT is no conflict
        try:
            sock.bind((host, port))
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise UnavailableError(f"cannot listen on {what}: port {port} is already in use {busy}") from None
            raise UnavailableError(f"cannot listen on {what}: {exc.strerror}; {other}") from None


def set_parent_death_signal(parent_pid: int) -> None:
    """Linux: SIGTERM this process when its parent dies; exit at once if the parent (``parent_pid``) is gone."""
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    except (OSError, AttributeError):
        return
    if os.getppid() != parent_pid:  # up died before prctl
        os._exit(1)


def child_command(module: str, args: Sequence[str]) -> list[str]:
    """The command line of a child running ``module``: through this module's launcher on Linux."""
    if not sys.platform.startswith("linux"):
        return [sys.executable, "-m", module, *args]
    return [sys.executable, "-m", LAUNCHER, str(os.getpid()), module, *args]


@dataclass
class Service:
    """One child process and how to tell that it is ready."""

    name: str
    module: str
    args: list[str]
    log: Path
    kind: str  # router | gateway | encoder | worker | learner | web
    optional: bool = False
    proc: subprocess.Popen | None = None
    ready: bool = False
    token: str | None = None  # the liveliness key or selector whose token means ready; None: ready once reached
    http: tuple[str, int] | None = None  # (host, port) that accepting a TCP connection means ready (place-web)
    note: str = ""
    started_at: float = 0.0
    ready_after_s: float | None = None
    exit_reported: bool = False

    @property
    def pid(self) -> int | None:
        return None if self.proc is None else self.proc.pid

    def log_text(self) -> str:
        try:
            return self.log.read_text(encoding="utf-8", errors="replace")
        except OSError:
            return ""

    def last_line(self) -> str:
        """The last line the service wrote (not the ``placectl up:`` lines up appends to its log)."""
        lines = [t for line in self.log_text().splitlines() if (t := line.strip()) and not t.startswith(UP_MARK)]
        return lines[-1] if lines else "(no output)"

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None


def main(argv: Sequence[str] | None = None) -> None:
    """``python -m placectl.local_processes <parent pid> <module> [args...]``: see the module."""
    argv = sys.argv[1:] if argv is None else list(argv)
    parent_pid, module, *args = argv
    set_parent_death_signal(int(parent_pid))
    sys.argv = [module, *args]
    runpy.run_module(module, run_name="__main__", alter_sys=True)


if __name__ == "__main__":
    main()
