"""``placectl up``: router, gateway, encoder, learner and sim workers on this machine, in the foreground."""

from __future__ import annotations

from pathlib import Path

import typer

from placectl.cli.app import app
from placectl.up_config import (
    DEFAULT_DB,
    DEFAULT_RUN_DIR,
    DEFAULT_WEB_LISTEN,
    MAX_WORKERS,
    TOKEN_GRACE_S,
    UpConfig,
    default_workers,
    restart_policy,
)


@app.command()
def up(
    workers: int | None = typer.Option(
        None,
        "--workers",
        help=f"sim worker processes (default: one per core, here {default_workers()}; 0-{MAX_WORKERS})",
    ),
    listen: str = typer.Option(
        "tcp/127.0.0.1:7447", "--listen", envvar="PLACE_ZENOH_LISTEN", help="the router's endpoint"
    ),
    db: Path = typer.Option(DEFAULT_DB, "--db", envvar="PLACE_GATEWAY_DB", help="the gateway's SQLite job database"),
    run_dir: Path = typer.Option(
        DEFAULT_RUN_DIR, "--run-dir", envvar="PLACE_UP_RUN_DIR", help="where the services' logs and up.json go"
    ),
    as_json: bool = typer.Option(
        False, "--json", help="once ready, print the services (name, pid, log) as JSON on stdout"
    ),
    restart_backoff_s: float | None = typer.Option(
        None,
        "--restart-backoff-s",
        envvar="PLACE_UP_RESTART_BACKOFF_S",
        help="delay before the first restart of a service that exited, doubled at each further one [s] (0.5)",
    ),
    restart_max_backoff_s: float | None = typer.Option(
        None, "--restart-max-backoff-s", envvar="PLACE_UP_RESTART_MAX_BACKOFF_S", help="longest restart delay [s] (30)"
    ),
    restart_burst: int | None = typer.Option(
        None,
        "--restart-burst",
        envvar="PLACE_UP_RESTART_BURST",
        help="restarts of one service allowed within --restart-window-s; one more exit: given up on (5; 0: never)",
    ),
    restart_window_s: float | None = typer.Option(
        None, "--restart-window-s", envvar="PLACE_UP_RESTART_WINDOW_S", help="the window of --restart-burst [s] (120)"
    ),
    web_listen: str = typer.Option(
        DEFAULT_WEB_LISTEN,
        "--web-listen",
        envvar="PLACE_UP_WEB_LISTEN",
        help="HOST:PORT of place-web, the dashboard and web API (off loopback it needs PLACE_WEB_TOKEN_FILE)",
    ),
    no_web: bool = typer.Option(False, "--no-web", help="do not start place-web"),
    token_grace_s: float = typer.Option(
        TOKEN_GRACE_S,
        "--token-grace-s",
        envvar="PLACE_UP_TOKEN_GRACE_S",
        help="a running service whose liveliness token is gone this long (the router up) is restarted [s]",
    ),
) -> int:
    """Run every service locally as separate processes until Ctrl-C or SIGTERM (then stop them all); restart
    a service that exits, with a growing delay, and give up on one that keeps exiting."""
    from placectl.cli.connection import default_client_id
    from placectl.up import run_up  # zenoh: only when the stack is started

    policy = restart_policy(restart_backoff_s, restart_max_backoff_s, restart_burst, restart_window_s)
    config = UpConfig(
        workers=default_workers() if workers is None else workers,
        listen=listen,
        db=db,
        run_dir=run_dir,
        restart=policy,
        token_grace_s=token_grace_s,
        web=None if no_web else web_listen,
        web_user=default_client_id(),  # the CLI's user on this machine: the dashboard shows the CLI's jobs
    )
    return run_up(config, as_json=as_json)
