"""numpy arrays as pydantic fields.

On the wire (msgpack, ``model_dump(mode="python")``) an array is ``{"dtype", "shape", "data"}`` with
the raw little-endian bytes; in JSON (``mode="json"``) it is a nested list. Decoding is bounded: only
the dtypes below, at most ``MAX_NDIM`` dimensions and ``MAX_ARRAY_BYTES`` bytes, and the byte count
must match the shape exactly. Decoded arrays are read-only so frozen models stay frozen.
"""

from __future__ import annotations

from typing import Annotated, Any

import numpy as np
from pydantic import PlainSerializer, PlainValidator, SerializationInfo, WithJsonSchema

MAX_ARRAY_BYTES = 256 * 1024 * 1024
MAX_NDIM = 4
ALLOWED_DTYPES = ("float64", "float32", "int64", "int32", "uint8", "bool")


_DTYPES = {name: np.dtype(name) for name in ALLOWED_DTYPES}
_WIRE_DTYPES = {name: dtype.newbyteorder("<") for name, dtype in _DTYPES.items()}  # the wire's little-endian
_NAMES = {dtype: name for name, dtype in _DTYPES.items()}  # a hash lookup: dtype.name is slow
_SWAPPED = {name for name, dtype in _DTYPES.items() if dtype != _WIRE_DTYPES[name]}  # empty on little-endian hosts


def _decode(value: Any) -> np.ndarray:
    if isinstance(value, np.ndarray):
        arr = value
    elif isinstance(value, dict):
        arr = _decode_packed(value)
    else:
        try:
            arr = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"expected a numeric array (nested list of numbers), got {type(value).__name__}") from exc
    if arr.dtype not in _NAMES and arr.dtype.name not in ALLOWED_DTYPES:  # the lookup first: .name is slow
        raise ValueError(f"array dtype {arr.dtype.name!r} not allowed; expected one of {', '.join(ALLOWED_DTYPES)}")
    if arr.ndim > MAX_NDIM:
        raise ValueError(f"array has {arr.ndim} dimensions; at most {MAX_NDIM} allowed")
    if arr.nbytes > MAX_ARRAY_BYTES:
        raise ValueError(f"array of {arr.nbytes} bytes exceeds the limit of {MAX_ARRAY_BYTES}")
    if arr.flags.writeable:
        arr = arr.copy()
        arr.flags.writeable = False
    return arr


def _decode_packed(value: dict) -> np.ndarray:
    if len(value) != 3 or "dtype" not in value or "shape" not in value or "data" not in value:
        raise ValueError("packed array must have exactly the keys dtype, shape, data")
    dtype, shape, data = value["dtype"], value["shape"], value["data"]
    if not isinstance(dtype, str) or dtype not in _DTYPES:
        raise ValueError(f"array dtype {dtype!r} not allowed; expected one of {', '.join(ALLOWED_DTYPES)}")
    if not isinstance(shape, (list, tuple)) or len(shape) > MAX_NDIM:
        raise ValueError(f"array shape must be a list of at most {MAX_NDIM} sizes")
    for n in shape:  # a plain loop: all() over a generator costs more than the check (a reply has ten arrays)
        if not isinstance(n, int) or n.__class__ is bool or not 0 <= n <= MAX_ARRAY_BYTES:
            raise ValueError("array shape entries must be non-negative integers")
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise ValueError("array data must be bytes")
    itemsize = _DTYPES[dtype].itemsize
    count = 1
    for n in shape:
        count *= n
        if count * itemsize > MAX_ARRAY_BYTES:
            raise ValueError(f"array exceeds the limit of {MAX_ARRAY_BYTES} bytes")
    if count * itemsize != len(data):
        raise ValueError(f"array data has {len(data)} bytes; shape {list(shape)} of {dtype} needs {count * itemsize}")
    arr = np.frombuffer(bytes(data), dtype=_WIRE_DTYPES[dtype]).reshape(shape)
    return arr.astype(_DTYPES[dtype]) if dtype in _SWAPPED else arr  # a big-endian host: one copy


def _encode(arr: np.ndarray, info: SerializationInfo) -> Any:
    if info.mode == "json":
        return arr.tolist()
    name = _NAMES.get(arr.dtype)
    if name is not None and name not in _SWAPPED:  # a native little-endian dtype: its bytes are the wire's
        return {"dtype": name, "shape": list(arr.shape), "data": arr.tobytes()}
    le = np.ascontiguousarray(arr, dtype=arr.dtype.newbyteorder("<"))
    return {"dtype": arr.dtype.name, "shape": list(arr.shape), "data": le.tobytes()}


NDArray = Annotated[
    np.ndarray,
    PlainValidator(_decode),
    PlainSerializer(_encode, when_used="always"),
    WithJsonSchema(
        {
            "description": "numeric array: nested list in JSON; {dtype, shape, data(bytes)} in msgpack",
            "anyOf": [
                {"type": "array"},
                {
                    "type": "object",
                    "properties": {
                        "dtype": {"enum": list(ALLOWED_DTYPES)},
                        "shape": {"type": "array", "items": {"type": "integer", "minimum": 0}},
                        "data": {"type": "string", "contentEncoding": "binary"},
                    },
                    "required": ["dtype", "shape", "data"],
                },
            ],
        }
    ),
]


def finite(arr: np.ndarray, name: str) -> np.ndarray:
    """Raise ValueError unless every entry of ``arr`` is finite."""
    if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinite values")
    return arr


def bounded(arr: np.ndarray, name: str, max_abs: float) -> np.ndarray:
    """Raise ValueError unless every entry of ``arr`` is finite and within +-``max_abs``."""
    finite(arr, name)
    if arr.size and float(np.max(np.abs(arr))) > max_abs:
        raise ValueError(f"{name} has entries beyond +-{max_abs:g} (a pose is metres and radians)")
    return arr
