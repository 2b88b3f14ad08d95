"""Client side of the gateway: one function per operation, and watching.

A user operation (submit, list, show, cancel, events, result) is a query on ``place/gateway/<user>/<op>``:
the gateway answers it as that user, who sees only its own jobs (another's is ``not_found``). ``user``
defaults to ``operator`` (keys.OPERATOR), the view of every job, which on the production router only the
``operator`` login may use; a submission's ``client`` is its user. The learners' operations are queries on
``place/gateway/<op>``.

Identifiers are checked here first (``validate_id``: InputError before anything is sent). The gateway's
error replies are raised as the matching PlaceError class (``bad_input`` InputError, ``not_found``
NotFoundError, ``refused`` RefusedError, ``unavailable`` UnavailableError, ``bad_message``
BadMessageError; ``too_large`` and ``internal`` as RemoteError with that code), so each reaches the shell
as its exit code. No answer within the timeout: UnavailableError.
"""

from __future__ import annotations

import sys
import traceback
from collections.abc import Callable, Sequence

import zenoh
from pydantic import ValidationError

from placectl.errors import InputError, PlaceError
from placectl.schemas.jobs import (
    GATEWAY_OPS,
    MAX_STATE_BYTES,
    USER_OPS,
    CancelReply,
    ClaimedJob,
    EventsReply,
    JobAck,
    JobOptions,
    JobState,
    JobSummary,
    Message,
    ProgressEvent,
    RenewReply,
    ResultReply,
    ShowReply,
    SubmitReply,
)
from placectl.schemas.keys import (
    OPERATOR,
    gateway_key,
    gateway_user_key,
    job_progress_key,
    job_progress_selector,
    tokens_selector,
    validate_id,
)
from placectl.schemas.wire import decode_message, encode_message
from placectl.settings_util import first_error_line
from placectl.transport.request import request

DEFAULT_TIMEOUT_S = 5.0
MAX_REPLY_BYTES = 1024**3 + MAX_STATE_BYTES + 2 * 1024 * 1024  # a claim carries the demo (<= 1 GiB) and a checkpoint
MAX_EVENT_BYTES = 256 * 1024


def _request(op: str, **fields: object) -> Message:
    try:
        return GATEWAY_OPS[op][0](**fields)
    except ValidationError as exc:
        raise InputError(f"invalid {op} request: {first_error_line(exc)}") from None


def call(
    session: zenoh.Session,
    op: str,
    request_msg: Message,
    timeout_s: float = DEFAULT_TIMEOUT_S,
    *,
    user: str = OPERATOR,
) -> Message:
    """Send ``request_msg`` to the gateway's ``op`` queryable (a user operation: asked as ``user``); its reply
    model, or the PlaceError it answered."""
    key = gateway_user_key(user, op) if op in USER_OPS else gateway_key(op)
    return request(
        session,
        key,
        encode_message(request_msg),
        GATEWAY_OPS[op][1],
        timeout_s=timeout_s,
        max_reply_bytes=MAX_REPLY_BYTES,
        peer=f"the gateway ({op})",
        unanswered=f"no gateway answered on {key} within {timeout_s:g} s: is `placectl up` running?",
        local_errors=True,
    )


def submit_job(
    session: zenoh.Session,
    demo: bytes,
    *,
    client: str,
    filename: str = "<demo>",
    options: JobOptions | None = None,
    key: str | None = None,
    more_demos: Sequence[tuple[bytes, str]] = (),
    timeout_s: float = DEFAULT_TIMEOUT_S,
) -> SubmitReply:
    """Submit a job as user ``client``; with ``key``, the same client's resubmission re-attaches (``created``
    False). ``more_demos``: further demonstrations (file bytes, name) of the same task, learned with the first
    as one."""
    validate_id(client, what="client id")
    if key is not None:
        validate_id(key, what="job key")
    more = [{"data": data, "filename": name} for data, name in more_demos]
    req = _request("submit", demo=demo, filename=filename, more_demos=more, options=options or JobOptions(), key=key)
    return call(session, "submit", req, timeout_s, user=client)  # type: ignore[return-value]


def list_jobs(
    session: zenoh.Session,
    *,
    state: JobState | str | None = None,
    client: str | None = None,
    limit: int = 100,
    timeout_s: float = DEFAULT_TIMEOUT_S,
    user: str = OPERATOR,
) -> list[JobSummary]:
    """``user``'s jobs (the operator's: everyone's, or ``client``'s), newest first."""
    if client is not None:
        validate_id(client, what="client id")
    request_msg = _request("list", state=state, client=client, limit=limit)
    return call(session, "list", request_msg, timeout_s, user=user).jobs  # type: ignore[attr-defined]


def _job_call(
    session: zenoh.Session, op: str, job_id: str, timeout_s: float, user: str = OPERATOR, **fields: object
) -> Message:
    validate_id(job_id, what="job id")
    return call(session, op, _request(op, job_id=job_id, **fields), timeout_s, user=user)


def _learner_call(
    session: zenoh.Session, op: str, job_id: str, learner_id: str, timeout_s: float, **fields: object
) -> Message:
    """:func:`_job_call` of a learner's operation on its job (the learner id checked first)."""
    validate_id(learner_id, what="learner id")
    return _job_call(session, op, job_id, timeout_s, learner_id=learner_id, **fields)


def show_job(
    session: zenoh.Session, job_id: str, timeout_s: float = DEFAULT_TIMEOUT_S, *, user: str = OPERATOR
) -> ShowReply:
    return _job_call(session, "show", job_id, timeout_s, user)  # type: ignore[return-value]


def cancel_job(
    session: zenoh.Session, job_id: str, timeout_s: float = DEFAULT_TIMEOUT_S, *, user: str = OPERATOR
) -> CancelReply:
    """Cancel a queued or running job; a finished one stays as it is (``cancelled`` False says so)."""
    return _job_call(session, "cancel", job_id, timeout_s, user)  # type: ignore[return-value]


def job_events(
    session: zenoh.Session,
    job_id: str,
    from_seq: int = 0,
    max_events: int = 1000,
    timeout_s: float = DEFAULT_TIMEOUT_S,
    *,
    user: str = OPERATOR,
) -> EventsReply:
    """The job's stored events numbered ``from_seq`` and up (replay)."""
    return _job_call(session, "events", job_id, timeout_s, user, from_seq=from_seq, max_events=max_events)  # type: ignore[return-value]


def job_result(session: zenoh.Session, job_id: str, timeout_s: float = 30.0, *, user: str = OPERATOR) -> ResultReply:
    return _job_call(session, "result", job_id, timeout_s, user)  # type: ignore[return-value]


def subscribe_progress(
    session: zenoh.Session, job_id: str, on_event: Callable[[ProgressEvent], None], *, owner: str | None = None
) -> zenoh.Subscriber:
    """Call ``on_event`` (on a zenoh thread: keep it short) with each live event of the job; undeclare when done.
    Malformed publications are skipped. Replay what came before with :func:`job_events`. ``owner``: the
    job's submitter, whose key ``place/job/<owner>/<job_id>/progress`` the production router lets that user
    subscribe to; None subscribes for any owner (the operator's view, or the open router)."""

    def handler(sample: zenoh.Sample) -> None:
        try:
            event = decode_message(sample.payload.to_bytes(), ProgressEvent, max_bytes=MAX_EVENT_BYTES)
        except PlaceError:
            return
        try:
            on_event(event)
        except Exception:  # noqa: BLE001 - the caller's bug must not reach zenoh's thread
            traceback.print_exc(file=sys.stderr)

    key = job_progress_selector(job_id) if owner is None else job_progress_key(owner, job_id)
    return session.declare_subscriber(key, handler)


def gateways_alive(session: zenoh.Session, timeout_s: float = 2.0) -> list[str]:
    """Liveliness-token keys of the gateways that are up (empty if none)."""
    replies = session.liveliness().get(tokens_selector("gateway"), timeout=timeout_s)
    return sorted(str(r.ok.key_expr) for r in replies if r.ok is not None)


def claim_job(
    session: zenoh.Session, learner_id: str, lease_s: float | None = None, timeout_s: float = 30.0
) -> ClaimedJob | None:
    """The next job for this learner (with the last checkpoint, if it was started before), or None."""
    validate_id(learner_id, what="learner id")
    return call(session, "claim", _request("claim", learner_id=learner_id, lease_s=lease_s), timeout_s).job  # type: ignore[attr-defined]


def learner_job_events(
    session: zenoh.Session, job_id: str, from_seq: int = 0, max_events: int = 1000, timeout_s: float = DEFAULT_TIMEOUT_S
) -> EventsReply:
    """A learner's read of a job's events numbered ``from_seq`` and up, on the learners' key
    ``place/gateway/job_events`` (the production router lets learners ask only the learner operations)."""
    validate_id(job_id, what="job id")
    req = _request("job_events", job_id=job_id, from_seq=from_seq, max_events=max_events)
    return call(session, "job_events", req, timeout_s)  # type: ignore[return-value]


def renew_lease(
    session: zenoh.Session,
    job_id: str,
    learner_id: str,
    lease_s: float | None = None,
    timeout_s: float = DEFAULT_TIMEOUT_S,
) -> RenewReply:
    """Keep the job; ``ok`` False means stop working on it (``cancelled``, or the lease was lost)."""
    return _learner_call(session, "renew", job_id, learner_id, timeout_s, lease_s=lease_s)  # type: ignore[return-value]


def report_progress(
    session: zenoh.Session, job_id: str, learner_id: str, data: dict, timeout_s: float = DEFAULT_TIMEOUT_S
) -> JobAck:
    return _learner_call(session, "progress", job_id, learner_id, timeout_s, data=data)  # type: ignore[return-value]


def save_checkpoint(
    session: zenoh.Session,
    job_id: str,
    learner_id: str,
    iteration: int,
    state: bytes,
    progress: dict | None = None,
    timeout_s: float = 60.0,
) -> JobAck:
    return _learner_call(
        session, "checkpoint", job_id, learner_id, timeout_s, iteration=iteration, state=state, progress=progress or {}
    )  # type: ignore[return-value]


def finish_job(
    session: zenoh.Session,
    job_id: str,
    learner_id: str,
    state: str,
    result: bytes = b"",
    summary: dict | None = None,
    error: str | None = None,
    timeout_s: float = 60.0,
) -> JobAck:
    return _learner_call(
        session, "finish", job_id, learner_id, timeout_s, state=state, result=result, summary=summary or {}, error=error
    )  # type: ignore[return-value]
