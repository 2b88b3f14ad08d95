"""One SSE client's view of a job's events (sans-I/O): replayed pages and live publications in, events in
order out, each exactly once, until the job's last event.

The live subscription starts before the first replay, so nothing falls between them. Events come out
numbered ``from_seq``, ``from_seq + 1``, ...; a live event beyond the next number waits in the buffer
while the replay fills the gap (:attr:`needs_replay`). At most ``max_buffered`` live events wait: a
client that does not keep up is dropped (:attr:`dropped`) rather than holding memory for it. The feed
ends (:attr:`ended`) after a ``finished`` or ``cancelled`` event, or when a replay says the job ended
and every stored event went out.
"""

from __future__ import annotations

from placectl.schemas.jobs import ACTIVE_STATES, JobState, ProgressEvent

TERMINAL_KINDS = frozenset({"finished", "cancelled"})


class EventFeed:
    def __init__(self, from_seq: int, max_buffered: int) -> None:
        if from_seq < 0 or max_buffered < 1:
            raise ValueError(f"from_seq must be >= 0 and max_buffered >= 1; got {from_seq}, {max_buffered}")
        self.next_seq, self.max_buffered = from_seq, max_buffered
        self.needs_replay, self.ended, self.dropped = True, False, False
        self._pending: dict[int, ProgressEvent] = {}
        self._live = 0  # how many of the pending events came live (bounded)
        self._job_over = False  # a replay said the job ended and held its last stored event

    def offer(self, event: ProgressEvent) -> None:
        """A live publication (from the subscription, on the loop's thread)."""
        if self.ended or self.dropped or event.seq < self.next_seq or event.seq in self._pending:
            return
        if self._live >= self.max_buffered:
            self.dropped = True
            self._pending.clear()
            return
        self._pending[event.seq] = event
        self._live += 1

    def replayed(self, events: list[ProgressEvent], job_next_seq: int, state: JobState) -> None:
        """A page of stored events (``job_events`` from :attr:`next_seq`) and what the reply says of the job."""
        for event in events:
            if event.seq >= self.next_seq:
                self._pending.setdefault(event.seq, event)
        have = max([self.next_seq - 1, *self._pending])
        self.needs_replay = have + 1 < job_next_seq  # more stored than this page held
        self._job_over = state not in ACTIVE_STATES and not self.needs_replay

    def take(self) -> list[ProgressEvent]:
        """The events to send now, in order; sets :attr:`ended` after the last one and
        :attr:`needs_replay` when a gap keeps the buffered ones back."""
        out: list[ProgressEvent] = []
        while not self.ended and self.next_seq in self._pending:
            event = self._pending.pop(self.next_seq)
            out.append(event)
            self.next_seq += 1
            self.ended = event.kind in TERMINAL_KINDS
        self._live = min(self._live, len(self._pending))
        if not self.ended and self._pending:
            self.needs_replay = True
        if not self.ended and not self._pending and self._job_over:
            self.ended = True
        return out


def sse_text(event: ProgressEvent) -> str:
    """One Server-Sent Event: ``id`` the sequence number, ``event`` the kind, ``data`` the event as JSON."""
    return f"id: {event.seq}\nevent: {event.kind}\ndata: {event.model_dump_json()}\n\n"


def resume_seq(last_event_id: str | None, from_seq: int | None) -> int:
    """Where a stream starts: after ``Last-Event-ID`` (a reconnecting EventSource), else ``?from=``, else 0.
    ValueError for an id that is no event number."""
    if last_event_id is not None and last_event_id.strip():
        text = last_event_id.strip()
        if not text.isdigit() or len(text) > 18:
            raise ValueError(f"Last-Event-ID must be an event number (0, 1, ...); got {text[:40]!r}")
        return int(text) + 1
    return 0 if from_seq is None else from_seq
