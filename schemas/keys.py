"""The Zenoh key-expression layout of placectl. Every key starts with ``place/``.

Queryables (request -> one reply):

    place/encoder/encode                  encoder: EncodeRequest -> EncodeResult
    place/worker/<worker_id>/rollout      one sim worker's rollouts (each worker its own key: zenoh
                                          does not load-balance queries, docs/design.md, Zenoh)
    place/worker/<worker_id>/info         one sim worker's self-report: (any payload) -> WorkerInfo;
                                          ``place/worker/*/info`` gets one reply per worker
    place/gateway/<op>                    gateway operations (submit, status, cancel, ...)

Publications:

    place/job/<job_id>/progress           sequence-numbered progress events of one job

Liveliness tokens (``place/alive/**`` lists every live process):

    place/alive/encoder/<instance_id>     one per encoder process
    place/alive/worker/<worker_id>        one per sim worker process
    place/alive/gateway/<instance_id>     one per gateway process
    place/alive/learner/<learner_id>      one per learner process

Identifiers put into keys pass :func:`validate_id` first: 1-64 characters of ``A-Z a-z 0-9 _ - .``,
not starting with ``.``, never containing ``..``; so no wildcard (``*``, ``**``, ``$*``), separator
(``/``), or selector characters (``?``, ``#``) can reach a key expression from user input.
"""

from __future__ import annotations

import re

from placectl.errors import InputError

PREFIX = "place"
MAX_ID_CHARS = 64
ALLOWED_ID = "1-64 characters of A-Z a-z 0-9 _ - . (not starting with '.', no '..')"
_ID = re.compile(r"[A-Za-z0-9_\-][A-Za-z0-9_.\-]{0,63}")


def validate_id(s: object, *, what: str = "identifier") -> str:
    """Return ``s`` if it is safe as one key chunk; else raise InputError listing what is allowed."""
    if not isinstance(s, str):
        raise InputError(f"{what} must be a string of {ALLOWED_ID}, got {type(s).__name__}")
    if not _ID.fullmatch(s) or ".." in s:
        shown = s if len(s) <= 80 else s[:77] + "..."
        raise InputError(f"invalid {what} {shown!r}: use {ALLOWED_ID}; never * $ / ? # or spaces")
    return s


def encoder_key() -> str:
    """Queryable of the encoder service."""
    return f"{PREFIX}/encoder/encode"


def encoder_token_key(instance_id: str) -> str:
    """Liveliness token of one encoder process."""
    return f"{PREFIX}/alive/encoder/{validate_id(instance_id, what='encoder instance id')}"


def encoder_tokens_selector() -> str:
    """Matches the liveliness tokens of every encoder."""
    return f"{PREFIX}/alive/encoder/*"


def worker_rollout_key(worker_id: str) -> str:
    """Queryable of one sim worker's rollouts."""
    return f"{PREFIX}/worker/{validate_id(worker_id, what='worker id')}/rollout"


def worker_token_key(worker_id: str) -> str:
    """Liveliness token of one sim worker."""
    return f"{PREFIX}/alive/worker/{validate_id(worker_id, what='worker id')}"


def worker_tokens_selector() -> str:
    """Matches the liveliness tokens of every sim worker."""
    return f"{PREFIX}/alive/worker/*"


def worker_info_key(worker_id: str) -> str:
    """Queryable of one sim worker's self-report (WorkerInfo)."""
    return f"{PREFIX}/worker/{validate_id(worker_id, what='worker id')}/info"


def workers_info_selector() -> str:
    """Matches the self-report queryables of every sim worker (one reply per worker)."""
    return f"{PREFIX}/worker/*/info"


def job_progress_key(job_id: str) -> str:
    """Publication key of one job's progress events."""
    return f"{PREFIX}/job/{validate_id(job_id, what='job id')}/progress"


def gateway_key(op: str) -> str:
    """Queryable of one gateway operation."""
    return f"{PREFIX}/gateway/{validate_id(op, what='gateway operation')}"


def gateway_selector() -> str:
    """Matches every gateway operation's queryable."""
    return f"{PREFIX}/gateway/*"


def gateway_token_key(instance_id: str) -> str:
    """Liveliness token of one gateway process."""
    return f"{PREFIX}/alive/gateway/{validate_id(instance_id, what='gateway instance id')}"


def gateway_tokens_selector() -> str:
    """Matches the liveliness tokens of every gateway."""
    return f"{PREFIX}/alive/gateway/*"


def jobs_progress_selector() -> str:
    """Matches the progress publications of every job."""
    return f"{PREFIX}/job/*/progress"


def learner_token_key(learner_id: str) -> str:
    """Liveliness token of one learner process."""
    return f"{PREFIX}/alive/learner/{validate_id(learner_id, what='learner id')}"


def learner_tokens_selector() -> str:
    """Matches the liveliness tokens of every learner."""
    return f"{PREFIX}/alive/learner/*"


def alive_selector() -> str:
    """Matches the liveliness tokens of every placectl process."""
    return f"{PREFIX}/alive/**"
