"""The Zenoh key-expression layout of placectl. Every key starts with ``place/``.

Queryables (request -> one reply):

    place/encoder/encode                  encoder: EncodeRequest -> EncodeResult
    place/worker/<worker_id>/rollout      one sim worker's rollouts (each worker its own key: zenoh
                                          does not load-balance queries, docs/design.md, Zenoh)
    place/worker/<worker_id>/info         one sim worker's self-report: (any payload) -> WorkerInfo;
                                          ``place/worker/*/info`` gets one reply per worker
    place/gateway/<user>/<op>             a user's gateway operations (submit, list, show, cancel, events,
                                          result): the gateway takes the user from this key, never from
                                          the payload; user ``operator`` sees every job (docs: README, Security)
    place/gateway/<op>                    the learners' gateway operations (claim, renew, progress, ...)

Publications:

    place/job/<user>/<job_id>/progress    sequence-numbered progress events of one job of ``user``
                                          (its submitter): the router's access control lets a user
                                          subscribe to its own jobs only (deploy/zenoh/router.json5)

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
from typing import Literal

from placectl.errors import InputError

PREFIX = "place"
OPERATOR = "operator"
"""The user whose gateway key sees and cancels every job (on the production router only the ``operator``
login may use it; on the open local router anyone can)."""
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


Role = Literal["encoder", "worker", "gateway", "learner"]
ROLES: tuple[Role, ...] = ("encoder", "worker", "gateway", "learner")
_ROLE_ID = {  # how an error names the id of each role
    "encoder": "encoder instance id",
    "worker": "worker id",
    "gateway": "gateway instance id",
    "learner": "learner id",
}


def _role(role: str) -> str:
    if role not in ROLES:
        raise InputError(f"unknown process role {role!r}; expected one of {', '.join(ROLES)}")
    return role


def token_key(role: Role, instance_id: str) -> str:
    """Liveliness token of one process of ``role`` (a sim worker's id is its worker id)."""
    return f"{PREFIX}/alive/{_role(role)}/{validate_id(instance_id, what=_ROLE_ID[role])}"


def tokens_selector(role: Role) -> str:
    """Matches the liveliness tokens of every process of ``role``."""
    return f"{PREFIX}/alive/{_role(role)}/*"


def alive_selector() -> str:
    """Matches the liveliness tokens of every placectl process."""
    return f"{PREFIX}/alive/**"


def encoder_key() -> str:
    """Queryable of the encoder service."""
    return f"{PREFIX}/encoder/encode"


def worker_rollout_key(worker_id: str) -> str:
    """Queryable of one sim worker's rollouts."""
    return f"{PREFIX}/worker/{validate_id(worker_id, what='worker id')}/rollout"


def worker_info_key(worker_id: str) -> str:
    """Queryable of one sim worker's self-report (WorkerInfo)."""
    return f"{PREFIX}/worker/{validate_id(worker_id, what='worker id')}/info"


def workers_info_selector() -> str:
    """Matches the self-report queryables of every sim worker (one reply per worker)."""
    return f"{PREFIX}/worker/*/info"


def job_progress_key(user: str, job_id: str) -> str:
    """Publication key of the progress events of ``user``'s job ``job_id``."""
    return f"{PREFIX}/job/{validate_id(user, what='user')}/{validate_id(job_id, what='job id')}/progress"


def job_progress_selector(job_id: str) -> str:
    """Matches the progress publications of job ``job_id`` whoever submitted it (the operator's view)."""
    return f"{PREFIX}/job/*/{validate_id(job_id, what='job id')}/progress"


def jobs_progress_selector() -> str:
    """Matches the progress publications of every job."""
    return f"{PREFIX}/job/*/*/progress"


def gateway_key(op: str) -> str:
    """Queryable of one learner operation of the gateway (claim, renew, progress, checkpoint, finish)."""
    return f"{PREFIX}/gateway/{validate_id(op, what='gateway operation')}"


def gateway_user_key(user: str, op: str) -> str:
    """Key of one user operation (submit, list, ...) asked as ``user``."""
    return f"{PREFIX}/gateway/{validate_id(user, what='user')}/{validate_id(op, what='gateway operation')}"


def gateway_users_selector(op: str) -> str:
    """The gateway's queryable of user operation ``op``, for every user."""
    return f"{PREFIX}/gateway/*/{validate_id(op, what='gateway operation')}"


def user_of_gateway_key(key: str, op: str) -> str:
    """The user named by ``key`` = ``place/gateway/<user>/<op>``; InputError for any other key (a wildcard
    or a selector in the user's place, another operation, more or fewer chunks)."""
    chunks = str(key).split("/")
    shape_ok = len(chunks) == 4 and chunks[:2] == [PREFIX, "gateway"] and chunks[3] == op
    if not shape_ok or not _ID.fullmatch(chunks[2]) or ".." in chunks[2]:
        shown = key if len(key) <= 120 else key[:117] + "..."
        raise InputError(
            f"ask the gateway on {PREFIX}/gateway/<user>/{op}, the user {ALLOWED_ID} (no wildcard); got {shown!r}"
        )
    return chunks[2]


def gateway_selector() -> str:
    """Matches every gateway operation's queryable (the learners' and every user's)."""
    return f"{PREFIX}/gateway/**"
