"""Client side of the sim workers: a rollout on one worker's key, the live workers, their self-reports.

There is no shared worker key to query (zenoh does not load-balance, docs/design.md, Zenoh): the caller
picks a worker id from :func:`live_workers` (liveliness tokens) and sends it a batch with
:func:`rollout_remote`; on UnavailableError (gone, hung, too slow) or a ``refused`` RemoteError it
sends the batch to another worker.
"""

from __future__ import annotations

import zenoh

from placectl.errors import BadMessageError, PlaceError, UnavailableError
from placectl.schemas.arrays import MAX_ARRAY_BYTES
from placectl.schemas.keys import tokens_selector, worker_info_key, worker_rollout_key, workers_info_selector
from placectl.schemas.rollout import RolloutReply, RolloutRequest, WorkerInfo
from placectl.schemas.wire import decode_message, encode_message
from placectl.transport.request import request as request_reply

DEFAULT_TIMEOUT_S = 120.0
DEFAULT_INFO_TIMEOUT_S = 2.0
MAX_REPLY_BYTES = 2 * MAX_ARRAY_BYTES
MAX_INFO_BYTES = 64 * 1024


def _check_reply(reply: RolloutReply, request: RolloutRequest, worker_id: str) -> RolloutReply:
    sent = (request.job_id, request.iteration, request.first_sample, request.n_samples)
    got = (reply.job_id, reply.iteration, reply.first_sample, len(reply.results))
    if got != sent:
        raise BadMessageError(
            f"worker {worker_id} answered another batch: expected (job, iteration, first sample, samples) {sent}, "
            f"got {got}"
        )
    return reply


def rollout_remote(
    session: zenoh.Session,
    worker_id: str,
    request: RolloutRequest,
    timeout_s: float = DEFAULT_TIMEOUT_S,
) -> RolloutReply:
    """Simulate ``request`` on worker ``worker_id``.

    Raises UnavailableError when the worker does not answer within ``timeout_s`` (not running, killed,
    hung, or too slow), RemoteError with the worker's code for an error reply (``refused``: its queue
    is full), BadMessageError for a reply that is not the RolloutReply of this request.
    """
    key = worker_rollout_key(worker_id)
    reply = request_reply(
        session,
        key,
        encode_message(request),
        RolloutReply,
        timeout_s=timeout_s,
        max_reply_bytes=MAX_REPLY_BYTES,
        peer=f"worker {worker_id}",
        unanswered=f"worker {worker_id} did not answer on {key} within {timeout_s:g} s: it is gone, hung or too slow; "
        "send the batch to another live worker",
    )
    return _check_reply(reply, request, worker_id)


def live_workers(session: zenoh.Session, timeout_s: float = DEFAULT_INFO_TIMEOUT_S) -> list[str]:
    """The ids of the sim workers whose liveliness tokens are up (sorted; empty if none)."""
    replies = session.liveliness().get(tokens_selector("worker"), timeout=timeout_s)
    return sorted(str(r.ok.key_expr).rsplit("/", 1)[-1] for r in replies if r.ok is not None)


def worker_info(session: zenoh.Session, worker_id: str, timeout_s: float = DEFAULT_INFO_TIMEOUT_S) -> WorkerInfo:
    """One worker's self-report; UnavailableError if it does not answer within ``timeout_s``."""
    key = worker_info_key(worker_id)
    for reply in session.get(key, timeout=timeout_s):
        if reply.ok is not None:
            return decode_message(reply.ok.payload.to_bytes(), WorkerInfo, max_bytes=MAX_INFO_BYTES)
        break
    raise UnavailableError(f"worker {worker_id} did not answer on {key} within {timeout_s:g} s: is it running?")


def workers_info(session: zenoh.Session, timeout_s: float = DEFAULT_INFO_TIMEOUT_S) -> list[WorkerInfo]:
    """The self-reports of every worker that answers within ``timeout_s``, sorted by worker id.
    A reply that is not a valid WorkerInfo is skipped (one bad worker must not hide the others)."""
    infos = []
    for reply in session.get(workers_info_selector(), timeout=timeout_s):
        if reply.ok is None:
            continue
        try:
            infos.append(decode_message(reply.ok.payload.to_bytes(), WorkerInfo, max_bytes=MAX_INFO_BYTES))
        except PlaceError:  # not a WorkerInfo, or an error envelope: skip that worker
            continue
    return sorted(infos, key=lambda info: info.worker_id)
