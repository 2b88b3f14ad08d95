"""Settings of ``place-sim-worker``: flags over PLACE_* environment variables over defaults."""

from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
from pathlib import Path

from pydantic import ConfigDict, Field, field_validator

from placectl.errors import InputError
from placectl.schemas.keys import validate_id
from placectl.settings_util import (
    ZENOH_LOGIN_ENV,
    CommaList,
    ZenohLogin,
    add_zenoh_login_flags,
    default_worker_id,
    settings_from,
)
from placectl.transport.config import DEFAULT_CONNECT

PROG = "place-sim-worker"
DEFAULT_MAX_REQUEST_BYTES = 64 * 1024 * 1024
DEFAULT_MAX_QUEUED = 2
ENV_NAMES = {
    "connect": "PLACE_ZENOH_CONNECT",
    "config": "PLACE_ZENOH_CONFIG",
    "connect_timeout_s": "PLACE_ZENOH_CONNECT_TIMEOUT_S",
    **ZENOH_LOGIN_ENV,
    "worker_id": "PLACE_WORKER_ID",
    "max_request_bytes": "PLACE_MAX_REQUEST_BYTES",
    "max_queued": "PLACE_WORKER_MAX_QUEUED",
}


class SimWorkerSettings(ZenohLogin):
    """Where the worker connects, its id and how much work it accepts."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    connect: CommaList | None = Field(
        default=None, min_length=1, description=f"router endpoints; None = the config file's, else {DEFAULT_CONNECT}"
    )
    config: Path | None = Field(default=None, description="json5 zenoh config file, applied before the flags")
    connect_timeout_s: float = Field(default=10.0, gt=0, le=3600, description="bound on reaching the router at start")
    worker_id: str = Field(
        default_factory=default_worker_id, description="this worker's key chunk (default <host>-<pid>)"
    )
    max_request_bytes: int = Field(
        default=DEFAULT_MAX_REQUEST_BYTES, ge=1024, le=1024**3, description="largest rollout request accepted [bytes]"
    )
    max_queued: int = Field(
        default=DEFAULT_MAX_QUEUED, ge=0, le=100, description="requests that may wait behind the one being simulated"
    )

    @field_validator("worker_id")
    @classmethod
    def _safe_id(cls, value: str) -> str:
        try:
            return validate_id(value, what="worker id")
        except InputError as err:
            raise ValueError(str(err)) from None


def parse_settings(argv: Sequence[str] | None = None, environ: Mapping[str, str] | None = None) -> SimWorkerSettings:
    """Parse ``place-sim-worker`` flags; unset flags fall back to the environment, then the defaults."""
    parser = argparse.ArgumentParser(
        prog=PROG, description="MuJoCo sim worker (queryables place/worker/<id>/rollout and place/worker/<id>/info)."
    )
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
    parser.add_argument("--worker-id", dest="worker_id", help="env PLACE_WORKER_ID (default <hostname>-<pid>)")
    parser.add_argument(
        "--max-request-bytes", dest="max_request_bytes", type=int, help="env PLACE_MAX_REQUEST_BYTES (default 64 MiB)"
    )
    parser.add_argument(
        "--max-queued", dest="max_queued", type=int, help=f"env PLACE_WORKER_MAX_QUEUED (default {DEFAULT_MAX_QUEUED})"
    )
    return settings_from(SimWorkerSettings, parser.parse_args(argv), ENV_NAMES, environ)
