"""PlaceError -> HTTP: the status of each wire code and the one-line JSON body ``{"error", "message"}``.

Options refused by place-web's own validation (an OptionError raised here, not a gateway's reply) are 422,
as FastAPI's validation errors; a gateway's refusal of options beyond its limits is ``bad_input``: 400.
"""

from __future__ import annotations

from placectl.errors import OptionError, PlaceError, TrajectoryRefusedError, WireCode, wire_code_of

STATUS_FOR_WIRE: dict[WireCode, int] = {
    WireCode.BAD_INPUT: 400,
    WireCode.TOO_LARGE: 413,
    WireCode.NOT_FOUND: 404,
    WireCode.REFUSED: 429,  # the gateway's limits: jobs per client, queue full; retry later
    WireCode.UNAVAILABLE: 503,
    WireCode.NEEDS_PROBLEM: 503,
    WireCode.STORE_UNWRITABLE: 503,
    WireCode.TIMEOUT: 504,
    WireCode.BAD_MESSAGE: 502,
    WireCode.INTERNAL: 500,
}
NOT_EXECUTABLE_STATUS = 422  # export: the trajectory cannot run on the robot (IK, joint speed)
INVALID_OPTIONS_STATUS = 422  # options that fail validation here (as FastAPI's own validation errors)


def http_status(err: BaseException) -> int:
    """The HTTP status of an error (500 for anything but a PlaceError)."""
    if isinstance(err, TrajectoryRefusedError):
        return NOT_EXECUTABLE_STATUS
    if isinstance(err, OptionError):
        return INVALID_OPTIONS_STATUS
    return STATUS_FOR_WIRE[wire_code_of(err)]


def error_body(err: BaseException) -> dict[str, str]:
    """``{"error": <wire code>, "message": <one line>}``; not a PlaceError: no details (they are logged)."""
    code = wire_code_of(err)
    if isinstance(err, TrajectoryRefusedError):
        return {"error": "not_executable", "message": str(err)}
    message = str(err) if isinstance(err, PlaceError) else "internal error (logged by place-web)"
    return {"error": code.value, "message": message}
