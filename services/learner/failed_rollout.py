"""The result of a sample the dispatcher gave up (its rollout killed or hung ``max_sample_tries`` sim workers).

It gets the result a worker gives a sample it cannot simulate (parameters that are not finite numbers,
placectl/sim/samples.py): not executed, not placed, costed along the demonstration's path (the thesis's
cost: 1000 on its final segment; more with shaping), so the search goes on and ranks it last or near
it. The reason says what happened, without worker ids, so that the result does not depend on which
workers tried it; the job's progress event of that iteration names them (:func:`failed_fields`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from placectl.learner.dispatch_events import FailedSample
from placectl.schemas.job_fields import MAX_EVENT_TEXT_CHARS
from placectl.sim.rollout_problem import RolloutProblem
from placectl.sim.sample_result import SampleResult
from placectl.sim.samples import SampleEvaluator


def failed_reason(tries: int) -> str:
    return f"given up: its rollout killed or hung {tries} sim workers (not simulated)"


def failed_result(problem: RolloutProblem, tries: int) -> SampleResult:
    """What a sample given up after ``tries`` gets in place of its rollout (builds the problem's scene once:
    ~0.03-0.1 s)."""
    evaluator = SampleEvaluator(problem.scene, problem.options())
    weights, goals = problem.expand(np.full((1, problem.n_learned), np.nan))
    (result,) = evaluator.evaluate(problem.sequence, problem.demo_pose, weights, goals, problem.target_end_pose, None)
    return replace(result, reason=failed_reason(tries))


def failed_fields(failed: list[FailedSample]) -> dict[str, int | str]:
    """The fields an iteration's progress event gets for its given-up samples (none if there are none):
    ``failed_samples`` (how many) and ``failed_samples_tries`` (each sample's tries, worker and what
    happened, at most MAX_EVENT_TEXT_CHARS characters)."""
    if not failed:
        return {}
    text = "; ".join(f"sample {f.sample}: " + ", ".join(f.tries) for f in failed)
    if len(text) > MAX_EVENT_TEXT_CHARS:
        text = text[: MAX_EVENT_TEXT_CHARS - 3] + "..."
    return {"failed_samples": len(failed), "failed_samples_tries": text}
