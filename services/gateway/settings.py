"""Settings of ``place-gateway``: flags over PLACE_* environment variables over defaults."""

from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
from pathlib import Path

from pydantic import ConfigDict, Field

from placectl.gateway.store import DEFAULT_MAX_DEMO_BYTES, DEFAULT_MAX_JOBS_PER_CLIENT, StoreLimits
from placectl.schemas.jobs import MAX_BUDGET, MAX_ITERATIONS, MAX_LEASE_S, MAX_WALL_S
from placectl.settings_util import ZENOH_LOGIN_ENV, CommaList, ZenohLogin, add_zenoh_login_flags, settings_from
from placectl.transport.config import DEFAULT_CONNECT

PROG = "place-gateway"
DEFAULT_DB = Path("placectl-jobs.sqlite3")
DEFAULT_LEASE_S = 30.0
DEFAULT_MAX_BUDGET = 100_000
DEFAULT_MAX_ITERATIONS = 10_000
DEFAULT_MAX_WALL_S = 86_400.0
DEFAULT_MAX_QUEUED_SUBMITS = 8
ENV_NAMES = {
    "connect": "PLACE_ZENOH_CONNECT",
    "config": "PLACE_ZENOH_CONFIG",
    "connect_timeout_s": "PLACE_ZENOH_CONNECT_TIMEOUT_S",
    **ZENOH_LOGIN_ENV,
    "db": "PLACE_GATEWAY_DB",
    "max_demo_bytes": "PLACE_MAX_DEMO_BYTES",
    "max_jobs_per_client": "PLACE_MAX_JOBS_PER_CLIENT",
    "lease_s": "PLACE_GATEWAY_LEASE_S",
    "max_queued": "PLACE_GATEWAY_MAX_QUEUED",
    "max_queued_submits": "PLACE_GATEWAY_MAX_QUEUED_SUBMITS",
    "max_budget": "PLACE_GATEWAY_MAX_BUDGET",
    "max_iterations": "PLACE_GATEWAY_MAX_ITERATIONS",
    "max_wall_s": "PLACE_GATEWAY_MAX_WALL_S",
}


class GatewaySettings(ZenohLogin):
    """Where the gateway connects, where it keeps the jobs, and what it accepts."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    connect: CommaList | None = Field(
        default=None, min_length=1, description=f"router endpoints; None = the config file's, else {DEFAULT_CONNECT}"
    )
    config: Path | None = Field(default=None, description="json5 zenoh config file, applied before the flags")
    connect_timeout_s: float = Field(default=10.0, gt=0, le=3600, description="bound on reaching the router at start")
    db: Path = Field(default=DEFAULT_DB, description="the SQLite job database (created if missing)")
    max_demo_bytes: int = Field(
        default=DEFAULT_MAX_DEMO_BYTES, ge=1, le=1024**3, description="largest demo file accepted"
    )
    max_jobs_per_client: int = Field(
        default=DEFAULT_MAX_JOBS_PER_CLIENT, ge=1, le=100_000, description="queued + running jobs per client"
    )
    lease_s: float = Field(
        default=DEFAULT_LEASE_S, gt=0, le=MAX_LEASE_S, description="a learner's lease unless it asks for another"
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
        default=DEFAULT_MAX_BUDGET, ge=1, le=MAX_BUDGET, description="largest rollout budget of a job"
    )
    max_iterations: int = Field(
        default=DEFAULT_MAX_ITERATIONS, ge=0, le=MAX_ITERATIONS, description="largest iteration budget of a job"
    )
    max_wall_s: float = Field(
        default=DEFAULT_MAX_WALL_S,
        gt=0,
        le=MAX_WALL_S,
        allow_inf_nan=False,
        description="longest wall-time limit of a job [s]",
    )

    def limits(self) -> StoreLimits:
        return StoreLimits(max_demo_bytes=self.max_demo_bytes, max_jobs_per_client=self.max_jobs_per_client)


def parse_settings(argv: Sequence[str] | None = None, environ: Mapping[str, str] | None = None) -> GatewaySettings:
    """Parse ``place-gateway`` flags; unset flags fall back to the environment, then the defaults."""
    parser = argparse.ArgumentParser(
        prog=PROG, description="Job gateway: submission, job store, progress (queryables place/gateway/<op>)."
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
    parser.add_argument("--db", help=f"SQLite job database (env PLACE_GATEWAY_DB; default ./{DEFAULT_DB})")
    parser.add_argument(
        "--max-demo-bytes", dest="max_demo_bytes", type=int, help="env PLACE_MAX_DEMO_BYTES (default 64 MiB)"
    )
    parser.add_argument(
        "--max-jobs-per-client",
        dest="max_jobs_per_client",
        type=int,
        help=f"env PLACE_MAX_JOBS_PER_CLIENT (default {DEFAULT_MAX_JOBS_PER_CLIENT})",
    )
    parser.add_argument(
        "--lease-s", dest="lease_s", type=float, help=f"env PLACE_GATEWAY_LEASE_S (default {DEFAULT_LEASE_S:g})"
    )
    parser.add_argument("--max-queued", dest="max_queued", type=int, help="env PLACE_GATEWAY_MAX_QUEUED (default 256)")
    parser.add_argument(
        "--max-queued-submits",
        dest="max_queued_submits",
        type=int,
        help=f"env PLACE_GATEWAY_MAX_QUEUED_SUBMITS (default {DEFAULT_MAX_QUEUED_SUBMITS})",
    )
    parser.add_argument(
        "--max-budget",
        dest="max_budget",
        type=int,
        help=f"largest rollout budget a job may ask for (env PLACE_GATEWAY_MAX_BUDGET; default {DEFAULT_MAX_BUDGET})",
    )
    parser.add_argument(
        "--max-iterations",
        dest="max_iterations",
        type=int,
        help=f"largest iteration budget (env PLACE_GATEWAY_MAX_ITERATIONS; default {DEFAULT_MAX_ITERATIONS})",
    )
    parser.add_argument(
        "--max-wall-s",
        dest="max_wall_s",
        type=float,
        help=f"longest wall-time limit of a job (env PLACE_GATEWAY_MAX_WALL_S; default {DEFAULT_MAX_WALL_S:g})",
    )
    return settings_from(GatewaySettings, parser.parse_args(argv), ENV_NAMES, environ)
