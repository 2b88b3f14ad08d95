"""``placectl up``'s state file, ``<run-dir>/up.json``: what it runs and what is down, for other commands.

``up`` writes it once every service is ready and again whenever a service changes state (an exit, a
restart, ready again, given up on), each time whole and atomically (a temporary file in the same
directory, then ``os.replace``), and removes it when it stops. Its ``services`` entries (one per
service, in the order of the start)::

    {"name": "worker-1", "kind": "worker", "module": ..., "pid": 4242, "log": ".placectl/run/worker-1.log",
     "state": "running" | "starting" | "restarting" | "gave up" | "exited",
     "restarts": 1, "last_exit": "SIGKILL" | "code 1" | null, "restart_at": 1766068800.5 | null (Unix time)}

``placectl workers`` and ``placectl status`` read it (:func:`local_stack_state`) from ``PLACE_UP_RUN_DIR``,
else ``.placectl/run`` (``up``'s default ``--run-dir``), when the endpoint they connect to is the one the
file names and the ``up`` that wrote it still runs; they add one line for each service that is not running
(:func:`down_lines`).
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
import time
from collections.abc import Mapping
from pathlib import Path

STATE_FILE = "up.json"
RUN_DIR_ENV = "PLACE_UP_RUN_DIR"
DEFAULT_CONNECT = "tcp/127.0.0.1:7447"


def write_state(run_dir: Path, info: Mapping) -> None:
    """Replace ``<run_dir>/up.json`` with ``info`` (and up's PID, the time) in one step; nothing on an OSError."""
    doc = {**info, "up_pid": os.getpid(), "written_at": time.time()}
    try:
        fd, tmp = tempfile.mkstemp(prefix=".up.", suffix=".json", dir=run_dir)
    except OSError:
        return
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump(doc, f, indent=1)
        os.replace(tmp, run_dir / STATE_FILE)
    except OSError:
        with contextlib.suppress(OSError):
            os.unlink(tmp)


def clear_state(run_dir: Path) -> None:
    with contextlib.suppress(OSError):
        (run_dir / STATE_FILE).unlink()


def _pid_alive(pid: object) -> bool:
    if not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def read_state(run_dir: Path) -> dict | None:
    """The state file's content; None if there is none, it is not readable JSON, or its ``up`` is gone."""
    try:
        doc = json.loads((run_dir / STATE_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(doc, dict) or not isinstance(doc.get("services"), list) or not _pid_alive(doc.get("up_pid")):
        return None
    return doc


def local_stack_state(connect: str | None, environ: Mapping[str, str] | None = None) -> dict | None:
    """The state of the ``placectl up`` whose router a command reaches through ``connect`` (comma-separated
    endpoints; None: the default endpoint), or None if there is no such ``up`` here."""
    env = os.environ if environ is None else environ
    state = read_state(Path(env.get(RUN_DIR_ENV) or ".placectl/run"))
    if state is None:
        return None
    endpoints = [e.strip() for e in (connect or DEFAULT_CONNECT).split(",") if e.strip()]
    return state if state.get("endpoint") in endpoints else None


def down_lines(state: Mapping, now_s: float | None = None) -> list[str]:
    """One line for each service of ``state`` that is not running, e.g.
    ``worker-1: restarting (exited: SIGKILL), restart 2 in 0.4 s; log .placectl/run/worker-1.log``."""
    now_s = time.time() if now_s is None else now_s
    lines = []
    for svc in state.get("services", []):
        if not isinstance(svc, Mapping):
            continue
        what = svc.get("state")
        if what in ("running", None):
            continue
        restarts, last = svc.get("restarts") or 0, svc.get("last_exit") or "unknown status"
        if what == "restarting":
            at = svc.get("restart_at")
            when = f" in {max(0.0, at - now_s):.1f} s" if isinstance(at, (int, float)) else ""
            text = f"restarting (exited: {last}), restart {restarts}{when}"
        elif what == "starting":
            text = f"starting again (PID {svc.get('pid')}, restart {restarts}; exited: {last}), not ready yet"
        elif what == "gave up":
            text = f"down: gave up on it after {restarts} restart(s) (last exit: {last})"
        else:
            text = f"down ({what})"
        lines.append(f"{svc.get('name')}: {text}; log {svc.get('log')}")
    return lines
