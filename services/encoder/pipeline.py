"""encode_demo: file bytes -> DMP sequence. Contract shared by the CLI and the encoder service."""

from __future__ import annotations

from placectl.schemas.encode import EncodeOptions, EncodeResult

DEFAULT_MAX_BYTES = 64 * 1024 * 1024


def encode_demo(data: bytes, options: EncodeOptions, *, source: str = "<demo>", max_bytes: int = DEFAULT_MAX_BYTES) -> EncodeResult:
    """Read, segment and fit a demonstration. Raises a PlaceError subclass on bad input."""
    raise NotImplementedError("being written")
