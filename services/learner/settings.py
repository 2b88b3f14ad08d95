"""Settings of ``place-learner``: flags over PLACE_* environment variables over defaults (placectl/settings.py).

Environment: the Zenoh client's (PLACE_ZENOH_CONNECT, _CONFIG, _CONNECT_TIMEOUT_S, _USER, _PASSWORD_FILE),
PLACE_LEARNER_ID and PLACE_LEARNER_<FIELD> for the others. The checkpoint key has no flag: a secret on a
command line is visible to every user (ps).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import ClassVar, Literal

from pydantic import Field, SecretStr, field_validator

from placectl.schemas.jobs import MAX_LEASE_S
from placectl.settings import ZenohClientSettings, checked_id, env
from placectl.settings_util import default_worker_id

PROG = "place-learner"
DESCRIPTION = "Learner: claims jobs from the gateway and runs their policy search on the sim workers."
DEFAULT_LEASE_S = 30.0
DEFAULT_ROLLOUT_TIMEOUT_S = 10.0  # ~40x the slowest rollout measured under load (docs/capacity.md, poison samples)


class LearnerSettings(ZenohClientSettings):
    """Where the learner connects, its id, its lease, and how it dispatches rollouts."""

    env_prefix: ClassVar[str] = "PLACE_LEARNER_"

    learner_id: str = Field(
        default_factory=lambda: default_worker_id(),
        description="this learner's id (default <hostname>-<pid>)",
        json_schema_extra=env("PLACE_LEARNER_ID"),
    )
    lease_s: float = Field(
        default=DEFAULT_LEASE_S,
        gt=0,
        le=MAX_LEASE_S,
        description="lease asked for each job; renewed every third of it [s]",
    )
    poll_s: float = Field(default=1.0, gt=0, le=60, description="wait between claims when there is no job [s]")
    request_timeout_s: float = Field(
        default=30.0,
        gt=0,
        le=3600,
        description="a rollout request without an answer this long goes to another worker [s]",
    )
    rollout_timeout_s: float = Field(
        default=DEFAULT_ROLLOUT_TIMEOUT_S,
        gt=0,
        le=3600,
        description="a rollout's wall limit on a sim worker: a request waiting for N rollouts there gets N times this "
        "(at most request_timeout_s); a sample whose worker hangs past it or dies on it 3 times is given up [s]",
    )
    max_in_flight: int = Field(default=2, ge=1, le=16, description="rollout requests in flight per worker")
    max_failures: int = Field(default=3, ge=1, le=100, description="consecutive failures that rest a worker")
    rest_s: float = Field(default=10.0, ge=0, le=3600, description="how long a failing worker gets no requests [s]")
    samples_per_request: int = Field(default=8, ge=1, le=256, description="most samples in one rollout request")
    wait_for_workers_s: float | None = Field(
        default=None,
        gt=0,
        le=86400,
        description="fail a job's iteration after this long without a usable sim worker; None = wait for workers "
        "(until the job's wall-time limit, a cancel or a stop) [s]",
    )
    encode_timeout_s: float = Field(
        default=120.0, gt=0, le=3600, description="bound on the encoder service's answer [s]"
    )
    unsupported: Literal["local", "fail"] = Field(
        default="local",
        description="a job the sim workers cannot cost alike (a scene they cannot build): simulate it here, or fail it",
    )
    checkpoint_key: SecretStr | None = Field(  # a secret: no flag (placectl/settings.py)
        default=None, description="sign and verify checkpoints with this key (same on every learner)"
    )

    @field_validator("learner_id")
    @classmethod
    def _safe_id(cls, value: str) -> str:
        return checked_id(value, "learner id")

    def key_bytes(self) -> bytes | None:
        return None if self.checkpoint_key is None else self.checkpoint_key.get_secret_value().encode("utf-8")


ENV_NAMES = LearnerSettings.env_names()


def parse_settings(argv: Sequence[str] | None = None, environ: Mapping[str, str] | None = None) -> LearnerSettings:
    """Parse ``place-learner`` flags; unset flags fall back to the environment, then the defaults."""
    return LearnerSettings.parse(argv, environ, prog=PROG, description=DESCRIPTION)
