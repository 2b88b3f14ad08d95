"""Constrained field types of the gateway's messages (schemas/jobs.py): names shown on terminals, and
flat event data that fits the store (its identifiers are schemas/ids.py's).

Names and event field names have no control characters; integers fit SQLite's 64 bits, numbers are
finite (JSON).
"""

from __future__ import annotations

import math
from typing import Annotated

from pydantic import AfterValidator

MAX_EVENT_FIELDS = 64
MAX_REPORT_FIELDS = 56  # a learner's report; the gateway adds a few fields to the event it makes of it
MAX_EVENT_TEXT_CHARS = 2000
MAX_INT = 2**63 - 1  # SQLite's INTEGER: larger numbers would not reach the store
MIN_INT = -(2**63)


Scalar = str | bool | int | float | None


def _control_char(text: str) -> str | None:
    """The first control character (C0, DEL, C1) of ``text`` as U+XXXX, or None."""
    for ch in text:
        if ord(ch) < 0x20 or 0x7F <= ord(ch) <= 0x9F:
            return f"U+{ord(ch):04X}"
    return None


def _check_printable(value: str) -> str:
    if (bad := _control_char(value)) is not None:
        raise ValueError(
            f"contains the control character {bad}: names are shown on terminals, use printable characters"
        )
    return value


Printable = Annotated[str, AfterValidator(_check_printable)]


def _data_checker(max_fields: int):
    def check(data: dict[str, Scalar]) -> dict[str, Scalar]:
        if len(data) > max_fields:
            raise ValueError(f"at most {max_fields} fields, got {len(data)}")
        for name, value in data.items():
            if not 1 <= len(name) <= 100:
                raise ValueError("field names must be 1-100 characters")
            if (bad := _control_char(name)) is not None:
                raise ValueError(f"field name {name[:40]!r} contains the control character {bad}")
            if isinstance(value, int) and not isinstance(value, bool) and not MIN_INT <= value <= MAX_INT:
                raise ValueError(f"field {name!r} is {value}: integers must fit in 64 bits (-2**63 to 2**63-1)")
            if isinstance(value, float) and not math.isfinite(value):
                raise ValueError(f"field {name!r} is {value}: numbers must be finite (JSON)")
            if isinstance(value, str) and len(value) > MAX_EVENT_TEXT_CHARS:
                raise ValueError(f"field {name!r} is longer than {MAX_EVENT_TEXT_CHARS} characters")
        return data

    return check


# Flat JSON-able data of an event: names -> str, bool, int, finite float or None; a learner's report has fewer fields.
EventData = Annotated[dict[str, Scalar], AfterValidator(_data_checker(MAX_EVENT_FIELDS))]
ReportData = Annotated[dict[str, Scalar], AfterValidator(_data_checker(MAX_REPORT_FIELDS))]
