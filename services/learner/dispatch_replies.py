"""Reading a sim worker's answer to one item: its results, or why it is not an answer (no I/O)."""

from __future__ import annotations

from placectl.errors import BadMessageError, PlaceError, RemoteError, WireCode
from placectl.learner.dispatch_state import Item
from placectl.schemas.rollout import RolloutReply, SampleResultModel
from placectl.schemas.wire import decode_message


def item_results(payload: bytes, item: Item, max_bytes: int) -> list[SampleResultModel]:
    """The results of ``item`` (item.count of them) in an ok reply; a PlaceError if the reply is not them
    (BadMessageError: malformed, oversize, or another batch's)."""
    reply = decode_message(payload, RolloutReply, max_bytes=max_bytes)
    got = (reply.iteration, reply.first_sample, len(reply.results))
    if got != (item.iteration, item.first, item.count) or reply.job_id != item.job_id:
        raise BadMessageError(f"answered another batch (iteration, first sample, samples) {got}")
    return reply.results


def error_of(payload: bytes, max_bytes: int) -> tuple[WireCode | None, str]:
    """An error reply's wire code (None: not an error envelope) and its text, one line:
    ``<wire code>: <message>``."""
    try:
        decode_message(payload, RolloutReply, max_bytes=max_bytes)
    except RemoteError as err:
        return err.code, f"{err.code.value}: {err}"
    except PlaceError as err:
        return None, str(err)
    return None, "an error reply that carries no error envelope"


def error_text(payload: bytes, max_bytes: int) -> str:
    """An error reply as one line: ``<wire code>: <message>`` for an error envelope."""
    return error_of(payload, max_bytes)[1]
