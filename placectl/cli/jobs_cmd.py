"""Jobs on the gateway: ``placectl submit | list | status | watch | cancel | result | workers``.

Every command connects to the Zenoh router (``--connect`` / PLACE_ZENOH_CONNECT, ``--config`` /
PLACE_ZENOH_CONFIG), checks that a gateway is alive (liveliness token) and says so in one line when
either is missing (exit 4; the connect phase is bounded by zenoh_config's timeout, the gateway's replies
by the client's). ``--json`` puts the data on stdout; messages and progress go to stderr.

Connecting: placectl/cli/connection.py; watching (``watch``, ``submit --wait``): placectl/cli/progress_view.py;
``result``: placectl/cli/result_cmd.py. ``submit``'s learning and reading flags are JobOptions's fields
(placectl/cli/option_flags.py), as ``learn``'s are.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import typer

from placectl.cli.app import app
from placectl.cli.common import note, print_json, read_demo_files
from placectl.cli.connection import USER_HELP, ConfigOpt, ConnectOpt, JobIdArg, JsonFlag, UserOpt, cli_user, connected
from placectl.cli.encode_cmd import max_demo_bytes
from placectl.cli.option_flags import job_option_flags
from placectl.cli.progress_view import fmt_cost, waiting_text, watch_and_report, yes_no
from placectl.cli.stack_notes import print_down_lines, stack_down_lines, unreachable_with_down_lines
from placectl.errors import OptionError
from placectl.schemas.jobs import JobState
from placectl.schemas.keys import validate_id
from placectl.schemas.options import JobOptions

T = TypeVar("T")


def _check_timeout(timeout: float | None) -> None:
    if timeout is not None and not (math.isfinite(timeout) and timeout > 0):
        raise OptionError(f"--timeout must be a positive number of seconds; got {timeout}")


def _check_job_id(job_id: str) -> str:
    return validate_id(job_id, what="job id")


def _ask_about_job(ask: Callable[..., T], job_id: str, connect: str | None, config: Path | None, user: str | None) -> T:
    """``ask(session, job_id, user=...)`` on a session connected to the gateway, the job id checked first."""
    _check_job_id(job_id)
    who = cli_user(user, config)
    with connected(connect, config) as session:
        return ask(session, job_id, user=who)


@app.command()
@job_option_flags()
def submit(
    demo: list[Path] = typer.Argument(..., help="demonstration CSV; several of one task: learned as one"),
    wait: bool = typer.Option(False, "--wait", help="follow the job's progress and exit with its outcome"),
    as_json: JsonFlag = False,
    key: str | None = typer.Option(None, "--key", help="your job key: submitting again with it re-attaches to the job"),
    client: str | None = typer.Option(
        None, "--user", "--client", envvar="PLACE_USER", help=USER_HELP + "; --client: the same"
    ),
    timeout: float | None = typer.Option(
        None, "--timeout", help="with --wait: stop waiting after this many seconds (exit 5)"
    ),
    connect: ConnectOpt = None,
    config: ConfigOpt = None,
    options: JobOptions | None = None,
) -> int:
    """Submit a learning job to the gateway; prints its id (with --wait: follows it, exits with its outcome)."""
    from placectl.clients.gateway import submit_job

    _check_timeout(timeout)
    client_id = cli_user(client, config)
    if key is not None:
        validate_id(key, what="job key (--key)")
    (data, filename), *more = read_demo_files(demo, max_demo_bytes())
    with connected(connect, config) as session:
        reply = submit_job(
            session, data, client=client_id, filename=filename, options=options, key=key, more_demos=more
        )
        if not reply.created:
            note(f"re-attached to job {reply.job_id} (key {key!r}), {reply.state.value}")
        if not wait:
            if as_json:
                print_json({"job_id": reply.job_id, "created": reply.created, "state": reply.state.value})
            else:
                print(reply.job_id, flush=True)
            return 0
        if not as_json:
            print(reply.job_id, flush=True)
        return watch_and_report(
            session,
            reply.job_id,
            from_seq=0,
            timeout_s=timeout,
            as_json=as_json,
            extra={"created": reply.created},
            user=client_id,
        )


@app.command()
def watch(
    job_id: JobIdArg,
    from_seq: int = typer.Option(0, "--from", help="replay the stored events from this number"),
    timeout: float | None = typer.Option(None, "--timeout", help="stop waiting after this many seconds (exit 5)"),
    as_json: JsonFlag = False,
    connect: ConnectOpt = None,
    config: ConfigOpt = None,
    user: UserOpt = None,
) -> int:
    """Replay a job's events, follow it live until it ends, exit with its outcome (0 placed, 10, 11, 12)."""
    _check_job_id(job_id)
    _check_timeout(timeout)
    if from_seq < 0:
        raise OptionError(f"--from must be an event number >= 0; got {from_seq}")
    who = cli_user(user, config)
    with connected(connect, config) as session:
        return watch_and_report(
            session, job_id, from_seq=from_seq, timeout_s=timeout, as_json=as_json, extra={}, user=who
        )


@app.command("list")
def list_cmd(
    state: str | None = typer.Option(
        None, "--state", help="only jobs in this state: " + " | ".join(s.value for s in JobState)
    ),
    client: str | None = typer.Option(None, "--client", help="the operator: only this user's jobs"),
    limit: int = typer.Option(50, "--limit", help="at most this many jobs (newest first)"),
    as_json: JsonFlag = False,
    connect: ConnectOpt = None,
    config: ConfigOpt = None,
    user: UserOpt = None,
) -> None:
    """Your jobs on the gateway (user operator: everyone's), newest first."""
    from placectl.clients.gateway import list_jobs
    from placectl.schemas.jobs import MAX_LIST_JOBS

    if state is not None and state not in {s.value for s in JobState}:
        raise OptionError(f"--state must be one of {', '.join(s.value for s in JobState)}; got {state!r}")
    if not 1 <= limit <= MAX_LIST_JOBS:
        raise OptionError(f"--limit must be between 1 and {MAX_LIST_JOBS}; got {limit}")
    if client is not None:
        validate_id(client, what="client id (--client)")
    who = cli_user(user, config)
    with connected(connect, config) as session:
        jobs = list_jobs(session, state=state, client=client, limit=limit, user=who)
    if as_json:
        print_json([j.model_dump(mode="json") for j in jobs])
        return
    if not jobs:
        note("no jobs")
        return
    print(f"{'JOB':<24} {'STATE':<10} {'AGE':>7} {'ITER':>5} {'ROLLOUTS':>8} {'BEST':>10} {'PLACED':>6}  FILE")
    for j in jobs:
        print(
            f"{j.job_id:<24} {_state_text(j):<10} {_age(j.created_at):>7} {j.iterations:>5} {j.rollouts:>8} "
            f"{fmt_cost(j.best_cost):>10} {yes_no(j.placed):>6}  {j.filename}"
        )


def _state_text(job) -> str:
    """A listed job's state; ``waiting`` for a running job whose learner waits for sim workers."""
    return "waiting" if job.waiting_for_workers_since is not None else job.state.value


def _age(at: float) -> str:
    s = max(0.0, time.time() - at)
    return (
        f"{s:.0f}s"
        if s < 120
        else f"{s / 60:.0f}m"
        if s < 7200
        else f"{s / 3600:.0f}h"
        if s < 172800
        else f"{s / 86400:.0f}d"
    )


@app.command()
def status(
    job_id: JobIdArg,
    as_json: JsonFlag = False,
    connect: ConnectOpt = None,
    config: ConfigOpt = None,
    user: UserOpt = None,
) -> None:
    """Everything the gateway knows about one job (and what of the local stack is down, if it runs here)."""
    with unreachable_with_down_lines(connect):
        shown, robustness = _ask_about_job(_show_with_robustness, job_id, connect, config, user)
    print_down_lines(stack_down_lines(connect), to_stdout=not as_json)
    if as_json:
        robust = None if robustness is None else robustness.model_dump(mode="json")
        out = shown.model_dump(mode="json")
        out["options"]["scene"] = scene_summary(shown.options.scene)
        print_json({**out, "robustness": robust})
        return
    j, o = shown.job, shown.options
    print(f"{j.job_id}  {j.state.value}  {j.filename} ({shown.demo_bytes} bytes, sha256 {shown.demo_sha256[:12]})")
    print(
        f"  client {j.client}  key {j.key or '-'}  submitted {_age(j.created_at)} ago, updated {_age(j.updated_at)} ago"
    )
    print(
        f"  iterations {j.iterations}  rollouts {j.rollouts}  best cost {fmt_cost(j.best_cost)}  "
        f"placed {yes_no(j.placed)}"
        + (f"  first placed at rollout {j.first_placed_rollout}" if j.first_placed_rollout is not None else "")
    )
    if j.claimed_by or shown.claims:
        lease = f", lease {shown.lease_expires_at - time.time():.0f} s left" if shown.lease_expires_at else ""
        print(
            f"  learner {j.claimed_by or '-'}  claims {shown.claims}{lease}  checkpoint iteration "
            f"{shown.checkpoint_iteration if shown.checkpoint_iteration is not None else '-'}"
        )
    if j.waiting_for_workers_since is not None:
        print(f"  {waiting_text(j.waiting_for_workers_since)}: start place-sim-worker processes (`placectl workers`)")
    if j.error:
        print(f"  error: {j.error}")
    shown_options = {**o.model_dump(mode="json"), "scene": scene_summary(o.scene)}
    print(f"  options: {' '.join(f'{k}={v}' for k, v in shown_options.items())}")
    print(f"  events 0-{shown.next_seq - 1} (`placectl watch {j.job_id}`)")
    if robustness is not None:
        print(f"  {robustness.describe()}")


def scene_summary(scene) -> dict | None:
    """A job's scene as status shows it: its file's name, digest and size (not the files' bytes)."""
    if scene is None:
        return None
    from placectl.schemas.convert_scene import bundle_from_model

    return {"source": scene.source, "sha256": bundle_from_model(scene).digest, "bytes": scene.size}


def _show_with_robustness(session, job_id: str, *, user: str):
    """The gateway's ShowReply and, for a finished robust job, its result's robustness (None otherwise)."""
    from placectl.cli.progress_view import TERMINAL
    from placectl.cli.result_cmd import result_doc
    from placectl.clients.gateway import job_result, show_job

    shown = show_job(session, job_id, user=user)
    if shown.job.state not in TERMINAL or not shown.options.robust:
        return shown, None
    doc = result_doc(job_result(session, job_id, user=user))
    return shown, None if doc is None else doc.robustness


@app.command()
def cancel(
    job_id: JobIdArg,
    as_json: JsonFlag = False,
    connect: ConnectOpt = None,
    config: ConfigOpt = None,
    user: UserOpt = None,
) -> None:
    """Cancel a queued or running job (a finished job stays as it is)."""
    from placectl.clients.gateway import cancel_job

    reply = _ask_about_job(cancel_job, job_id, connect, config, user)
    if as_json:
        print_json(reply.model_dump(mode="json"))
    else:
        print(reply.message)


@app.command()
def workers(
    as_json: JsonFlag = False,
    connect: ConnectOpt = None,
    config: ConfigOpt = None,
) -> None:
    """The live sim workers, with their host and load (and what of the local stack is down, if it runs here)."""
    from placectl.clients.workers import live_workers, workers_info

    with unreachable_with_down_lines(connect), connected(connect, config, need_gateway=False) as session:
        ids = live_workers(session)
        infos = {i.worker_id: i for i in workers_info(session)} if ids else {}
    rows = []
    for wid in ids:
        info = infos.get(wid)
        rows.append(
            {
                "worker_id": wid,
                "answered": info is not None,
                **({} if info is None else info.model_dump(mode="json", exclude={"worker_id"})),
            }
        )
    down = stack_down_lines(connect)
    if as_json:
        print_json(rows)
        print_down_lines(down, to_stdout=False)
        return
    if not rows:
        note("no live sim workers (start some with `placectl up` or place-sim-worker)")
        print_down_lines(down, to_stdout=True)
        return
    print(
        f"{'WORKER':<32} {'HOST':<20} {'PID':>7} {'BUSY':>4} {'SERVED':>6} {'FAILED':>6} {'QUEUED':>6} "
        f"{'LOAD':>5} {'UP':>6}"
    )
    for r in rows:
        if not r["answered"]:
            print(f"{r['worker_id']:<32} (token alive, no answer to info)")
            continue
        load = "-" if r.get("load_1m") is None else f"{r['load_1m']:.2f}"
        print(
            f"{r['worker_id']:<32} {r['host']:<20} {r['pid']:>7} {yes_no(r['busy']):>4} {r['served']:>6} "
            f"{r['failed']:>6} "
            f"{r['queued']:>3}/{r['max_queued']:<2} {load:>5} {_age(r['started_at']):>6}"
        )
    print_down_lines(down, to_stdout=True)
