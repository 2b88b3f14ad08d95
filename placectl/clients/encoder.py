"""Client side of the encoder service: one query on ``place/encoder/encode``."""

from __future__ import annotations

import zenoh

from placectl.errors import BadMessageError, UnavailableError
from placectl.schemas.arrays import MAX_ARRAY_BYTES
from placectl.schemas.encode import EncodeOptions, EncodeResult
from placectl.schemas.keys import encoder_key, encoder_tokens_selector
from placectl.schemas.messages import EncodeRequest
from placectl.schemas.wire import decode_message, encode_message

DEFAULT_TIMEOUT_S = 60.0
MAX_REPLY_BYTES = 2 * MAX_ARRAY_BYTES
ZENOH_TIMEOUT_PAYLOAD = b"Timeout"  # the error reply zenoh itself delivers when a query times out


def encode_remote(
    session: zenoh.Session,
    data: bytes,
    options: EncodeOptions,
    filename: str = "<demo>",
    timeout_s: float = DEFAULT_TIMEOUT_S,
    *,
    max_reply_bytes: int = MAX_REPLY_BYTES,
) -> EncodeResult:
    """Encode ``data`` on an encoder service.

    Raises UnavailableError when no encoder answers within ``timeout_s`` (none running, or too
    slow), RemoteError with the service's code for an error reply, BadMessageError for a reply
    that is not a valid EncodeResult.
    """
    payload = encode_message(EncodeRequest(demo=data, filename=filename, options=options))
    replies = session.get(encoder_key(), payload=payload, timeout=timeout_s)
    for reply in replies:
        if reply.ok is not None:
            return decode_message(reply.ok.payload.to_bytes(), EncodeResult, max_bytes=max_reply_bytes)
        err = reply.err.payload.to_bytes() if reply.err is not None else b""
        if err == ZENOH_TIMEOUT_PAYLOAD:
            break
        decode_message(err, EncodeResult, max_bytes=max_reply_bytes)  # raises RemoteError
        raise BadMessageError("the encoder sent an error reply that carries no error envelope")
    raise UnavailableError(
        f"no encoder service answered on {encoder_key()} within {timeout_s:g} s: is place-encoder running?"
    )


def encoders_alive(session: zenoh.Session, timeout_s: float = 2.0) -> list[str]:
    """Liveliness-token keys of the encoders that are up (empty if none)."""
    replies = session.liveliness().get(encoder_tokens_selector(), timeout=timeout_s)
    return sorted(str(r.ok.key_expr) for r in replies if r.ok is not None)
