"""Build a ``zenoh.Config`` for a placectl service or client, and open a session without hanging.

Order of precedence: zenoh's defaults < the json5 file given with ``--config`` < the explicit
arguments of :func:`build_config`. On top of that, always (DESIGN.md section 5):

- multicast scouting is OFF unless the config file turns it on (tests, containers, CI);
- shared memory is OFF (automatic SHM dropped queries under load; our traffic crosses machines);
- in client and peer mode the connect phase is bounded: ``connect/timeout_ms`` (from
  ``connect_timeout_s``), ``connect/exit_on_failure = true`` and a short retry period, each unless
  the file sets it. Measured with zenoh 1.10.2: zenoh's client default (one attempt) fails in about
  5 ms on a refused port; a peer with ``exit_on_failure`` but no ``timeout_ms`` waits forever; with
  ``timeout_ms`` zenoh retries until the timeout and then fails.

:func:`open_session` turns zenoh's ``ZError`` into :class:`~placectl.errors.UnavailableError`
(unreachable router, busy listen port) with a one-line message saying what to do.
"""

from __future__ import annotations

import json
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import zenoh

from placectl.errors import InputError, OptionError, UnavailableError

Mode = Literal["client", "peer", "router"]
MODES: tuple[str, ...] = ("client", "peer", "router")
DEFAULT_CONNECT = "tcp/127.0.0.1:7447"
DEFAULT_LISTEN = "tcp/127.0.0.1:7447"
DEFAULT_CONNECT_TIMEOUT_S = 2.0
RETRY_PERIOD_INIT_MS = 100
RETRY_PERIOD_MAX_MS = 500
ENDPOINT_EXAMPLE = "tcp/127.0.0.1:7447"

_RUST_LOCATION = re.compile(r"\s+at\s+/\S+\.rs:\d+\.?")


def zerror_text(err: BaseException) -> str:
    """zenoh's error text as one line, without the Rust source locations it carries."""
    return " ".join(_RUST_LOCATION.sub("", str(err)).split())


def _get(config: zenoh.Config, key: str) -> object:
    return json.loads(config.get_json(key))


def _set(config: zenoh.Config, key: str, value: object) -> None:
    config.insert_json5(key, json.dumps(value))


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


def build_config(
    *,
    connect: Sequence[str] | None = None,
    listen: Sequence[str] | None = None,
    mode: Mode = "client",
    config_path: str | Path | None = None,
    connect_timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S,
) -> zenoh.Config:
    """The zenoh configuration of one process.

    connect: endpoints to connect to; None keeps the file's, else (client, peer) ``DEFAULT_CONNECT``.
    listen: endpoints to listen on; None keeps the file's (or zenoh's default for the mode).
    connect_timeout_s: bound on the whole connect phase in client and peer mode (unless the file
        sets ``connect/timeout_ms``).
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
    if _get(config, "scouting/multicast/enabled") is None:
        _set(config, "scouting/multicast/enabled", False)
    _set(config, "transport/shared_memory/enabled", False)
    if mode != "router":
        _bound_connect(config, connect_timeout_s)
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


def connect_endpoints(config: zenoh.Config) -> list[str]:
    """The connect endpoints of a config, for messages."""
    endpoints = _get(config, "connect/endpoints")
    if isinstance(endpoints, dict):  # a per-mode map {router: [...], peer: [...], client: [...]}
        endpoints = endpoints.get(str(_get(config, "mode") or "peer"), [])
    return [str(e) for e in endpoints or []]


def open_session(config: zenoh.Config) -> zenoh.Session:
    """``zenoh.open`` with zenoh's failures turned into a one-line UnavailableError."""
    try:
        return zenoh.open(config)
    except zenoh.ZError as exc:
        text = zerror_text(exc)
        if "listener" in text.lower():
            raise UnavailableError(f"cannot listen: {text}; choose a free endpoint with --listen or PLACE_ZENOH_LISTEN") from None
        where = ", ".join(connect_endpoints(config)) or "(no endpoint configured)"
        detail = "" if text.startswith("Unable to connect") else f" ({text})"
        raise UnavailableError(
            f"cannot reach the Zenoh router at {where}: is `placectl up` or place-router running? "
            f"set --connect or PLACE_ZENOH_CONNECT{detail}"
        ) from None

def connect_session(
    connect: Sequence[str] | None = None,
    *,
    config_path: str | Path | None = None,
    mode: Mode = "client",
    connect_timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S,
) -> zenoh.Session:
    """Build the config and open a session in one call (the common case for clients and services)."""
    config = build_config(connect=connect, mode=mode, config_path=config_path, connect_timeout_s=connect_timeout_s)
    return open_session(config)
