"""The life of a service process: connect to the router, start serving, wait for SIGINT/SIGTERM,
stop the service, close the session. Shared by every ``place-*`` service."""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Protocol

import zenoh

from placectl.settings_util import install_stop_handlers
from placectl.transport.config import connect_session


class Service(Protocol):
    def start(self) -> None: ...

    def stop(self) -> None: ...


class ConnectSettings(Protocol):
    connect: tuple[str, ...] | None
    config: str | None
    connect_timeout_s: float
    zenoh_user: str | None
    zenoh_password_file: str | None


def session_of(settings: ConnectSettings) -> zenoh.Session:
    """The session a service's settings describe: its endpoints, config file, connect timeout and login."""
    return connect_session(
        None if settings.connect is None else list(settings.connect),
        config_path=settings.config,
        connect_timeout_s=settings.connect_timeout_s,
        user=settings.zenoh_user,
        password_file=settings.zenoh_password_file,
    )


def serve(
    prog: str,
    settings: ConnectSettings,
    make_service: Callable[[zenoh.Session], Service],
    ready_line: Callable[[Service], str],
    stopped_line: str | None = None,
) -> int:
    """Run ``make_service(session)`` until a stop signal; print ``ready_line(service)`` once serving."""
    stop = install_stop_handlers()
    session = session_of(settings)
    service = make_service(session)
    try:
        service.start()
        print(f"{prog} {ready_line(service)}", file=sys.stderr, flush=True)
        while not stop.wait(0.5):
            pass
        service.stop()
    finally:
        session.close()
    print(stopped_line or f"{prog} stopped", file=sys.stderr, flush=True)
    return 0


def undeclare_all(entities: list) -> None:
    """Undeclare a service's zenoh entities, newest first (its token, declared last, goes first); forget them."""
    for entity in reversed(entities):
        entity.undeclare()
    entities.clear()
