"""Settings of ``place-learner``: flags over PLACE_* environment variables over defaults."""

from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Literal

from pydantic import ConfigDict, Field, SecretStr, field_validator

from placectl.errors import InputError
from placectl.schemas.jobs import MAX_LEASE_S
from placectl.schemas.keys import learner_token_key, learner_tokens_selector, validate_id  # noqa: F401 - key functions re-exported
from placectl.settings_util import (
    ZENOH_LOGIN_ENV,
    CommaList,
    ZenohLogin,
    add_zenoh_login_flags,
    default_worker_id,
    settings_from,
)
from placectl.transport.config import DEFAULT_CONNECT

PROG = "place-learner"
DEFAULT_LEASE_S = 30.0
ENV_NAMES = {
    "connect": "PLACE_ZENOH_CONNECT",
    "config": "PLACE_ZENOH_CONFIG",
    "connect_timeout_s": "PLACE_ZENOH_CONNECT_TIMEOUT_S",
    **ZENOH_LOGIN_ENV,
    "learner_id": "PLACE_LEARNER_ID",
    "lease_s": "PLACE_LEARNER_LEASE_S",
    "poll_s": "PLACE_LEARNER_POLL_S",
    "request_timeout_s": "PLACE_LEARNER_REQUEST_TIMEOUT_S",
    "max_in_flight": "PLACE_LEARNER_MAX_IN_FLIGHT",
    "max_failures": "PLACE_LEARNER_MAX_FAILURES",
    "rest_s": "PLACE_LEARNER_REST_S",
    "samples_per_request": "PLACE_LEARNER_SAMPLES_PER_REQUEST",
    "wait_for_workers_s": "PLACE_LEARNER_WAIT_FOR_WORKERS_S",
    "encode_timeout_s": "PLACE_LEARNER_ENCODE_TIMEOUT_S",
    "unsupported": "PLACE_LEARNER_UNSUPPORTED",
    "checkpoint_key": "PLACE_LEARNER_CHECKPOINT_KEY",
}


class LearnerSettings(ZenohLogin):
    """Where the learner connects, its id, its lease, and how it dispatches rollouts."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    connect: CommaList | None = Field(
        default=None, min_length=1, description=f"router endpoints; None = the config file's, else {DEFAULT_CONNECT}"
    )
    config: Path | None = Field(default=None, description="json5 zenoh config file, applied before the flags")
    connect_timeout_s: float = Field(default=10.0, gt=0, le=3600, description="bound on reaching the router at start")
    learner_id: str = Field(
        default_factory=lambda: default_worker_id(), description="this learner's id (default <host>-<pid>)"
    )
    lease_s: float = Field(
        default=DEFAULT_LEASE_S, gt=0, le=MAX_LEASE_S, description="lease asked for each job; renewed every third of it"
    )
    poll_s: float = Field(default=1.0, gt=0, le=60, description="wait between claims when there is no job")
    request_timeout_s: float = Field(
        default=30.0, gt=0, le=3600, description="a rollout request without an answer this long goes to another worker"
    )
    max_in_flight: int = Field(default=2, ge=1, le=16, description="rollout requests in flight per worker")
    max_failures: int = Field(default=3, ge=1, le=100, description="consecutive failures that rest a worker")
    rest_s: float = Field(default=10.0, ge=0, le=3600, description="how long a failing worker gets no requests")
    samples_per_request: int = Field(default=2, ge=1, le=256, description="most samples in one rollout request")
    wait_for_workers_s: float = Field(
        default=60.0, gt=0, le=86400, description="a job fails after this long without a usable worker"
    )
    encode_timeout_s: float = Field(default=120.0, gt=0, le=3600, description="bound on the encoder service's answer")
    unsupported: Literal["local", "fail"] = Field(
        default="local",
        description="a job the sim workers cannot cost alike (shaping, jerk term): simulate it here, or fail it",
    )
    checkpoint_key: SecretStr | None = Field(
        default=None, description="sign and verify checkpoints with this key (same on every learner)"
    )

    @field_validator("learner_id")
    @classmethod
    def _safe_id(cls, value: str) -> str:
        try:
            return validate_id(value, what="learner id")
        except InputError as err:
            raise ValueError(str(err)) from None

    def key_bytes(self) -> bytes | None:
        return None if self.checkpoint_key is None else self.checkpoint_key.get_secret_value().encode("utf-8")


def parse_settings(argv: Sequence[str] | None = None, environ: Mapping[str, str] | None = None) -> LearnerSettings:
    """Parse ``place-learner`` flags; unset flags fall back to the environment, then the defaults."""
    parser = argparse.ArgumentParser(
        prog=PROG, description="Learner: claims jobs from the gateway and runs their policy search on the sim workers."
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
    parser.add_argument("--learner-id", dest="learner_id", help="env PLACE_LEARNER_ID (default <hostname>-<pid>)")
    parser.add_argument(
        "--lease-s", dest="lease_s", type=float, help=f"env PLACE_LEARNER_LEASE_S (default {DEFAULT_LEASE_S:g})"
    )
    parser.add_argument("--poll-s", dest="poll_s", type=float, help="env PLACE_LEARNER_POLL_S (default 1)")
    parser.add_argument(
        "--request-timeout-s",
        dest="request_timeout_s",
        type=float,
        help="env PLACE_LEARNER_REQUEST_TIMEOUT_S (default 30)",
    )
    parser.add_argument(
        "--max-in-flight", dest="max_in_flight", type=int, help="env PLACE_LEARNER_MAX_IN_FLIGHT (default 2)"
    )
    parser.add_argument(
        "--max-failures", dest="max_failures", type=int, help="env PLACE_LEARNER_MAX_FAILURES (default 3)"
    )
    parser.add_argument("--rest-s", dest="rest_s", type=float, help="env PLACE_LEARNER_REST_S (default 10)")
    parser.add_argument(
        "--samples-per-request",
        dest="samples_per_request",
        type=int,
        help="env PLACE_LEARNER_SAMPLES_PER_REQUEST (default 2)",
    )
    parser.add_argument(
        "--wait-for-workers-s",
        dest="wait_for_workers_s",
        type=float,
        help="env PLACE_LEARNER_WAIT_FOR_WORKERS_S (default 60)",
    )
    parser.add_argument(
        "--encode-timeout-s",
        dest="encode_timeout_s",
        type=float,
        help="env PLACE_LEARNER_ENCODE_TIMEOUT_S (default 120)",
    )
    parser.add_argument(
        "--unsupported", choices=("local", "fail"), help="env PLACE_LEARNER_UNSUPPORTED (default local)"
    )
    # No flag for the checkpoint key: a secret on a command line is visible to every user (ps).
    return settings_from(LearnerSettings, parser.parse_args(argv), ENV_NAMES, environ)
