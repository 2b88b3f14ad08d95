"""Who may see which job: the user of a request is the one its key names (``place/gateway/<user>/<op>``).

The gateway never takes identity from a payload. A user sees, cancels and reads (status, events,
result) only the jobs it submitted; another user's job is answered exactly as a job that does not exist
(``not_found``, the store's own message), so a job id reveals nothing. User :data:`OPERATOR` sees and
cancels every job. Who may name which user in a key is the router's business: on the production router
its access control lets each login use only its own name (deploy/zenoh/router.json5); on the open
local router anyone may name anyone (README, Security).
"""

from __future__ import annotations

from placectl.errors import RefusedError
from placectl.gateway.store import JobStore
from placectl.gateway.store_connection import no_such_job
from placectl.schemas.jobs import ListRequest, SubmitRequest
from placectl.schemas.keys import OPERATOR


def owner(store: JobStore, job_id: str) -> str:
    """The user who submitted ``job_id``; NotFoundError if the store has no such job."""
    return store.row(job_id)["client"]


def check_visible(store: JobStore, job_id: str, user: str) -> None:
    """Return if ``user`` may see ``job_id``; else the same NotFoundError as for a job that does not exist."""
    if owner(store, job_id) != user and user != OPERATOR:
        raise no_such_job(job_id)


def submitter(request: SubmitRequest, user: str) -> str:
    """The client a submission is stored under: ``user``. A payload naming someone else is refused."""
    if request.client is not None and request.client != user:
        raise RefusedError(
            f"submit request says client {request.client!r} but was sent as user {user!r}: the submitter is "
            "the user in the key place/gateway/<user>/submit; leave client out or give that user"
        )
    return user


def may_list(request: ListRequest, user: str) -> bool:
    """False when ``user`` (not the operator) asks for another user's jobs: answered with an empty list."""
    return user == OPERATOR or request.client in (None, user)


def list_client(request: ListRequest, user: str) -> str | None:
    """The client filter of a listing by ``user``: its own jobs; the operator's filter as it asked
    (None: everyone's)."""
    return request.client if user == OPERATOR else user
