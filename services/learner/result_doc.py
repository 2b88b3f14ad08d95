"""What the learner stores of a job besides checkpoints and its result: progress events, error lines.

The result document is schemas/result.py's JobResult, built by schemas/convert_result.job_result (the
same function ``placectl learn --out`` uses). Its summary's ``placed`` and ``reason`` are the best
sample's, as the search simulated it (no rollout after the search: ``rollouts`` is every rollout made).
"""

from __future__ import annotations

import math

import numpy as np

from placectl.errors import PlaceError
from placectl.schemas.jobs import MAX_EVENT_TEXT_CHARS
from placectl.search.job import progress_dict
from placectl.search.loop import Progress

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
