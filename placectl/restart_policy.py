"""When ``placectl up`` restarts a service that exited, and when it gives up on one (sans-I/O).

One :class:`Supervision` per service, fed events with the time they happened (monotonic seconds):
:class:`Exited` (the process is gone: its exit code, negative for a signal), :class:`Started` (the shell
started it again), :class:`Ready` (its liveliness token is back) and :class:`Tick` (the clock). It answers
with what the shell must do: :class:`ScheduleRestart` (say so; start it again at ``at_s``),
:class:`RestartNow` (the time has come) or :class:`GiveUp`.

The rules, as systemd's ``Restart=always`` with ``RestartSec``, ``StartLimitBurst`` and
``StartLimitIntervalSec`` (a service that exits 0 on its own is restarted too: only ``up`` stops services):

- every exit is answered with a restart after a delay: ``backoff_s`` at first, multiplied by ``factor``
  at each further exit, at most ``max_backoff_s``;
- a service that stayed ready for ``stable_s`` gets the first delay again at its next exit;
- the exit that would be the ``burst + 1``-th restart within ``window_s`` is given up on: the service
  stays down (GiveUp says how many restarts, within what window).
"""

from __future__ import annotations

import enum
import signal
from collections import deque
from dataclasses import dataclass
from typing import ClassVar


@dataclass(frozen=True)
class RestartPolicy:
    """The numbers of the rules above (seconds)."""

    DEFAULT_BACKOFF_S: ClassVar[float] = 0.5
    DEFAULT_MAX_BACKOFF_S: ClassVar[float] = 30.0
    DEFAULT_STABLE_S: ClassVar[float] = 60.0
    DEFAULT_BURST: ClassVar[int] = 5
    DEFAULT_WINDOW_S: ClassVar[float] = 120.0

    backoff_s: float = DEFAULT_BACKOFF_S
    max_backoff_s: float = DEFAULT_MAX_BACKOFF_S
    factor: float = 2.0
    stable_s: float = DEFAULT_STABLE_S
    burst: int = DEFAULT_BURST
    window_s: float = DEFAULT_WINDOW_S

    def __post_init__(self) -> None:
        if not 0 <= self.backoff_s <= self.max_backoff_s:
            raise ValueError(f"need 0 <= backoff_s <= max_backoff_s; got {self.backoff_s}, {self.max_backoff_s}")
        if self.factor < 1 or self.stable_s < 0 or self.burst < 0 or self.window_s < 0:
            raise ValueError(f"need factor >= 1 and stable_s, burst, window_s >= 0: {self}")


@dataclass(frozen=True)
class Exited:
    code: int | None  # Popen.returncode: negative = killed by that signal
    at_s: float


@dataclass(frozen=True)
class Started:
    at_s: float


@dataclass(frozen=True)
class Ready:
    at_s: float


@dataclass(frozen=True)
class Tick:
    now_s: float


Event = Exited | Started | Ready | Tick


@dataclass(frozen=True)
class ScheduleRestart:
    restart: int  # the how-manieth restart of this service (1, 2, ...)
    delay_s: float
    at_s: float


@dataclass(frozen=True)
class RestartNow:
    restart: int


@dataclass(frozen=True)
class GiveUp:
    restarts_in_window: int
    window_s: float
    restarts: int  # in all


Action = ScheduleRestart | RestartNow | GiveUp


class Phase(enum.Enum):
    STARTING = "starting"  # running, not ready (yet, again)
    RUNNING = "running"  # running and ready
    RESTARTING = "restarting"  # exited; waiting for its restart time
    GAVE_UP = "gave up"


class Supervision:
    """The restart state of one service that has been started and became ready once (``up``'s start)."""

    def __init__(self, policy: RestartPolicy, ready_at_s: float) -> None:
        self.policy = policy
        self.phase = Phase.RUNNING
        self.restarts = 0
        self.last_code: int | None = None
        self.restart_at_s: float | None = None
        self._delay_s = policy.backoff_s
        self._ready_at_s: float | None = ready_at_s
        self._recent: deque[float] = deque()  # when each restart of the window was decided

    def handle(self, event: Event) -> list[Action]:
        if isinstance(event, Exited):
            return self._exited(event)
        if isinstance(event, Started):
            self.phase, self._ready_at_s, self.restart_at_s = Phase.STARTING, None, None
        elif isinstance(event, Ready) and self.phase is Phase.STARTING:
            self.phase, self._ready_at_s = Phase.RUNNING, event.at_s
        elif isinstance(event, Tick):
            return self._tick(event.now_s)
        return []

    def _exited(self, event: Exited) -> list[Action]:
        if self.phase in (Phase.RESTARTING, Phase.GAVE_UP):
            return []  # already known
        self.last_code = event.code
        self._stable_check(event.at_s)
        while self._recent and self._recent[0] <= event.at_s - self.policy.window_s:
            self._recent.popleft()
        if len(self._recent) >= self.policy.burst:
            self.phase, self.restart_at_s = Phase.GAVE_UP, None
            return [GiveUp(len(self._recent), self.policy.window_s, self.restarts)]
        delay_s = self._delay_s
        self._delay_s = min(self.policy.max_backoff_s, max(delay_s, 1e-3) * self.policy.factor)
        self._recent.append(event.at_s)
        self.restarts += 1
        self.phase, self.restart_at_s, self._ready_at_s = Phase.RESTARTING, event.at_s + delay_s, None
        return [ScheduleRestart(self.restarts, delay_s, self.restart_at_s)]

    def _tick(self, now_s: float) -> list[Action]:
        if self.phase is Phase.RESTARTING and self.restart_at_s is not None and now_s >= self.restart_at_s:
            self.restart_at_s = None
            self.phase = Phase.STARTING  # until the shell says Started (it does at once)
            return [RestartNow(self.restarts)]
        self._stable_check(now_s)
        return []

    def _stable_check(self, now_s: float) -> None:
        """Ready for ``stable_s``: the next exit gets the first delay again."""
        if self._ready_at_s is not None and now_s - self._ready_at_s >= self.policy.stable_s:
            self._delay_s = self.policy.backoff_s

    @property
    def next_delay_s(self) -> float:
        """The delay the next exit would get (for tests and the state file)."""
        return self._delay_s


def exit_text(code: int | None) -> str:
    """``SIGKILL``, ``code 3``, ... for a Popen return code."""
    if code is None:
        return "unknown status"
    if code < 0:
        try:
            return signal.Signals(-code).name
        except ValueError:
            return f"signal {-code}"
    return f"code {code}"
