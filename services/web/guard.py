"""ASGI middleware in front of every route: the bearer token (when place-web has one) and the per-client
token bucket (limits.py). Both answer before the app reads a byte of the body.

``/healthz`` needs no token (probes), nor ``/login`` (where a browser trades the token for a cookie: pages.py);
the token comes as ``Authorization: Bearer`` (scripts) or as the ``place_web_token`` cookie (the pages; SameSite
Strict, so no other site's page can send it). A page request without either is sent to ``/login``. Everything is
rate limited, keyed by the client's address.
"""

from __future__ import annotations

import hmac
import json
import time
from collections.abc import Callable

from starlette.types import ASGIApp, Receive, Scope, Send

from placectl.web.limits import TokenBuckets

OPEN_PATHS = frozenset({"/healthz", "/login"})
COOKIE = "place_web_token"


async def _json(send: Send, status: int, body: dict, headers: list[tuple[bytes, bytes]]) -> None:
    data = json.dumps(body).encode("utf-8")
    head = [(b"content-type", b"application/json"), (b"content-length", str(len(data)).encode()), *headers]
    await send({"type": "http.response.start", "status": status, "headers": head})
    await send({"type": "http.response.body", "body": data})


class Guard:
    def __init__(
        self, app: ASGIApp, token: str | None, buckets: TokenBuckets, clock: Callable[[], float] = time.monotonic
    ) -> None:
        self.app, self.buckets, self.clock = app, buckets, clock
        self._expected = None if token is None else f"Bearer {token}".encode()
        self._token = None if token is None else token.encode()

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        client = scope.get("client")
        wait_s = self.buckets.take(client[0] if client else "?", self.clock())
        if wait_s:
            message = f"too many requests from this client; retry in {wait_s} s (PLACE_WEB_RATE_PER_S, PLACE_WEB_BURST)"
            await _json(send, 429, {"error": "refused", "message": message}, [(b"retry-after", str(wait_s).encode())])
            return
        if self._expected is not None and scope["path"] not in OPEN_PATHS and not self._allowed(scope):
            if not scope["path"].startswith("/api/") and b"text/html" in dict(scope["headers"]).get(b"accept", b""):
                await send({"type": "http.response.start", "status": 303, "headers": [(b"location", b"/login")]})
                await send({"type": "http.response.body", "body": b""})
                return
            message = "missing or wrong token: send Authorization: Bearer <the token of PLACE_WEB_TOKEN_FILE>"
            await _json(send, 401, {"error": "refused", "message": message}, [(b"www-authenticate", b"Bearer")])
            return
        await self.app(scope, receive, send)

    def _allowed(self, scope: Scope) -> bool:
        headers = dict(scope["headers"])
        if hmac.compare_digest(headers.get(b"authorization", b""), self._expected):
            return True
        return hmac.compare_digest(cookie_value(headers.get(b"cookie", b""), COOKIE.encode()), self._token)


def cookie_value(header: bytes, name: bytes) -> bytes:
    """The value of cookie ``name`` in a Cookie header (b"" if absent)."""
    for part in header.split(b";"):
        key, _, value = part.strip().partition(b"=")
        if key == name:
            return value
    return b""
