"""Settings of ``place-encoder``: flags over PLACE_* environment variables over defaults (placectl/settings.py).

Environment: the Zenoh client's (PLACE_ZENOH_CONNECT, _CONFIG, _CONNECT_TIMEOUT_S, _USER, _PASSWORD_FILE),
PLACE_MAX_DEMO_BYTES, PLACE_ENCODER_WORKERS, PLACE_ENCODER_MAX_QUEUED.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import ClassVar

from pydantic import Field

from placectl.settings import MaxDemoBytes, ZenohClientSettings
from placectl.settings_util import DEFAULT_MAX_DEMO_BYTES

PROG = "place-encoder"
DESCRIPTION = "DMP encoder service (queryable place/encoder/encode)."


class EncoderSettings(ZenohClientSettings):
    """Where the encoder connects and how much work it accepts."""

    env_prefix: ClassVar[str] = "PLACE_ENCODER_"

    max_demo_bytes: MaxDemoBytes = DEFAULT_MAX_DEMO_BYTES
    workers: int = Field(default=1, ge=1, le=64, description="encoding threads")
    max_queued: int = Field(default=4, ge=0, le=1000, description="requests waiting beyond the busy workers")


ENV_NAMES = EncoderSettings.env_names()


def parse_settings(argv: Sequence[str] | None = None, environ: Mapping[str, str] | None = None) -> EncoderSettings:
    """Parse ``place-encoder`` flags; unset flags fall back to the environment, then the defaults."""
    return EncoderSettings.parse(argv, environ, prog=PROG, description=DESCRIPTION)
