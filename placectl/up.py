"""``placectl up``: the embedded local default - every placectl service as a separate process on this machine.

    placectl up [--workers N] [--listen tcp/127.0.0.1:7447] [--db .placectl/jobs.sqlite3] [--run-dir .placectl/run]

Starts, each as ``sys.executable -m <module>`` (on Linux through placectl.local_processes' launcher, which
sets the parent-death signal first) in a new session with stdout and stderr going to ``<run-dir>/<name>.log``:

    router      placectl.router              listens on --listen (127.0.0.1 by default)
    gateway     placectl.gateway.service     --db
    encoder     placectl.encoder.service
    worker-<i>  placectl.sim_worker.service  N of them (default: one per core)
    learner     placectl.learner.service     only if that module is installed; otherwise up says so

Every service connects to the router (``--connect``, and PLACE_ZENOH_CONNECT for the learner); multicast
scouting stays off (placectl's config builder). Ready means (placectl.local_stack): the router accepts
up's own zenoh session; the gateway's, the encoder's, each worker's and the learner's liveliness token is
visible on it (no log is read for that). Then one line per service with its PID,
and ``up`` stays in the foreground, restarting a service that exits (placectl.supervisor, by the policy of
placectl.restart_policy: 0.5 s doubling to 30 s, given up on after 5 restarts within 120 s; the router or
the gateway given up on stops everything, exit 4) and keeping ``<run-dir>/up.json`` (placectl.up_state)
up to date for ``placectl workers`` / ``status``. SIGINT (Ctrl-C) or SIGTERM stops the services by PID in
the reverse order of their start (learner, workers, encoder, gateway, router): SIGTERM, then SIGKILL after
``stop_timeout_s``; exit 0. The children also get SIGTERM if ``up`` itself is killed (Linux
PR_SET_PDEATHSIG). A busy router port: :class:`~placectl.errors.UnavailableError` (exit 4) before anything
starts.

Only the children's PIDs are ever signalled (never a process group or a name).
"""

from __future__ import annotations

import contextlib
import json
import signal
import sys
import threading
from collections.abc import Iterator

from placectl.errors import UnavailableError
from placectl.local_stack import LocalStack
from placectl.restart_policy import exit_text
from placectl.supervisor import StackSupervisor
from placectl.up_config import DEFAULT_DB, DEFAULT_RUN_DIR, MAX_WORKERS, UpConfig, default_workers
from placectl.up_state import clear_state, write_state

__all__ = ["DEFAULT_DB", "DEFAULT_RUN_DIR", "MAX_WORKERS", "LocalStack", "UpConfig", "default_workers", "run_up"]


@contextlib.contextmanager
def stop_signals() -> Iterator[threading.Event]:
    """An event set by SIGINT or SIGTERM while the block runs (the previous handlers are restored)."""
    stop = threading.Event()
    previous = {signum: signal.signal(signum, lambda *_: stop.set()) for signum in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def ready_lines(stack: LocalStack) -> list[str]:
    width = max(len(s.name) for s in stack.services)
    lines = []
    for s in stack.services:
        what = {"router": stack.config.listen, "gateway": f"db {stack.config.db}", "web": stack.config.web_url or ""}
        what = what.get(s.kind, "")
        status = f"  ({s.note})" if s.note else ""
        lines.append(f"{s.name:<{width}}  PID {s.pid:<7d}  {s.module:<28}  {what:<24}  log {s.log}{status}".rstrip())
    return lines


def run_up(config: UpConfig, *, as_json: bool = False) -> int:
    """``placectl up``: start everything, print it, look after it until SIGINT/SIGTERM, stop everything; the
    exit code."""
    stack = LocalStack(config)
    say = stack._say
    stack.check_ports()  # before any message: a busy port is one line, exit 4
    with stop_signals() as stop:
        say(
            f"starting the router on {config.listen}, gateway (db {config.db}), encoder, {config.workers} sim worker(s)"
            f"{', web' if config.web else ''}{', learner' if stack.want_learner else ''}; logs in {config.run_dir}"
        )
        if not stack.start(stop):
            return 0
        info = {
            "endpoint": stack.endpoint,
            "listen": config.listen,
            "db": str(config.db),
            "run_dir": str(config.run_dir),
            "ready_s": round(stack.ready_s or 0.0, 3),
            "learner": stack.want_learner,
            "web": config.web_url,
        }
        supervisor = StackSupervisor(
            stack,
            config.restart,
            on_change=lambda: write_state(config.run_dir, state(supervisor, info)),
            token_grace_s=config.token_grace_s,
        )
        write_state(config.run_dir, state(supervisor, info))
        if as_json:
            json.dump({**info, "services": stack.describe()}, sys.stdout)
            sys.stdout.write("\n")
        else:
            for line in ready_lines(stack):
                print(line)
        sys.stdout.flush()
        web = f"; the dashboard and web API (place-web) at {config.web_url}" if config.web else ""
        say(
            f"ready in {stack.ready_s:.1f} s; clients connect to {stack.endpoint} (--connect / PLACE_ZENOH_CONNECT)"
            f"{web}; "
            f"a service that exits is restarted ({restart_text(config)}); Ctrl-C or SIGTERM stops everything"
        )
        fatal = supervisor.run(stop)
        say("stopping" if fatal is None else f"gave up on {fatal.name}; stopping everything")
        for svc, code in stack.stop():
            if code not in (0, None) and not svc.exit_reported:
                say(f"{svc.name} (PID {svc.pid}) exited with code {code} on stop (log {svc.log})")
        clear_state(config.run_dir)
    say("stopped")
    if fatal is not None:
        policy = config.restart
        raise UnavailableError(
            f"gave up on {fatal.name}: it exited ({exit_text(fatal.proc.returncode)}) again after {policy.burst} "
            f"restart(s) within {policy.window_s:g} s (its last output: {fatal.last_line()}); "
            f"everything was stopped (log {fatal.log})"
        )
    return 0


def state(supervisor: StackSupervisor, info: dict) -> dict:
    """What the state file holds (placectl.up_state)."""
    return {**info, "services": supervisor.describe()}


def restart_text(config: UpConfig) -> str:
    p = config.restart
    if p.burst == 0:
        return "no: --restart-burst 0"
    return (
        f"after {p.backoff_s:g} s, doubling to {p.max_backoff_s:g} s; given up on after {p.burst} restart(s) "
        f"within {p.window_s:g} s"
    )
