"""``place-web``: the job system over HTTP, a uvicorn server in front of one Zenoh session.

    place-web [--listen 127.0.0.1:8750] [--connect tcp/...] [--user web] [--token-file FILE] ...

Routes: placectl/web/app.py (``/openapi.json`` describes them). Its own gateway user is its Zenoh login
(PLACE_ZENOH_USER) behind the production router, else PLACE_WEB_USER (``web``); each visitor asks as the user
their token names (PLACE_WEB_TOKEN_FILE's ``USER TOKEN`` lines, visitors.py), or as place-web's own user with
one bare token or none. Listening on anything but loopback needs PLACE_WEB_TOKEN_FILE (refused otherwise: one
line, exit 3); with tokens every request but ``/healthz`` and ``/login`` needs ``Authorization: Bearer <token>``
or the login's cookie.
SIGINT/SIGTERM: stop taking connections, finish the requests in progress, close the session, exit 0.
"""

from __future__ import annotations

import contextlib
import os
import sys
import threading
from collections.abc import Iterator, Sequence

import uvicorn

from placectl.errors import OptionError
from placectl.settings_util import install_stop_handlers, run_main
from placectl.transport.runner import session_of
from placectl.web.app import create_app

os.environ.setdefault("MUJOCO_GL", "egl")  # job videos render offscreen (videos.py), before mujoco loads
from placectl.web.guard import Guard
from placectl.web.limits import TokenBuckets
from placectl.web.link import GatewayLink
from placectl.web.settings import PROG, WebSettings, parse_settings

SHUTDOWN_GRACE_S = 5.0


class _Server(uvicorn.Server):
    """uvicorn's server with placectl's ready line and signal handling (exit 0 on SIGTERM, not re-raised)."""

    ready_line = ""

    async def startup(self, sockets=None) -> None:
        await super().startup(sockets)
        if self.started:
            print(self.ready_line, file=sys.stderr, flush=True)

    @contextlib.contextmanager
    def capture_signals(self) -> Iterator[None]:
        yield


def run(settings: WebSettings) -> int:
    host, port = settings.host_port
    tokens = settings.tokens()
    if tokens is None and not settings.loopback:
        raise OptionError(
            f"--listen {settings.listen} is not a loopback address: set PLACE_WEB_TOKEN_FILE (--token-file) to a "
            "file holding a token, or listen on 127.0.0.1"
        )
    user = settings.gateway_user()
    stop = install_stop_handlers()
    session = session_of(settings)
    try:
        link = GatewayLink(session, user, settings.gateway_timeout_s)
        buckets = TokenBuckets(settings.rate_per_s, settings.burst)
        app = Guard(create_app(link, settings), tokens, buckets, default_user=user)
        config = uvicorn.Config(
            app, host=host, port=port, log_level="warning", lifespan="off", timeout_graceful_shutdown=SHUTDOWN_GRACE_S
        )
        server = _Server(config)
        shown = f"[{host}]" if ":" in host else host
        server.ready_line = f"{PROG} serving http://{shown}:{port}/ as gateway user {user}" + (
            "" if tokens is None else f" (bearer token required; {len(set(tokens.values()))} visitor user(s))"
        )
        install_watch(server, stop)
        server.run()
    finally:
        session.close()
    print(f"{PROG} stopped", file=sys.stderr, flush=True)
    return 0


def install_watch(server: uvicorn.Server, stop: threading.Event) -> None:
    """Let SIGINT/SIGTERM (the ``stop`` event) end the server: a thread turns it into ``should_exit``."""

    def watch() -> None:
        stop.wait()
        server.should_exit = True

    threading.Thread(target=watch, name="place-web-stop", daemon=True).start()


def main(argv: Sequence[str] | None = None) -> int:
    """Console-script entry point: settings from flags and PLACE_* variables, then serve until SIGINT/SIGTERM."""
    return run_main(PROG, parse_settings, run, argv)


if __name__ == "__main__":
    sys.exit(main())
