"""A learner's checkpoint as bytes: versioned msgpack of typed fields, with a digest always and a signature when keyed.

    b"PLCKPT" | version (1 byte) | signed (1 byte) | SHA-256 (32 bytes) | HMAC-SHA256 (32 bytes, if signed) | body

The body is one msgpack map of plain values and typed arrays (state_fields.py), written field by field
by the code that knows each piece of the state (run_state.py: the LearnRun with its counters, history,
configuration, generator and optimiser, cma_state.py for CMA-ES, problem_state.py for the prepared
Problem; the learner service adds the job's id and fit, services/learner/job_state.py). The SHA-256
covers the header and the body; the HMAC (key ``PLACE_LEARNER_CHECKPOINT_KEY``) covers the header, the
digest and the body.

Trust: reading a checkpoint never runs code named by its bytes. msgpack decodes only maps, lists,
numbers, strings and bytes (no extension types); arrays are rebuilt from raw bytes of a float64, int64
or bool dtype with their shape checked against the byte count; every field is read by name with the
type its reader expects, and an unknown or missing one is refused. CMA-ES is rebuilt from a fresh
``cma.CMAEvolutionStrategy`` made by our code from typed numbers, and only its numeric state is
overwritten (cma_state.py). What is not protected without a key: a writer of the job's checkpoint (its
learner, or whoever can write the gateway's database) can still hand the next learner a *valid* state
that steers the search (other means, sigma, best); with a key only learners that hold it can.

A checkpoint of another format version, with a digest or signature that does not match, not signed
when this learner has a key, truncated, or with a field unknown, missing or of the wrong type raises
:class:`CheckpointError` (one line). The learner then logs it and starts the job again from the
beginning (services/learner/job_state.py): same seed, so the same result, only later.
"""

from __future__ import annotations

import hashlib
import hmac

import msgpack

from placectl.errors import BadMessageError

MAGIC = b"PLCKPT"
VERSION = 3  # 3: msgpack of typed fields (issue 15); 2 and 1: Python object streams, no longer read
DIGEST_BYTES = 32
SIG_BYTES = 32
HEAD_BYTES = len(MAGIC) + 2
MAX_BODY_BYTES = 256 * 1024 * 1024


class CheckpointError(BadMessageError, ValueError):
    """A checkpoint that cannot be used (not one, another version, bad digest or signature, unknown content)."""


def _digest(head: bytes, body: bytes) -> bytes:
    return hashlib.sha256(head + body).digest()


def _sign(key: bytes, head: bytes, digest: bytes, body: bytes) -> bytes:
    return hmac.new(key, head + digest + body, hashlib.sha256).digest()


def _no_extension(code: int, data: bytes) -> object:
    raise ValueError(f"msgpack extension type {code}: a checkpoint holds none")


def dumps(doc: dict, key: bytes | None = None) -> bytes:
    """``doc`` (a map of plain values and packed arrays) as checkpoint bytes; signed with ``key`` if given."""
    body = msgpack.packb(doc, use_bin_type=True)
    head = MAGIC + bytes([VERSION, 1 if key else 0])
    digest = _digest(head, body)
    return head + digest + (_sign(key, head, digest, body) if key else b"") + body


def loads(data: bytes, key: bytes | None = None) -> dict:
    """The map in checkpoint bytes. With ``key``, only a checkpoint signed with it is accepted."""
    if len(data) < HEAD_BYTES or not data.startswith(MAGIC):
        raise CheckpointError("not a placectl learner checkpoint (no PLCKPT header)")
    version, signed = data[len(MAGIC)], data[len(MAGIC) + 1]
    if version != VERSION:
        raise CheckpointError(f"checkpoint format version {version}, this learner reads version {VERSION}")
    if signed not in (0, 1):
        raise CheckpointError(f"checkpoint header has signed flag {signed}; expected 0 or 1")
    head, start = data[:HEAD_BYTES], HEAD_BYTES + DIGEST_BYTES + (SIG_BYTES if signed else 0)
    if len(data) < start:
        raise CheckpointError(f"checkpoint is truncated: {len(data)} bytes, its header alone needs {start}")
    digest, body = data[HEAD_BYTES : HEAD_BYTES + DIGEST_BYTES], data[start:]
    if key:
        if not signed:
            raise CheckpointError("checkpoint is not signed, and this learner has a checkpoint key: refused")
        if not hmac.compare_digest(data[HEAD_BYTES + DIGEST_BYTES : start], _sign(key, head, digest, body)):
            raise CheckpointError("checkpoint signature does not match this learner's checkpoint key: refused")
    if not hmac.compare_digest(digest, _digest(head, body)):
        raise CheckpointError("checkpoint digest does not match its content (truncated or altered): refused")
    if len(body) > MAX_BODY_BYTES:
        raise CheckpointError(f"checkpoint body of {len(body)} bytes exceeds {MAX_BODY_BYTES}")
    try:
        doc = msgpack.unpackb(body, raw=False, strict_map_key=True, use_list=True, ext_hook=_no_extension)
    except (ValueError, TypeError, msgpack.ExtraData, msgpack.FormatError, msgpack.StackError) as err:
        raise CheckpointError(f"checkpoint body is not msgpack: {type(err).__name__} {err}".rstrip()) from None
    if not isinstance(doc, dict):
        raise CheckpointError(f"checkpoint body must be a map, got {type(doc).__name__}")
    return doc
