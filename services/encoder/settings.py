"""Settings of ``place-encoder``: flags over PLACE_* environment variables over defaults."""

from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
from pathlib import Path

from pydantic import ConfigDict, Field

from placectl.settings_util import ZENOH_LOGIN_ENV, CommaList, ZenohLogin, add_zenoh_login_flags, settings_from
from placectl.transport.config import DEFAULT_CONNECT

PROG = "place-encoder"
DEFAULT_MAX_DEMO_BYTES = 64 * 1024 * 1024
ENV_NAMES = {
    "connect": "PLACE_ZENOH_CONNECT",
    "config": "PLACE_ZENOH_CONFIG",
    "connect_timeout_s": "PLACE_ZENOH_CONNECT_TIMEOUT_S",
    **ZENOH_LOGIN_ENV,
    "max_demo_bytes": "PLACE_MAX_DEMO_BYTES",
    "workers": "PLACE_ENCODER_WORKERS",
    "max_queued": "PLACE_ENCODER_MAX_QUEUED",
}


class EncoderSettings(ZenohLogin):
    """Where the encoder connects and how much work it accepts."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    connect: CommaList | None = Field(
        default=None, min_length=1, description=f"router endpoints; None = the config file's, else {DEFAULT_CONNECT}"
    )
    config: Path | None = Field(default=None, description="json5 zenoh config file, applied before the flags")
    connect_timeout_s: float = Field(default=10.0, gt=0, le=3600, description="bound on reaching the router at start")
    max_demo_bytes: int = Field(
        default=DEFAULT_MAX_DEMO_BYTES, ge=1, le=1024**3, description="largest demo file accepted"
    )
    workers: int = Field(default=1, ge=1, le=64, description="encoding threads")
    max_queued: int = Field(default=4, ge=0, le=1000, description="requests waiting beyond the busy workers")


def parse_settings(argv: Sequence[str] | None = None, environ: Mapping[str, str] | None = None) -> EncoderSettings:
    """Parse ``place-encoder`` flags; unset flags fall back to the environment, then the defaults."""
    parser = argparse.ArgumentParser(prog=PROG, description="DMP encoder service (queryable place/encoder/encode).")
    parser.add_argument(
        "--connect", help=f"comma-separated router endpoints (env PLACE_ZENOH_CONNECT; default {DEFAULT_CONNECT})"
    )
    parser.add_argument("--config", help="json5 zenoh config file (env PLACE_ZENOH_CONFIG)")
    parser.add_argument(
        "--connect-timeout-s",
        dest="connect_timeout_s",
        type=float,
        help="env PLACE_ZENOH_CONNECT_TIMEOUT_S (default 10)",
    )
    add_zenoh_login_flags(parser)
    parser.add_argument(
        "--max-demo-bytes", dest="max_demo_bytes", type=int, help="env PLACE_MAX_DEMO_BYTES (default 64 MiB)"
    )
    parser.add_argument("--workers", type=int, help="env PLACE_ENCODER_WORKERS (default 1)")
    parser.add_argument("--max-queued", dest="max_queued", type=int, help="env PLACE_ENCODER_MAX_QUEUED (default 4)")
    return settings_from(EncoderSettings, parser.parse_args(argv), ENV_NAMES, environ)
