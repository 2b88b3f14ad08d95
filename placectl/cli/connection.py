"""How the job commands reach the system: the shared ``--connect`` / ``--config`` / ``--user`` / ``--json``
options, the user the gateway knows this CLI as (:func:`cli_user`), and :func:`connected` (a session to the
router, checked for a live gateway, closed after)."""

from __future__ import annotations

import contextlib
import getpass
import os
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated

import typer

from placectl.errors import OptionError, UnavailableError
from placectl.schemas.keys import validate_id
from placectl.settings_util import split_list

CONNECT_HELP = "router endpoints, comma separated (default tcp/127.0.0.1:7447)"
CONFIG_HELP = "json5 zenoh config file"
USER_HELP = (
    "who you are to the gateway on an open router (default: PLACE_CLIENT_ID, else your user name); "
    "logged in to Zenoh, always your login"
)
_NOT_ID_CHAR = re.compile(r"[^A-Za-z0-9_.\-]+")


# The options every job command shares, as typer's Annotated parameter types (default in the signature).
JobIdArg = Annotated[str, typer.Argument(help="job id (from submit or list)")]
JsonFlag = Annotated[bool, typer.Option("--json", help="print JSON on stdout")]
ConnectOpt = Annotated[str | None, typer.Option("--connect", envvar="PLACE_ZENOH_CONNECT", help=CONNECT_HELP)]
ConfigOpt = Annotated[Path | None, typer.Option("--config", envvar="PLACE_ZENOH_CONFIG", help=CONFIG_HELP)]
UserOpt = Annotated[str | None, typer.Option("--user", envvar="PLACE_USER", help=USER_HELP)]


def default_client_id() -> str:
    """PLACE_CLIENT_ID, else the user name made safe as an id: the namespace of job keys and the per-client limit."""
    env = os.environ.get("PLACE_CLIENT_ID", "").strip()
    if env:
        return validate_id(env, what="client id (PLACE_CLIENT_ID)")
    try:
        user = getpass.getuser()
    except (KeyError, OSError):
        user = "user"
    user = re.sub(r"\.{2,}", ".", _NOT_ID_CHAR.sub("-", user)).strip(".-")[:64] or "user"
    return validate_id(user, what="client id")


def cli_user(user: str | None, config: Path | None) -> str:
    """The user this CLI asks the gateway as (the ``<user>`` of ``place/gateway/<user>/<op>``): its Zenoh
    login (PLACE_ZENOH_USER, else the config file's user), which the production router lets it use and no
    other; without a login (the open local router) ``user`` (``--user`` / PLACE_USER), else
    :func:`default_client_id`. OptionError if ``user`` differs from the login or the login is no valid id."""
    from placectl.transport.config import login_from_env

    login = login_from_env()["user"] or _config_user(config)
    if login:
        validate_id(login, what="Zenoh login user (the gateway knows you by it)")
        if user is not None and user != login:
            raise OptionError(
                f"--user / PLACE_USER {user!r} is not your Zenoh login {login!r}: logged in, the gateway knows you "
                "by your login only; leave --user out or log in as that user"
            )
        return login
    if user is not None:
        return validate_id(user, what="user (--user / PLACE_USER)")
    return default_client_id()


@contextlib.contextmanager
def connected(connect: str | None, config: Path | None, *, need_gateway: bool = True) -> Iterator:
    """An open client session (closed afterwards); UnavailableError if the router, or the gateway, is not there."""
    from placectl.transport.config import build_config, connect_endpoints, login_from_env, open_session
    from placectl.transport.probe import check_listening

    endpoints = list(split_list(connect)) if connect and connect.strip() else None
    login = login_from_env()  # PLACE_ZENOH_USER, PLACE_ZENOH_PASSWORD_FILE
    zenoh_config = build_config(connect=endpoints, mode="client", config_path=config, **login)
    check_listening(connect_endpoints(zenoh_config))  # nothing listens: say so now, not after zenoh's retries
    session = open_session(zenoh_config)
    try:
        from placectl.clients.gateway import gateways_alive  # numpy, through the message schemas: after the checks

        if need_gateway and not gateways_alive(session, timeout_s=2.0):
            where = ", ".join(endpoints) if endpoints else "the configured router"
            user = login["user"] or _config_user(config)
            if user:  # logged in: the production router's access control may hide the gateway from this user
                raise UnavailableError(
                    f"the Zenoh router at {where} answers, but no gateway is visible to user {user!r}: none is "
                    "running, or the router's access control does not let this user use it (the operator's "
                    "login may)"
                )
            raise UnavailableError(
                f"the Zenoh router at {where} answers, but no gateway is running: "
                "start `placectl up` (or place-gateway) on it"
            )
        yield session
    finally:
        session.close()


def _config_user(config: Path | None) -> str | None:
    """The Zenoh user a json5 config logs in as (transport/auth/usrpwd/user), or None."""
    import json

    import zenoh

    if config is None:
        return None
    try:
        user = json.loads(zenoh.Config.from_file(str(config)).get_json("transport/auth/usrpwd/user"))
    except Exception:  # noqa: BLE001 - only for a message; connect_session has read the file already
        return None
    return user if isinstance(user, str) and user else None
