"""The life of a service process: connect to the router, start serving, wait for SIGINT/SIGTERM,
stop the service, close the session. Shared by every ``place-*`` service."""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import ClassVar, Protocol, TypeVar

import zenoh

from placectl.settings_util import install_stop_handlers
from placectl.transport.config import connect_session
from placectl.transport.server import QueuedServer


class Service(Protocol):
    """What :func:`serve` runs: built from (session, settings), started, described once serving, stopped."""

    def start(self) -> None: ...

    def serving_line(self) -> str: ...

    def stop(self) -> None: ...


class ConnectSettings(Protocol):
    connect: tuple[str, ...] | None
    config: str | None
    connect_timeout_s: float
    zenoh_user: str | None
    zenoh_password_file: str | None


S = TypeVar("S", bound=ConnectSettings)


def session_of(settings: ConnectSettings) -> zenoh.Session:
    """The session a service's settings describe: its endpoints, config file, connect timeout and login."""
    return connect_session(
        None if settings.connect is None else list(settings.connect),
        config_path=settings.config,
        connect_timeout_s=settings.connect_timeout_s,
        user=settings.zenoh_user,
        password_file=settings.zenoh_password_file,
    )


def serve(prog: str, settings: S, make_service: Callable[[zenoh.Session, S], Service]) -> int:
    """Run ``make_service(session, settings)`` until SIGINT/SIGTERM; say on stderr when it serves and stopped."""
    stop = install_stop_handlers()
    session = session_of(settings)
    service = make_service(session, settings)
    try:
        service.start()
        print(f"{prog} {service.serving_line()}", file=sys.stderr, flush=True)
        while not stop.wait(0.5):
            pass
        service.stop()
    finally:
        session.close()
    print(f"{prog} stopped", file=sys.stderr, flush=True)
    return 0


def undeclare_all(entities: list) -> None:
    """Undeclare a service's zenoh entities, newest first (its token, declared last, goes first); forget them."""
    for entity in reversed(entities):
        entity.undeclare()
    entities.clear()


class QueuedService:
    """Base of a service that is one :class:`QueuedServer` (``_server``) and the zenoh entities declared for
    it (``_entities``, its liveliness token last). :meth:`stop`: token first, then the queue drains."""

    grace_s: ClassVar[float] = 30.0  # how long stop() waits for the queued requests [s]
    _server: QueuedServer
    _entities: list

    def stop(self) -> None:
        """Stop taking queries (undeclare, token first), answer what is queued, join the threads (bounded)."""
        undeclare_all(self._entities)
        self._server.stop(self.grace_s)
