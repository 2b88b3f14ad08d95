"""place-web's side of Zenoh: one session, one method per thing the HTTP side asks, each asked as the visitor's
gateway user (``user``: guard.py's, from the visitor's token; ``self.user`` is place-web's own, for its health).

Every method blocks (a Zenoh query): the HTTP side calls them on worker threads. Errors are the client
library's PlaceError classes (placectl/clients/gateway.py), mapped to HTTP statuses by errors.py.
"""

from __future__ import annotations

from collections.abc import Callable

import zenoh

from placectl.clients import gateway as gw
from placectl.clients import workers as wk
from placectl.schemas.jobs import (
    CancelReply,
    EventsReply,
    JobOptions,
    JobSummary,
    ProgressEvent,
    ResultReply,
    ShowReply,
    SubmitReply,
)
from placectl.schemas.keys import OPERATOR

HEALTH_TIMEOUT_S = 2.0


class GatewayLink:
    def __init__(self, session: zenoh.Session, user: str, timeout_s: float) -> None:
        self.session, self.user, self.timeout_s = session, user, timeout_s

    def submit(self, user: str, demo: bytes, filename: str, options: JobOptions, key: str | None) -> SubmitReply:
        return gw.submit_job(
            self.session, demo, client=user, filename=filename, options=options, key=key, timeout_s=self.timeout_s
        )

    def list(self, user: str, state: str | None, limit: int) -> list[JobSummary]:
        return gw.list_jobs(self.session, state=state, limit=limit, timeout_s=self.timeout_s, user=user)

    def show(self, user: str, job_id: str) -> ShowReply:
        return gw.show_job(self.session, job_id, self.timeout_s, user=user)

    def cancel(self, user: str, job_id: str) -> CancelReply:
        return gw.cancel_job(self.session, job_id, self.timeout_s, user=user)

    def events(self, user: str, job_id: str, from_seq: int) -> EventsReply:
        return gw.job_events(self.session, job_id, from_seq, timeout_s=self.timeout_s, user=user)

    def result(self, user: str, job_id: str) -> ResultReply:
        return gw.job_result(self.session, job_id, max(30.0, self.timeout_s), user=user)

    def subscribe(self, user: str, job_id: str, on_event: Callable[[ProgressEvent], None]) -> zenoh.Subscriber:
        """Live events of the job, on the user's key (the one the production router lets it subscribe to;
        the operator's: every user's). Called after ``events`` answered: the job is the user's."""
        owner = None if user == OPERATOR else user
        return gw.subscribe_progress(self.session, job_id, on_event, owner=owner)

    def workers(self) -> list[dict]:
        """One row per live sim worker: its id, whether it answered, and its self-report (as `placectl workers`)."""
        ids = wk.live_workers(self.session)
        infos = {i.worker_id: i for i in wk.workers_info(self.session)} if ids else {}
        rows = []
        for wid in ids:
            info = infos.get(wid)
            extra = {} if info is None else info.model_dump(mode="json", exclude={"worker_id"})
            rows.append({"worker_id": wid, "answered": info is not None, **extra})
        return rows

    def healthy(self) -> bool:
        """Whether the gateway answers (a one-job list as this user) within HEALTH_TIMEOUT_S."""
        gw.list_jobs(self.session, limit=1, timeout_s=HEALTH_TIMEOUT_S, user=self.user)
        return True
