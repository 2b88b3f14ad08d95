"""What every service process shares besides its settings (those: placectl/settings.py).

List-valued settings (endpoints) are comma separated in the environment: :data:`CommaList`.
:func:`run_main` parses and runs, one line on stderr and an exit code for a PlaceError;
:func:`install_stop_handlers` turns SIGINT/SIGTERM into an event; :func:`default_worker_id` is the
``<host>-<pid>`` id of a worker or learner; :func:`first_error_line` makes a validation error one line.
This module imports only pydantic (the CLI uses it too).
"""

from __future__ import annotations

import os
import re
import signal
import socket
import sys
import threading
from collections.abc import Callable, Sequence
from typing import Annotated, Any

from pydantic import BaseModel, BeforeValidator, ValidationError

from placectl.errors import ExitCode, PlaceError
from placectl.schemas.keys import MAX_ID_CHARS, validate_id


def split_list(value: Any) -> Any:
    """``"a, b,,c"`` -> ``("a", "b", "c")``; lists and tuples pass through (entries stripped)."""
    if isinstance(value, str):
        value = value.split(",")
    if isinstance(value, (list, tuple)):
        return tuple(str(v).strip() for v in value if str(v).strip())
    return value


CommaList = Annotated[tuple[str, ...], BeforeValidator(split_list)]

# PLACE_MAX_DEMO_BYTES's default: the largest demonstration file the CLI, the gateway and the encoder accept [bytes].
DEFAULT_MAX_DEMO_BYTES = 64 * 1024 * 1024


def first_error_line(exc: ValidationError) -> str:
    """One line: the location and message of the first validation error, and how many more there are."""
    errors = exc.errors(include_url=False, include_input=False)
    if not errors:
        return "invalid value"
    first = errors[0]
    loc = ".".join(str(part) for part in first.get("loc", ())) or "(top level)"
    more = "" if len(errors) == 1 else f" (and {len(errors) - 1} more errors)"
    return " ".join(f"{loc}: {first.get('msg', 'invalid value')}{more}".split())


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
