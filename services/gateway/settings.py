"""Settings of ``place-gateway``: flags over PLACE_* environment variables over defaults (placectl/settings.py).

Environment: the Zenoh client's (PLACE_ZENOH_CONNECT, _CONFIG, _CONNECT_TIMEOUT_S, _USER, _PASSWORD_FILE),
PLACE_MAX_DEMO_BYTES, PLACE_MAX_JOBS_PER_CLIENT and PLACE_GATEWAY_<FIELD> for the others.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Annotated, ClassVar

from pydantic import AfterValidator, Field

from placectl.durations import format_duration, parse_duration_s
from placectl.errors import OptionError
from placectl.gateway.leases import DEFAULT_MAX_CLAIMS, MAX_MAX_CLAIMS
from placectl.gateway.store import DEFAULT_MAX_JOBS_PER_CLIENT, StoreLimits
from placectl.scenes.bundle import DEFAULT_MAX_SCENE_BYTES
from placectl.schemas.jobs import MAX_BUDGET, MAX_ITERATIONS, MAX_LEASE_S, MAX_WALL_S, MAX_WORLDS
from placectl.settings import MaxDemoBytes, MaxSceneBytes, ZenohClientSettings, env
from placectl.settings_util import DEFAULT_MAX_DEMO_BYTES

PROG = "place-gateway"
DESCRIPTION = "Job gateway: submission, job store, progress (queryables place/gateway/<user>/<op>, place/gateway/<op>)."
DEFAULT_DB = Path("placectl-jobs.sqlite3")
DEFAULT_LEASE_S = 30.0
DEFAULT_MAX_BUDGET = 100_000
DEFAULT_MAX_ITERATIONS = 10_000
DEFAULT_MAX_WALL_S = 86_400.0
DEFAULT_MAX_QUEUED_SUBMITS = 8
DEFAULT_MAX_WORLDS = 64
DEFAULT_PRUNE_EVERY_S = 60.0


def _duration_text(value: str | None) -> str | None:
    """A duration's canonical text (``"720h"`` -> ``"30d"``); a ValueError with the valid forms otherwise."""
    if value is None:
        return None
    try:
        return format_duration(parse_duration_s(value, "duration"))
    except OptionError as err:
        raise ValueError(str(err)) from None


class GatewaySettings(ZenohClientSettings):
    """Where the gateway connects, where it keeps the jobs, and what it accepts."""

    env_prefix: ClassVar[str] = "PLACE_GATEWAY_"

    db: Path = Field(default=DEFAULT_DB, description="the SQLite job database (created if missing)")
    max_demo_bytes: MaxDemoBytes = DEFAULT_MAX_DEMO_BYTES
    max_scene_bytes: MaxSceneBytes = DEFAULT_MAX_SCENE_BYTES
    max_jobs_per_client: int = Field(
        default=DEFAULT_MAX_JOBS_PER_CLIENT,
        ge=1,
        le=100_000,
        description="queued + running jobs per client",
        json_schema_extra=env("PLACE_MAX_JOBS_PER_CLIENT"),
    )
    lease_s: float = Field(
        default=DEFAULT_LEASE_S, gt=0, le=MAX_LEASE_S, description="a learner's lease unless it asks for another [s]"
    )
    max_claims: int = Field(
        default=DEFAULT_MAX_CLAIMS,
        ge=1,
        le=MAX_MAX_CLAIMS,
        description="claims of a job without progress (a checkpoint) before it fails as a poison job",
    )
    max_queued: int = Field(
        default=256, ge=1, le=100_000, description="requests waiting for the store; more are refused"
    )
    max_queued_submits: int = Field(
        default=DEFAULT_MAX_QUEUED_SUBMITS,
        ge=1,
        le=1000,
        description="submissions waiting to be read (each holds its demonstration in memory); more are refused",
    )
    max_budget: int = Field(
        default=DEFAULT_MAX_BUDGET, ge=1, le=MAX_BUDGET, description="largest rollout budget a job may ask for"
    )
    max_iterations: int = Field(
        default=DEFAULT_MAX_ITERATIONS,
        ge=0,
        le=MAX_ITERATIONS,
        description="largest iteration budget a job may ask for",
    )
    max_wall_s: float = Field(
        default=DEFAULT_MAX_WALL_S,
        gt=0,
        le=MAX_WALL_S,
        allow_inf_nan=False,
        description="longest wall-time limit of a job [s]",
    )
    # every candidate of a robust job is simulated in each of its training worlds
    max_worlds: int = Field(
        default=DEFAULT_MAX_WORLDS, ge=1, le=MAX_WORLDS, description="most training worlds a job may ask for"
    )

    retention: Annotated[str | None, AfterValidator(_duration_text)] = Field(
        default=None,
        description="remove finished jobs (and all of theirs) this long after they ended, e.g. 30d, 12h, 0s;"
        " unset: keep them",
    )
    prune_every_s: float = Field(
        default=DEFAULT_PRUNE_EVERY_S, gt=0, le=86_400, description="how often the retention prunes [s]"
    )
    max_db_bytes: int | None = Field(
        default=None,
        ge=64 * 1024,
        le=1 << 44,
        description="the job database grows to at most about this size; past it writes are refused as on a full"
        " disk [bytes]; unset: the disk's space",
    )

    @property
    def retention_s(self) -> int | None:
        """PLACE_GATEWAY_RETENTION in seconds (None: off)."""
        return None if self.retention is None else parse_duration_s(self.retention, "PLACE_GATEWAY_RETENTION")

    def limits(self) -> StoreLimits:
        return StoreLimits(
            max_demo_bytes=self.max_demo_bytes,
            max_jobs_per_client=self.max_jobs_per_client,
            max_db_bytes=self.max_db_bytes,
        )


ENV_NAMES = GatewaySettings.env_names()


def parse_settings(argv: Sequence[str] | None = None, environ: Mapping[str, str] | None = None) -> GatewaySettings:
    """Parse ``place-gateway`` flags; unset flags fall back to the environment, then the defaults."""
    return GatewaySettings.parse(argv, environ, prog=PROG, description=DESCRIPTION)
