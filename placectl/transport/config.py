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

Login (deploy/zenoh/README.md): ``user`` sets ``transport/auth/usrpwd/user`` and ``password_file``
names a file holding the password (one line; surrounding whitespace and the newline are dropped, as
zenoh drops them in the router's users file), which sets ``transport/auth/usrpwd/password``; so no
secret needs to be in a config file, on a command line or in the environment. Files the config
names (TLS certificates and keys, the router's users file) are checked before zenoh sees them.

:func:`open_session` turns zenoh's ``ZError`` into :class:`~placectl.errors.UnavailableError`
(unreachable router, busy listen port) with a one-line message saying what to do. zenoh says only
"Unable to connect" whatever the cause, so on that failure the first endpoints are probed (a TCP
connect and, for ``tls/``, a TLS handshake with the configured CA, at most ``PROBE_TIMEOUT_S`` each)
to tell "nothing listens there" from "TLS failed" from "the router refused the session" (which,
once TLS is fine, means the login: a wrong user name or password, or none).
"""

from __future__ import annotations

import json
import os
import re
import socket
import ssl
from collections.abc import Mapping, Sequence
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
PROBE_TIMEOUT_S = 1.0
PROBE_MAX_ENDPOINTS = 3
MAX_PASSWORD_FILE_BYTES = 4096
LOGIN_ENV = {"user": "PLACE_ZENOH_USER", "password_file": "PLACE_ZENOH_PASSWORD_FILE"}
TLS_FILE_KEYS = (
    "root_ca_certificate",
    "listen_private_key",
    "listen_certificate",
    "connect_private_key",
    "connect_certificate",
)
_USER = re.compile(r"[^\s:]{1,128}")
_ENDPOINT = re.compile(
    r"^(?P<proto>[a-z0-9-]+)/(?:\[(?P<ip6>[^\]]+)\]|(?P<host>[^:/\[\]?#]+)):(?P<port>\d{1,5})(?:[?#].*)?$"
)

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


def read_password_file(path: str | Path) -> str:
    """The password in ``path``: its one line without surrounding whitespace; InputError if unusable."""
    where = f"Zenoh password file {str(path)!r}"
    p = Path(path)
    if not p.exists():
        raise InputError(f"{where} does not exist: give the file that holds this service's Zenoh password")
    if not p.is_file():
        raise InputError(f"{where} is not a file: give the file that holds this service's Zenoh password")
    try:
        with p.open("rb") as fh:
            data = fh.read(MAX_PASSWORD_FILE_BYTES + 1)
    except OSError as exc:
        raise InputError(f"cannot read {where}: {exc.strerror or exc}") from None
    if len(data) > MAX_PASSWORD_FILE_BYTES:
        raise InputError(f"{where} is over {MAX_PASSWORD_FILE_BYTES} bytes: it must hold the password only")
    try:
        password = data.decode("utf-8").strip()
    except UnicodeDecodeError:
        raise InputError(f"{where} is not UTF-8 text: it must hold the password on one line") from None
    if not password:
        raise InputError(f"{where} is empty: it must hold the password on one line")
    if "\n" in password or "\r" in password:
        raise InputError(f"{where} has more than one line: it must hold the password only, on one line")
    return password


def login_from_env(environ: Mapping[str, str] | None = None) -> dict[str, str | None]:
    """``{"user": PLACE_ZENOH_USER, "password_file": PLACE_ZENOH_PASSWORD_FILE}`` (None where unset),
    for :func:`connect_session` in processes without their own settings class (the CLI)."""
    environ = os.environ if environ is None else environ
    return {arg: (environ.get(name, "").strip() or None) for arg, name in LOGIN_ENV.items()}


def _readable_file(path: object, what: str, config_path: str | Path | None) -> None:
    where = f" ({what} in {str(config_path)!r})" if config_path is not None else f" ({what})"
    p = Path(str(path))
    if not p.is_file():
        raise InputError(f"file {str(path)!r}{where} does not exist")
    if not os.access(p, os.R_OK):
        raise InputError(f"file {str(path)!r}{where} is not readable by this user")


def _check_files(config: zenoh.Config, config_path: str | Path | None) -> None:
    """The TLS files and the users file the config names must exist and be readable (zenoh would
    say only "Unable to connect" for a missing CA file)."""
    for key in TLS_FILE_KEYS:
        value = _get(config, f"transport/link/tls/{key}")
        if value:
            _readable_file(value, f"transport/link/tls/{key}", config_path)
    dictionary = _get(config, "transport/auth/usrpwd/dictionary_file")
    if dictionary:
        _readable_file(dictionary, "transport/auth/usrpwd/dictionary_file, the users file", config_path)
        check_users_file(dictionary)


def check_users_file(path: str | Path) -> list[str]:
    """The user names of a router's users file (``user:password`` lines, blank lines allowed, as zenoh
    reads it); InputError naming the line (never the password) for anything zenoh would refuse or a
    line that would let an empty password log in."""
    where = f"Zenoh users file {str(path)!r}"
    try:
        text = Path(path).read_bytes().decode("utf-8")
    except OSError as exc:
        raise InputError(f"cannot read {where}: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise InputError(f"{where} is not UTF-8 text: expected lines user:password") from None
    users: list[str] = []
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        user, colon, password = line.partition(":")
        if not colon:
            raise InputError(f"{where} line {number}: expected user:password (no comments; blank lines are fine)")
        if not user.strip() or not password.strip():
            raise InputError(
                f"{where} line {number}: empty {'user name' if not user.strip() else 'password'} in user:password"
            )
        if user.strip() in users:
            raise InputError(
                f"{where} line {number}: user {user.strip()!r} listed twice (zenoh would keep only the last)"
            )
        users.append(user.strip())
    if not users:
        raise InputError(f"{where} lists no user: expected lines user:password")
    return users


def _apply_login(config: zenoh.Config, user: str | None, password_file: str | Path | None) -> None:
    if user is not None:
        if not _USER.fullmatch(user):
            raise OptionError(f"invalid Zenoh user name {user!r}: 1-128 characters, no spaces and no ':'")
        _set(config, "transport/auth/usrpwd/user", user)
    if password_file is not None:
        password = read_password_file(password_file)
        if not _get(config, "transport/auth/usrpwd/user"):
            raise OptionError(
                "a Zenoh password file needs a user name: set --zenoh-user / PLACE_ZENOH_USER, "
                "or transport/auth/usrpwd/user in the config file"
            )
        _set(config, "transport/auth/usrpwd/password", password)
    login_user = _get(config, "transport/auth/usrpwd/user")
    if login_user and not _get(config, "transport/auth/usrpwd/password"):
        raise OptionError(
            f"Zenoh user {login_user!r} has no password: give the file that holds it with "
            "--zenoh-password-file / PLACE_ZENOH_PASSWORD_FILE"
        )


def _file_sets(config: zenoh.Config, key: str) -> bool:
    """Whether the loaded file changed ``key`` from zenoh's default."""
    return _get(config, key) != json.loads(zenoh.Config().get_json(key))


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
    _apply_login(config, user, password_file)
    _check_files(config, config_path)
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


def _tls_context(config: zenoh.Config, *, verify: bool) -> ssl.SSLContext:
    if not verify:
        ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
        ctx.check_hostname = False
        ctx.verify_mode = ssl.CERT_NONE
        return ctx
    ca = _get(config, "transport/link/tls/root_ca_certificate")
    ctx = ssl.create_default_context(cafile=str(ca) if ca else None)
    ctx.check_hostname = _get(config, "transport/link/tls/verify_name_on_connect") is not False
    return ctx


def _probe(config: zenoh.Config, endpoint: str) -> str | None:
    """Why opening a session over ``endpoint`` failed, if a quick probe can tell; None if it cannot
    (nothing listens there, or not a tcp/tls endpoint)."""
    m = _ENDPOINT.match(endpoint)
    protocols = _get(config, "transport/link/protocols")
    if m is not None and protocols and m["proto"] not in protocols:
        return (
            f"cannot connect to {endpoint}: this config allows only {', '.join(map(str, protocols))} links "
            f"(transport/link/protocols)"
        )
    if m is None or m["proto"] not in ("tcp", "tls"):
        return None
    host, port = m["ip6"] or m["host"], int(m["port"])
    try:
        sock = socket.create_connection((host, port), timeout=PROBE_TIMEOUT_S)
    except OSError:
        return None
    user = _get(config, "transport/auth/usrpwd/user")
    login = (
        f"authentication failed for user {user!r}: check the user name and its password file "
        "(--zenoh-user, --zenoh-password-file)"
        if user
        else "it requires a login? set a user (--zenoh-user / PLACE_ZENOH_USER) and its password file "
        "(--zenoh-password-file / PLACE_ZENOH_PASSWORD_FILE)"
    )
    with sock:
        if m["proto"] == "tcp":
            try:  # a TLS listener answers a TLS handshake (not verified: only the protocol is in question)
                with _tls_context(config, verify=False).wrap_socket(sock, server_hostname=host):
                    pass
            except (OSError, ssl.SSLError):
                return f"the Zenoh router at {endpoint} accepts connections but refused the session: {login}"
            return f"the Zenoh router at {endpoint} speaks TLS, not plain TCP: connect to tls/{endpoint[4:]} with its CA certificate"
        try:
            ctx = _tls_context(config, verify=True)
        except (OSError, ssl.SSLError) as exc:
            return f"cannot use the CA certificate {_get(config, 'transport/link/tls/root_ca_certificate')!r}: {exc}"
        try:
            with ctx.wrap_socket(sock, server_hostname=host):
                pass
        except ssl.SSLCertVerificationError as exc:
            return (
                f"TLS with the Zenoh router at {endpoint} failed: its certificate is not accepted "
                f"({exc.verify_message or exc.reason}): check root_ca_certificate and the names in the router certificate"
            )
        except (OSError, ssl.SSLError) as exc:
            return f"TLS handshake with the Zenoh router at {endpoint} failed ({getattr(exc, 'reason', None) or exc}): is it a TLS listener?"
    return f"the Zenoh router at {endpoint} accepted the TLS connection but refused the session: {login}"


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
            reason = _probe(config, endpoint)
            if reason is not None:
                raise UnavailableError(reason)
    where = ", ".join(endpoints) or "(no endpoint configured)"
    detail = "" if text.startswith("Unable to connect") else f" ({text})"
    raise UnavailableError(
        f"cannot reach the Zenoh router at {where}: is `placectl up` or place-router running? "
        f"set --connect or PLACE_ZENOH_CONNECT{detail}"
    )


def connect_session(
    connect: Sequence[str] | None = None,
    *,
    config_path: str | Path | None = None,
    mode: Mode = "client",
    connect_timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S,
    user: str | None = None,
    password_file: str | Path | None = None,
) -> zenoh.Session:
    """Build the config and open a session in one call (the common case for clients and services)."""
    config = build_config(
        connect=connect,
        mode=mode,
        config_path=config_path,
        connect_timeout_s=connect_timeout_s,
        user=user,
        password_file=password_file,
    )
    return open_session(config)
