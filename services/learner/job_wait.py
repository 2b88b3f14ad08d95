"""While a job's iteration waits for sim workers: say so to the gateway, and know what ends the wait.

A job whose workers are all gone does not fail: its iteration waits in the dispatcher until a worker
comes (a restarted one, or the first of a fleet scaled from zero). :class:`JobWatch` is the job's side
of that wait. Its :meth:`~JobWatch.on_wait` reports the wait's start as a progress event with
``waiting_for_workers_since`` (Unix time; the gateway shows it in ``placectl status`` and ``placectl
watch``) and its end with ``waiting_for_workers_since`` None. Its :meth:`~JobWatch.should_abort` (asked
all along by the dispatcher) gives the iteration up on a second stop signal, a stop signal while no
worker is alive, a lost lease (the job was cancelled or taken), and raises :class:`WallTimeWhileWaiting`
when the job's wall-time limit passes during a wait: the job then ends with the best of the iterations
before (job_run.py).
"""

from __future__ import annotations

import time
from collections.abc import Callable

from placectl.learner.dispatch import Dispatcher
from placectl.learner.gateway_link import ClaimReports
from placectl.learner.lease import Lease, StopSignals, log
from placectl.schemas.jobs import WAITING_FIELD


class WallTimeWhileWaiting(Exception):  # noqa: N818 - not an error: the wall-time stop, reached while waiting
    """The job's wall-time limit passed while its iteration waited for sim workers."""


class JobWatch:
    """One claimed job's wait hooks; :meth:`begin_iteration` before each iteration (its wall-time deadline)."""

    def __init__(
        self,
        dispatcher: Dispatcher,
        signals: StopSignals,
        lease: Lease,
        reports: ClaimReports,
        max_wall_s: float | None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.dispatcher, self.signals, self.lease, self.reports = dispatcher, signals, lease, reports
        self.max_wall_s, self.clock = max_wall_s, clock
        self.iteration = 0
        self._deadline_s: float | None = None
        self._since: float | None = None

    def begin_iteration(self, iteration: int, wall_s_used: float) -> None:
        """Iteration ``iteration`` starts, ``wall_s_used`` [s] of the job's wall time spent before it."""
        self.iteration = iteration
        left = None if self.max_wall_s is None else self.max_wall_s - wall_s_used
        self._deadline_s = None if left is None else self.clock() + left

    def should_abort(self) -> bool:
        if self.signals.abort.is_set() or self.lease.lost.is_set():
            return True
        if self.signals.stop.is_set() and not self.dispatcher.live_workers():
            return True
        if self.dispatcher.waiting and self._deadline_s is not None and self.clock() >= self._deadline_s:
            raise WallTimeWhileWaiting(
                f"wall-time limit of {self.max_wall_s:g} s (reached while iteration {self.iteration} waited for "
                "sim workers)"
            )
        return False

    def on_wait(self, since_unix: float | None) -> None:
        """The dispatcher's WaitHook: report the wait's start (Unix time) or its end (None)."""
        job_id = self.lease.job_id
        data: dict = {
            WAITING_FIELD: since_unix,
            "waiting_iteration": self.iteration,
            "live_workers": len(self.dispatcher.live_workers()),
            "learner_id": self.reports.link.learner_id,  # as every progress event says who ran the job
            "claims": self.reports.claims,
        }
        if since_unix is None:
            data["waited_s"] = round(time.time() - self._since, 3) if self._since is not None else None
            log(f"job {job_id}: sim workers back for iteration {self.iteration}")
        else:
            log(f"job {job_id}: iteration {self.iteration} waits for sim workers (none usable)")
        self._since = since_unix
        self.reports.note(data)
