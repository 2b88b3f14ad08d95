"""Helpers of the place-web tests that follow a job's Server-Sent Events over real HTTP."""

from __future__ import annotations

import threading
from dataclasses import dataclass, field

import httpx


@dataclass
class EventKinds:
    """The ``event:`` names of one SSE stream, read on a background thread until the server ends it."""

    base_url: str
    path: str
    headers: dict[str, str] = field(default_factory=dict)
    kinds: list[str] = field(default_factory=list)
    opened: threading.Event = field(default_factory=threading.Event)  # the first event came

    def start(self) -> EventKinds:
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()
        return self

    def _read(self) -> None:
        with (
            httpx.Client(base_url=self.base_url, headers=self.headers, timeout=30) as sse,
            sse.stream("GET", self.path) as resp,
        ):
            assert resp.status_code == 200, resp.status_code
            for line in resp.iter_lines():
                if line.startswith("event: "):
                    self.kinds.append(line[len("event: ") :])
                    self.opened.set()

    def ended(self, timeout_s: float) -> bool:
        """Whether the server ended the stream within ``timeout_s``."""
        self._thread.join(timeout_s)
        return not self._thread.is_alive()
