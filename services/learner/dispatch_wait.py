"""How long a generation's items have waited for a usable sim worker, and what to say about it (no I/O).

While items wait and no worker is usable (none alive, or every live one resting after failures),
:class:`WorkerWait` counts from the first moment. After ``waiting_after_s`` it says :class:`Waiting` once
(the learner shows the job as waiting for sim workers: ``placectl status`` / ``watch``), and when a worker
takes items again :class:`WorkersBack`. With ``wait_for_workers_s`` set it gives the generation up after
that long (UnavailableError, the old bounded wait); by default (None) it waits as long as it takes, and
what ends the wait is the learner's (its should_abort: the job's wall-time limit, a cancel, a stop).
"""

from __future__ import annotations

from placectl.errors import UnavailableError
from placectl.learner.dispatch_events import Action, DispatchRules, Waiting, WorkersBack


class WorkerWait:
    """The wait of the generation being evaluated; :meth:`reset` at its start."""

    def __init__(self, rules: DispatchRules) -> None:
        self.rules = rules
        self.since_s: float | None = None  # when items began to wait for a usable worker (None: not waiting)
        self.said = False  # Waiting was said for this wait

    def reset(self) -> None:
        self.since_s, self.said = None, False

    @property
    def waiting(self) -> bool:
        """Waiting was said and no worker has taken the items since."""
        return self.said

    def update(self, no_worker: bool, now_s: float, alive: int, pending: int, iteration: int) -> list[Action]:
        """After a tick: ``no_worker`` (items wait and no worker is usable). What to say; UnavailableError
        once ``wait_for_workers_s`` (if set) has passed."""
        if not no_worker:
            back = [WorkersBack(self.since_s)] if self.said and self.since_s is not None else []
            self.reset()
            return back
        if self.since_s is None:
            self.since_s = now_s
        out: list[Action] = []
        if not self.said and now_s - self.since_s >= self.rules.waiting_after_s:
            self.said = True
            out.append(Waiting(self.since_s, alive))
        limit = self.rules.wait_for_workers_s
        if limit is not None and now_s - self.since_s >= limit:
            detail = f"{alive} alive but resting after repeated failures" if alive else "none alive"
            raise UnavailableError(
                f"no sim worker could take iteration {iteration}'s {pending} waiting requests for {limit:g} s "
                f"({detail}): start place-sim-worker processes (`placectl up`)"
            )
        return out

    def next_wake_s(self) -> float | None:
        """When the next tick is due for the wait (saying Waiting, or the end of a bounded wait)."""
        if self.since_s is None:
            return None
        wake = [] if self.said else [self.since_s + self.rules.waiting_after_s]
        if self.rules.wait_for_workers_s is not None:
            wake.append(self.since_s + self.rules.wait_for_workers_s)
        return min(wake) if wake else None
