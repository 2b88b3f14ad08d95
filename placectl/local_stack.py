"""The services of ``placectl up`` as child processes: start them in order, wait until each is ready
(its liveliness token, seen on ``up``'s own session to the router), watch them, stop them by PID.

Ready means: the router accepts ``up``'s session; the gateway's, the encoder's, each worker's and the
learner's liveliness token is visible on the router (keys from schemas/keys.py; each service declares its
token only once it serves). No process's output is read to decide that. The learner starts once the
gateway's token is up (it claims jobs from the gateway). A learner that runs but shows no token within
``OPTIONAL_GRACE_S`` does not hold up the rest.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence

import zenoh

from placectl.errors import InputError, PlaceError, UnavailableError
from placectl.local_processes import Service, check_port_free, check_tcp_port_free, child_command, connect_endpoint
from placectl.schemas.keys import (
    alive_selector,
    token_key,
    tokens_selector,
)
from placectl.settings_util import default_worker_id
from placectl.transport.liveliness import TokenWatch
from placectl.up_config import LEARNER_MODULE, UpConfig, child_env, learner_available, plan_services, web_address

OPTIONAL_GRACE_S = 15.0  # the learner: alive this long without a token counts as started
POLL_S = 0.05  # how often the children are checked for an early exit while waiting for tokens
CONNECT_TRY_S = 1.0  # one attempt at up's session to the router while it starts
READY_ROLES = ("gateway", "encoder", "learner")  # services whose readiness is any token of their role


def accepts_connections(host: str, port: int, timeout_s: float = 0.2) -> bool:
    """Whether something accepts TCP connections on (host, port): place-web serves HTTP there."""
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            return True
    except OSError:
        return False


class LocalStack:
    """The services of ``placectl up``: :meth:`start`, then placectl.supervisor watches them, :meth:`stop`."""

    def __init__(
        self, config: UpConfig, *, say: Callable[[str], None] | None = None, environ: Mapping[str, str] | None = None
    ) -> None:
        config.check()
        self.config = config
        self.endpoint = connect_endpoint(config.listen)
        self.services: list[Service] = []
        self._say = say or (lambda text: print(f"placectl up: {text}", file=sys.stderr, flush=True))
        self._env = child_env(os.environ if environ is None else environ, self.endpoint)
        self.want_learner = learner_available() if config.learner is None else config.learner
        self.ready_s: float | None = None
        self.session: zenoh.Session | None = None
        self.watch: TokenWatch | None = None

    def check_ports(self) -> None:
        """UnavailableError (exit 4) if the router's or place-web's port is taken: before anything starts."""
        check_port_free(self.config.listen)
        if self.config.web is not None:
            check_tcp_port_free(
                *web_address(self.config.web),
                what=f"{self.config.web} (place-web)",
                busy="(another `placectl up`?); choose another with --web-listen HOST:PORT, or --no-web",
                other="choose another with --web-listen HOST:PORT, or --no-web",
            )

    def _spawn(self, svc: Service) -> None:
        """Start ``svc`` for the first time (its log truncated) and add it to :attr:`services`."""
        self.launch(svc)
        self.services.append(svc)

    def launch(self, svc: Service, *, append: bool = False) -> None:
        """Start ``svc``'s command (no preexec_fn: safe while up's zenoh session runs its threads); its output
        to its log, appended to what is there if ``append`` (a restart)."""
        svc.log.parent.mkdir(parents=True, exist_ok=True)
        with open(svc.log, "ab" if append else "wb") as log:
            svc.proc = subprocess.Popen(
                child_command(svc.module, svc.args),
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=log,
                env=self._env,
                start_new_session=True,
                close_fds=True,
            )
        svc.started_at = time.monotonic()
        svc.exit_reported = False
        if svc.kind == "worker":
            svc.token = token_key("worker", default_worker_id(pid=svc.proc.pid))  # the child's default id
        else:
            svc.token = tokens_selector(svc.kind) if svc.kind in READY_ROLES else None

    def _failed(self, svc: Service) -> PlaceError:
        code = svc.proc.returncode if svc.proc is not None else None
        return UnavailableError(
            f"{svc.name} ({svc.module}) exited with code {code} while starting: {svc.last_line()} (log {svc.log})"
        )

    def _router_failed(self, router: Service) -> PlaceError:
        text = router.log_text()
        if "Address already in use" in text or "cannot listen" in text:
            return UnavailableError(
                f"cannot listen on {self.config.listen}: the port is already in use (another `placectl up` or "
                "place-router?); stop it, or choose a free port with --listen tcp/127.0.0.1:<port>"
            )
        return self._failed(router)

    def start(self, stop: threading.Event) -> bool:
        """Start every service and wait until all are ready. False if ``stop`` was set meanwhile (then
        everything started is stopped). On a failure everything started is stopped and the PlaceError raised."""
        try:
            return self._start(stop)
        except BaseException:
            self.stop()
            raise

    def _start(self, stop: threading.Event) -> bool:
        t0 = time.monotonic()
        deadline = t0 + self.config.ready_timeout_s
        self.check_ports()
        for flag, directory in (("--db", self.config.db.parent), ("--run-dir", self.config.run_dir)):
            try:
                directory.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise InputError(f"{flag}: cannot create the directory {str(directory)!r}: {exc.strerror}") from None
        plan = plan_services(self.config, self.endpoint, want_learner=self.want_learner)
        router, rest = plan[0], plan[1:]
        self._spawn(router)
        session = self._connect(router, deadline, stop)
        if session is None:
            return self._interrupted()
        self.session = session  # kept until stop: the supervisor follows the tokens on it
        self.watch = TokenWatch(session, alive_selector())
        if not self._start_services(router, rest, self.watch, deadline, stop):
            return self._interrupted()
        self.ready_s = time.monotonic() - t0
        return True

    def _connect(self, router: Service, deadline: float, stop: threading.Event) -> zenoh.Session | None:
        """up's own session to the router, once it listens (None on stop); the router is then ready."""
        from placectl.transport.config import connect_session

        while not stop.is_set():
            if not router.alive():
                raise self._router_failed(router)
            remaining_s = deadline - time.monotonic()
            if remaining_s <= 0:
                raise UnavailableError(
                    f"router did not start within {self.config.ready_timeout_s:g} s: {router.last_line()} "
                    f"(log {router.log})"
                )
            try:
                session = connect_session([self.endpoint], connect_timeout_s=min(CONNECT_TRY_S, remaining_s))
            except UnavailableError:
                continue
            self._mark_ready(router)
            return session
        return None

    def _start_services(
        self, router: Service, rest: Sequence[Service], watch: TokenWatch, deadline: float, stop: threading.Event
    ) -> bool:
        learner = [s for s in rest if s.kind == "learner"]
        for svc in rest:
            if svc.kind != "learner":
                self._spawn(svc)
        gateway = [s for s in self.services if s.kind == "gateway"]
        # The learner claims jobs from the gateway: start it once the gateway's token is up.
        if not self._wait_ready(gateway, watch, deadline, stop):
            return False
        for svc in learner:
            self._spawn(svc)
        if not learner and not self.want_learner:
            self._say(
                f"no learner: {LEARNER_MODULE} is not installed; running without one (submitted jobs stay queued)"
            )
        return self._wait_ready(self.services, watch, deadline, stop)

    def _interrupted(self) -> bool:
        self._say("interrupted while starting; stopping what was started")
        self.stop()
        return False

    def _mark_ready(self, svc: Service) -> None:
        svc.ready = True
        svc.ready_after_s = time.monotonic() - svc.started_at

    def _wait_ready(
        self, services: Sequence[Service], watch: TokenWatch, deadline: float, stop: threading.Event
    ) -> bool:
        """True once each of ``services`` is ready (its token seen); False on stop; PlaceError on an exit or
        when the time runs out. Wakes on every token change, and every POLL_S to notice exits."""
        while not stop.is_set():
            version = watch.version()
            for svc in services:
                if not svc.ready:
                    self._check_one(svc, watch)
            if all(s.ready for s in services):
                return True
            if time.monotonic() > deadline:
                late = [s for s in services if not s.ready]
                names = ", ".join(f"{s.name} ({s.last_line()})" for s in late)
                raise UnavailableError(
                    f"not ready within {self.config.ready_timeout_s:g} s: {names}; logs in {self.config.run_dir}"
                )
            watch.wait_change(version, POLL_S)
        return False

    def _check_one(self, svc: Service, watch: TokenWatch) -> None:
        if not svc.alive():
            if not svc.optional:
                raise self._failed(svc)
            self._say(
                f"{svc.name} exited with code {svc.proc.returncode} while starting: {svc.last_line()} "
                f"(log {svc.log}); running without it"
            )
            svc.exit_reported = svc.ready = True
            svc.note = "exited"
        elif svc.http is not None:
            if accepts_connections(*svc.http):
                self._mark_ready(svc)
        elif svc.token is None or watch.any_alive(svc.token):
            self._mark_ready(svc)
        elif svc.optional and time.monotonic() - svc.started_at > OPTIONAL_GRACE_S:
            self._mark_ready(svc)  # alive, but no token: do not hold up the rest
            svc.note = "running, no liveliness token seen"
            self._say(
                f"{svc.name} (PID {svc.pid}) runs but declared no liveliness token within {OPTIONAL_GRACE_S:g} s "
                f"(last: {svc.last_line()}); going on"
            )

    def stop(self) -> list[tuple[Service, int | None]]:
        """Stop every child by PID, in the reverse order of the start, by kind: SIGTERM, SIGKILL after the timeout."""
        order = ["web", "learner", "worker", "encoder", "gateway", "router"]
        stopped: list[tuple[Service, int | None]] = []
        for kind in order:
            group = [s for s in self.services if s.kind == kind and s.proc is not None]
            for svc in group:
                if svc.proc.poll() is None:
                    with contextlib.suppress(ProcessLookupError):
                        os.kill(svc.proc.pid, signal.SIGTERM)
            deadline = time.monotonic() + self.config.stop_timeout_s
            for svc in group:
                try:
                    svc.proc.wait(timeout=max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    self._say(
                        f"{svc.name} (PID {svc.pid}) did not stop within {self.config.stop_timeout_s:g} s of SIGTERM; "
                        "killing it"
                    )
                    with contextlib.suppress(ProcessLookupError):
                        os.kill(svc.proc.pid, signal.SIGKILL)
                    svc.proc.wait()
                stopped.append((svc, svc.proc.returncode))
        self._close_session()
        return stopped

    def _close_session(self) -> None:
        if self.watch is not None:
            with contextlib.suppress(Exception):  # noqa: BLE001 - closing on the way out; zenoh's errors vary
                self.watch.close()
            self.watch = None
        if self.session is not None:
            with contextlib.suppress(Exception):  # noqa: BLE001 - as above
                self.session.close()
            self.session = None

    def describe(self) -> list[dict]:
        """One entry per service, for the ready lines and --json."""
        return [
            {
                "name": s.name,
                "module": s.module,
                "pid": s.pid,
                "log": str(s.log),
                "ready_after_s": s.ready_after_s,
                "status": s.note or ("ready" if s.ready else "starting"),
            }
            for s in self.services
        ]
