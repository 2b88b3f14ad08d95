"""``place-router``: a Zenoh router in a Python process (there is no zenohd on PyPI).

    place-router [--listen tcp/127.0.0.1:7447[,...]] [--config router.json5]

Environment: PLACE_ZENOH_LISTEN (comma separated), PLACE_ZENOH_CONFIG. The listen endpoints are
``--listen``'s, else the config file's (``listen/endpoints``), else tcp/127.0.0.1:7447. Everything
else comes from the file unchanged: TLS, the users file of user-password logins
(``transport/auth/usrpwd/dictionary_file``; the router logs in to nobody, so it takes no user or
password settings) and access control; deploy/zenoh/router.json5 is the production file, readable
by zenohd as well. Multicast scouting is off unless the config file turns it on.

Prints ``place-router listening on <endpoints>`` on stderr once the listeners are up, runs until
SIGINT or SIGTERM, closes the session and exits 0. Exit code 4 if it cannot listen, 3 for a config
file (or a file it names: certificates, keys, users) that is missing, unreadable or invalid, 2 for
bad settings.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import ClassVar

from pydantic import Field

from placectl.settings import PlaceSettings
from placectl.settings_util import CommaList, install_stop_handlers, run_main
from placectl.transport.config import DEFAULT_LISTEN, build_config, listen_endpoints, open_session

PROG = "place-router"
DESCRIPTION = "Zenoh router for placectl services."


class RouterSettings(PlaceSettings):
    """What the router listens on and which zenoh config file it starts from (PLACE_ZENOH_LISTEN, _CONFIG)."""

    env_prefix: ClassVar[str] = "PLACE_ZENOH_"

    listen: CommaList | None = Field(
        default=None,
        min_length=1,
        description=f"comma-separated endpoints to listen on; None = the config file's, else {DEFAULT_LISTEN}",
    )
    config: Path | None = Field(default=None, description="json5 zenoh config file, applied before the flags")


ENV_NAMES = RouterSettings.env_names()


def parse_settings(argv: Sequence[str] | None = None, environ: Mapping[str, str] | None = None) -> RouterSettings:
    """Flags over PLACE_* environment variables over defaults."""
    return RouterSettings.parse(argv, environ, prog=PROG, description=DESCRIPTION)


def run(settings: RouterSettings) -> int:
    """Open the router session, announce it, wait for a stop signal, close."""
    stop = install_stop_handlers()
    listen = None if settings.listen is None else list(settings.listen)
    config = build_config(listen=listen, mode="router", config_path=settings.config)
    session = open_session(config)
    try:
        print(f"{PROG} listening on {', '.join(listen_endpoints(config))}", file=sys.stderr, flush=True)
        while not stop.wait(0.5):
            pass
    finally:
        session.close()
    print(f"{PROG} stopped", file=sys.stderr, flush=True)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Console-script entry point."""
    return run_main(PROG, parse_settings, run, argv)


if __name__ == "__main__":
    sys.exit(main())
