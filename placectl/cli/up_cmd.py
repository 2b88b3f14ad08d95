"""``placectl up``: router, gateway, encoder, learner and sim workers on this machine, in the foreground."""

from __future__ import annotations

from pathlib import Path

import typer

from placectl.cli.app import app
from placectl.up_config import DEFAULT_DB, DEFAULT_RUN_DIR, MAX_WORKERS, UpConfig, default_workers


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
    run_dir: Path = typer.Option(DEFAULT_RUN_DIR, "--run-dir", help="where the services' logs go"),
    as_json: bool = typer.Option(
        False, "--json", help="once ready, print the services (name, pid, log) as JSON on stdout"
    ),
) -> int:
    """Run every service locally as separate processes until Ctrl-C or SIGTERM (then stop them all)."""
    from placectl.up import run_up  # zenoh: only when the stack is started

    config = UpConfig(workers=default_workers() if workers is None else workers, listen=listen, db=db, run_dir=run_dir)
    return run_up(config, as_json=as_json)
