"""Keeping the job store: ``placectl backup FILE`` and ``placectl prune --older-than DURATION``.

Admin commands on the host that holds the gateway's database file (``--db`` / PLACE_GATEWAY_DB; by
default ``placectl up``'s), safe while the gateway runs: the backup reads one consistent snapshot
(placectl/gateway/backup.py), the prune is one write transaction (placectl/gateway/prune.py). They talk
to SQLite, not to the gateway: no router is needed.
"""

from __future__ import annotations

import datetime as dt
import sqlite3
from pathlib import Path

import typer

from placectl.cli.app import app
from placectl.cli.common import print_json
from placectl.cli.connection import JsonFlag
from placectl.durations import DURATION_FORMS, format_duration, parse_duration_s
from placectl.errors import StoreUnwritableError, UnavailableError
from placectl.up_config import DEFAULT_DB

DbOpt = typer.Option(
    DEFAULT_DB, "--db", envvar="PLACE_GATEWAY_DB", help="the gateway's job database (default: placectl up's)"
)


@app.command()
def backup(
    file: Path = typer.Argument(..., help="where to write the copy (refused if it exists, unless --force)"),
    db: Path = DbOpt,
    force: bool = typer.Option(False, "--force", help="replace FILE if it exists"),
    as_json: JsonFlag = False,
) -> int:
    """Write a consistent copy of the job database to FILE, while the gateway runs (SQLite's online backup)."""
    from placectl.gateway.backup import backup_database

    info = backup_database(db, file, force=force)
    if as_json:
        print_json({"file": str(info.path), "jobs": info.jobs, "events": info.events, "bytes": info.size_bytes})
    else:
        print(
            f"backed up {info.jobs} jobs ({info.events} events) from {db} to {info.path}: "
            f"{info.size_bytes / 1e6:.1f} MB in {info.took_s:.2f} s"
        )
    return 0


@app.command()
def prune(
    older_than: str = typer.Option(
        ..., "--older-than", help=f"remove finished jobs that ended longer ago: {DURATION_FORMS}"
    ),
    state: list[str] | None = typer.Option(
        None, "--state", help="only jobs in this finished state (repeatable): placed | not_placed | failed | cancelled"
    ),
    db: Path = DbOpt,
    as_json: JsonFlag = False,
) -> int:
    """Remove finished jobs that ended over DURATION ago, with their events, demos, checkpoints, results and keys."""
    older_than_s = parse_duration_s(older_than, "--older-than")
    from placectl.gateway.backup import open_existing
    from placectl.gateway.prune import prunable_states
    from placectl.gateway.store import JobStore
    from placectl.gateway.store_schema import unwritable_reason

    states = prunable_states(state)
    open_existing(db).close()  # never create a database here: refuse a wrong --db in one line
    try:
        with JobStore(db) as store:
            cutoff_s = store.now() - older_than_s
            removed = store.prune(older_than_s, states)
            kept = store.counts()
    except sqlite3.Error as exc:
        if (unwritable := unwritable_reason(exc)) is not None:
            raise StoreUnwritableError(f"job database {str(db)!r} {unwritable[0]}: nothing pruned ({exc})") from None
        raise UnavailableError(f"job database {str(db)!r}: nothing pruned ({exc}); retry") from None
    cutoff = dt.datetime.fromtimestamp(cutoff_s, dt.UTC).strftime("%Y-%m-%d %H:%M:%S UTC")
    if as_json:
        print_json({"removed": removed.as_dict(), "older_than_s": older_than_s, "ended_before": cutoff_s, "kept": kept})
    else:
        left = ", ".join(f"{n} {s}" for s, n in sorted(kept.items())) or "no jobs"
        print(
            f"removed {removed.text()} of {'/'.join(s.value for s in states)} jobs that ended over "
            f"{format_duration(older_than_s)} ago (before {cutoff}); kept {left}"
        )
    return 0
