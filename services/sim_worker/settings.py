"""Settings of ``place-sim-worker``: flags over PLACE_* environment variables over defaults (placectl/settings.py).

Environment: the Zenoh client's (PLACE_ZENOH_CONNECT, _CONFIG, _CONNECT_TIMEOUT_S, _USER, _PASSWORD_FILE),
PLACE_WORKER_ID, PLACE_MAX_REQUEST_BYTES, PLACE_WORKER_MAX_QUEUED, PLACE_MAX_PROBLEMS, PLACE_MAX_PROBLEM_BYTES
(the problems a worker keeps by digest, least recently used out: placectl/sim/problem_cache.py), and the
test-only fault switch PLACE_WORKER_FAULT_TEST (sim_worker/fault_test.py; off unless set).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from pydantic import Field, field_validator

from placectl.settings import ZenohClientSettings, checked_id, env
from placectl.settings_util import default_worker_id
from placectl.sim.problem_cache import DEFAULT_MAX_BYTES, DEFAULT_MAX_PROBLEMS
from placectl.sim_worker.fault_test import ENV_NAME as FAULT_ENV
from placectl.sim_worker.fault_test import parse_faults

PROG = "place-sim-worker"
DESCRIPTION = "MuJoCo sim worker (queryables place/worker/<id>/rollout and place/worker/<id>/info)."
DEFAULT_MAX_REQUEST_BYTES = 64 * 1024 * 1024
DEFAULT_MAX_QUEUED = 2


class SimWorkerSettings(ZenohClientSettings):
    """Where the worker connects, its id and how much work it accepts."""

    worker_id: str = Field(
        default_factory=default_worker_id, description="this worker's key chunk (default <hostname>-<pid>)"
    )
    max_request_bytes: int = Field(
        default=DEFAULT_MAX_REQUEST_BYTES, ge=1024, le=1024**3, description="largest rollout request accepted [bytes]"
    )
    max_queued: int = Field(
        default=DEFAULT_MAX_QUEUED,
        ge=0,
        le=100,
        description="requests that may wait behind the one being simulated",
        json_schema_extra=env("PLACE_WORKER_MAX_QUEUED"),
    )

    max_problems: int = Field(default=DEFAULT_MAX_PROBLEMS, ge=1, le=10_000, description="problems kept by digest")
    max_problem_bytes: int = Field(
        default=DEFAULT_MAX_BYTES, ge=1024, le=64 * 1024**3, description="bytes of problems kept (encoded) [bytes]"
    )

    fault_test: str | None = Field(
        default=None,
        description="TEST ONLY, off unless set: kill@I/S or hang@I/S (comma separated): the worker kills or hangs "
        "itself on sample S of iteration I (sim_worker/fault_test.py)",
        json_schema_extra=env(FAULT_ENV, flag=False),
    )

    @field_validator("worker_id")
    @classmethod
    def _safe_id(cls, value: str) -> str:
        return checked_id(value, "worker id")

    @field_validator("fault_test")
    @classmethod
    def _faults(cls, value: str | None) -> str | None:
        parse_faults(value)
        return value


ENV_NAMES = SimWorkerSettings.env_names()


def parse_settings(argv: Sequence[str] | None = None, environ: Mapping[str, str] | None = None) -> SimWorkerSettings:
    """Parse ``place-sim-worker`` flags; unset flags fall back to the environment, then the defaults."""
    return SimWorkerSettings.parse(argv, environ, prog=PROG, description=DESCRIPTION)
