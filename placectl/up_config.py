"""What ``placectl up`` starts: :class:`UpConfig` (its options, their defaults), the children in order and
their environment."""

from __future__ import annotations

import importlib.util
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from placectl.errors import OptionError
from placectl.local_processes import Service, connect_endpoint
from placectl.restart_policy import RestartPolicy

DEFAULT_RUN_DIR = Path(".placectl/run")
DEFAULT_DB = Path(".placectl/jobs.sqlite3")
MAX_WORKERS = 256
READY_TIMEOUT_S = 90.0
STOP_TIMEOUT_S = 10.0
TOKEN_GRACE_S = 15.0  # a running service's token missing this long (up connected): its session is gone
LEARNER_MODULE = "placectl.learner.service"
WEB_MODULE = "placectl.web.service"
DEFAULT_WEB_LISTEN = "127.0.0.1:8750"
_WEB_LISTEN = re.compile(r"(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9.\-]+):(?P<port>[0-9]{1,5})")
# Settings of the user's shell that must not reach the children: up chooses these itself.
CHILD_ENV_DROP = (
    "PLACE_ZENOH_CONNECT",
    "PLACE_ZENOH_LISTEN",
    "PLACE_ZENOH_CONFIG",
    "PLACE_ZENOH_USER",
    "PLACE_ZENOH_PASSWORD_FILE",
    "PLACE_WORKER_ID",
    "PLACE_GATEWAY_DB",
)


def default_workers() -> int:
    return max(1, os.cpu_count() or 1)


def learner_available() -> bool:
    """Whether ``placectl.learner.service`` is installed (found, not imported)."""
    try:
        return importlib.util.find_spec(LEARNER_MODULE) is not None
    except (ImportError, ValueError):
        return False


@dataclass
class UpConfig:
    workers: int = field(default_factory=default_workers)
    listen: str = "tcp/127.0.0.1:7447"
    db: Path = DEFAULT_DB
    run_dir: Path = DEFAULT_RUN_DIR
    learner: bool | None = None  # None: if installed
    ready_timeout_s: float = READY_TIMEOUT_S
    stop_timeout_s: float = STOP_TIMEOUT_S
    restart: RestartPolicy = field(default_factory=RestartPolicy)
    token_grace_s: float = TOKEN_GRACE_S
    web: str | None = None  # place-web's HOST:PORT (the CLI's default: DEFAULT_WEB_LISTEN); None: no web
    web_user: str = "user"  # the gateway user place-web asks as (the CLI's own user: one view of the jobs)

    def check(self) -> None:
        if not 0 <= self.workers <= MAX_WORKERS:
            raise OptionError(f"--workers must be between 0 and {MAX_WORKERS}; got {self.workers}")
        connect_endpoint(self.listen)
        if not 0 < self.token_grace_s <= 3600:  # NaN fails too
            raise OptionError(f"--token-grace-s must be more than 0 and at most 3600; got {self.token_grace_s}")
        if self.web is not None:
            web_address(self.web)

    @property
    def web_url(self) -> str | None:
        """The dashboard's URL (None without web)."""
        if self.web is None:
            return None
        host, port = web_address(self.web)
        return f"http://{f'[{host}]' if ':' in host else host}:{port}/"


def web_address(listen: str) -> tuple[str, int]:
    """(host, port) of ``--web-listen HOST:PORT``; OptionError naming the flag and the valid form."""
    m = _WEB_LISTEN.fullmatch(listen.strip())
    if m is None or not 1 <= int(m["port"]) <= 65535:
        raise OptionError(
            f"--web-listen must be HOST:PORT with a port 1-65535 (e.g. {DEFAULT_WEB_LISTEN}, [::1]:8750); "
            f"got {listen!r}"
        )
    return m["host"].strip("[]"), int(m["port"])


def restart_policy(
    backoff_s: float | None = None,
    max_backoff_s: float | None = None,
    burst: int | None = None,
    window_s: float | None = None,
) -> RestartPolicy:
    """The restart policy of up's ``--restart-*`` options (None: the default); OptionError naming the bad one."""
    d = RestartPolicy
    values = {
        "--restart-backoff-s": (d.DEFAULT_BACKOFF_S if backoff_s is None else backoff_s, 0.0, 3600.0),
        "--restart-max-backoff-s": (d.DEFAULT_MAX_BACKOFF_S if max_backoff_s is None else max_backoff_s, 0.0, 3600.0),
        "--restart-burst": (d.DEFAULT_BURST if burst is None else burst, 0, 1000),
        "--restart-window-s": (d.DEFAULT_WINDOW_S if window_s is None else window_s, 0.0, 86400.0),
    }
    for flag, (value, low, high) in values.items():
        if not low <= value <= high:  # NaN fails too
            raise OptionError(f"{flag} must be between {low:g} and {high:g}; got {value}")
    backoff, max_backoff = values["--restart-backoff-s"][0], values["--restart-max-backoff-s"][0]
    if backoff > max_backoff:
        raise OptionError(
            f"--restart-backoff-s ({backoff:g}) must not exceed --restart-max-backoff-s ({max_backoff:g})"
        )
    return RestartPolicy(
        backoff_s=backoff,
        max_backoff_s=max_backoff,
        burst=values["--restart-burst"][0],
        window_s=values["--restart-window-s"][0],
    )


def child_env(environ: Mapping[str, str], endpoint: str) -> dict[str, str]:
    """The children's environment: ``environ`` without CHILD_ENV_DROP, with the router's endpoint."""
    env = {k: v for k, v in environ.items() if k not in CHILD_ENV_DROP}
    env.update({"PYTHONUNBUFFERED": "1", "PLACE_ZENOH_CONNECT": endpoint, "MPLBACKEND": "Agg"})
    return env


def plan_services(config: UpConfig, endpoint: str, *, want_learner: bool) -> list[Service]:
    """The children in the order of their start: router, gateway, encoder, workers, web, learner."""
    run, ep = config.run_dir, endpoint
    plan = [
        Service("router", "placectl.router", ["--listen", config.listen], run / "router.log", "router"),
        Service(
            "gateway",
            "placectl.gateway.service",
            ["--connect", ep, "--db", str(config.db)],
            run / "gateway.log",
            "gateway",
        ),
        Service("encoder", "placectl.encoder.service", ["--connect", ep], run / "encoder.log", "encoder"),
    ]
    for i in range(1, config.workers + 1):
        plan.append(
            Service(f"worker-{i}", "placectl.sim_worker.service", ["--connect", ep], run / f"worker-{i}.log", "worker")
        )
    if config.web is not None:
        args = ["--connect", ep, "--listen", config.web, "--user", config.web_user]
        plan.append(Service("web", WEB_MODULE, args, run / "web.log", "web", http=web_address(config.web)))
    if want_learner:
        # The learner gets the router from PLACE_ZENOH_CONNECT (every service reads it).
        plan.append(Service("learner", LEARNER_MODULE, [], run / "learner.log", "learner", optional=True))
    return plan
