"""Build a ``zenoh.Config`` for a placectl service or client, and open a session without hanging.

Order of precedence: zenoh's defaults < the json5 file given with ``--config`` < the explicit
arguments of :func:`build_config`. On top of that, always (docs/design.md, Zenoh):

- multicast scouting is OFF unless the config file turns it on (tests, containers, CI);
- shared memory is OFF (automatic SHM dropped queries under load; our traffic crosses machines);
- in client and peer mode the connect phase is bounded: ``connect/timeout_ms`` (from
  ``connect_timeout_s``), ``connect/exit_on_failure = true`` and a short retry period, each unless
  the file sets it. Measured with zenoh 1.10.2: zenoh's client default (one attempt) fails in about
  5 ms on a refused port; a peer with ``exit_on_failure`` but no ``timeout_ms`` waits forever; with
  ``timeout_ms`` zenoh retries until the timeout and then fails.

Nothing else of the file is touched: its TLS (``transport/link/tls``), login
(``transport/auth/usrpwd``) and access control stay as written. A router keeps the file's listen
endpoints unless ``listen`` is given (and listens on ``DEFAULT_LISTEN`` if neither says where).

Login (placectl.transport.login, deploy/zenoh/README.md): ``user`` sets ``transport/auth/usrpwd/user``
and ``password_file`` names a file holding the password, which sets ``transport/auth/usrpwd/password``.
Files the config names (TLS certificates and keys, the router's users file) are checked before zenoh
sees them. The login helpers are re-exported here.

:func:`open_session` turns zenoh's ``ZError`` into :class:`~placectl.errors.UnavailableError`
(unreachable router, busy listen port) with a one-line message saying what to do. zenoh says only
"Unable to connect" whatever the cause, so on that failure the first endpoints are probed
(placectl.transport.probe) to tell "nothing listens there" from "TLS failed" from "the router refused
the session".
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import zenoh

from placectl.errors import InputError, OptionError, UnavailableError
from placectl.transport.config_values import get_value as _get
from placectl.transport.config_values import set_value as _set
from placectl.transport.config_values import zerror_text
from placectl.transport.login import (
    LOGIN_ENV,
    apply_login,
    check_files,
    check_users_file,
    login_from_env,
    read_password_file,
)
from placectl.transport.probe import PROBE_MAX_ENDPOINTS, probe_endpoint, unreachable_error

__all__ = [
    "DEFAULT_CONNECT",
    "DEFAULT_CONNECT_TIMEOUT_S",
    "DEFAULT_LISTEN",
    "LOGIN_ENV",
    "MODES",
    "Mode",
    "build_config",
    "check_users_file",
    "connect_endpoints",
    "connect_session",
    "listen_endpoints",
    "load_config_file",
    "login_from_env",
    "open_session",
    "read_password_file",
    "zerror_text",
]

Mode = Literal["client", "peer", "router"]
MODES: tuple[str, ...] = ("client", "peer", "router")
DEFAULT_CONNECT = "tcp/127.0.0.1:7447"
DEFAULT_LISTEN = "tcp/127.0.0.1:7447"
DEFAULT_CONNECT_TIMEOUT_S = 2.0
RETRY_PERIOD_INIT_MS = 100
RETRY_PERIOD_MAX_MS = 500
ENDPOINT_EXAMPLE = "tcp/127.0.0.1:7447"


def _set_endpoints(config: zenoh.Config, key: str, endpoints: Sequence[str]) -> None:
    for endpoint in endpoints:
        try:
            _set(config, key, [endpoint])
        except zenoh.ZError:
            raise OptionError(
                f"invalid Zenoh endpoint {endpoint!r}: expected <protocol>/<address>:<port>, e.g. {ENDPOINT_EXAMPLE}"
            ) from None
    _set(config, key, list(endpoints))


def load_config_file(path: str | Path) -> zenoh.Config:
    """Read a zenoh json5 config file; refuse it with an InputError naming the file."""
    if not Path(path).is_file():
        raise InputError(f"Zenoh config file {str(path)!r} does not exist: give the path of a json5 zenoh config file")
    try:
        return zenoh.Config.from_file(str(path))
    except zenoh.ZError as exc:
        raise InputError(f"Zenoh config file {str(path)!r} is not a valid zenoh config: {zerror_text(exc)}") from None


def _file_sets(config: zenoh.Config, key: str) -> bool:
    """Whether the loaded file changed ``key`` from zenoh's default."""
    return _get(config, key) != _get(zenoh.Config(), key)


def build_config(
    *,
    connect: Sequence[str] | None = None,
    listen: Sequence[str] | None = None,
    mode: Mode = "client",
    config_path: str | Path | None = None,
    connect_timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S,
    user: str | None = None,
    password_file: str | Path | None = None,
) -> zenoh.Config:
    """The zenoh configuration of one process.

    connect: endpoints to connect to; None keeps the file's, else (client, peer) ``DEFAULT_CONNECT``.
    listen: endpoints to listen on; None keeps the file's, else (router) ``DEFAULT_LISTEN`` (peers:
        zenoh's default).
    connect_timeout_s: bound on the whole connect phase in client and peer mode (unless the file
        sets ``connect/timeout_ms``).
    user, password_file: the login (``transport/auth/usrpwd``); None keeps the file's. A user needs a
        password (from ``password_file``: passwords do not belong in config files).
    """
    if mode not in MODES:
        raise OptionError(f"invalid Zenoh mode {mode!r}: expected one of {', '.join(MODES)}")
    if not (0 < connect_timeout_s <= 3600):
        raise OptionError(f"connect timeout {connect_timeout_s!r} s out of range: expected 0 < timeout <= 3600 s")
    config = zenoh.Config() if config_path is None else load_config_file(config_path)
    _set(config, "mode", mode)
    if connect is not None:
        _set_endpoints(config, "connect/endpoints", connect)
    elif mode != "router" and not _get(config, "connect/endpoints"):
        _set(config, "connect/endpoints", [DEFAULT_CONNECT])
    if listen is not None:
        _set_endpoints(config, "listen/endpoints", listen)
    elif mode == "router" and not _file_sets(config, "listen/endpoints"):
        _set(config, "listen/endpoints", [DEFAULT_LISTEN])
    if _get(config, "scouting/multicast/enabled") is None:
        _set(config, "scouting/multicast/enabled", False)
    _set(config, "transport/shared_memory/enabled", False)
    if mode != "router":
        _bound_connect(config, connect_timeout_s)
    apply_login(config, user, password_file)
    check_files(config, config_path)
    return config


def _bound_connect(config: zenoh.Config, connect_timeout_s: float) -> None:
    if _get(config, "connect/timeout_ms") is None:
        _set(config, "connect/timeout_ms", max(1, round(connect_timeout_s * 1000)))
    if _get(config, "connect/exit_on_failure") is None:
        _set(config, "connect/exit_on_failure", True)
    if _get(config, "connect/retry") is None:
        _set(
            config,
            "connect/retry",
            {"period_init_ms": RETRY_PERIOD_INIT_MS, "period_max_ms": RETRY_PERIOD_MAX_MS, "period_increase_factor": 2},
        )


def _mode_value(config: zenoh.Config, key: str) -> object:
    value = _get(config, key)
    if isinstance(value, dict):  # a per-mode map {router: ..., peer: ..., client: ...}
        value = value.get(str(_get(config, "mode") or "peer"))
    return value


def connect_endpoints(config: zenoh.Config) -> list[str]:
    """The connect endpoints of a config, for messages."""
    return [str(e) for e in _mode_value(config, "connect/endpoints") or []]


def listen_endpoints(config: zenoh.Config) -> list[str]:
    """The listen endpoints of a config, for messages."""
    return [str(e) for e in _mode_value(config, "listen/endpoints") or []]


def open_session(config: zenoh.Config) -> zenoh.Session:
    """``zenoh.open`` with zenoh's failures turned into a one-line UnavailableError."""
    try:
        return zenoh.open(config)
    except zenoh.ZError as exc:
        text = zerror_text(exc)
    lower = text.lower()
    if "usrpwd" in lower and "dictionary" in lower:
        raise InputError(f"the Zenoh users file is not usable: {text} (expected lines user:password)")
    if "listener" in lower or "unsupported protocol" in lower:
        where = ", ".join(listen_endpoints(config)) or "(no endpoint configured)"
        hint = (
            "; choose a free endpoint with --listen or PLACE_ZENOH_LISTEN" if "address already in use" in lower else ""
        )
        raise UnavailableError(f"cannot listen on {where}: {text}{hint}")
    endpoints = connect_endpoints(config)
    if text.startswith("Unable to connect"):
        for endpoint in endpoints[:PROBE_MAX_ENDPOINTS]:
            reason = probe_endpoint(config, endpoint)
            if reason is not None:
                raise UnavailableError(reason)
    raise unreachable_error(endpoints, "" if text.startswith("Unable to connect") else f" ({text})")


def connect_session(connect: Sequence[str] | None = None, **options: Any) -> zenoh.Session:
    """Build the config and open a session in one call (the common case for clients and services).

    ``connect`` and the keyword ``options`` (mode, config_path, connect_timeout_s, user, password_file)
    are :func:`build_config`'s, with its defaults (a client).
    """
    return open_session(build_config(connect=connect, **options))
