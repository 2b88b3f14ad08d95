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
    if arr.dtype.name not in ALLOWED_DTYPES:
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
    if set(value) != {"dtype", "shape", "data"}:
        raise ValueError("packed array must have exactly the keys dtype, shape, data")
    dtype, shape, data = value["dtype"], value["shape"], value["data"]
    if dtype not in ALLOWED_DTYPES:
        raise ValueError(f"array dtype {dtype!r} not allowed; expected one of {', '.join(ALLOWED_DTYPES)}")
    if not isinstance(shape, (list, tuple)) or len(shape) > MAX_NDIM:
        raise ValueError(f"array shape must be a list of at most {MAX_NDIM} sizes")
    if not all(isinstance(n, int) and not isinstance(n, bool) and 0 <= n <= MAX_ARRAY_BYTES for n in shape):
        raise ValueError("array shape entries must be non-negative integers")
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise ValueError("array data must be bytes")
    itemsize = np.dtype(dtype).itemsize
    count = 1
    for n in shape:
        count *= n
        if count * itemsize > MAX_ARRAY_BYTES:
            raise ValueError(f"array exceeds the limit of {MAX_ARRAY_BYTES} bytes")
    if count * itemsize != len(data):
        raise ValueError(f"array data has {len(data)} bytes; shape {list(shape)} of {dtype} needs {count * itemsize}")
    arr = np.frombuffer(bytes(data), dtype=np.dtype(dtype).newbyteorder("<")).reshape(shape)
    return arr.astype(np.dtype(dtype), copy=False)


def _encode(arr: np.ndarray, info: SerializationInfo) -> Any:
    if info.mode == "json":
        return arr.tolist()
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
