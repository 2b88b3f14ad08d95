"""``placectl up`` looking after its services once they are ready: the thin shell around
placectl.restart_policy (when to restart, when to give up) and placectl.token_watchdog (a running
service whose session is gone).

Every ``POLL_S`` (and at every liveliness change) each child is polled (``Popen.poll``, no signal); an exit
is told to its :class:`~placectl.restart_policy.Supervision` and the answer carried out: said on stderr and
appended to the service's log (``worker-1 exited (SIGKILL); restart 1 in 0.5 s``), then at its time the
same command started again, its output appended to the same log. A restarted service is ready again once
its liveliness token is back (the router: once ``up``'s own session has a router again). A service given
up on stays down; if it is the router or the gateway, :meth:`StackSupervisor.run` returns it and ``up``
stops everything (nothing works without them). A running service that lost its token for
``token_grace_s`` while ``up``'s session is connected is SIGKILLed by PID and so restarted.

Each change is handed to ``on_change`` (``up`` rewrites its state file, placectl.up_state).
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
from collections.abc import Callable

from placectl.local_processes import UP_MARK, Service
from placectl.local_stack import LocalStack
from placectl.restart_policy import (
    Exited,
    GiveUp,
    Phase,
    Ready,
    RestartNow,
    RestartPolicy,
    ScheduleRestart,
    Started,
    Supervision,
    Tick,
    exit_text,
)
from placectl.token_watchdog import TokenWatchdog
from placectl.up_config import TOKEN_GRACE_S

POLL_S = 0.1
FATAL_KINDS = ("router", "gateway")


class StackSupervisor:
    """Restarts the services of a started :class:`LocalStack` by its policy; see the module."""

    def __init__(
        self,
        stack: LocalStack,
        policy: RestartPolicy,
        *,
        on_change: Callable[[], None] = lambda: None,
        token_grace_s: float = TOKEN_GRACE_S,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.stack = stack
        self._clock = clock
        self._on_change = on_change
        self._say = stack._say
        now = clock()
        # a service that already exited while up started (the optional learner) is not supervised
        self.supervision = {s.name: Supervision(policy, now) for s in stack.services if s.note != "exited"}
        self._restart_at_wall: dict[str, float] = {}
        self.dog = TokenWatchdog(token_grace_s)
        self.dog.connected(self._connected(), now)
        for svc in stack.services:
            if svc.token is not None and self._token_present(svc):
                self.dog.token(svc.name, True, now)

    def run(self, stop: threading.Event) -> Service | None:
        """Until ``stop`` is set (None) or a service of FATAL_KINDS was given up on (that service)."""
        watch = self.stack.watch
        while not stop.is_set():
            version = watch.version() if watch is not None else 0
            fatal = self.step()
            if fatal is not None:
                return fatal
            if watch is not None:
                watch.wait_change(version, POLL_S)
            else:
                stop.wait(POLL_S)
        return None

    def step(self) -> Service | None:
        """One pass over the services; a FATAL_KINDS service just given up on, else None."""
        now = self._clock()
        connected = self._connected()
        self.dog.connected(connected, now)
        changed, fatal = False, None
        for svc in self.stack.services:
            sup = self.supervision.get(svc.name)
            if sup is None:
                continue
            if sup.phase in (Phase.STARTING, Phase.RUNNING) and svc.proc is not None and svc.proc.poll() is not None:
                changed = True
                self.dog.forget(svc.name)
                for action in sup.handle(Exited(svc.proc.returncode, now)):
                    if self._exited(svc, sup, action, now) and svc.kind in FATAL_KINDS:
                        fatal = svc
            elif sup.phase is Phase.STARTING and (connected if svc.token is None else self._token_present(svc)):
                changed = True
                sup.handle(Ready(now))
                self.dog.token(svc.name, True, now)
                after_s = now - svc.started_at
                self._tell(svc, f"{svc.name} (PID {svc.pid}) is ready again, {after_s:.1f} s after its start")
            elif sup.phase is Phase.RUNNING and svc.token is not None:
                self.dog.token(svc.name, self._token_present(svc), now)
            for action in sup.handle(Tick(now)):
                if isinstance(action, RestartNow):
                    changed = True
                    self._restart(svc, sup, action, now)
        for name in self.dog.due(now):
            changed = True
            self._kill_tokenless(name)
        if changed:
            self._on_change()
        return fatal

    def _exited(self, svc: Service, sup: Supervision, action, now: float) -> bool:
        """Say what the policy decided about ``svc``'s exit; True if it gave up."""
        svc.exit_reported = True
        code = exit_text(svc.proc.returncode)
        why = f"{svc.name} (PID {svc.pid}) exited ({code})"
        if svc.proc.returncode is not None and svc.proc.returncode >= 0:
            why += f": {svc.last_line()}"
        if isinstance(action, ScheduleRestart):
            self._restart_at_wall[svc.name] = time.time() + (action.at_s - now)
            self._tell(svc, f"{why}; restart {action.restart} in {action.delay_s:g} s")
            return False
        assert isinstance(action, GiveUp)
        self._restart_at_wall.pop(svc.name, None)
        what = "stopping everything" if svc.kind in FATAL_KINDS else "running without it"
        self._tell(
            svc,
            f"{why}; {action.restarts_in_window} restart(s) within {action.window_s:g} s already: giving up on "
            f"{svc.name} ({what}; log {svc.log})",
        )
        return True

    def _restart(self, svc: Service, sup: Supervision, action: RestartNow, now: float) -> None:
        self._restart_at_wall.pop(svc.name, None)
        try:
            self.stack.launch(svc, append=True)
        except OSError as exc:  # cannot even start the command: an exit like any other
            self._tell(svc, f"{svc.name}: cannot start {svc.module}: {exc.strerror}")
            sup.handle(Started(now))
            return
        sup.handle(Started(now))
        self._tell(svc, f"{svc.name} restarted (restart {action.restart}, PID {svc.pid})")

    def _kill_tokenless(self, name: str) -> None:
        svc = next(s for s in self.stack.services if s.name == name)
        if not svc.alive():
            return
        self._tell(
            svc,
            f"{name} (PID {svc.pid}) runs but its liveliness token has been gone for {self.dog.grace_s:g} s while "
            "the router is up (its session did not reconnect): killing it to restart it",
        )
        with contextlib.suppress(ProcessLookupError):
            os.kill(svc.proc.pid, signal.SIGKILL)

    def _tell(self, svc: Service, text: str) -> None:
        """On up's stderr and at the end of the service's log."""
        self._say(text)
        with contextlib.suppress(OSError), open(svc.log, "a", encoding="utf-8") as log:
            log.write(f"{UP_MARK}{text}\n")

    def _connected(self) -> bool:
        session = self.stack.session
        if session is None:
            return False
        try:
            return any(True for _ in session.info.routers_zid())
        except Exception:  # noqa: BLE001 - a closed session: not connected
            return False

    def _token_present(self, svc: Service) -> bool:
        watch = self.stack.watch
        return watch is not None and svc.token is not None and watch.any_alive(svc.token)

    def describe(self) -> list[dict]:
        """The stack's services (LocalStack.describe) with their supervision: state, restarts, last exit."""
        out = []
        for svc, entry in zip(self.stack.services, self.stack.describe()):
            sup = self.supervision.get(svc.name)
            if sup is None:
                state = "exited" if svc.note == "exited" else "running"
                extra = {"state": state, "restarts": 0, "last_exit": None, "restart_at": None}
            else:
                extra = {
                    "state": sup.phase.value,
                    "restarts": sup.restarts,
                    "last_exit": None if sup.last_code is None else exit_text(sup.last_code),
                    "restart_at": self._restart_at_wall.get(svc.name),
                }
            out.append({**entry, "kind": svc.kind, **extra})
        return out
