"""Quick probes of the router's endpoints: before a client opens a session, and after it failed.

- :func:`check_listening`, before: when every endpoint is ``tcp/<host>:<port>`` and every one refuses the
  connection at once (nothing listens there), a command says so at once instead of waiting for zenoh,
  which retries a refused connection until its connect timeout (right for a service started with its
  router, a wait for nothing for a command typed while no router runs). Any other answer (a listener,
  a timeout, a name that does not resolve, a tls/ or other endpoint) is left to zenoh.
- :func:`probe_endpoint`, after zenoh said only "Unable to connect": a TCP connect and, for ``tls/``, a
  TLS handshake with the configured CA (at most ``PROBE_TIMEOUT_S`` each) tell "nothing listens there"
  from "TLS failed" from "the router refused the session" (which, once TLS is fine, means the login: a
  wrong user name or password, or none).
"""

from __future__ import annotations

import re
import socket
import ssl

import zenoh

from placectl.errors import UnavailableError
from placectl.transport.config_values import get_value

PROBE_TIMEOUT_S = 1.0
REFUSE_PROBE_TIMEOUT_S = 0.5
PROBE_MAX_ENDPOINTS = 3
_ENDPOINT = re.compile(
    r"^(?P<proto>[a-z0-9-]+)/(?:\[(?P<ip6>[^\]]+)\]|(?P<host>[^:/\[\]?#]+)):(?P<port>\d{1,5})(?:[?#].*)?$"
)


def unreachable_error(endpoints: list[str], detail: str = "") -> UnavailableError:
    """The one-line error of a router that cannot be reached at ``endpoints`` (``detail``: zenoh's words)."""
    where = ", ".join(endpoints) or "(no endpoint configured)"
    return UnavailableError(
        f"cannot reach the Zenoh router at {where}: is `placectl up` or place-router running? "
        f"set --connect or PLACE_ZENOH_CONNECT{detail}"
    )


def refuses(endpoint: str, timeout_s: float = REFUSE_PROBE_TIMEOUT_S) -> bool:
    """True if ``endpoint`` is plain TCP and its host refuses a connection to it (nothing listens there)."""
    m = _ENDPOINT.match(endpoint.strip())
    if m is None or m["proto"] != "tcp":
        return False
    try:
        with socket.create_connection((m["ip6"] or m["host"], int(m["port"])), timeout=timeout_s):
            return False
    except ConnectionRefusedError:
        return True
    except OSError:  # a timeout, an unknown host, no route: zenoh's own attempt says what it is
        return False


def check_listening(endpoints: list[str]) -> None:
    """:func:`unreachable_error` at once if every endpoint refuses (see the module docstring); else nothing."""
    if endpoints and all(refuses(e) for e in endpoints):
        raise unreachable_error(list(endpoints))


def tls_context(config: zenoh.Config, *, verify: bool) -> ssl.SSLContext:
    if not verify:
        ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
        ctx.check_hostname = False
        ctx.verify_mode = ssl.CERT_NONE
        return ctx
    ca = get_value(config, "transport/link/tls/root_ca_certificate")
    ctx = ssl.create_default_context(cafile=str(ca) if ca else None)
    ctx.check_hostname = get_value(config, "transport/link/tls/verify_name_on_connect") is not False
    return ctx


def probe_endpoint(config: zenoh.Config, endpoint: str) -> str | None:
    """Why opening a session over ``endpoint`` failed, if a quick probe can tell; None if it cannot
    (nothing listens there, or not a tcp/tls endpoint)."""
    m = _ENDPOINT.match(endpoint)
    protocols = get_value(config, "transport/link/protocols")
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
    user = get_value(config, "transport/auth/usrpwd/user")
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
                with tls_context(config, verify=False).wrap_socket(sock, server_hostname=host):
                    pass
            except (OSError, ssl.SSLError):
                return f"the Zenoh router at {endpoint} accepts connections but refused the session: {login}"
            return (
                f"the Zenoh router at {endpoint} speaks TLS, not plain TCP: "
                f"connect to tls/{endpoint[4:]} with its CA certificate"
            )
        try:
            ctx = tls_context(config, verify=True)
        except (OSError, ssl.SSLError) as exc:
            return (
                f"cannot use the CA certificate {get_value(config, 'transport/link/tls/root_ca_certificate')!r}: {exc}"
            )
        try:
            with ctx.wrap_socket(sock, server_hostname=host):
                pass
        except ssl.SSLCertVerificationError as exc:
            return (
                f"TLS with the Zenoh router at {endpoint} failed: its certificate is not accepted "
                f"({exc.verify_message or exc.reason}): "
                "check root_ca_certificate and the names in the router certificate"
            )
        except (OSError, ssl.SSLError) as exc:
            reason = getattr(exc, "reason", None) or exc
            return f"TLS handshake with the Zenoh router at {endpoint} failed ({reason}): is it a TLS listener?"
    return f"the Zenoh router at {endpoint} accepted the TLS connection but refused the session: {login}"
