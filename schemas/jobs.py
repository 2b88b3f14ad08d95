"""Messages of the gateway (``place-gateway``): job submission, the job list, progress events, learners' leases.

    place/gateway/<user>/<op>           a user's operations (USER_OPS), request -> reply (table GATEWAY_OPS)
    place/gateway/<op>                  the learners' operations (LEARNER_OPS)
    place/job/<user>/<job_id>/progress  every ProgressEvent of a job, published as it is stored

Users submit, list, show, cancel, read events and results; learners claim a job for a lease, renew it,
report progress and checkpoints, and finish it. Events are numbered 0, 1, 2, ... per job ("submitted" is
0), replayable from any number (EventsRequest). Every identifier passes ``keys.validate_id`` (no wildcard
can reach a key). A job's options are a JobOptions (schemas/options.py: the flags of ``placectl learn`` and
``placectl submit``, their defaults, and the bounds any gateway could accept). Integers that reach the
store fit SQLite's 64 bits; names shown on terminals (file names, event fields) have no
control characters.
"""

from __future__ import annotations

import enum
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from placectl.schemas.demo_files import MoreDemos
from placectl.schemas.ids import ClientId, JobId, JobKey, LearnerId

# The field types and their limits (job_fields.py) and the option limits (options.py) are re-exported:
# the gateway and the learner check against them as schemas.jobs's.
from placectl.schemas.job_fields import MAX_EVENT_FIELDS as MAX_EVENT_FIELDS
from placectl.schemas.job_fields import MAX_EVENT_TEXT_CHARS as MAX_EVENT_TEXT_CHARS
from placectl.schemas.job_fields import MAX_INT as MAX_INT
from placectl.schemas.job_fields import MAX_REPORT_FIELDS as MAX_REPORT_FIELDS
from placectl.schemas.job_fields import EventData, Printable, ReportData
from placectl.schemas.options import MAX_BUDGET as MAX_BUDGET
from placectl.schemas.options import MAX_ITERATIONS as MAX_ITERATIONS
from placectl.schemas.options import MAX_WALL_S as MAX_WALL_S
from placectl.schemas.options import MAX_WORLDS as MAX_WORLDS
from placectl.schemas.options import JobOptions

MAX_STATE_BYTES = 64 * 1024 * 1024  # a learner's checkpoint or result
MAX_EVENTS_PER_REPLY = 1000
MAX_LIST_JOBS = 1000
MAX_LEASE_S = 3600.0
WAITING_FIELD = "waiting_for_workers_since"
"""A learner's progress note (services/learner/job_wait.py) with this field says since when (Unix time [s])
its iteration waits for sim workers, or (None) that they are back; JobSummary shows it while the job runs."""


class Message(BaseModel):
    """Base of the gateway's messages: immutable, unknown fields refused."""

    model_config = ConfigDict(frozen=True, extra="forbid")


class JobState(str, enum.Enum):
    """Where a job is. queued -> running -> placed | not_placed | failed; cancelled from queued or running."""

    QUEUED = "queued"
    RUNNING = "running"
    PLACED = "placed"
    NOT_PLACED = "not_placed"
    FAILED = "failed"
    CANCELLED = "cancelled"


ACTIVE_STATES = (JobState.QUEUED, JobState.RUNNING)


class SubmitRequest(Message):
    """A new job. With ``key``, a resubmission by the same client re-attaches to the job it created."""

    demo: bytes = Field(description="the demonstration file, raw bytes as read from disk")
    filename: Printable = Field(default="<demo>", min_length=1, max_length=4096, description="used in messages")
    more_demos: MoreDemos
    options: JobOptions = JobOptions()
    key: JobKey | None = Field(default=None, description="client-chosen idempotency key, unique per client")
    client: ClientId | None = Field(
        default=None,
        description="ignored as identity: the submitter is the user in the key place/gateway/<user>/submit; "
        "kept for older clients, a value other than that user is refused",
    )


class SubmitReply(Message):
    job_id: JobId
    created: bool = Field(description="False when the key re-attached to an existing job")
    state: JobState


class JobSummary(Message):
    """One job as listed; times are Unix seconds."""

    job_id: JobId
    key: JobKey | None
    client: ClientId
    filename: str
    state: JobState
    created_at: float
    updated_at: float
    iterations: int = 0
    rollouts: int = 0
    best_cost: float | None = None
    placed: bool | None = None
    first_placed_rollout: int | None = None
    claimed_by: LearnerId | None = None
    error: str | None = None
    waiting_for_workers_since: float | None = Field(
        default=None, description="a running job whose learner waits for sim workers: since when (Unix time [s])"
    )


class ListRequest(Message):
    state: JobState | None = None
    client: ClientId | None = None
    limit: int = Field(default=100, ge=1, le=MAX_LIST_JOBS)


class ListReply(Message):
    jobs: list[JobSummary] = Field(description="newest first")


class ShowRequest(Message):
    job_id: JobId


class ShowReply(Message):
    job: JobSummary
    options: JobOptions
    demo_bytes: int
    demo_sha256: str
    claims: int = Field(description="how many times a learner claimed it")
    lease_expires_at: float | None
    checkpoint_iteration: int | None
    next_seq: int = Field(description="the number the next event will get")


class CancelRequest(Message):
    job_id: JobId


class CancelReply(Message):
    job_id: JobId
    cancelled: bool = Field(description="False when the job had already finished (its state is unchanged)")
    state: JobState
    message: str


class ProgressEvent(Message):
    """One numbered event of a job; published on ``place/job/<user>/<job_id>/progress`` and replayable."""

    job_id: JobId
    seq: int = Field(ge=0, le=MAX_INT)
    kind: Literal["submitted", "claimed", "progress", "checkpoint", "finished", "cancelled", "requeued"]
    at: float = Field(description="Unix time [s]")
    data: EventData = {}


class EventsRequest(Message):
    job_id: JobId
    from_seq: int = Field(default=0, ge=0, le=MAX_INT, description="first event number to return")
    max_events: int = Field(default=MAX_EVENTS_PER_REPLY, ge=1, le=MAX_EVENTS_PER_REPLY)


class EventsReply(Message):
    job_id: JobId
    events: list[ProgressEvent]
    next_seq: int = Field(description="the number the job's next event will get")
    state: JobState


class ClaimRequest(Message):
    """A learner asks for work: the oldest queued job, or one whose learner's lease expired."""

    learner_id: LearnerId
    lease_s: float | None = Field(
        default=None, gt=0, le=MAX_LEASE_S, allow_inf_nan=False, description="None = the gateway's default"
    )


class ClaimedJob(Message):
    job_id: JobId
    demo: bytes
    filename: str
    more_demos: MoreDemos
    options: JobOptions
    checkpoint: bytes | None = Field(description="the last checkpoint's state (resume from it), None for a fresh job")
    checkpoint_iteration: int | None
    lease_s: float
    claims: int = Field(description="1 for the first learner, more after requeues")


class ClaimReply(Message):
    job: ClaimedJob | None = Field(description="None: no work now")


class RenewRequest(Message):
    job_id: JobId
    learner_id: LearnerId
    lease_s: float | None = Field(default=None, gt=0, le=MAX_LEASE_S, allow_inf_nan=False)


class RenewReply(Message):
    """``ok`` False: the learner no longer holds the job and must stop (``cancelled`` says why, if so)."""

    ok: bool
    cancelled: bool
    lease_expires_at: float | None
    message: str


class ProgressRequest(Message):
    """A learner's progress report (an event of kind "progress"). Only RenewRequest extends the lease."""

    job_id: JobId
    learner_id: LearnerId
    data: ReportData


class CheckpointRequest(Message):
    """The learner's resumable state after ``iteration``; only the latest is kept."""

    job_id: JobId
    learner_id: LearnerId
    iteration: int = Field(ge=0, le=MAX_INT)
    state: bytes = Field(max_length=MAX_STATE_BYTES, description="opaque to the gateway")
    progress: ReportData = {}


class FinishRequest(Message):
    job_id: JobId
    learner_id: LearnerId
    state: Literal["placed", "not_placed", "failed"]
    result: bytes = Field(default=b"", max_length=MAX_STATE_BYTES, description="opaque JSON: learned DMPs etc.")
    summary: ReportData = {}
    error: str | None = Field(default=None, max_length=MAX_EVENT_TEXT_CHARS)


class JobAck(Message):
    """A stored progress report, checkpoint or finish: the number of the event it appended."""

    job_id: JobId
    seq: int


class ResultRequest(Message):
    job_id: JobId


class ResultReply(Message):
    job_id: JobId
    state: JobState
    result: bytes | None = Field(description="None until the job finished (and for cancelled jobs)")
    summary: EventData = {}
    error: str | None = None


GATEWAY_OPS: dict[str, tuple[type[Message], type[Message]]] = {
    "submit": (SubmitRequest, SubmitReply),
    "list": (ListRequest, ListReply),
    "show": (ShowRequest, ShowReply),
    "cancel": (CancelRequest, CancelReply),
    "events": (EventsRequest, EventsReply),
    "result": (ResultRequest, ResultReply),
    "claim": (ClaimRequest, ClaimReply),
    "renew": (RenewRequest, RenewReply),
    "progress": (ProgressRequest, JobAck),
    "checkpoint": (CheckpointRequest, JobAck),
    "finish": (FinishRequest, JobAck),
    "job_events": (EventsRequest, EventsReply),  # a learner's read of its job's events (gateway_link.py)
}
"""operation (the last chunk of its key) -> (request, reply) message classes."""

USER_OPS = ("submit", "list", "show", "cancel", "events", "result")
"""Asked on ``place/gateway/<user>/<op>``: the user is the key's, a user sees only its own jobs."""
LEARNER_OPS = tuple(op for op in GATEWAY_OPS if op not in USER_OPS)
"""Asked on ``place/gateway/<op>`` by the learners."""
