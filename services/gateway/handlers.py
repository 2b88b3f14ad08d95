"""The gateway's requests without Zenoh: decode and check one request, run it on the store, encode the answer.

:func:`decode_request` is the check at the door (size, envelope, schema; for a submission also the
gateway's per-job limits, :func:`within_limits`, and the demonstration itself, read with the encoder's
reader so a malformed file is refused at once with the reader's one-line ``file:line:`` error, code
``bad_input``; several files of one job: their sum within the size limit, each read, and checked to be one
task, submit_check.check_demos). :func:`run_op` calls the store, as the user the request's key named
(identity.py: a user sees only its own jobs).
:func:`answer` turns any outcome into reply bytes and never raises.
"""

from __future__ import annotations

import sqlite3
import sys
from collections.abc import Callable

from pydantic import BaseModel

from placectl.dmp.submit_check import check_demos
from placectl.errors import (
    BadMessageError,
    DemoTooLargeError,
    RefusedError,
    RemoteError,
    StoreUnwritableError,
    UnavailableError,
)
from placectl.gateway import identity
from placectl.gateway.settings import PROG, GatewaySettings
from placectl.gateway.store import JobStore
from placectl.gateway.store_schema import unwritable_reason
from placectl.scenes.submit_check import check_submitted_scene
from placectl.schemas.jobs import (
    GATEWAY_OPS,
    MAX_STATE_BYTES,
    USER_OPS,
    ClaimReply,
    JobOptions,
    ListReply,
    Message,
    SubmitRequest,
)
from placectl.schemas.wire import MessageTooLargeError, decode_message, encode_message, message_type_of
from placectl.transport.server import error_reply

ENVELOPE_OVERHEAD_BYTES = 1024 * 1024  # options, ids, progress fields and framing around the bytes fields
SMALL_REQUEST_BYTES = 1024 * 1024
BLOB_OPS = ("checkpoint", "finish")


def max_request_bytes(op: str, settings: GatewaySettings) -> int:
    """The largest request accepted for ``op``: a demo, a checkpoint or result, or a small request."""
    if op == "submit":
        return settings.max_demo_bytes + settings.max_scene_bytes + ENVELOPE_OVERHEAD_BYTES
    if op in BLOB_OPS:
        return MAX_STATE_BYTES + ENVELOPE_OVERHEAD_BYTES
    return SMALL_REQUEST_BYTES


def decode_request(op: str, payload: bytes, settings: GatewaySettings) -> Message:
    """Validated request of ``op``; BadMessageError / MessageTooLargeError / DemoError otherwise."""
    request_cls = GATEWAY_OPS[op][0]
    limit_bytes = max_request_bytes(op, settings)
    if len(payload) > limit_bytes:
        what = (
            f"demo files up to {settings.max_demo_bytes} bytes (PLACE_MAX_DEMO_BYTES) and a scene up to "
            f"{settings.max_scene_bytes} bytes (PLACE_MAX_SCENE_BYTES)"
            if op == "submit"
            else f"up to {limit_bytes} bytes"
        )
        raise MessageTooLargeError(f"{op} request of {len(payload)} bytes is larger than this gateway accepts: {what}")
    try:
        request = decode_message(payload, request_cls, max_bytes=limit_bytes)
    except RemoteError:  # an error envelope as a request: answer it as what it is, never with the code it carries
        raise BadMessageError(
            f"expected a {message_type_of(request_cls)!r} message, got an error reply; a request is never an error"
        ) from None
    if isinstance(request, SubmitRequest):
        files = [(request.demo, request.filename), *((m.data, m.filename) for m in request.more_demos)]
        total = sum(len(data) for data, _ in files)
        if total > settings.max_demo_bytes:
            what = "file is" if len(files) == 1 else f"the {len(files)} files are"
            raise DemoTooLargeError(
                f"{what} {total} bytes, over the gateway's limit of "
                f"{settings.max_demo_bytes} bytes (PLACE_MAX_DEMO_BYTES)",
                source=request.filename,
            )
        request = request.model_copy(update={"options": within_limits(request.options, settings)})
        check_demos(files, request.options.read_options(), max_bytes=settings.max_demo_bytes)
        if request.options.scene is not None:
            check_submitted_scene(request.options.scene, settings.max_scene_bytes)
    return request


def within_limits(options: JobOptions, settings: GatewaySettings) -> JobOptions:
    """The options a job runs with: RefusedError (one line: option, value, allowed range) for a budget,
    iteration budget, wall-time limit or number of worlds over this gateway's; a budget or wall time left
    None gets the maximum."""
    if options.iterations > settings.max_iterations:
        raise RefusedError(
            f"option iterations={options.iterations} refused: this gateway accepts 0 to "
            f"{settings.max_iterations} iterations (PLACE_GATEWAY_MAX_ITERATIONS)"
        )
    if options.budget is not None and options.budget > settings.max_budget:
        raise RefusedError(
            f"option budget={options.budget} refused: this gateway accepts 1 to "
            f"{settings.max_budget} rollouts (PLACE_GATEWAY_MAX_BUDGET)"
        )
    if options.max_wall_s is not None and options.max_wall_s > settings.max_wall_s:
        raise RefusedError(
            f"option max_wall_s={options.max_wall_s:g} refused: this gateway accepts more than 0 and "
            f"at most {settings.max_wall_s:g} s (PLACE_GATEWAY_MAX_WALL_S)"
        )
    if options.worlds > settings.max_worlds:
        raise RefusedError(
            f"option worlds={options.worlds} refused: this gateway accepts 1 to "
            f"{settings.max_worlds} worlds (PLACE_GATEWAY_MAX_WORLDS)"
        )
    filled = {
        "budget": settings.max_budget if options.budget is None else options.budget,
        "max_wall_s": settings.max_wall_s if options.max_wall_s is None else options.max_wall_s,
    }
    return options.model_copy(update=filled)


def run_op(op: str, req, store: JobStore, settings: GatewaySettings, user: str | None = None) -> BaseModel:
    """Perform one decoded request on the store; the reply model. ``user``: who asked a user operation (the
    user in its key, identity.py), None for the learners' operations."""
    lease_s = getattr(req, "lease_s", None) or settings.lease_s
    if op in USER_OPS:
        if user is None:
            raise AssertionError(f"user operation {op!r} without its user")  # service.py passes it: a bug
        if op not in ("submit", "list"):
            identity.check_visible(store, req.job_id, user)
    if op == "submit":
        fields = ("demo", "filename", "options", "key", "more_demos")
        return store.submit(client=identity.submitter(req, user), **{name: getattr(req, name) for name in fields})
    if op == "list":
        if not identity.may_list(req, user):
            return ListReply(jobs=[])
        return ListReply(jobs=store.list(state=req.state, client=identity.list_client(req, user), limit=req.limit))
    if op == "show":
        return store.get(req.job_id)
    if op == "cancel":
        return store.cancel(req.job_id)
    if op in ("events", "job_events"):  # job_events: a learner's, of the job it holds or held (no user)
        return store.events(req.job_id, req.from_seq, req.max_events)
    if op == "result":
        return store.result(req.job_id)
    if op == "claim":
        return ClaimReply(job=store.claim(req.learner_id, lease_s, max_claims=settings.max_claims))
    if op == "renew":
        return store.renew(req.job_id, req.learner_id, lease_s)
    if op == "progress":
        return store.progress(req.job_id, req.learner_id, req.data)
    if op == "checkpoint":
        return store.checkpoint(req.job_id, req.learner_id, req.iteration, req.state, req.progress)
    if op == "finish":
        return store.finish(req.job_id, req.learner_id, req.state, req.result, req.summary, req.error)
    raise AssertionError(f"unknown gateway operation {op!r}")  # GATEWAY_OPS and this table disagree: a bug


def failure_reply(op: str, err: BaseException) -> bytes:
    """The error reply for ``err``: refusals keep their code; database trouble is ``unavailable``; anything
    else is ``internal`` and its traceback goes to stderr."""
    if (unwritable := unwritable_reason(err)) is not None:  # disk full, read-only: nothing was stored
        why, hint = unwritable
        print(f"{PROG}: job database {why}: {op} refused ({err})", file=sys.stderr, flush=True)
        err = StoreUnwritableError(
            f"the gateway's job database {why} ({err}): {op} refused and nothing of it stored; "
            f"the jobs already accepted are kept and served; {hint}"
        )
    elif isinstance(err, sqlite3.OperationalError):  # locked, I/O: the store, not the request
        print(f"{PROG}: job database error during {op}: {err}", file=sys.stderr, flush=True)
        err = UnavailableError(f"the gateway's job database failed during {op} ({err}); retry later")
    return error_reply(err, f"{PROG}: unexpected error during {op}:")


def answer(op: str, work: Callable[[], BaseModel]) -> tuple[bool, bytes]:
    """(ok, reply bytes) of ``work()``. Never raises."""
    try:
        return True, encode_message(work())
    except Exception as err:  # noqa: BLE001 - every failure is answered, never raised into zenoh
        return False, failure_reply(op, err)
