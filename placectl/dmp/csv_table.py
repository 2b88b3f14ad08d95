"""Text -> numeric table with file line numbers: the lowest layer of reading a demonstration.

No I/O: everything works on the file's bytes or text. Lines are found one at a time (no list of all
lines is built), each is length-checked before it is split, and only the requested columns are
converted, into flat float64 buffers, so memory stays proportional to the numbers actually kept.
"""

from __future__ import annotations

from array import array
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from placectl.errors import DemoError

MAX_LINE_CHARS = 1024 * 1024  # 1 MiB: a real header of an RTDE recording is a few kB
DELIMITER_NAMES = {",": "comma", ";": "semicolon", "\t": "tab", None: "whitespace"}


@dataclass(frozen=True)
class NumericTable:
    """The requested columns of the data rows.

    values: (N, k) float64, columns in the requested order, as written in the file (no units applied).
    line_no: (N,) int64 1-based line of the file each row came from (for error messages).
    names: (k,) the columns' names as the file (or --columns) spells them.
    """

    values: np.ndarray
    line_no: np.ndarray
    names: tuple[str, ...]


def decode_text(data: bytes, *, source: str) -> str:
    """Bytes -> text: UTF-8 (a BOM is dropped), refusing binary files with one line naming the place."""
    if data[:2] in (b"\xff\xfe", b"\xfe\xff"):
        raise DemoError("not a UTF-8 text file: it is UTF-16; save it as UTF-8", source=source)
    nul = data.find(b"\x00")
    if nul >= 0:
        line = data.count(b"\n", 0, nul) + 1
        raise DemoError(f"not a text file: NUL byte at byte offset {nul}", source=source, line=line)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        bad = data[exc.start : exc.start + 1].hex()
        raise DemoError(
            f"not a text file: invalid UTF-8 byte 0x{bad} at byte offset {exc.start} (save the file as UTF-8)",
            source=source,
            line=line,
        ) from None
    if text.startswith("\ufeff"):
        text = text[1:]
    if "\n" not in text and "\r" in text:  # old Mac line endings
        text = text.replace("\r", "\n")
    return text


def iter_lines(text: str, *, source: str, max_line_chars: int = MAX_LINE_CHARS) -> Iterator[tuple[int, str]]:
    """Yield (line number, line without its CR/LF) for every line, checking each one's length first."""
    pos, number, end_of_text = 0, 0, len(text)
    while pos < end_of_text:
        end = text.find("\n", pos)
        if end < 0:
            end = end_of_text
        number += 1
        if end - pos > max_line_chars:
            raise DemoError(
                f"line is {end - pos} characters long, over the limit of {max_line_chars} (1 MiB); "
                "this does not look like a demonstration CSV",
                source=source,
                line=number,
            )
        line = text[pos:end]
        pos = end + 1
        yield number, line[:-1] if line.endswith("\r") else line


def is_blank(line: str) -> bool:
    """Blank lines and ``#`` comments carry no data."""
    stripped = line.strip()
    return not stripped or stripped.startswith("#")


def detect_delimiter(line: str) -> str | None:
    """The field delimiter of a line: tab, then semicolon, then comma if present; None = whitespace.

    Tab and semicolon win over comma because files using them may write decimal commas.
    """
    for delimiter in ("\t", ";", ","):
        if delimiter in line:
            return delimiter
    return None


def split_fields(line: str, delimiter: str | None) -> list[str]:
    """Fields of one line. A single trailing delimiter (``1,2,3,``) does not make an extra field."""
    if delimiter is None:
        return line.split()
    fields = line.split(delimiter)
    if len(fields) > 1 and not fields[-1].strip():
        fields.pop()
    return fields


def make_number_parser(delimiter: str | None) -> Callable[[str], float]:
    """float(), accepting decimal commas when the delimiter is not a comma."""
    if delimiter in (";", "\t"):
        return lambda s: float(s.replace(",", "."))
    return float


def looks_numeric(field: str) -> bool:
    try:
        float(field.strip().strip("\"'").replace(",", "."))
    except ValueError:
        return False
    return True


def read_numeric(
    lines: Iterator[tuple[int, str]],
    *,
    delimiter: str | None,
    n_fields: int,
    indices: Sequence[int],
    names: Sequence[str],
    source: str,
) -> NumericTable:
    """Convert the columns ``indices`` (named ``names``) of every remaining data line to float64.

    Every data line must have ``n_fields`` fields. Refuses (DemoError, with the line and column) a
    wrong field count, a value that is not a number and NaN / infinite values.
    """
    parse = make_number_parser(delimiter)
    idx = tuple(indices)
    k = len(idx)
    values = array("d")
    line_no = array("q")
    for number, line in lines:
        # Fast path first; blank lines, comments and trailing delimiters are sorted out when it fails.
        fields = line.split(delimiter)
        if len(fields) != n_fields:
            if is_blank(line):
                continue
            fields = split_fields(line, delimiter)
            if len(fields) != n_fields:
                raise DemoError(
                    f"expected {n_fields} fields ({DELIMITER_NAMES[delimiter]}-separated, as in the header "
                    f"or the first row), got {len(fields)}",
                    source=source,
                    line=number,
                )
        try:
            row = [parse(fields[i]) for i in idx]
        except ValueError:
            if is_blank(line):
                continue
            row = _parse_slowly(fields, idx, names, parse, source=source, line=number)
        values.extend(row)
        line_no.append(number)
    table = np.frombuffer(values, dtype=np.float64).reshape(-1, k).copy() if values else np.zeros((0, k))
    lines_arr = np.frombuffer(line_no, dtype=np.int64).copy() if line_no else np.zeros(0, dtype=np.int64)
    _check_finite(table, lines_arr, names, source=source)
    return NumericTable(values=table, line_no=lines_arr, names=tuple(names))


def _parse_slowly(
    fields: list[str],
    idx: tuple[int, ...],
    names: Sequence[str],
    parse: Callable[[str], float],
    *,
    source: str,
    line: int,
) -> list[float]:
    """Retry a row whose fast conversion failed: allow quoted numbers, else name the bad field."""
    row = []
    for i, name in zip(idx, names):
        token = fields[i].strip()
        try:
            row.append(parse(token.strip("\"'")))
        except ValueError:
            shown = token if len(token) <= 40 else token[:37] + "..."
            what = "an empty field" if not token else repr(shown)
            raise DemoError(f"expected a number, got {what}", source=source, line=line, column=name) from None
    return row


def _check_finite(values: np.ndarray, line_no: np.ndarray, names: Sequence[str], *, source: str) -> None:
    bad = ~np.isfinite(values)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        raise DemoError(
            f"value {float(values[row, col])} is not a finite number (NaN or infinite values cannot be encoded)",
            source=source,
            line=int(line_no[row]),
            column=names[col],
        )
