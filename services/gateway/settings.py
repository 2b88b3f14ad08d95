"""Settings of ``place-gateway``: flags over PLACE_* environment variables over defaults (placectl/settings.py).

Environment: the Zenoh client's (PLACE_ZENOH_CONNECT, _CONFIG, _CONNECT_TIMEOUT_S, _USER, _PASSWORD_FILE),
PLACE_MAX_DEMO_BYTES, PLACE_MAX_JOBS_PER_CLIENT and PLACE_GATEWAY_<FIELD> for the others.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import ClassVar

from pydantic import Field

from placectl.gateway.leases import DEFAULT_MAX_CLAIMS, MAX_MAX_CLAIMS
from placectl.gateway.store import DEFAULT_MAX_JOBS_PER_CLIENT, StoreLimits
from placectl.scenes.bundle import DEFAULT_MAX_SCENE_BYTES
from placectl.schemas.jobs import MAX_BUDGET, MAX_ITERATIONS, MAX_LEASE_S, MAX_WALL_S, MAX_WORLDS
from placectl.settings import MaxDemoBytes, MaxSceneBytes, ZenohClientSettings, env
from placectl.settings_util import DEFAULT_MAX_DEMO_BYTES

PROG = "place-gateway"
DESCRIPTION = "Job gateway: submission, job store, progress (queryables place/gateway/<op>)."
DEFAULT_DB = Path("placectl-jobs.sqlite3")
DEFAULT_LEASE_S = 30.0
DEFAULT_MAX_BUDGET = 100_000
DEFAULT_MAX_ITERATIONS = 10_000
DEFAULT_MAX_WALL_S = 86_400.0
DEFAULT_MAX_QUEUED_SUBMITS = 8
DEFAULT_MAX_WORLDS = 64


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

    def limits(self) -> StoreLimits:
        return StoreLimits(max_demo_bytes=self.max_demo_bytes, max_jobs_per_client=self.max_jobs_per_client)


ENV_NAMES = GatewaySettings.env_names()


def parse_settings(argv: Sequence[str] | None = None, environ: Mapping[str, str] | None = None) -> GatewaySettings:
    """Parse ``place-gateway`` flags; unset flags fall back to the environment, then the defaults."""
    return GatewaySettings.parse(argv, environ, prog=PROG, description=DESCRIPTION)
