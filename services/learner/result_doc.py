"""What the learner stores of a job besides checkpoints: its progress events and its result document.

The result document (JSON, stored with the job's end; read by ``placectl result`` / cli/result_files.py):
``format``, ``job_id``, ``summary``, ``learned`` and ``initial`` (DMP sequence models), ``best_theta``
and ``history`` (one progress dict per iteration). The summary's ``placed`` and ``reason`` are the best
sample's, as the search simulated it (no rollout after the search: ``rollouts`` is every rollout made).
"""

from __future__ import annotations

import json
import math

import numpy as np

from placectl.dmp.dmp import DmpSequence
from placectl.errors import PlaceError
from placectl.schemas.convert_dmp import sequence_to_model
from placectl.schemas.jobs import MAX_EVENT_TEXT_CHARS
from placectl.search.job import JobSpec, progress_dict
from placectl.search.loop import LearnResult, Progress

RESULT_FORMAT = 1


def one_line(err: BaseException) -> str:
    """An exception as one line for a job's error: a PlaceError's own message, else its type and message."""
    text = str(err) if isinstance(err, PlaceError) else f"{type(err).__name__}: {err}"
    text = " ".join(text.split()) or type(err).__name__
    return text if len(text) <= MAX_EVENT_TEXT_CHARS else text[: MAX_EVENT_TEXT_CHARS - 3] + "..."


def json_scalar(value: object) -> object:
    """A JSON-able event value: numpy scalars as Python ones, non-finite floats as None."""
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(value) else None
    return value


def progress_data(progress: Progress, **more: object) -> dict:
    """One iteration's progress event: the loop's Progress (sigma norms as two numbers) and ``more``
    (live_workers, rollouts_per_s, evaluator, learner_id, resumed_from)."""
    return {
        **{k: json_scalar(v) for k, v in progress_dict(progress).items() if k != "sigma_norms"},
        "sigma_weights": json_scalar(progress.sigma_norms["weights"]),
        "sigma_goals": json_scalar(progress.sigma_norms["goals"]),
        **more,
    }


def job_summary(result: LearnResult, spec: JobSpec, placed: bool, reason: str, **more: object) -> dict:
    """The job's summary: the search's outcome, the best sample's ``placed`` and ``reason``, and ``more``
    (claims, resumed_from, evaluator, learner_id)."""
    return {
        "placed": bool(placed),
        "best_cost": json_scalar(result.best_cost),
        "iterations": result.iterations,
        "rollouts": result.rollouts,
        "first_placed_rollout": result.first_placed_rollout,
        "stopped_because": result.stopped_because,
        "optimizer": spec.config.optimizer,
        "seed": spec.seed,
        "reason": reason[:MAX_EVENT_TEXT_CHARS],
        **more,
    }


def result_document(
    job_id: str, summary: dict, learned: DmpSequence, initial: DmpSequence, result: LearnResult
) -> bytes:
    """The result document as UTF-8 JSON (no NaN: non-finite values are None)."""
    document = {
        "format": RESULT_FORMAT,
        "job_id": job_id,
        "summary": summary,
        "learned": json.loads(sequence_to_model(learned).model_dump_json()),
        "initial": json.loads(sequence_to_model(initial).model_dump_json()),
        "best_theta": [float(v) for v in result.best_theta],
        "history": [progress_dict(p) for p in result.history],
    }
    return json.dumps(document, allow_nan=False).encode("utf-8")
