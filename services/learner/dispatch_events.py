"""What the dispatcher's state machine (dispatch_core.py) is fed, what it asks for, and its rules.

Plain frozen data, no I/O. The Zenoh adapter (dispatch.py) turns zenoh's callbacks into events:

- :class:`TokenChanged`: a worker's liveliness token came (``alive``) or went;
- :class:`Replied`: a reply to request ``rid`` arrived: ``ok`` (its payload: a RolloutReply), ``error``
  (an error envelope) or ``timeout`` (zenoh's own reply when the query outlived its timeout);
- :class:`Closed`: the query of request ``rid`` closed (after its replies, or with none: the worker died);
- :class:`SendFailed`: zenoh refused to send request ``rid``;
- :class:`Tick`: time has passed (deadlines, rests and the wait for workers are checked);
- :class:`Abort`: give the generation up (a second stop signal).

Each event is handled at a time given by the caller (``now_s``, seconds on any monotonic clock); the
machine answers with actions: :class:`Send` (query worker W with an item, answer hoped for by
``deadline_s``; ``with_problem``: attach the problem), :class:`Requeued` (an item is back in the queue),
:class:`Rested` (worker W gets nothing until ``until_s``), :class:`Waiting` (items have waited for a
usable worker since ``since_s``), :class:`WorkersBack` (a worker took them again) and :class:`Done` (the
generation's results, in sample order).
"""

from __future__ import annotations

from dataclasses import dataclass

from placectl.errors import PlaceError
from placectl.schemas.arrays import MAX_ARRAY_BYTES
from placectl.transport.request import ReplyKind

DEFAULT_REQUEST_TIMEOUT_S = 30.0
DEFAULT_WAIT_FOR_WORKERS_S: float | None = None  # wait for sim workers as long as it takes
DEFAULT_WAITING_AFTER_S = 1.0
DEFAULT_MAX_ATTEMPTS = 10
DEFAULT_MAX_SAMPLE_TRIES = 3
DEFAULT_MAX_REPLY_BYTES = 2 * MAX_ARRAY_BYTES  # = placectl.clients.workers.MAX_REPLY_BYTES (which imports zenoh)


class AbortedError(PlaceError):
    """``should_abort()`` said to give up on the generation (a second stop signal)."""


@dataclass(frozen=True)
class DispatchRules:
    """The dispatcher's limits. Times in seconds; ``late_window_s`` None: twice ``request_timeout_s``.
    ``wait_for_workers_s``: give a generation up after this long without a usable worker (None: wait as
    long as it takes); ``waiting_after_s``: say :class:`Waiting` after this long without one.
    ``rollout_timeout_s``: a request's answer is hoped for within this per rollout it waits for on its
    worker (its own samples and those of the worker's open requests before it), at most
    ``request_timeout_s`` (None: ``request_timeout_s`` for every request). ``max_sample_tries``: a sample
    whose worker died or hung this many times is given up (a :class:`FailedSample`)."""

    request_timeout_s: float = DEFAULT_REQUEST_TIMEOUT_S
    max_in_flight_per_worker: int = 2
    max_failures: int = 3
    rest_s: float = 10.0
    max_samples_per_request: int = 8
    wait_for_workers_s: float | None = DEFAULT_WAIT_FOR_WORKERS_S
    waiting_after_s: float = DEFAULT_WAITING_AFTER_S
    late_window_s: float | None = None
    max_attempts: int = DEFAULT_MAX_ATTEMPTS
    max_reply_bytes: int = DEFAULT_MAX_REPLY_BYTES
    rollout_timeout_s: float | None = None
    max_sample_tries: int = DEFAULT_MAX_SAMPLE_TRIES

    def __post_init__(self) -> None:
        if (
            not self.request_timeout_s > 0
            or (self.rollout_timeout_s is not None and not self.rollout_timeout_s > 0)
            or self.max_sample_tries < 1
            or self.max_in_flight_per_worker < 1
            or self.max_failures < 1
            or self.rest_s < 0
            or not self.waiting_after_s >= 0
            or (self.wait_for_workers_s is not None and not self.wait_for_workers_s >= 0)
        ):
            raise ValueError(
                "request_timeout_s > 0, rollout_timeout_s > 0 or None, max_sample_tries >= 1, "
                "max_in_flight_per_worker >= 1, max_failures >= 1, rest_s >= 0, "
                "waiting_after_s >= 0, wait_for_workers_s >= 0 or None"
            )
        late_s = 2.0 * self.request_timeout_s if self.late_window_s is None else self.late_window_s
        object.__setattr__(self, "late_window_s", float(late_s))
        object.__setattr__(self, "max_samples_per_request", max(1, int(self.max_samples_per_request)))

    @property
    def query_timeout_s(self) -> float:
        """How long a query stays open: the request timeout, then the window for late answers."""
        return self.request_timeout_s + self.late_window_s


@dataclass(frozen=True)
class TokenChanged:
    worker_id: str
    alive: bool


@dataclass(frozen=True)
class Replied:
    rid: int
    kind: ReplyKind
    payload: bytes = b""


@dataclass(frozen=True)
class Closed:
    rid: int


@dataclass(frozen=True)
class SendFailed:
    rid: int
    why: str


@dataclass(frozen=True)
class Tick:
    pass


@dataclass(frozen=True)
class Abort:
    why: str


Event = TokenChanged | Replied | Closed | SendFailed | Tick | Abort


@dataclass(frozen=True)
class Send:
    """Query ``worker_id`` for samples first .. first + count - 1 of (job_id, iteration) as request ``rid``;
    the query stays open ``timeout_s``, its answer is hoped for by ``deadline_s``. ``with_problem``: the
    request carries the generation's problem (the worker may not hold it)."""

    rid: int
    worker_id: str
    job_id: str
    iteration: int
    first: int
    count: int
    deadline_s: float
    timeout_s: float
    with_problem: bool = False


@dataclass(frozen=True)
class Requeued:
    first: int
    count: int
    why: str


@dataclass(frozen=True)
class Rested:
    worker_id: str
    until_s: float


@dataclass(frozen=True)
class Waiting:
    """Items have waited for a usable worker since ``since_s`` (said once ``waiting_after_s`` has passed)."""

    since_s: float
    alive: int  # workers alive but resting


@dataclass(frozen=True)
class WorkersBack:
    """A worker took the waiting items again, after a :class:`Waiting` from ``since_s``."""

    since_s: float


@dataclass(frozen=True)
class FailedSample:
    """A sample given up: its rollout killed or hung ``len(tries)`` workers (``tries``: what happened each
    time, worker ids included). Stands in Done's results where its SampleResultModel would be."""

    sample: int
    tries: tuple[str, ...]


@dataclass(frozen=True)
class Done:
    results: tuple  # SampleResultModel (or FailedSample) per sample, in sample order


Action = Send | Requeued | Rested | Waiting | WorkersBack | Done
