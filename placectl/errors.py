"""One error hierarchy for the whole system.

Every error a user can cause is a :class:`PlaceError` subclass whose message is one line that names
the problem and what would have been valid. Each class carries a wire code (sent in error replies
between services) and the CLI maps wire codes to exit codes, so a refusal raised inside a service
reaches the user's shell as the same exit code it would have had locally.
"""

from __future__ import annotations

import enum
from typing import ClassVar


class ExitCode(enum.IntEnum):
    """Process exit codes of ``placectl`` (documented in the README)."""

    OK = 0
    INTERNAL = 1
    USAGE = 2  # click/typer's own code for bad flags
    BAD_INPUT = 3  # a demonstration or option value was refused
    UNAVAILABLE = 4  # router, service or worker could not be reached
    TIMEOUT = 5
    NOT_FOUND = 6
    REFUSED = 7  # a limit or a permission refused the request
    BAD_MESSAGE = 8  # a peer sent something that is not a valid message
    NOT_EXECUTABLE = 9  # ``placectl export``: the trajectory cannot run on the robot (IK, joint speed)
    # Job outcomes (``submit --wait``, ``watch``).
    NOT_PLACED = 10
    JOB_FAILED = 11
    JOB_CANCELLED = 12
    STORE_UNWRITABLE = 13  # the gateway's job database takes no writes (disk full, read-only): nothing was stored


class WireCode(str, enum.Enum):
    """Error codes carried in error replies on the wire."""

    BAD_INPUT = "bad_input"
    TOO_LARGE = "too_large"
    UNAVAILABLE = "unavailable"
    TIMEOUT = "timeout"
    NOT_FOUND = "not_found"
    REFUSED = "refused"
    BAD_MESSAGE = "bad_message"
    NEEDS_PROBLEM = "needs_problem"
    STORE_UNWRITABLE = "store_unwritable"
    INTERNAL = "internal"


EXIT_FOR_WIRE: dict[WireCode, ExitCode] = {
    WireCode.BAD_INPUT: ExitCode.BAD_INPUT,
    WireCode.TOO_LARGE: ExitCode.BAD_INPUT,
    WireCode.UNAVAILABLE: ExitCode.UNAVAILABLE,
    WireCode.TIMEOUT: ExitCode.TIMEOUT,
    WireCode.NOT_FOUND: ExitCode.NOT_FOUND,
    WireCode.REFUSED: ExitCode.REFUSED,
    WireCode.BAD_MESSAGE: ExitCode.BAD_MESSAGE,
    WireCode.NEEDS_PROBLEM: ExitCode.UNAVAILABLE,
    WireCode.STORE_UNWRITABLE: ExitCode.STORE_UNWRITABLE,
    WireCode.INTERNAL: ExitCode.INTERNAL,
}


class PlaceError(Exception):
    """Base of every error placectl reports to a user. ``str(err)`` is one line."""

    wire_code: ClassVar[WireCode] = WireCode.INTERNAL

    def __init__(self, message: str) -> None:
        super().__init__(" ".join(message.split()))  # one line, always

    @property
    def message(self) -> str:
        return str(self)

    @property
    def exit_code(self) -> ExitCode:
        return EXIT_FOR_WIRE[self.wire_code]


class InputError(PlaceError):
    """A value given by the user (file content, option) is not acceptable."""

    wire_code = WireCode.BAD_INPUT


class ShapeError(InputError, ValueError):
    """A core value built with an array of the wrong shape or dtype: names the field, the shape got and
    the shape expected. Also a ValueError, so that a pydantic validator raising it reports a validation
    error (a bad message) rather than an internal one."""


class DemoError(InputError):
    """A demonstration file was refused. The message starts with ``file:line:`` where one applies."""

    def __init__(
        self,
        message: str,
        *,
        source: str = "<demo>",
        line: int | None = None,
        column: str | None = None,
    ) -> None:
        where = source if line is None else f"{source}:{line}"
        col = "" if column is None else f" column {column!r}:"
        super().__init__(f"{where}:{col} {message}")
        self.source = source
        self.line = line
        self.column = column


class DemoTooLargeError(DemoError):
    wire_code = WireCode.TOO_LARGE


class OptionError(InputError):
    """An option value is out of range; the message lists what is valid."""


class UnavailableError(PlaceError):
    wire_code = WireCode.UNAVAILABLE


class StoreUnwritableError(UnavailableError):
    """The gateway's job database refused a write: the disk (or PLACE_GATEWAY_MAX_DB_BYTES) is full, or the
    file is read-only. Nothing of the request was stored; what was stored before is kept and still served.
    An UnavailableError, so a learner retries its reports until the store takes writes again."""

    wire_code = WireCode.STORE_UNWRITABLE


class TimeoutError_(PlaceError):  # noqa: N818 - the builtin name TimeoutError is taken; the trailing _ keeps it apart
    wire_code = WireCode.TIMEOUT


class NotFoundError(PlaceError):
    wire_code = WireCode.NOT_FOUND


class RefusedError(PlaceError):
    wire_code = WireCode.REFUSED


class TrajectoryRefusedError(RefusedError):
    """A trajectory the robot cannot execute: the IK failed at a waypoint, or a joint would move faster
    than its limit. Its own exit code (9), so a script can tell it from other refusals (7); on the wire
    it is ``refused``."""

    @property
    def exit_code(self) -> ExitCode:
        return ExitCode.NOT_EXECUTABLE


class BadMessageError(PlaceError):
    wire_code = WireCode.BAD_MESSAGE


class NeedsProblemError(PlaceError):
    """A sim worker does not hold the problem a rollout request names by its digest (it restarted, or its
    cache let it go): the sender sends the request again with the problem attached. A protocol signal
    between the learner and its workers, never a failure of the worker."""

    wire_code = WireCode.NEEDS_PROBLEM


class RemoteError(PlaceError):
    """An error reply received from another service, re-raised with the sender's code."""

    def __init__(self, code: WireCode, message: str) -> None:
        super().__init__(message)
        self._code = code

    @property
    def exit_code(self) -> ExitCode:
        return EXIT_FOR_WIRE[self._code]

    @property
    def code(self) -> WireCode:
        return self._code


def wire_code_of(err: BaseException) -> WireCode:
    if isinstance(err, RemoteError):
        return err.code
    if isinstance(err, PlaceError):
        return err.wire_code
    return WireCode.INTERNAL


class SceneError(InputError):
    """A scene file was refused: one line per problem (``problems``), each naming the file, the field, the
    value and what was expected. ``str(err)`` is the first, with how many more there are."""

    def __init__(self, problems: list[str] | tuple[str, ...]) -> None:
        lines = tuple(" ".join(p.split()) for p in problems) or ("scene refused",)
        more = f" (and {len(lines) - 1} more problem{'s' if len(lines) > 2 else ''})" if len(lines) > 1 else ""
        super().__init__(lines[0] + more)
        self.problems = lines


class SceneTooLargeError(SceneError):
    wire_code = WireCode.TOO_LARGE
