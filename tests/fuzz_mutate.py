"""Hypothesis strategies that turn valid wire messages into hostile ones (no I/O).

A :class:`Case` is one payload to send and what made it:

    random      bytes that are no message (arbitrary bytes, random msgpack values, envelopes of any
                registered type around a random body)
    truncated   a valid message cut short, from 0 bytes to all but its last byte
    bitflip     a valid message with 1 to 8 bits flipped
    field       a valid message with 1 or 2 of its envelope's or body's values changed, at a path drawn
                from every map key and the first and last item of every list (arrays are maps too):
                remove, wrong_type, hostile_text, huge, negative, nan, nested (10 to 100 000 levels of
                arrays or maps), unknown_field (a new key, possibly not a string); and for a packed
                array ({dtype, shape, data}, schemas/arrays.py): array_value (one entry NaN, infinite,
                huge, negative or zero; or the array as a nested list) and array_shape (the same entries
                in another shape: transposed, flat, with a dimension of 1, or empty)

A ``reseal`` function (by message type) may repair what a mutation broke that a hostile sender could
repair too, so the case reaches past that check: a rollout request's problem digest recomputed for its
mutated problem (tests/fuzz_corpus.py). Half the field and bit-flip cases are resealed.

Huge values are built, not drawn (a 2 MiB binary from one draw), so a case's size does not depend on
hypothesis's entropy budget. Values msgpack cannot pack (integers beyond 64 bits) are never produced.
"""

from __future__ import annotations

import copy
import math
import random
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import msgpack
import numpy as np
from hypothesis import strategies as st

from placectl.schemas.messages import MESSAGE_TYPES

KINDS = ("random", "truncated", "bitflip", "field")
MUTATIONS = (
    "remove",
    "wrong_type",
    "hostile_text",
    "huge",
    "negative",
    "nan",
    "nested",
    "unknown_field",
    "array_value",
    "array_shape",
)
KIND_WEIGHTS = ("random", "truncated", "bitflip", "field", "field", "field")  # half the cases mutate fields
MAX_RANDOM_BYTES = 2048
_NEST_MARK = "\x00fuzz-nest-mark\x00"  # a string no valid message holds; replaced by raw nested msgpack

Path = tuple[Any, ...]
Reseal = Callable[[dict], None]
SPECIAL_FLOATS = [math.nan, math.inf, -math.inf, 1e300, -1e300, 0.0, -0.0, -1.0, 5e-324]


@dataclass(frozen=True)
class Case:
    """One fuzz input: ``kind`` (KINDS), ``what`` (the mutations and their paths, for reports), ``payload``."""

    kind: str
    what: str
    payload: bytes


def pack(obj: object) -> bytes:
    return msgpack.packb(obj, use_bin_type=True)


def unpack(data: bytes) -> dict:
    return msgpack.unpackb(data, raw=False, strict_map_key=False)


_SCALARS = (
    st.none()
    | st.booleans()
    | st.integers(min_value=-(2**63), max_value=2**64 - 1)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=24)
    | st.binary(max_size=24)
)
MSGPACK_VALUES = st.recursive(
    _SCALARS,
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=4),
    max_leaves=24,
)


def random_payloads() -> st.SearchStrategy[Case]:
    """Bytes, a random msgpack value, or an envelope of a registered type (or "error") around a random body."""
    raw = st.binary(max_size=MAX_RANDOM_BYTES).map(lambda b: Case("random", "bytes", b))
    value = MSGPACK_VALUES.map(lambda v: Case("random", "msgpack value", pack(v)))
    envelope = st.builds(
        lambda v, t, body: Case("random", f"envelope of {t}", pack({"v": v, "type": t, "body": body})),
        st.sampled_from([1, 1, 1, 0, 2, -1, "1", 1.0, None]),
        st.sampled_from([*MESSAGE_TYPES, "error"]),
        MSGPACK_VALUES,
    )
    return st.one_of(raw, value, envelope)


def truncated(valid: bytes) -> st.SearchStrategy[Case]:
    return st.integers(0, max(0, len(valid) - 1)).map(lambda n: Case("truncated", f"first {n} bytes", valid[:n]))


def bit_flipped(valid: bytes, reseal: Mapping[str, Reseal] = {}) -> st.SearchStrategy[Case]:  # noqa: B006
    def flip(bits: list[int], sealed: bool) -> Case:
        data = bytearray(valid)
        for bit in bits:
            data[bit // 8] ^= 1 << (bit % 8)
        what = f"bits {sorted(bits)}"
        if sealed:
            try:
                envelope = unpack(bytes(data))
                if _resealed(envelope, reseal):
                    return Case("bitflip", f"{what}; resealed", pack(envelope))
            except Exception:  # noqa: BLE001 - a flip that broke the msgpack is sent as it is
                pass
        return Case("bitflip", what, bytes(data))

    bits = st.lists(st.integers(0, 8 * len(valid) - 1), min_size=1, max_size=8, unique=True)
    return st.builds(flip, bits, st.booleans())


def paths(obj: object, prefix: Path = ()) -> list[Path]:
    """Every mutable position in ``obj``: each map value, the first and last item of each list; depth first."""
    out: list[Path] = []
    if isinstance(obj, dict):
        for key, value in obj.items():
            out.append((*prefix, key))
            out.extend(paths(value, (*prefix, key)))
    elif isinstance(obj, list) and obj:
        for index in sorted({0, len(obj) - 1}):
            out.append((*prefix, index))
            out.extend(paths(obj[index], (*prefix, index)))
    return out


def _parent(obj: object, path: Path) -> Any:
    for step in path[:-1]:
        obj = obj[step]  # type: ignore[index]
    return obj


def _wrong_types(value: object) -> list[object]:
    others: list[object] = [None, True, 0, 1.5, "text", b"bytes", [], {}, [1, "a"], {"k": 1}]
    return [o for o in others if type(o) is not type(value)]


def _huge_values() -> list[object]:
    return [
        2**63,
        2**64 - 1,
        1e308,
        "x" * (1 << 20),
        b"\x00" * (2 << 20),
        [0] * 200_000,
        {f"k{i}": i for i in range(20_000)},
    ]


def _negatives(value: object) -> list[object]:
    out: list[object] = [-1, -(2**63), -1e308, -0.0]
    if isinstance(value, (int, float)) and not isinstance(value, bool) and -(2**63) <= -value <= 2**64 - 1:
        out.append(-value)
    return out


HOSTILE_TEXT = ["", "*", "**", "$*", "a/b", "..", "../../etc/passwd", "\x1b[31m", "a\nb", "\x00", "é", "x" * 5000]
UNKNOWN_KEYS: list[object] = ["zz_unknown", "__class__", "", "\x00", 7, b"bin-key", None]
NEST_DEPTHS = [10, 100, 999, 1000, 1023, 100_000]  # msgpack refuses more than 1024 levels


def nested(depth: int, maps: bool) -> bytes:
    """``depth`` levels of one-element arrays (or one-key maps) around nil, as raw msgpack."""
    head = b"\x81\xa1k" if maps else b"\x91"
    return head * depth + b"\xc0"


@st.composite
def _mutate_once(draw: st.DrawFn, envelope: dict) -> tuple[str, bool]:
    """Mutate ``envelope`` in place; (what was done, whether the nesting mark was placed)."""
    where = paths(envelope)
    path = random.Random(draw(st.integers(0, 2**32 - 1))).choice(where)  # uniform: sampled_from favours the first
    parent, last = _parent(envelope, path), path[-1]
    value = parent[last]
    mutation = draw(st.sampled_from(MUTATIONS))
    shown = "/".join(str(p) for p in path)
    if mutation == "remove":
        del parent[last]
        return f"remove {shown}", False
    if mutation == "unknown_field":
        target = value if isinstance(value, dict) else parent
        if isinstance(target, list):
            target.append(None)
            return f"extra item after {shown}", False
        key = draw(st.sampled_from(UNKNOWN_KEYS))
        target[key] = draw(_SCALARS)
        return f"unknown field {key!r} at {shown}", False
    if mutation in ("array_value", "array_shape") and _is_packed(value):
        parent[last] = draw(_array_mutation(value, mutation))
        return f"{mutation} {shown}", False
    if mutation == "nested":
        parent[last] = _NEST_MARK
        return f"nested at {shown}", True
    if mutation in ("array_value", "array_shape"):
        mutation = "nan"
    choices = {
        "wrong_type": lambda: _wrong_types(value),
        "hostile_text": lambda: HOSTILE_TEXT,
        "huge": _huge_values,
        "negative": lambda: _negatives(value),
        "nan": lambda: [math.nan, math.inf, -math.inf],
    }[mutation]()
    new = draw(st.sampled_from(choices))
    parent[last] = new
    return f"{mutation} {shown} = {_short(new)}", False


def _is_packed(value: object) -> bool:
    return isinstance(value, dict) and set(value) == {"dtype", "shape", "data"} and isinstance(value["data"], bytes)


def _as_array(packed: dict) -> np.ndarray | None:
    try:
        return np.frombuffer(packed["data"], dtype=np.dtype(packed["dtype"]).newbyteorder("<")).reshape(packed["shape"])
    except (TypeError, ValueError):
        return None


def _packed(arr: np.ndarray) -> dict:
    le = np.ascontiguousarray(arr, dtype=arr.dtype.newbyteorder("<"))
    return {"dtype": arr.dtype.name, "shape": list(arr.shape), "data": le.tobytes()}


@st.composite
def _array_mutation(draw: st.DrawFn, packed: dict, mutation: str) -> object:
    arr = _as_array(packed)
    if arr is None:
        return packed
    if mutation == "array_shape":
        shapes = [arr.shape[::-1], (arr.size,), (*arr.shape, 1), (1, *arr.shape), (0,)]
        shape = draw(st.sampled_from(shapes))
        return _packed(arr.reshape(shape) if shape != (0,) else arr.reshape(-1)[:0])
    out = np.array(arr)
    if out.size and out.dtype.kind == "f":
        out.reshape(-1)[draw(st.integers(0, out.size - 1))] = draw(st.sampled_from(SPECIAL_FLOATS))
    elif out.size and out.dtype.kind in "iu":
        info = np.iinfo(out.dtype)
        out.reshape(-1)[draw(st.integers(0, out.size - 1))] = draw(st.sampled_from([info.min, info.max, 0, 1]))
    elif out.size and out.dtype.kind == "b":
        out = ~out
    if draw(st.booleans()) and out.size <= 4096:
        return out.tolist()  # the nested-list form the decoder accepts too
    return _packed(out)


def _short(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 40 else f"{type(value).__name__} of {len(value)}"  # type: ignore[arg-type]


def _resealed(envelope: object, reseal: Mapping[str, Reseal]) -> bool:
    if not isinstance(envelope, dict) or not isinstance(envelope.get("body"), dict):
        return False
    kind = envelope.get("type")
    fix = reseal.get(kind) if isinstance(kind, str) else None
    if fix is None:
        return False
    fix(envelope["body"])
    return True


@st.composite
def field_mutated(draw: st.DrawFn, valid: bytes, reseal: Mapping[str, Reseal] = {}) -> Case:  # noqa: B006 - read only
    """``valid`` unpacked, 1 or 2 mutations applied, maybe resealed, packed again (nested values spliced in raw)."""
    envelope = copy.deepcopy(unpack(valid))
    done: list[str] = []
    nest = False
    for _ in range(draw(st.integers(1, 2))):
        if not paths(envelope):
            break
        what, marked = draw(_mutate_once(envelope))
        done.append(what)
        nest = nest or marked
    if draw(st.booleans()) and _resealed(envelope, reseal):
        done.append("resealed")
    payload = pack(envelope)
    if nest:
        depth, maps = draw(st.sampled_from(NEST_DEPTHS)), draw(st.booleans())
        payload = payload.replace(pack(_NEST_MARK), nested(depth, maps), 1)
        done.append(f"{depth} levels of {'maps' if maps else 'arrays'}")
    return Case("field", "; ".join(done), payload)


def cases(valid: Sequence[bytes], reseal: Mapping[str, Reseal] = {}) -> st.SearchStrategy[Case]:  # noqa: B006
    """Any kind of case, built from one of the ``valid`` messages (random ones need none)."""
    if not valid:
        return random_payloads()
    base = st.sampled_from(list(valid))
    by_kind = {
        "random": random_payloads(),
        "truncated": base.flatmap(truncated),
        "bitflip": base.flatmap(lambda v: bit_flipped(v, reseal)),
        "field": base.flatmap(lambda v: field_mutated(v, reseal)),
    }
    return st.sampled_from(KIND_WEIGHTS).flatmap(by_kind.__getitem__)
