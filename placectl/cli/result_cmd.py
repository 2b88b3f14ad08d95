"""``placectl result JOB``: a finished job's summary, and with ``--out DIR`` its files (result_files.py).

The result document (schemas/result.py JobResult) is read through the model; ``--json`` prints the
gateway's summary and the document as it was stored (the fields it had), messages go to stderr.
"""

from __future__ import annotations

from pathlib import Path

import typer
from pydantic import ValidationError

from placectl.cli.app import app
from placectl.cli.common import note, print_json
from placectl.cli.connection import ConfigOpt, ConnectOpt, JsonFlag, UserOpt, cli_user, connected
from placectl.cli.progress_view import TERMINAL, fmt_cost
from placectl.errors import InputError, NotFoundError
from placectl.schemas.jobs import ProgressEvent
from placectl.schemas.keys import validate_id


@app.command()
def result(
    job_id: str = typer.Argument(..., help="job id of a finished job"),
    out: Path | None = typer.Option(
        None, "--out", help="directory for result.json, the learned DMPs, history and plots"
    ),
    video: Path | None = typer.Option(
        None,
        "--video",
        help="write a video of the learned rollout (nominal world): FILE.mp4 (H.264) or FILE.webm (VP9)",
    ),
    as_json: JsonFlag = False,
    connect: ConnectOpt = None,
    config: ConfigOpt = None,
    user: UserOpt = None,
) -> None:
    """A finished job's result: its summary, and with --out its files."""
    from placectl.cli.result_files import write_result
    from placectl.clients.gateway import job_result
    from placectl.schemas.result import ResultSummary

    validate_id(job_id, what="job id")
    if video is not None:
        from placectl.video import check_video_path

        check_video_path(video)
    who = cli_user(user, config)
    with connected(connect, config) as session:
        reply = job_result(session, job_id, user=who)
        if reply.state not in TERMINAL:
            raise NotFoundError(
                f"job {job_id} is {reply.state.value}: no result yet; `placectl watch {job_id}` waits for it"
            )
        events = _all_events(session, job_id, who) if out is not None else []
    doc = result_doc(reply)
    written: list[str] = []
    if out is not None:
        written = write_result(out, reply, events)
    try:
        summary = ResultSummary.model_validate(reply.summary)
    except ValidationError:  # a gateway's summary of another learner's making: the JSON still has it all
        summary = ResultSummary()
    if as_json:
        print_json(
            {
                "job_id": job_id,
                "state": reply.state.value,
                "summary": reply.summary,
                "error": reply.error,
                "result_bytes": None if reply.result is None else len(reply.result),
                "result": None if doc is None else doc.model_dump(mode="json", exclude_unset=True),
                "files": written,
            }
        )
    else:
        line = f"{job_id}: {reply.state.value}"
        for name in ("best_cost", "iterations", "rollouts", "first_placed_rollout", "stopped_because"):
            value = getattr(summary, name)
            if value is not None:
                line += f"   {name.replace('_', ' ')} {fmt_cost(value) if name == 'best_cost' else value}"
        print(line + (f"   error: {reply.error}" if reply.error else ""))
        if doc is not None and doc.robustness is not None:
            print(doc.robustness.describe())
        if doc is not None and doc.fit is not None:
            from placectl.cli.fit_text import fit_advice, fit_summary

            print(fit_summary(doc.fit))
            if (advice := fit_advice(doc.fit)) is not None:
                note(advice)
        if not reply.result:
            note(f"job {job_id} has no result ({reply.state.value})")
    if written:
        note(f"wrote {', '.join(written)} in {out}")
    if video is not None:
        _write_video(doc, job_id, video)


def _write_video(doc, job_id: str, path: Path) -> None:
    """The learned sequence's rollout in the job's nominal scene (as ``simulate --result`` replays it), as a video."""
    from placectl.cli.sim_replay import replay_of_doc
    from placectl.video_render import note_video, render_video

    if doc is None:
        raise NotFoundError(f"job {job_id} has no result document: no video")
    info = render_video(replay_of_doc(doc, f"job {job_id}"), path)
    note_video(info, path)
    note(f"the rollout in the video: placed {'yes' if info.result.placed else 'no'}, cost {fmt_cost(info.result.cost)}")


def result_doc(reply):
    """The reply's result document, or None when it has none or its bytes are not one (said on stderr)."""
    from placectl.cli.result_files import parse_json, result_model

    value = parse_json(reply.result)
    if not isinstance(value, dict):
        return None
    try:
        return result_model(value, f"job {reply.job_id}")
    except InputError as err:
        note(f"note: {err}")
        return None


def _all_events(session, job_id: str, user: str) -> list[ProgressEvent]:
    from placectl.clients.gateway import job_events

    events: list[ProgressEvent] = []
    while True:
        reply = job_events(session, job_id, len(events) and events[-1].seq + 1, user=user)
        events += reply.events
        if not reply.events or events[-1].seq + 1 >= reply.next_seq:
            return events
