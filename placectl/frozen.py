"""Read-only float64 arrays of checked shape: what the core's frozen dataclasses hold (as mink's SE3 does).

``frozen_array(value, "SampleResult.pose_error", (6,))`` returns ``value`` as a float64 array that
cannot be written through, or raises :class:`placectl.errors.ShapeError` naming the field, the shape
got and the shape expected. A dimension is an int (that size) or a name (any size, named in the
message: ``("T", 6)`` reads "(T, 6)").

Cost: an array that is already float64 and read-only all the way down (a wire array decoded from
bytes, another core value's field) is taken as is, without a copy; anything else is copied once. So a
value crossing core -> wire -> core is checked at each step but copied at most once.
"""

from __future__ import annotations

import numpy as np

from placectl.errors import ShapeError

Dim = int | str
FLOAT64 = np.dtype(np.float64)
REAL_KINDS = "fiu"  # float, signed and unsigned int; bool, complex, object and strings are refused


def shape_text(shape: tuple[Dim, ...]) -> str:
    """(6,) -> "(6,)", ("T", 6) -> "(T, 6)", () -> "()"."""
    return "(" + ", ".join(str(n) for n in shape) + ("," if len(shape) == 1 else "") + ")"


def frozen_array(value: object, where: str, shape: tuple[Dim, ...]) -> np.ndarray:
    """``value`` as a read-only float64 array of ``shape``; ``where`` names the field ("Type.field")."""
    arr = value if isinstance(value, np.ndarray) else _as_array(value, where)
    if not _fits(arr.shape, shape):
        raise ShapeError(f"{where} must have shape {shape_text(shape)}, got {shape_text(arr.shape)}")
    if is_final(arr):
        return arr
    if arr.dtype.kind not in REAL_KINDS:
        raise ShapeError(f"{where} must be an array of real numbers (float64), got dtype {arr.dtype.name}")
    out = np.array(arr, dtype=np.float64)
    out.setflags(write=False)
    return out


def _fits(got: tuple[int, ...], want: tuple[Dim, ...]) -> bool:
    return len(got) == len(want) and all(n == w or w.__class__ is str for n, w in zip(got, want))


def is_final(arr: np.ndarray) -> bool:
    """True when frozen_array takes ``arr`` as it is: float64, read-only all the way down (:func:`is_frozen`)."""
    return arr.dtype == FLOAT64 and not arr.flags.writeable and is_frozen(arr)


def is_frozen(arr: np.ndarray) -> bool:
    """True when no array in ``arr``'s chain of bases is writeable and the memory at the end is an
    immutable ``bytes`` object or owned by a read-only array."""
    base: object = arr
    while isinstance(base, np.ndarray):
        if base.flags.writeable:
            return False
        base = base.base
    return base is None or isinstance(base, bytes)


def _as_array(value: object, where: str) -> np.ndarray:
    try:
        return np.asarray(value)
    except (TypeError, ValueError) as err:  # ragged nested lists
        raise ShapeError(f"{where} must be a numeric array, got {type(value).__name__} ({err})") from None
