"""The versioned msgpack envelope every placectl message travels in.

    OK reply / request:  {"v": 1, "type": "<message type>", "body": {...model fields...}}
    error reply:         {"v": 1, "type": "error", "code": "<WireCode value>", "message": "<one line>"}

``code`` is a :class:`~placectl.errors.WireCode` value. All but one name a failure; ``needs_problem`` is a
sim worker saying it does not hold the problem a rollout request names by digest (schemas/problem.py):
the sender sends the same request again with the problem attached.

``type`` names come from the catalogue ``schemas/messages.py:MESSAGE_TYPES`` (a registry dict, not
a ClassVar, so models defined elsewhere such as ``EncodeResult`` need not know about the wire).
Bodies are ``model.model_dump(mode="python")`` packed with ``use_bin_type=True``; numpy arrays are
``{dtype, shape, data(bytes)}`` (schemas/arrays.py).

Decoding is bounded and total: any input either yields a validated model or raises
:class:`~placectl.errors.BadMessageError` (:class:`MessageTooLargeError` for oversize input) or, for
an error envelope, :class:`~placectl.errors.RemoteError` with the sender's code. Size is checked before
unpacking, msgpack's own limits bound every string, binary, array and map, ext types are refused, and maps
and lists may nest at most MAX_DEPTH levels.
"""

from __future__ import annotations

from typing import Any, TypeVar

import msgpack
from pydantic import BaseModel, ValidationError

from placectl.errors import BadMessageError, PlaceError, RemoteError, WireCode, wire_code_of
from placectl.schemas.messages import MESSAGE_TYPES
from placectl.settings_util import first_error_line

WIRE_VERSION = 1
ERROR_TYPE = "error"
MAX_ERROR_CHARS = 2000
DEFAULT_MAX_ARRAY_LEN = 100_000
DEFAULT_MAX_MAP_LEN = 10_000
MAX_DEPTH = 32  # levels of maps and lists in one message; valid ones have up to about 8

M = TypeVar("M", bound=BaseModel)


class MessageTooLargeError(BadMessageError):
    """A message larger than the receiver accepts (sent back as ``too_large``)."""

    wire_code = WireCode.TOO_LARGE


def message_type_of(cls: type[BaseModel]) -> str:
    """The registered ``type`` name of a message class; TypeError for an unregistered class (a bug)."""
    for name, registered in MESSAGE_TYPES.items():
        if registered is cls:
            return name
    raise TypeError(f"{cls.__name__} is not a registered message type; registered: {', '.join(MESSAGE_TYPES)}")


def encode_message(model: BaseModel) -> bytes:
    """Pack a registered message model into its envelope."""
    envelope = {"v": WIRE_VERSION, "type": message_type_of(type(model)), "body": model.model_dump(mode="python")}
    return msgpack.packb(envelope, use_bin_type=True)


def _one_line(text: str) -> str:
    line = " ".join(text.split())
    return line if len(line) <= MAX_ERROR_CHARS else line[: MAX_ERROR_CHARS - 3] + "..."


def encode_error(err: BaseException) -> bytes:
    """Pack an exception as an error envelope: a PlaceError keeps its code, anything else is ``internal``."""
    if isinstance(err, PlaceError):
        message = str(err)
    else:
        message = (
            f"internal error: {type(err).__name__}: {err}" if str(err) else f"internal error: {type(err).__name__}"
        )
    envelope = {"v": WIRE_VERSION, "type": ERROR_TYPE, "code": wire_code_of(err).value, "message": _one_line(message)}
    return msgpack.packb(envelope, use_bin_type=True)


def _unpack(data: bytes, *, max_bytes: int, max_array_len: int, max_map_len: int) -> Any:
    unpacker = msgpack.Unpacker(
        raw=False,
        strict_map_key=True,
        use_list=True,
        max_buffer_size=max(1, len(data)),
        max_bin_len=max_bytes,
        max_str_len=max_bytes,
        max_array_len=max_array_len,
        max_map_len=max_map_len,
        max_ext_len=0,
    )
    try:
        unpacker.feed(data)
        obj = unpacker.unpack()
    except msgpack.OutOfData:
        raise BadMessageError(f"truncated message: {len(data)} bytes end inside a msgpack value") from None
    except msgpack.StackError:
        raise BadMessageError("not a msgpack message: values nested too deeply") from None
    except Exception as exc:  # noqa: BLE001 - any parser failure is the sender's fault, reported as one line
        raise BadMessageError(f"not a msgpack message: {_one_line(str(exc)) or type(exc).__name__}") from None
    if unpacker.tell() != len(data):
        if not isinstance(obj, dict):  # text or other bytes that happen to start with a msgpack scalar
            raise BadMessageError(
                f"not a placectl message: expected a msgpack map with keys v, type, body; got {len(data)} "
                f"bytes starting with a msgpack {type(obj).__name__}"
            )
        raise BadMessageError(f"message has {len(data) - unpacker.tell()} bytes of trailing data after the envelope")
    return obj


def _check_depth(obj: object, limit: int = MAX_DEPTH) -> None:
    """BadMessageError if maps and lists nest deeper than ``limit`` in ``obj``. A value nested a thousand
    deep (msgpack allows 1024) would make repr(), pydantic or an Enum's error raise RecursionError, an
    ``internal`` answer (found by fuzzing). The walk recurses, but never deeper than ``limit`` + 1 frames:
    it raises there."""
    if isinstance(obj, (dict, list)):
        _walk(obj, 1, limit)


def _walk(value: dict | list, depth: int, limit: int) -> None:
    if depth > limit:
        raise BadMessageError(f"not a placectl message: maps and lists nested more than {limit} levels deep")
    for child in value.values() if isinstance(value, dict) else value:
        if isinstance(child, (dict, list)):
            _walk(child, depth + 1, limit)


def _shown(value: object) -> str:
    """A sender's value in an error message: a scalar's repr (a string cut to 60 characters), else only its type.
    Never the repr of a list or map: one nested a thousand deep would raise RecursionError (found by fuzzing)."""
    if isinstance(value, str):
        return repr(value[:60])
    if value is None or isinstance(value, (bool, int, float, bytes)):
        return repr(value[:60] if isinstance(value, bytes) else value)
    return f"of a msgpack {type(value).__name__}"


def _remote_error(envelope: dict) -> RemoteError:
    code, message = envelope.get("code"), envelope.get("message")
    if set(envelope) != {"v", "type", "code", "message"} or not isinstance(code, str) or not isinstance(message, str):
        return RemoteError(
            WireCode.BAD_MESSAGE, "malformed error reply: expected keys v, type, code, message (strings)"
        )
    try:
        wire_code = WireCode(code)
    except ValueError:
        return RemoteError(WireCode.INTERNAL, f"{_one_line(message)} (unknown error code {code[:40]!r})")
    return RemoteError(wire_code, _one_line(message) or f"remote error {code}")


def decode_message(
    data: bytes | bytearray | memoryview,
    expected: type[M],
    *,
    max_bytes: int,
    max_array_len: int = DEFAULT_MAX_ARRAY_LEN,
    max_map_len: int = DEFAULT_MAX_MAP_LEN,
) -> M:
    """Unpack and validate one message of type ``expected``; raise RemoteError for an error envelope."""
    name = message_type_of(expected)
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise BadMessageError(f"expected message bytes, got {type(data).__name__}")
    data = bytes(data)
    if len(data) > max_bytes:
        raise MessageTooLargeError(f"message of {len(data)} bytes exceeds the limit of {max_bytes} bytes")
    envelope = _unpack(data, max_bytes=max_bytes, max_array_len=max_array_len, max_map_len=max_map_len)
    _check_depth(envelope)
    if not isinstance(envelope, dict) or "v" not in envelope:
        raise BadMessageError(
            f"not a placectl message: expected a map with keys v, type, body; got {type(envelope).__name__}"
        )
    version = envelope["v"]
    if type(version) is not int or version != WIRE_VERSION:
        raise BadMessageError(f"message version {_shown(version)} not supported: expected version {WIRE_VERSION}")
    kind = envelope.get("type")
    if kind == ERROR_TYPE:
        raise _remote_error(envelope)
    if kind != name:
        raise BadMessageError(f"expected a {name!r} message, got type {_shown(kind)}")
    if set(envelope) != {"v", "type", "body"} or not isinstance(envelope["body"], dict):
        raise BadMessageError(f"malformed {name!r} message: expected exactly the keys v, type, body (a map)")
    try:
        return expected.model_validate(envelope["body"])
    except ValidationError as exc:
        raise BadMessageError(f"invalid {name!r} message: {first_error_line(exc)}") from None


def decode_request(data: bytes | bytearray | memoryview, expected: type[M], *, max_bytes: int) -> M:
    """:func:`decode_message` for a service reading a request: an error envelope sent as a request is a
    BadMessageError, never a RemoteError whose code and message the sender chose (a service would
    otherwise answer with them)."""
    try:
        return decode_message(data, expected, max_bytes=max_bytes)
    except RemoteError:
        raise BadMessageError(
            f"expected a {message_type_of(expected)!r} message, got an error reply; a request is never an error"
        ) from None


def message_json_schemas() -> dict[str, dict]:
    """The JSON Schema of the body of every registered message, by type name."""
    return {name: cls.model_json_schema() for name, cls in MESSAGE_TYPES.items()}
