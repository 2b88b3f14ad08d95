"""A job's events as Server-Sent Events: the I/O around feed.EventFeed.

:class:`EventStream` subscribes to the job's live events (before the first replay, so nothing falls
between them), replays the stored ones from the gateway, and yields them as SSE text until the job's last
event. An idle stream sends a comment every ``poll_s`` (a dead client shows up on that write) and reads
the stored events again (a live publication Zenoh lost is replayed). :class:`SSEResponse` sends it,
each write bounded by ``send_timeout_s``: a stalled client is dropped, as is one whose live events
overflow the feed's buffer; other clients have their own.
"""

from __future__ import annotations

import asyncio
import contextlib
import sys
from collections.abc import AsyncIterator

import anyio
from starlette.concurrency import run_in_threadpool
from starlette.responses import Response
from starlette.types import Receive, Scope, Send

from placectl.errors import PlaceError
from placectl.schemas.jobs import ProgressEvent
from placectl.web.feed import EventFeed, sse_text
from placectl.web.link import GatewayLink

PROG = "place-web"


class EventStream:
    def __init__(
        self, link: GatewayLink, user: str, job_id: str, from_seq: int, *, max_buffered: int, poll_s: float
    ) -> None:
        self.link, self.user, self.job_id, self.poll_s = link, user, job_id, poll_s
        self.feed = EventFeed(from_seq, max_buffered)
        self._sub = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._wake = asyncio.Event()

    async def open(self) -> None:
        """Subscribe, then the first replay (a PlaceError, e.g. not_found, before any byte is sent)."""
        self._loop = asyncio.get_running_loop()
        self._sub = await run_in_threadpool(self.link.subscribe, self.user, self.job_id, self._on_live)
        try:
            await self._replay()
        except BaseException:
            self.close()
            raise

    def _on_live(self, event: ProgressEvent) -> None:
        """On a Zenoh thread: hand the event to the loop (never block here)."""
        loop = self._loop
        if loop is not None:
            with contextlib.suppress(RuntimeError):  # the loop closed meanwhile
                loop.call_soon_threadsafe(self._offer, event)

    def _offer(self, event: ProgressEvent) -> None:
        self.feed.offer(event)
        self._wake.set()

    async def _replay(self) -> None:
        reply = await run_in_threadpool(self.link.events, self.user, self.job_id, self.feed.next_seq)
        self.feed.replayed(reply.events, reply.next_seq, reply.state)

    async def chunks(self) -> AsyncIterator[str]:
        """SSE text until the job's last event (or the client is dropped); unsubscribes at the end."""
        feed = self.feed
        try:
            while True:
                if feed.dropped:
                    print(
                        f"{PROG}: dropped an SSE client of {self.job_id}: over {feed.max_buffered} events behind",
                        file=sys.stderr,
                        flush=True,
                    )
                    yield f"event: dropped\ndata: over {feed.max_buffered} events behind; reconnect to resume\n\n"
                    return
                for event in feed.take():
                    yield sse_text(event)
                if feed.ended:
                    return
                if feed.needs_replay:
                    try:
                        await self._replay()
                    except PlaceError as err:
                        yield f"event: error\ndata: {err}\n\n"
                        return
                    continue
                self._wake.clear()
                try:
                    await asyncio.wait_for(self._wake.wait(), self.poll_s)
                except TimeoutError:
                    feed.needs_replay = True
                    yield ": keep-alive\n\n"
        finally:
            self.close()

    def close(self) -> None:
        sub, self._sub = self._sub, None
        if sub is not None:
            with contextlib.suppress(Exception):  # the session may be closing
                sub.undeclare()


class SSEResponse(Response):
    """``text/event-stream`` of an EventStream; each write bounded by ``send_timeout_s``; ends on disconnect."""

    media_type = "text/event-stream"

    def __init__(self, stream: EventStream, send_timeout_s: float) -> None:
        self.stream, self.send_timeout_s = stream, send_timeout_s
        self.status_code, self.background = 200, None
        self.init_headers({"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        async with anyio.create_task_group() as group:

            async def until_disconnect() -> None:
                while (await receive())["type"] != "http.disconnect":
                    pass
                group.cancel_scope.cancel()

            group.start_soon(until_disconnect)
            try:
                await self._send_all(send)
            except TimeoutError:
                print(
                    f"{PROG}: dropped a stalled SSE client of {self.stream.job_id} (no write for "
                    f"{self.send_timeout_s:g} s)",
                    file=sys.stderr,
                    flush=True,
                )
            except OSError:  # the client went away
                pass
            group.cancel_scope.cancel()

    async def _send_all(self, send: Send) -> None:
        await send({"type": "http.response.start", "status": self.status_code, "headers": self.raw_headers})
        async with contextlib.aclosing(self.stream.chunks()) as chunks:
            async for text in chunks:
                with anyio.fail_after(self.send_timeout_s):
                    await send({"type": "http.response.body", "body": text.encode("utf-8"), "more_body": True})
        with anyio.fail_after(self.send_timeout_s):
            await send({"type": "http.response.body", "body": b"", "more_body": False})
