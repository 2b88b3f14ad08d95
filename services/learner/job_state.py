"""A claimed job's search state: made fresh, or restored from the checkpoint the gateway handed back.

A checkpoint is the learner's whole state after an iteration: ``{"format", "job_id", "run", "problem",
"fit"}`` (the LearnRun field by field: placectl/search/run_state.py; the prepared Problem through its
wire form: problem_state.py; the encoder's fit check as plain JSON values) in checkpoint bytes
(placectl/search/checkpoint.py: versioned msgpack, a SHA-256 digest always, an HMAC-SHA256 with
PLACE_LEARNER_CHECKPOINT_KEY). A checkpoint that cannot be read (another version, bad digest or
signature, unknown or mistyped fields), is not of this job, or whose search configuration is not the
one the job's own options give, is refused, logged with the reason, and the job starts again from the
beginning: same seed, so the same result, only later.
"""

from __future__ import annotations

from dataclasses import dataclass

from pydantic import ValidationError

from placectl.learner.lease import log
from placectl.schemas.encode import FitReport
from placectl.schemas.jobs import ClaimedJob
from placectl.search.checkpoint import CheckpointError, dumps, loads
from placectl.search.job import spec_from_options
from placectl.search.loop import LearnRun
from placectl.search.params import ParamLayout
from placectl.search.problem import Problem
from placectl.search.problem_state import problem_from_doc, problem_to_doc
from placectl.search.run_state import run_from_doc, run_to_doc
from placectl.search.state_fields import Fields

CHECKPOINT_FORMAT = 2  # 2: typed fields (issue 15); 1: a Python object stream


@dataclass
class JobState:
    problem: Problem
    run: LearnRun
    resumed_from: int | None  # the iteration of the checkpoint it was restored from (None: fresh)
    fit: FitReport | None = None  # the encoder's fit check, reported in the result (kept in the checkpoint)


def checkpoint_bytes(job_id: str, state: JobState, key: bytes | None) -> bytes:
    """The state as checkpoint bytes, signed with ``key`` if given."""
    fit = None if state.fit is None else state.fit.model_dump(mode="json")
    doc = {
        "format": CHECKPOINT_FORMAT,
        "job_id": job_id,
        "run": run_to_doc(state.run),
        "problem": problem_to_doc(state.problem),
        "fit": fit,
    }
    return dumps(doc, key)


def read_checkpoint(checkpoint: bytes, key: bytes | None, job_id: str) -> JobState:
    """The job state in checkpoint bytes of job ``job_id`` (checkpoint_bytes); CheckpointError if it is not one."""
    f = Fields(loads(checkpoint, key), "checkpoint")
    if f.int("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(f"checkpoint is a learner state of format {f.raw('format')}, not {CHECKPOINT_FORMAT}")
    if f.str("job_id") != job_id:
        raise CheckpointError(f"checkpoint is of job {f.raw('job_id')!r}, not of {job_id}")
    run, problem = run_from_doc(f.fields("run")), problem_from_doc(f.fields("problem"))
    fit_doc = f.raw("fit")
    f.done()
    try:
        fit = None if fit_doc is None else FitReport.model_validate(fit_doc)
    except ValidationError as err:
        raise CheckpointError(
            f"checkpoint field checkpoint.fit is not a fit report: {err.errors()[0]['msg']}"
        ) from None
    if ParamLayout.of(problem.sequence) != run.layout:
        raise CheckpointError("checkpoint's search and problem have different parameter layouts")
    return JobState(problem, run, run.iteration, fit)


def run_of(checkpoint: bytes, key: bytes | None, job_id: str) -> LearnRun:
    """The search state in checkpoint bytes this learner made (checkpoint_bytes)."""
    return read_checkpoint(checkpoint, key, job_id).run


def restore(claimed: ClaimedJob, key: bytes | None) -> JobState | None:
    """The state in the claimed job's checkpoint; None (logged) if it is refused: the job starts again."""
    try:
        state = read_checkpoint(claimed.checkpoint or b"", key, claimed.job_id)
        expected = spec_from_options(claimed.options).config
        if state.run.config != expected:
            raise CheckpointError(f"checkpoint's search configuration {state.run.config} is not the job's {expected}")
    except CheckpointError as err:
        where = f"job {claimed.job_id}: checkpoint of iteration {claimed.checkpoint_iteration}"
        log(f"{where} refused ({err}); starting again from the beginning (same seed: same result, only later)")
        return None
    run = state.run
    log(f"job {claimed.job_id} resumed after iteration {run.iteration} ({run.rollouts} rollouts)")
    return state
