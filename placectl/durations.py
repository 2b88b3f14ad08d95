"""Durations as people write them: ``30d``, ``12h``, ``15m``, ``0s`` (``placectl prune --older-than``,
PLACE_GATEWAY_RETENTION). Imports nothing heavy (the CLI uses it)."""

from __future__ import annotations

import re

from placectl.errors import OptionError

UNIT_S = {"s": 1, "m": 60, "h": 3600, "d": 86_400}
MAX_DURATION_S = 36_500 * 86_400  # 100 years: anything longer is a typo
DURATION_FORMS = "a whole number and a unit s, m, h or d, such as 30d, 12h, 15m or 0s"
_DURATION = re.compile(r"(\d{1,12})([smhd])")


def parse_duration_s(text: str, what: str) -> int:
    """``"12h"`` -> 43200 [s]; an OptionError naming ``what`` (the flag or variable) and the valid forms."""
    match = _DURATION.fullmatch(str(text).strip().lower())
    seconds = int(match[1]) * UNIT_S[match[2]] if match else None
    if seconds is None or seconds > MAX_DURATION_S:
        why = "is longer than 100 years" if seconds is not None else "is not a duration"
        raise OptionError(f"{what} {text!r} {why}: expected {DURATION_FORMS}")
    return seconds


def format_duration(seconds: float) -> str:
    """43200 -> ``"12h"``: the largest unit that divides it (``"0s"`` for 0)."""
    whole = int(seconds)
    for unit in ("d", "h", "m"):
        if whole and whole % UNIT_S[unit] == 0:
            return f"{whole // UNIT_S[unit]}{unit}"
    return f"{whole}s"
