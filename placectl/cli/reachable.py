"""Whether anything listens at the router's plain TCP endpoints, asked before the CLI opens a Zenoh session.

Zenoh retries a refused connection until its connect timeout (2 s for clients): right for a service
started together with its router, a wait for nothing for a command typed while no router runs. When
every endpoint is ``tcp/<host>:<port>`` and every one refuses the connection at once (nothing listens
there), the command says so at once, with the words ``open_session`` uses. Any other answer (a
listener, a timeout, a name that does not resolve, a tls/ or other endpoint) leaves it to Zenoh.
Standard library only: this runs before zenoh is imported.
"""

from __future__ import annotations

import re
import socket
from collections.abc import Sequence

from placectl.errors import UnavailableError

PROBE_TIMEOUT_S = 0.5
_TCP = re.compile(r"^tcp/(?:\[(?P<ip6>[^\]]+)\]|(?P<host>[^:\[\]/]+)):(?P<port>\d{1,5})$")


def refuses(endpoint: str, timeout_s: float = PROBE_TIMEOUT_S) -> bool:
    """True if ``endpoint`` is plain TCP and its host refuses a connection to it (nothing listens there)."""
    m = _TCP.match(endpoint.strip())
    if m is None:
        return False
    try:
        with socket.create_connection((m["ip6"] or m["host"], int(m["port"])), timeout=timeout_s):
            return False
    except ConnectionRefusedError:
        return True
    except OSError:  # a timeout, an unknown host, no route: Zenoh's own attempt says what it is
        return False


def check_listening(endpoints: Sequence[str]) -> None:
    """UnavailableError at once if every endpoint refuses (see the module docstring); nothing otherwise."""
    if endpoints and all(refuses(e) for e in endpoints):
        raise UnavailableError(
            f"cannot reach the Zenoh router at {', '.join(endpoints)}: is `placectl up` or place-router running? "
            "set --connect or PLACE_ZENOH_CONNECT"
        )
