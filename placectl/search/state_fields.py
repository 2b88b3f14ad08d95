"""Typed values of a checkpoint: what its msgpack body may hold, written and read field by field.

A checkpoint's body is a tree of msgpack maps whose leaves are ``None``, bool, int (64-bit), float
(IEEE double, bit for bit), str, bytes, lists and arrays. An array is a map ``{"dtype", "shape", "data"}``
with the raw little-endian bytes of one of :data:`DTYPES` (never an object dtype); reading one checks
the dtype, that the shape's element count times the item size is exactly the byte count, and the shape
the caller expects. Every map is read with :class:`Fields`: its getters name the type they expect
(``fields.int("iteration")``, ``fields.array("mean", "float64", (d,))``) and :meth:`Fields.done`
refuses a map with a key nobody asked for, so a field that is unknown, missing or of another type is a
:class:`~placectl.search.checkpoint.CheckpointError` naming its path. Nothing in a checkpoint names a
type, a class or a function: the code that reads it knows what each field is.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from placectl.frozen import shape_text
from placectl.search.checkpoint import CheckpointError

DTYPES = ("float64", "int64", "bool")
MAX_ARRAY_BYTES = 64 * 1024 * 1024
MAX_NDIM = 3
ARRAY_KEYS = frozenset({"dtype", "shape", "data"})

Shape = Sequence[int | None]  # None: any size in that dimension


def pack_array(value: object, dtype: str = "float64") -> dict:
    """``value`` as a checkpoint array of ``dtype`` (one of DTYPES): dtype, shape, little-endian bytes."""
    arr = np.asarray(value)
    if arr.dtype.name != dtype:
        if arr.dtype.kind == "O" or (dtype != "float64" and arr.dtype.kind not in "biu"):
            raise TypeError(f"cannot write a {arr.dtype.name} array as {dtype}")
        arr = arr.astype(dtype)
    le = np.ascontiguousarray(arr, dtype=np.dtype(dtype).newbyteorder("<"))
    return {"dtype": dtype, "shape": [int(n) for n in arr.shape], "data": le.tobytes()}


def pack_u128(value: int) -> bytes:
    """A non-negative integer below 2**128 (a PCG64 state) as 16 little-endian bytes (msgpack ints are 64-bit)."""
    return int(value).to_bytes(16, "little")


def unpack_array(value: object, where: str, dtype: str, shape: Shape | None = None) -> np.ndarray:
    """A writable array of ``dtype`` and ``shape`` from its packed form; CheckpointError naming ``where``."""
    if not isinstance(value, dict) or set(value) != ARRAY_KEYS:
        raise CheckpointError(f"checkpoint field {where} must be an array (dtype, shape, data)")
    got, dims, data = value["dtype"], value["shape"], value["data"]
    if got not in DTYPES:
        raise CheckpointError(
            f"checkpoint field {where} has dtype {got!r}; a checkpoint holds only {', '.join(DTYPES)}"
        )
    if got != dtype:
        raise CheckpointError(f"checkpoint field {where} must be a {dtype} array, got {got}")
    if not (isinstance(dims, list) and len(dims) <= MAX_NDIM and all(_is_int(n) and n >= 0 for n in dims)):
        raise CheckpointError(f"checkpoint field {where} has shape {dims!r}: at most {MAX_NDIM} non-negative sizes")
    if not isinstance(data, bytes):
        raise CheckpointError(f"checkpoint field {where} has no array bytes")
    count = int(np.prod(dims, dtype=object))
    size_bytes = count * np.dtype(dtype).itemsize
    if size_bytes > MAX_ARRAY_BYTES or size_bytes != len(data):
        raise CheckpointError(
            f"checkpoint field {where} has {len(data)} bytes; shape {dims} of {dtype} needs {size_bytes}"
        )
    if shape is not None and (len(shape) != len(dims) or any(e is not None and e != n for e, n in zip(shape, dims))):
        want = shape_text(tuple("any" if e is None else e for e in shape))
        raise CheckpointError(f"checkpoint field {where} must have shape {want}, got {shape_text(tuple(dims))}")
    arr = np.frombuffer(data, dtype=np.dtype(dtype).newbyteorder("<")).reshape(dims)
    return arr.astype(np.dtype(dtype), copy=True)


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


class Fields:
    """Reads one checkpoint map: each getter takes a key and the type it must have; ``done()`` at the end."""

    def __init__(self, value: object, where: str) -> None:
        if not isinstance(value, dict) or not all(isinstance(k, str) for k in value):
            raise CheckpointError(f"checkpoint field {where} must be a map of named fields")
        self._map, self._where, self._read = value, where, set()

    @property
    def where(self) -> str:
        return self._where

    def path(self, key: str) -> str:
        return f"{self._where}.{key}"

    def has(self, key: str) -> bool:
        return key in self._map

    def raw(self, key: str) -> object:
        if key not in self._map:
            raise CheckpointError(f"checkpoint field {self.path(key)} is missing")
        self._read.add(key)
        return self._map[key]

    def _typed(self, key: str, ok, kind: str, optional: bool):
        value = self.raw(key)
        if (value is None and optional) or ok(value):
            return value
        got = "nothing" if value is None else type(value).__name__
        raise CheckpointError(f"checkpoint field {self.path(key)} must be {kind}, got {got}")

    def int(self, key: str, optional: bool = False) -> int | None:
        return self._typed(key, _is_int, "an integer", optional)

    def float(self, key: str, optional: bool = False) -> float | None:
        return self._typed(key, lambda v: isinstance(v, float), "a float", optional)

    def bool(self, key: str, optional: bool = False) -> bool | None:
        return self._typed(key, lambda v: isinstance(v, bool), "true or false", optional)

    def str(self, key: str, choices: Sequence[str] | None = None) -> str:
        value = self._typed(key, lambda v: isinstance(v, str), "a string", False)
        if choices is not None and value not in choices:
            raise CheckpointError(
                f"checkpoint field {self.path(key)} is {value!r}; expected one of {', '.join(choices)}"
            )
        return value

    def bytes(self, key: str, size: int) -> bytes:
        value = self._typed(key, lambda v: isinstance(v, bytes) and len(v) == size, f"{size} bytes", False)
        return value

    def list(self, key: str) -> list:
        return self._typed(key, lambda v: isinstance(v, list), "a list", False)

    def fields(self, key: str) -> Fields:
        return Fields(self.raw(key), self.path(key))

    def array(self, key: str, dtype: str = "float64", shape: Shape | None = None, optional: bool = False):
        value = self.raw(key)
        if value is None and optional:
            return None
        return unpack_array(value, self.path(key), dtype, shape)

    def done(self) -> None:
        """Refuse the map if it holds a field nobody read (unknown to this version of the reader)."""
        extra = sorted(set(self._map) - self._read)
        if extra:
            raise CheckpointError(f"checkpoint field {self._where} has unknown field(s) {', '.join(extra)}")
