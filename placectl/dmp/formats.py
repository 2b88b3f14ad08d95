"""Which columns of a demonstration file hold time, position and orientation (thesis 7.1.1).

Formats, found by column name so that column order and extra columns do not matter:

- ``ur``:   timestamp, x, y, z, rx, ry, rz (UR tool pose: metres and a rotation vector, Eq. 7-1)
- ``rtde``: timestamp, actual_TCP_pose_0..5 among any other columns (UR's RTDE recorder, ur_rtde)
- ``rpy``:  x, y, z, roll, pitch, yaw
- ``quat``: x, y, z, qw, qx, qy, qz (any order)

The time column (timestamp, time or t) is optional; without it the user gives the rate.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

from placectl.dmp.pose import POSE_DOFS
from placectl.errors import DemoError, OptionError

Orientation = Literal["rotvec", "rpy", "quat"]

TIME_NAMES = ("timestamp", "time", "t", "time_s", "t_s")
SKIP_NAMES = ("_", "skip", "")
RTDE_POSE = tuple(f"actual_tcp_pose_{i}" for i in range(6))
POSE_COLUMNS: dict[str, tuple[str, ...]] = {
    "rtde": RTDE_POSE,
    "ur": ("x", "y", "z", "rx", "ry", "rz"),
    "quat": ("x", "y", "z", "qw", "qx", "qy", "qz"),
    "rpy": POSE_DOFS,
}
ORIENTATION: dict[str, Orientation] = {"rtde": "rotvec", "ur": "rotvec", "quat": "quat", "rpy": "rpy"}
FORMAT_HELP = (
    "ur: timestamp,x,y,z,rx,ry,rz | rtde: timestamp,actual_TCP_pose_0..5 | rpy: x,y,z,roll,pitch,yaw | "
    "quat: x,y,z,qw,qx,qy,qz (time column optional)"
)
# Column names assumed for a file without a header, by number of fields (and explicit format).
HEADERLESS_DEFAULTS: dict[tuple[str, int], tuple[str, ...]] = {
    ("ur", 7): ("timestamp", "x", "y", "z", "rx", "ry", "rz"),
    ("ur", 6): ("x", "y", "z", "rx", "ry", "rz"),
    ("rpy", 7): ("timestamp", *POSE_DOFS),
    ("rpy", 6): POSE_DOFS,
}
KNOWN_NAMES = frozenset(TIME_NAMES) | {n for cols in POSE_COLUMNS.values() for n in cols}


@dataclass(frozen=True)
class ColumnPlan:
    """Where the numbers are.

    fmt: the format found or chosen. names: every column's name as spelled in the file (or --columns).
    time_index: column of the time stamps, None if the file has none.
    pose_indices: 3 position columns (x, y, z) then 3 orientation columns (rx, ry, rz or roll, pitch, yaw)
        or 4 quaternion columns in (w, x, y, z) order.
    """

    fmt: str
    orientation: Orientation
    names: tuple[str, ...]
    time_index: int | None
    pose_indices: tuple[int, ...]

    @property
    def n_fields(self) -> int:
        return len(self.names)

    def wanted(self) -> tuple[int, ...]:
        """Columns to convert: time first (if any), then the pose columns."""
        return ((self.time_index,) if self.time_index is not None else ()) + self.pose_indices


def normalize_name(name: str) -> str:
    """Header spelling -> lookup key: strip quotes and blanks, lower case (actual_TCP_pose_0 -> ...tcp...)."""
    return name.strip().strip("\"'").strip().lower()


def is_header(fields: Sequence[str], looks_numeric: Sequence[bool]) -> bool:
    """A first line is a header if it names two known columns or if fewer than half its fields are numbers.

    (One known name is not enough: a data row may hold a stray text field such as ``x``.)
    """
    if sum(normalize_name(f) in KNOWN_NAMES for f in fields) >= 2:
        return True
    return sum(looks_numeric) * 2 < len(fields)


def check_columns_option(columns: Sequence[str]) -> tuple[str, ...]:
    """Validate --columns: known names or _/skip, no name twice. Raises OptionError."""
    keys = tuple(normalize_name(c) for c in columns)
    unknown = [c for c, k in zip(columns, keys) if k not in KNOWN_NAMES and k not in SKIP_NAMES]
    if unknown:
        raise OptionError(
            f"--columns: unknown column name(s) {', '.join(repr(u) for u in unknown[:5])}; use timestamp, "
            "x, y, z, rx, ry, rz, roll, pitch, yaw, qw, qx, qy, qz, actual_TCP_pose_0..5, "
            "or _ / skip to ignore a column"
        )
    twice = sorted({k for k in keys if k not in SKIP_NAMES and keys.count(k) > 1})
    if twice:
        raise OptionError(f"--columns: column(s) {', '.join(repr(t) for t in twice)} named more than once")
    return tuple(columns)


def headerless_names(
    n_fields: int, fmt: str, columns: Sequence[str] | None, *, source: str, line: int
) -> tuple[str, ...]:
    """Column names for a file whose first row is data: --columns, else the defaults by field count."""
    if columns is not None:
        if len(columns) != n_fields:
            raise DemoError(
                f"--columns names {len(columns)} columns but the row has {n_fields} fields",
                source=source,
                line=line,
            )
        return tuple(columns)
    default = HEADERLESS_DEFAULTS.get(("ur" if fmt == "auto" else fmt, n_fields))
    if default is None:
        raise DemoError(
            f"the file has no header and {n_fields} fields per row, so the columns are unknown; name them with "
            "--columns, e.g. --columns timestamp,x,y,z,rx,ry,rz (7 fields: ur with time, 6: ur without time; "
            "use _ to skip a column)",
            source=source,
            line=line,
        )
    return default


def plan_columns(names: Sequence[str], fmt: str, *, source: str, line: int | None) -> ColumnPlan:
    """Find the format (``fmt`` = auto) or check the chosen one, and locate its columns by name."""
    names = tuple(names)
    where: dict[str, int] = {}
    for i, name in enumerate(names):
        where.setdefault(normalize_name(name), i)
    if fmt == "auto":
        fmt = _guess_format(names, where, source=source, line=line)
    missing = [c for c in POSE_COLUMNS[fmt] if c not in where]
    if missing:
        shown = ["actual_TCP_pose_" + c[-1] if c.startswith("actual_tcp") else c for c in missing]
        raise DemoError(
            f"format {fmt} needs column(s) {', '.join(shown)}, missing from the columns "
            f"({_found(names)}); formats: {FORMAT_HELP}; or name the columns with --columns",
            source=source,
            line=line,
        )
    time_index = next((where[n] for n in TIME_NAMES if n in where), None)
    pose_indices = tuple(where[c] for c in POSE_COLUMNS[fmt])
    return ColumnPlan(
        fmt=fmt, orientation=ORIENTATION[fmt], names=names, time_index=time_index, pose_indices=pose_indices
    )


def _guess_format(names: tuple[str, ...], where: dict[str, int], *, source: str, line: int | None) -> str:
    """The first complete format (rtde, ur, quat, rpy); else the one with most of its own columns."""
    complete = [f for f, cols in POSE_COLUMNS.items() if all(c in where for c in cols)]
    if complete:
        return complete[0]
    own = {f: sum(c in where for c in cols if c not in ("x", "y", "z")) for f, cols in POSE_COLUMNS.items()}
    best = max(own, key=lambda f: own[f])
    if own[best] == 0:
        raise DemoError(
            f"no orientation columns found ({_found(names)}); formats: {FORMAT_HELP}; "
            "or name the columns with --columns",
            source=source,
            line=line,
        )
    return best


def _found(names: tuple[str, ...], max_chars: int = 80) -> str:
    """'found 'a', 'b', ... (N columns)', cut to about max_chars so the message stays readable."""
    shown: list[str] = []
    for name in names:
        if shown and sum(len(s) + 4 for s in shown) + len(name) > max_chars:
            return "found " + ", ".join(shown) + f", ... ({len(names)} columns)"
        shown.append(repr(name.strip()))
    return "found " + ", ".join(shown)
