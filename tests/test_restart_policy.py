"""placectl up's restart policy and token watchdog as state machines on a made-up clock (no process)."""

from __future__ import annotations

import signal

import pytest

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

KILLED = -signal.SIGKILL


def crash_and_restart(sup: Supervision, at_s: float) -> ScheduleRestart:
    """An exit at ``at_s``, then the clock reaching its restart time and the shell starting it again."""
    (scheduled,) = sup.handle(Exited(KILLED, at_s))
    assert isinstance(scheduled, ScheduleRestart), scheduled
    assert sup.handle(Tick(scheduled.at_s - 1e-6)) == []
    assert sup.handle(Tick(scheduled.at_s)) == [RestartNow(scheduled.restart)]
    sup.handle(Started(scheduled.at_s))
    return scheduled


def test_an_exit_is_restarted_after_half_a_second_then_the_delay_doubles_up_to_thirty_seconds() -> None:
    sup = Supervision(RestartPolicy(burst=100, window_s=1.0), ready_at_s=0.0)
    t, delays = 0.0, []
    for _ in range(9):
        t += 1.5  # each crash 1 s after the restart: never stable, window of 1 s holds one restart
        s = crash_and_restart(sup, t)
        delays.append(s.delay_s)
        t = s.at_s
    assert delays == [0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 30.0, 30.0, 30.0]
    assert sup.restarts == 9 and sup.phase is Phase.STARTING


def test_an_exit_with_code_zero_is_restarted_too() -> None:
    sup = Supervision(RestartPolicy(), ready_at_s=0.0)
    assert sup.handle(Exited(0, 3.0)) == [ScheduleRestart(1, 0.5, 3.5)]
    assert sup.phase is Phase.RESTARTING and sup.last_code == 0


def test_ready_for_the_stable_time_resets_the_backoff() -> None:
    sup = Supervision(RestartPolicy(stable_s=60.0), ready_at_s=0.0)
    s1 = crash_and_restart(sup, 1.0)
    s2 = crash_and_restart(sup, s1.at_s + 1.0)
    assert (s1.delay_s, s2.delay_s) == (0.5, 1.0)
    sup.handle(Ready(s2.at_s + 2.0))
    assert sup.phase is Phase.RUNNING
    sup.handle(Tick(s2.at_s + 61.0))  # 59 s ready: not yet
    assert sup.next_delay_s == 2.0
    sup.handle(Tick(s2.at_s + 62.0))
    assert sup.next_delay_s == 0.5
    assert crash_and_restart(sup, s2.at_s + 70.0).delay_s == 0.5


def test_running_without_becoming_ready_does_not_reset_the_backoff() -> None:
    sup = Supervision(RestartPolicy(stable_s=10.0), ready_at_s=0.0)
    s1 = crash_and_restart(sup, 1.0)
    sup.handle(Tick(s1.at_s + 100.0))  # started, never ready
    assert crash_and_restart(sup, s1.at_s + 100.0).delay_s == 1.0


def test_the_exit_after_burst_restarts_within_the_window_gives_up() -> None:
    sup = Supervision(RestartPolicy(burst=5, window_s=120.0), ready_at_s=0.0)
    t = 0.0
    for _ in range(5):
        t = crash_and_restart(sup, t + 1.0).at_s
    assert sup.handle(Exited(3, t + 1.0)) == [GiveUp(restarts_in_window=5, window_s=120.0, restarts=5)]
    assert sup.phase is Phase.GAVE_UP and sup.last_code == 3
    assert sup.handle(Tick(t + 1000.0)) == [] and sup.handle(Exited(3, t + 1000.0)) == []  # stays down


def test_restarts_older_than_the_window_do_not_count() -> None:
    sup = Supervision(RestartPolicy(burst=2, window_s=10.0, stable_s=1e9), ready_at_s=0.0)
    crash_and_restart(sup, 0.0)
    crash_and_restart(sup, 5.0)
    assert isinstance(sup.handle(Exited(1, 10.5))[0], ScheduleRestart)  # the one at 0 s left the window
    assert sup.restarts == 3


def test_burst_zero_never_restarts() -> None:
    sup = Supervision(RestartPolicy(burst=0), ready_at_s=0.0)
    assert sup.handle(Exited(KILLED, 1.0)) == [GiveUp(0, RestartPolicy.DEFAULT_WINDOW_S, 0)]


def test_a_second_exit_report_while_waiting_is_ignored() -> None:
    sup = Supervision(RestartPolicy(), ready_at_s=0.0)
    assert len(sup.handle(Exited(KILLED, 1.0))) == 1
    assert sup.handle(Exited(KILLED, 1.1)) == [] and sup.restarts == 1


def test_a_bad_policy_is_refused() -> None:
    for bad in ({"backoff_s": 40.0}, {"factor": 0.5}, {"burst": -1}, {"backoff_s": -1.0}):
        with pytest.raises(ValueError):
            RestartPolicy(**bad)


def test_exit_text_names_the_signal_or_the_code() -> None:
    assert [exit_text(c) for c in (KILLED, -signal.SIGTERM, 0, 4, None)] == [
        "SIGKILL",
        "SIGTERM",
        "code 0",
        "code 4",
        "unknown status",
    ]


def test_the_watchdog_names_a_service_whose_token_stays_away_while_up_is_connected() -> None:
    dog = TokenWatchdog(grace_s=10.0)
    dog.connected(True, 0.0)
    dog.token("worker-1", True, 0.0)
    dog.token("worker-1", False, 5.0)
    assert dog.due(14.9) == []
    assert dog.due(15.0) == ["worker-1"]
    assert dog.due(30.0) == []  # named once; forgotten until its token is seen again


def test_the_watchdog_counts_only_connected_time_and_never_judges_a_service_never_seen() -> None:
    dog = TokenWatchdog(grace_s=10.0)
    dog.connected(True, 0.0)
    dog.token("learner", False, 0.0)  # never present: not watched
    dog.token("gateway", True, 0.0)
    dog.token("gateway", False, 1.0)
    dog.connected(False, 2.0)  # the router went: every token goes with it
    assert dog.due(50.0) == []
    dog.connected(True, 50.0)
    assert dog.due(59.0) == []
    dog.token("gateway", True, 59.5)  # reconnected by itself
    assert dog.due(100.0) == []
    dog.token("gateway", False, 100.0)
    dog.forget("gateway")  # its process exited: the restart policy's business
    assert dog.due(200.0) == []
