"""Settings and entry points of a service process: command-line flags over PLACE_* environment variables over defaults.

A service declares a frozen pydantic settings class and a table ``{field: "PLACE_..."}``;
:func:`settings_from` merges an ``argparse`` namespace (flags left at ``None`` are "not given"),
the environment and the class defaults, and turns validation errors into one-line OptionErrors.
List-valued settings (endpoints) are comma separated in the environment: :data:`CommaList`.
Every service logs in to the router the same way: :class:`ZenohLogin` (fields ``zenoh_user`` and
``zenoh_password_file``), :data:`ZENOH_LOGIN_ENV` and :func:`add_zenoh_login_flags`.
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import socket
import sys
import threading
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Annotated, Any, TypeVar

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, ValidationError

from placectl.errors import ExitCode, OptionError, PlaceError
from placectl.schemas.keys import MAX_ID_CHARS, validate_id

M = TypeVar("M", bound=BaseModel)


def split_list(value: Any) -> Any:
    """``"a, b,,c"`` -> ``("a", "b", "c")``; lists and tuples pass through (entries stripped)."""
    if isinstance(value, str):
        value = value.split(",")
    if isinstance(value, (list, tuple)):
        return tuple(str(v).strip() for v in value if str(v).strip())
    return value


CommaList = Annotated[tuple[str, ...], BeforeValidator(split_list)]

ZENOH_LOGIN_ENV = {"zenoh_user": "PLACE_ZENOH_USER", "zenoh_password_file": "PLACE_ZENOH_PASSWORD_FILE"}


class ZenohLogin(BaseModel):
    """The login to the Zenoh router (``transport/auth/usrpwd``), applied over the config file's.

    There is no password setting: the password is read from ``zenoh_password_file`` (a secret on a
    command line or in the environment is visible to other users and in process listings)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    zenoh_user: str | None = Field(
        default=None,
        min_length=1,
        max_length=128,
        pattern=r"^[^\s:]+$",
        description="user name to log in to the router; None = the config file's (transport/auth/usrpwd/user)",
    )
    zenoh_password_file: Path | None = Field(
        default=None, description="file holding the password of zenoh_user (one line); None = the config file's"
    )


def add_zenoh_login_flags(parser: argparse.ArgumentParser) -> None:
    """``--zenoh-user`` and ``--zenoh-password-file`` (for a settings class derived from ZenohLogin)."""
    parser.add_argument(
        "--zenoh-user",
        dest="zenoh_user",
        help="user name to log in to the router (env PLACE_ZENOH_USER; default: the config file's)",
    )
    parser.add_argument(
        "--zenoh-password-file",
        dest="zenoh_password_file",
        help="file holding that user's password (env PLACE_ZENOH_PASSWORD_FILE)",
    )


def first_error_line(exc: ValidationError) -> str:
    """One line: the location and message of the first validation error, and how many more there are."""
    errors = exc.errors(include_url=False, include_input=False)
    if not errors:
        return "invalid value"
    first = errors[0]
    loc = ".".join(str(part) for part in first.get("loc", ())) or "(top level)"
    more = "" if len(errors) == 1 else f" (and {len(errors) - 1} more errors)"
    return " ".join(f"{loc}: {first.get('msg', 'invalid value')}{more}".split())


def settings_from(
    cls: type[M],
    flags: argparse.Namespace | Mapping[str, Any],
    env_names: Mapping[str, str],
    environ: Mapping[str, str] | None = None,
) -> M:
    """Flags (not None) > environment (non-empty) > the class defaults, validated by ``cls``."""
    environ = os.environ if environ is None else environ
    given = vars(flags) if isinstance(flags, argparse.Namespace) else dict(flags)
    values: dict[str, Any] = {}
    for field in cls.model_fields:
        if given.get(field) is not None:
            values[field] = given[field]
        elif field in env_names and environ.get(env_names[field], "").strip():
            values[field] = environ[env_names[field]].strip()
    try:
        return cls(**values)
    except ValidationError as exc:
        errors = exc.errors(include_url=False, include_input=False)
        field = str(errors[0]["loc"][0]) if errors and errors[0]["loc"] else "?"
        where = f"--{field.replace('_', '-')}" + (f" / {env_names[field]}" if field in env_names else "")
        msg = errors[0]["msg"] if errors else "invalid value"
        raise OptionError(f"setting {where}: {msg}") from None


def run_main(
    prog: str,
    parse: Callable[[Sequence[str] | None], BaseModel],
    run: Callable[[Any], int],
    argv: Sequence[str] | None = None,
) -> int:
    """Parse settings and run; a PlaceError ends the process with one line on stderr and its exit code."""
    try:
        settings = parse(argv)
    except PlaceError as err:
        print(f"{prog}: error: {err}", file=sys.stderr, flush=True)
        return int(ExitCode.USAGE)
    try:
        return run(settings)
    except PlaceError as err:
        print(f"{prog}: error: {err}", file=sys.stderr, flush=True)
        return int(err.exit_code)


def install_stop_handlers() -> threading.Event:
    """An event set by SIGINT or SIGTERM (call from the main thread, before serving)."""
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    return stop


_NOT_ID_CHAR = re.compile(r"[^A-Za-z0-9_.\-]+")


def default_worker_id(hostname: str | None = None, pid: int | None = None) -> str:
    """``<hostname>-<pid>`` made safe as a key chunk: other characters become ``-``, no leading or double dot,
    the host part cut so that the whole id fits in 64 characters (the pid is always kept)."""
    host = socket.gethostname() if hostname is None else hostname
    suffix = f"-{os.getpid() if pid is None else pid}"
    host = re.sub(r"\.{2,}", ".", _NOT_ID_CHAR.sub("-", host)).lstrip(".")
    host = host[: MAX_ID_CHARS - len(suffix)].rstrip(".") or "worker"
    return validate_id(host + suffix, what="worker id")
