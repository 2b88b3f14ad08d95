"""Following a job's progress (``watch``, ``submit --wait``): :class:`ProgressView` (one updating line on a
terminal, plain lines otherwise), :func:`follow` (live events plus replay, so none is missed or shown
twice) and the outcome line / JSON and exit code.

Watching subscribes to the job's live events first, then replays the stored ones from ``--from`` (0 by
default) and follows: an event with a number beyond the next expected one makes it read the missing
ones again, and every ``POLL_S`` without events it asks the gateway, so no event is missed or shown
twice and the end of the job is seen even if its publication is lost. It exits with the job's outcome:
0 placed, 10 not placed, 11 failed, 12 cancelled (5 after ``--timeout``). A job whose learner waits for
sim workers (a progress event with ``waiting_for_workers_since``) shows "waiting for sim workers since
HH:MM:SS" until they are back or the job ends.
"""

from __future__ import annotations

import contextlib
import queue
import sys
import time
from collections import deque

from placectl.cli.common import note, print_json
from placectl.errors import ExitCode, TimeoutError_, UnavailableError
from placectl.schemas.jobs import WAITING_FIELD, JobState, JobSummary, ProgressEvent

POLL_S = 2.0  # ask the gateway for missed events after this long without a live one
WORKERS_REFRESH_S = 3.0
LOST_GATEWAY_S = 30.0  # while watching: give up after the gateway has not answered for this long
RATE_WINDOW = 10  # progress events over which rollouts per second are measured
TERMINAL = (JobState.PLACED, JobState.NOT_PLACED, JobState.FAILED, JobState.CANCELLED)
OUTCOME_EXIT = {
    JobState.PLACED: ExitCode.OK,
    JobState.NOT_PLACED: ExitCode.NOT_PLACED,
    JobState.FAILED: ExitCode.JOB_FAILED,
    JobState.CANCELLED: ExitCode.JOB_CANCELLED,
}


def fmt_cost(value) -> str:
    return f"{value:.3f}" if isinstance(value, (int, float)) and not isinstance(value, bool) else "-"


def yes_no(value) -> str:
    return "-" if value is None else ("yes" if value else "no")


def waiting_text(since_unix: float) -> str:
    """``waiting for sim workers since 14:03:07 (2 min)`` (local time)."""
    waited_s = max(0.0, time.time() - since_unix)
    waited = f"{waited_s:.0f} s" if waited_s < 120 else f"{waited_s / 60:.0f} min"
    return f"waiting for sim workers since {time.strftime('%H:%M:%S', time.localtime(since_unix))} ({waited})"


class ProgressView:
    """A job's events on stderr: one updating line on a terminal, plain lines otherwise."""

    def __init__(self, job_id: str, stream=None) -> None:
        self.job_id, self.stream = job_id, stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.state = "queued"
        self.iteration = self.rollouts = self.best_cost = self.placed = None
        self.workers: int | None = None
        self.waiting_since: float | None = None  # the learner waits for sim workers since (Unix time)
        self.reported_rate: float | None = None
        self._samples: deque[tuple[float, int]] = deque(maxlen=RATE_WINDOW)
        self._drawn = False

    def rate(self) -> float | None:
        """The learner's own figure if it reports one, else measured from the events' times."""
        if self.reported_rate is not None:
            return self.reported_rate
        if len(self._samples) < 2:
            return None
        (t0, r0), (t1, r1) = self._samples[0], self._samples[-1]
        return (r1 - r0) / (t1 - t0) if t1 > t0 and r1 >= r0 else None

    def status_line(self) -> str:
        rate = self.rate()
        parts = [f"{self.job_id}  {self.state}"]
        if self.waiting_since is not None:
            parts.append(waiting_text(self.waiting_since))
        if self.iteration is not None:
            parts.append(f"iteration {self.iteration}")
        if self.rollouts is not None:
            parts.append(f"rollouts {self.rollouts}")
        parts += [
            f"best {fmt_cost(self.best_cost)}",
            f"placed {yes_no(self.placed)}",
            f"{rate:.1f} rollouts/s" if rate is not None else "- rollouts/s",
            f"workers {self.workers}" if self.workers is not None else "workers -",
        ]
        return "  ".join(parts)

    def _write(self, text: str) -> None:
        self.stream.write(text)
        self.stream.flush()

    def message(self, text: str) -> None:
        """A line of its own (above the updating line on a terminal)."""
        if self.tty:
            self._write("\r\x1b[K" + text + "\n")
            self._drawn = False
            self.redraw()
        else:
            self._write(text + "\n")

    def redraw(self) -> None:
        if self.tty:
            self._write("\r\x1b[K" + self.status_line())
            self._drawn = True

    def event(self, e: ProgressEvent) -> None:
        d = e.data
        if e.kind == "progress" and WAITING_FIELD in d:
            self._waiting(e)
            return
        if e.kind in ("progress", "checkpoint"):
            self.waiting_since = None
            self.state = "running"
            for name in ("iteration", "rollouts", "best_cost", "placed"):
                value = d.get(name, d.get("iterations") if name == "iteration" else None)
                if value is not None:
                    setattr(self, name, value)
            reported = d.get("live_workers")
            if isinstance(reported, int) and not isinstance(reported, bool):
                self.workers = reported
            rate = d.get("rollouts_per_s")
            self.reported_rate = float(rate) if isinstance(rate, (int, float)) and not isinstance(rate, bool) else None
            if isinstance(self.rollouts, int):
                self._samples.append((e.at, self.rollouts))
            if e.kind == "progress" and d.get("failed_samples"):  # samples that killed or hung their sim workers
                self.message(
                    f"{e.seq:4d} iteration {d.get('iteration')}: {d['failed_samples']} sample(s) given up as failed "
                    f"rollouts ({d.get('failed_samples_tries', '')})"
                )
            if e.kind == "progress":
                self.redraw() if self.tty else self._write(self.status_line() + "\n")
            return
        if e.kind == "submitted":
            self.message(f"{e.seq:4d} submitted {d.get('filename', '')} ({d.get('demo_bytes', '?')} bytes)")
        elif e.kind == "claimed":
            self.state = "running"
            self._samples.clear()  # the rate counts from the claim (a resumed job starts at its checkpoint's count)
            self._samples.append((e.at, self.rollouts if isinstance(self.rollouts, int) else 0))
            self.message(f"{e.seq:4d} claimed by learner {d.get('learner_id')} (claim {d.get('claims')})")
        elif e.kind == "requeued":
            self.state, self.waiting_since = "queued", None
            self.message(f"{e.seq:4d} requeued: {d.get('reason', '')} (learner {d.get('learner_id')})")
        elif e.kind == "cancelled":
            self.state, self.waiting_since = "cancelled", None
            self.message(f"{e.seq:4d} cancelled (was {d.get('was')})")
        elif e.kind == "finished":
            self.waiting_since = None
            self.state = str(d.get("state", "finished"))
            for name in ("iterations", "rollouts", "best_cost", "placed"):
                if d.get(name) is not None:
                    setattr(self, "iteration" if name == "iterations" else name, d[name])
            error = f"  error: {d['error']}" if d.get("error") else ""
            self.message(f"{e.seq:4d} finished: {self.state}{error}")

    def _waiting(self, e: ProgressEvent) -> None:
        """A learner's note: its iteration waits for sim workers since a time, or they are back (None)."""
        since, d = e.data.get(WAITING_FIELD), e.data
        self.state = "running"
        if isinstance(d.get("live_workers"), int) and not isinstance(d.get("live_workers"), bool):
            self.workers = d["live_workers"]
        if isinstance(since, (int, float)) and not isinstance(since, bool):
            self.waiting_since = float(since)
            self.message(f"{e.seq:4d} iteration {d.get('waiting_iteration', '?')} {waiting_text(self.waiting_since)}")
        else:
            self.waiting_since = None
            waited = d.get("waited_s")
            after = f" after {waited:.0f} s" if isinstance(waited, (int, float)) else ""
            self.message(f"{e.seq:4d} sim workers back{after}: iteration {d.get('waiting_iteration', '?')} goes on")

    def close(self) -> None:
        if self.tty and self._drawn:
            self._write("\n")
            self._drawn = False


def follow(
    session, job_id: str, view: ProgressView, *, from_seq: int = 0, timeout_s: float | None = None, user: str
) -> JobState:
    """Show the job's events from ``from_seq`` until it ends, asked as ``user`` (its owner, or the operator);
    its final state. TimeoutError_ after ``timeout_s``."""
    from placectl.clients import gateway as gw
    from placectl.clients.workers import live_workers
    from placectl.schemas.keys import OPERATOR

    live: queue.SimpleQueue[ProgressEvent] = queue.SimpleQueue()
    owner = None if user == OPERATOR else user  # a user may subscribe to its own jobs' key only
    subscriber = gw.subscribe_progress(session, job_id, live.put, owner=owner)  # first: nothing later is lost
    next_seq, server_next, state = from_seq, from_seq, None
    last_contact = time.monotonic()
    deadline = None if timeout_s is None else time.monotonic() + timeout_s
    next_workers = 0.0

    def catch_up(tolerant: bool) -> None:
        nonlocal next_seq, server_next, state, last_contact
        while True:
            try:
                reply = gw.job_events(session, job_id, next_seq, user=user)
            except UnavailableError:
                if not tolerant:
                    raise
                lost = time.monotonic() - last_contact
                if lost > LOST_GATEWAY_S:
                    raise UnavailableError(
                        f"lost the gateway for {lost:.0f} s while watching {job_id}; the job is kept: "
                        f"`placectl watch {job_id}` once the gateway is back"
                    ) from None
                return
            last_contact = time.monotonic()
            for e in reply.events:
                if e.seq >= next_seq:
                    view.event(e)
                    next_seq = e.seq + 1
            state, server_next = reply.state, reply.next_seq
            if not reply.events or next_seq >= reply.next_seq:
                return

    try:
        catch_up(tolerant=False)
        while not (state in TERMINAL and next_seq >= server_next):
            now = time.monotonic()
            if deadline is not None and now > deadline:
                raise TimeoutError_(
                    f"job {job_id} is still {state.value if state else 'unknown'} after {timeout_s:g} s; "
                    f"it goes on: `placectl watch {job_id}`"
                )
            if now >= next_workers:
                with contextlib.suppress(Exception):
                    view.workers = len(live_workers(session, timeout_s=1.0))
                    view.redraw()
                next_workers = now + WORKERS_REFRESH_S
            wait = min(POLL_S, WORKERS_REFRESH_S) if deadline is None else max(0.01, min(POLL_S, deadline - now))
            try:
                e = live.get(timeout=wait)
            except queue.Empty:
                catch_up(tolerant=True)
                continue
            if e.seq < next_seq:
                continue  # replayed already
            if e.seq > next_seq or e.kind in ("finished", "cancelled"):
                catch_up(tolerant=True)  # a gap, or the end: the stored events say it all (and the state)
                continue
            view.event(e)
            next_seq = e.seq + 1
            server_next = max(server_next, next_seq)
    finally:
        with contextlib.suppress(Exception):
            subscriber.undeclare()
    return state


def outcome_dict(job: JobSummary, **extra) -> dict:
    return {
        "job_id": job.job_id,
        **extra,
        "state": job.state.value,
        "placed": bool(job.placed),
        "best_cost": job.best_cost,
        "iterations": job.iterations,
        "rollouts": job.rollouts,
        "first_placed_rollout": job.first_placed_rollout,
        "error": job.error,
        "filename": job.filename,
        "key": job.key,
        "claimed_by": job.claimed_by,
    }


def outcome_line(job: JobSummary) -> str:
    line = (
        f"{job.job_id}: {job.state.value}   best cost {fmt_cost(job.best_cost)}   "
        f"{job.iterations} iterations, {job.rollouts} rollouts"
    )
    if job.first_placed_rollout is not None:
        line += f"   first placed at rollout {job.first_placed_rollout}"
    if job.error:
        line += f"   error: {job.error}"
    return line


def watch_and_report(
    session, job_id: str, *, from_seq: int, timeout_s: float | None, as_json: bool, extra: dict, user: str
) -> int:
    """Follow the job to its end, print its outcome (stdout), return the outcome's exit code."""
    from placectl.clients.gateway import show_job

    view = ProgressView(job_id)
    try:
        state = follow(session, job_id, view, from_seq=from_seq, timeout_s=timeout_s, user=user)
    except KeyboardInterrupt:
        view.close()
        note(f"stopped watching; job {job_id} goes on (`placectl watch {job_id}`, `placectl cancel {job_id}`)")
        return 130
    finally:
        view.close()
    job = show_job(session, job_id, user=user).job
    if as_json:
        print_json(outcome_dict(job, **extra))
    else:
        print(outcome_line(job))
    return int(OUTCOME_EXIT.get(state, ExitCode.INTERNAL))
