"""Settings of ``place-web``: flags over PLACE_* environment variables over defaults (placectl/settings.py).

Environment: the Zenoh client's (PLACE_ZENOH_CONNECT, _CONFIG, _CONNECT_TIMEOUT_S, _USER, _PASSWORD_FILE),
PLACE_MAX_DEMO_BYTES (the limit ``placectl submit`` and the gateway apply) and PLACE_WEB_<FIELD> for the others.
"""

from __future__ import annotations

import ipaddress
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import ClassVar

from pydantic import Field

from placectl.errors import InputError, OptionError
from placectl.schemas.keys import validate_id
from placectl.settings import MaxDemoBytes, ZenohClientSettings
from placectl.settings_util import DEFAULT_MAX_DEMO_BYTES

PROG = "place-web"
DESCRIPTION = "The job system over HTTP: REST and Server-Sent Events, asking the gateway as each visitor's user."
DEFAULT_LISTEN = "127.0.0.1:8750"
DEFAULT_USER = "web"


class WebSettings(ZenohClientSettings):
    """Where place-web listens, who it is towards the gateway, and what it accepts from HTTP clients."""

    env_prefix: ClassVar[str] = "PLACE_WEB_"

    listen: str = Field(
        default=DEFAULT_LISTEN,
        pattern=r"^(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9.\-]+):[0-9]{1,5}$",
        description="HOST:PORT to serve HTTP on ([::1]:PORT for IPv6); anything but loopback needs token_file",
    )
    user: str = Field(
        default=DEFAULT_USER,
        min_length=1,
        max_length=64,
        description="the gateway user place-web asks as on a router without logins (a Zenoh login overrides it)",
    )
    token_file: Path | None = Field(
        default=None,
        description="the bearer token(s) HTTP requests must carry: one token, or `USER TOKEN` lines (each visitor "
        "acts as that gateway user); tokens of at least 16 characters",
    )
    max_demo_bytes: MaxDemoBytes = DEFAULT_MAX_DEMO_BYTES
    rate_per_s: float = Field(default=20.0, gt=0, le=100_000, description="requests per second one client may make")
    burst: int = Field(default=60, ge=1, le=100_000, description="requests one client may make at once (bucket size)")
    sse_buffer_events: int = Field(
        default=256, ge=1, le=100_000, description="live events waiting for one slow SSE client; beyond, it is dropped"
    )
    sse_send_timeout_s: float = Field(
        default=10.0, gt=0, le=3600, description="an SSE client that takes no data this long is dropped [s]"
    )
    sse_poll_s: float = Field(
        default=5.0, gt=0, le=3600, description="an idle SSE stream sends a keep-alive and re-reads the events [s]"
    )
    gateway_timeout_s: float = Field(default=10.0, gt=0, le=3600, description="wait for a gateway reply [s]")
    video_dir: Path | None = Field(
        default=None, description="where job videos are kept (default: a directory under the system's temp dir)"
    )

    def video_path(self) -> Path:
        """The directory job videos go to."""
        import tempfile

        return self.video_dir or Path(tempfile.gettempdir()) / f"place-web-videos-{os.getuid()}"

    @property
    def host_port(self) -> tuple[str, int]:
        host, _, port = self.listen.rpartition(":")
        if not 1 <= int(port) <= 65535:
            raise OptionError(f"setting --listen / PLACE_WEB_LISTEN: port must be 1-65535; got {port}")
        return host.strip("[]"), int(port)

    @property
    def loopback(self) -> bool:
        host = self.host_port[0]
        if host == "localhost":
            return True
        try:
            return ipaddress.ip_address(host).is_loopback
        except ValueError:  # a host name: not known to be loopback
            return False

    def tokens(self) -> dict[str, str] | None:
        """``{token: gateway user}`` of the token file (visitors.py; None: no token file); InputError for an
        unreadable file or one not in either form."""
        from placectl.web.visitors import parse_tokens

        if self.token_file is None:
            return None
        try:
            text = self.token_file.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"PLACE_WEB_TOKEN_FILE {str(self.token_file)!r}: cannot read: {exc}") from None
        return parse_tokens(text, f"PLACE_WEB_TOKEN_FILE {self.token_file}", self.gateway_user())

    def gateway_user(self) -> str:
        """Who place-web is towards the gateway: its Zenoh login if it has one, else ``user``."""
        return validate_id(self.zenoh_user or self.user, what="place-web's gateway user (PLACE_WEB_USER)")


ENV_NAMES = WebSettings.env_names()


def parse_settings(argv: Sequence[str] | None = None, environ: Mapping[str, str] | None = None) -> WebSettings:
    """Parse ``place-web`` flags; unset flags fall back to the environment, then the defaults."""
    return WebSettings.parse(argv, environ, prog=PROG, description=DESCRIPTION)
