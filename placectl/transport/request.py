"""One request, one reply: :func:`request` sends a message to a queryable and returns the decoded reply, or
raises a typed error. No error text of zenoh's is ever matched.

How a timeout is told from an error reply (zenoh-python 1.10.2): when a query's timeout expires, zenoh
itself delivers an error reply (from the session, and possibly from the router's copy of the deadline)
that carries no placectl error envelope. So an error reply is classified by :func:`classify`:

- it carries a placectl error envelope (msgpack map, ``type`` ``error``): an error reply of the service;
- else, if it came at or after the query's own deadline (measured here, monotonic): a timeout;
- else: a malformed error reply (decoding it raises BadMessageError).

Errors of :func:`request` (each a PlaceError, so each reaches the shell as its exit code):

- :class:`RequestTimeoutError` (``unavailable``): no reply within ``timeout_s``;
- :class:`NoReplyError` (``unavailable``): the query ended without a reply before the deadline (nothing
  serves the key, or the service closed the query unanswered);
- RemoteError with the service's code for its error reply; with ``local_errors`` the PlaceError class of
  that code (:func:`local_error`: ``refused`` RefusedError, ``not_found`` NotFoundError, ...);
- MessageTooLargeError (``too_large``) for a reply over ``max_reply_bytes``; BadMessageError for a reply
  that is not a valid ``reply_type`` message or an error reply without an envelope.
"""

from __future__ import annotations

import enum
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, TypeVar

import msgpack
from pydantic import BaseModel

from placectl.errors import (
    BadMessageError,
    InputError,
    NotFoundError,
    PlaceError,
    RefusedError,
    RemoteError,
    StoreUnwritableError,
    TimeoutError_,
    UnavailableError,
    WireCode,
)
from placectl.schemas.wire import ERROR_TYPE, MAX_ERROR_CHARS, decode_message

if TYPE_CHECKING:
    import zenoh

M = TypeVar("M", bound=BaseModel)

TIMEOUT_SLACK_S = 0.01  # an envelope-less error reply this close to the deadline is zenoh's timeout
MAX_ERROR_ENVELOPE_BYTES = 4 * MAX_ERROR_CHARS + 256
ERROR_CLASSES: dict[WireCode, type[PlaceError]] = {
    WireCode.BAD_INPUT: InputError,
    WireCode.NOT_FOUND: NotFoundError,
    WireCode.REFUSED: RefusedError,
    WireCode.UNAVAILABLE: UnavailableError,
    WireCode.STORE_UNWRITABLE: StoreUnwritableError,
    WireCode.TIMEOUT: TimeoutError_,
    WireCode.BAD_MESSAGE: BadMessageError,
}


class UnansweredError(UnavailableError):
    """No reply to use: the base of :class:`RequestTimeoutError` and :class:`NoReplyError`."""


class RequestTimeoutError(UnansweredError):
    """No reply within the request's timeout (the service is gone, hung or too slow)."""


class NoReplyError(UnansweredError):
    """The query ended without a reply before its deadline: nothing serves the key, or the service
    closed the query unanswered."""


class ReplyKind(enum.Enum):
    OK = "ok"
    ERROR = "error"  # an error reply of the service (or a malformed one: decoding says which)
    TIMEOUT = "timeout"  # zenoh's own reply once the query's timeout expired


def is_error_envelope(payload: bytes) -> bool:
    """Whether ``payload`` is a placectl error envelope (a msgpack map whose ``type`` is ``error``)."""
    if len(payload) > MAX_ERROR_ENVELOPE_BYTES:
        return False
    try:
        envelope = msgpack.unpackb(payload, raw=False, max_array_len=0, max_ext_len=0)
    except Exception:  # noqa: BLE001 - anything msgpack refuses is not an envelope
        return False
    return isinstance(envelope, dict) and envelope.get("type") == ERROR_TYPE


def classify(ok: bool, payload: bytes, *, elapsed_s: float, timeout_s: float) -> ReplyKind:
    """The kind of one reply: ``ok`` and its payload as zenoh delivered them, ``elapsed_s`` since the query
    was sent (monotonic), ``timeout_s`` the query's zenoh timeout. Pure: for callbacks too (the learner's
    dispatcher receives its replies on zenoh threads)."""
    if ok:
        return ReplyKind.OK
    if not is_error_envelope(payload) and elapsed_s >= timeout_s - TIMEOUT_SLACK_S:
        return ReplyKind.TIMEOUT
    return ReplyKind.ERROR


def reply_parts(reply: zenoh.Reply) -> tuple[bool, bytes]:
    """(ok, payload bytes) of one zenoh reply."""
    if reply.ok is not None:
        return True, reply.ok.payload.to_bytes()
    return False, b"" if reply.err is None else reply.err.payload.to_bytes()


def classify_reply(reply: zenoh.Reply, *, elapsed_s: float, timeout_s: float) -> tuple[ReplyKind, bytes]:
    """:func:`classify` of a ``zenoh.Reply``, with its payload bytes."""
    ok, payload = reply_parts(reply)
    return classify(ok, payload, elapsed_s=elapsed_s, timeout_s=timeout_s), payload


def local_error(remote: RemoteError) -> PlaceError:
    """The PlaceError class of a remote error's code, with its message (``too_large`` and ``internal``:
    the RemoteError itself)."""
    cls = ERROR_CLASSES.get(remote.code)
    return remote if cls is None else cls(str(remote))


def raise_error_reply(payload: bytes, reply_type: type[BaseModel], *, max_bytes: int, peer: str) -> None:
    """Raise what an error reply says: its RemoteError, or BadMessageError if it is not an envelope."""
    decode_message(payload, reply_type, max_bytes=max_bytes)  # an envelope raises RemoteError
    raise BadMessageError(f"{peer} sent an error reply that carries no error envelope")


def request(
    session: zenoh.Session,
    key: str,
    payload: bytes | None,
    reply_type: type[M],
    *,
    timeout_s: float,
    max_reply_bytes: int,
    peer: str = "the service",
    unanswered: str | None = None,
    local_errors: bool = False,
    clock: Callable[[], float] = time.monotonic,
) -> M:
    """Send ``payload`` to the queryable ``key``; its reply decoded as ``reply_type``.

    peer: who answers, for messages ("worker w-1"). unanswered: the message of RequestTimeoutError and
    NoReplyError (what to do about it); None for a generic one. local_errors: raise an error reply as its
    PlaceError class (:func:`local_error`) instead of RemoteError. clock: monotonic seconds (tests pass a
    fake one). The errors: see the module.
    """
    sent_s = clock()
    for reply in session.get(key, payload=payload, timeout=timeout_s):
        kind, data = classify_reply(reply, elapsed_s=clock() - sent_s, timeout_s=timeout_s)
        if kind is ReplyKind.OK:
            return decode_message(data, reply_type, max_bytes=max_reply_bytes)
        if kind is ReplyKind.TIMEOUT:
            break
        try:
            raise_error_reply(data, reply_type, max_bytes=max_reply_bytes, peer=peer)
        except RemoteError as remote:
            if not local_errors:
                raise
            raise local_error(remote) from None
    elapsed_s = clock() - sent_s
    if elapsed_s >= timeout_s - TIMEOUT_SLACK_S:
        raise RequestTimeoutError(unanswered or f"{peer} did not answer on {key} within {timeout_s:g} s")
    raise NoReplyError(unanswered or f"no reply on {key}: nothing serves it, or {peer} closed the query unanswered")
