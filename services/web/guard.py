"""ASGI middleware in front of every route: the bearer token (when place-web has one) and the per-client
token bucket (limits.py). Both answer before the app reads a byte of the body.

``/healthz`` needs no token (probes), nor ``/login`` (where a browser trades the token for a cookie: pages.py);
the token comes as ``Authorization: Bearer`` (scripts) or as the ``place_web_token`` cookie (the pages; SameSite
Strict, so no other site's page can send it). A page request without either is sent to ``/login``. Everything is
rate limited, keyed by the client's address.

Whose the token is (visitors.py) goes into the request's scope as ``state["place_user"]``: the gateway user every
route then asks as (:func:`visitor`). Without tokens (loopback) every visitor is place-web's own user.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable

from starlette.types import ASGIApp, Receive, Scope, Send

from placectl.web.limits import TokenBuckets
from placectl.web.visitors import visitor_of

OPEN_PATHS = frozenset({"/healthz", "/login"})
COOKIE = "place_web_token"
USER_STATE = "place_user"


def visitor(request) -> str:
    """The gateway user a request asks as (set by :class:`Guard`)."""
    return request.state.place_user


async def _json(send: Send, status: int, body: dict, headers: list[tuple[bytes, bytes]]) -> None:
    data = json.dumps(body).encode("utf-8")
    head = [(b"content-type", b"application/json"), (b"content-length", str(len(data)).encode()), *headers]
    await send({"type": "http.response.start", "status": status, "headers": head})
    await send({"type": "http.response.body", "body": data})


class Guard:
    """``tokens``: token -> gateway user (None: no token needed, every visitor is ``default_user``)."""

    def __init__(
        self,
        app: ASGIApp,
        tokens: dict[str, str] | None,
        buckets: TokenBuckets,
        default_user: str,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.app, self.buckets, self.clock, self.default_user = app, buckets, clock, default_user
        self._tokens = None if tokens is None else {t.encode(): u for t, u in tokens.items()}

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
        user = self.default_user if self._tokens is None else self._visitor(scope)
        if user is None and scope["path"] not in OPEN_PATHS:
            if not scope["path"].startswith("/api/") and b"text/html" in dict(scope["headers"]).get(b"accept", b""):
                await send({"type": "http.response.start", "status": 303, "headers": [(b"location", b"/login")]})
                await send({"type": "http.response.body", "body": b""})
                return
            message = "missing or wrong token: send Authorization: Bearer <your token from PLACE_WEB_TOKEN_FILE>"
            await _json(send, 401, {"error": "refused", "message": message}, [(b"www-authenticate", b"Bearer")])
            return
        scope.setdefault("state", {})[USER_STATE] = user or self.default_user
        await self.app(scope, receive, send)

    def _visitor(self, scope: Scope) -> str | None:
        """The user of the bearer token, else of the cookie's (None: neither is anyone's)."""
        headers = dict(scope["headers"])
        bearer = headers.get(b"authorization", b"")
        if bearer.startswith(b"Bearer ") and (user := visitor_of(bearer[len(b"Bearer ") :], self._tokens)):
            return user
        cookie = cookie_value(headers.get(b"cookie", b""), COOKIE.encode())
        return visitor_of(cookie, self._tokens) if cookie else None


def cookie_value(header: bytes, name: bytes) -> bytes:
    """The value of cookie ``name`` in a Cookie header (b"" if absent)."""
    for part in header.split(b";"):
        key, _, value = part.strip().partition(b"=")
        if key == name:
            return value
    return b""
