"""The search keeps its best sample's result, so nothing is simulated after it (issue 11, point 4).

The kept result is the rollout of ``best_theta`` the search itself made: simulating ``best_theta``
again gives the same result bit for bit (rollouts are deterministic), so the re-simulation was a
rollout the budget did not count. Checkpoints keep the outcome (placed, reason), not the SampleResult.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from importlib.resources import files

import msgpack
import numpy as np
import pytest
from test_resumable_loop import LAYOUT, bowl_evaluate, new_run

from placectl.search.loop import LearnRun

DEMO = files("placectl").joinpath("examples/demo_partial.csv").read_bytes()


@dataclass(frozen=True)
class Counted:
    """bowl_evaluate, counting its rollouts."""

    calls: list

    def __call__(self, weights: np.ndarray, goals: np.ndarray) -> list:
        self.calls.append(weights.shape[0])
        return bowl_evaluate(weights, goals)


@pytest.mark.parametrize("name", ["thesis", "cma"])
def test_the_best_result_is_the_rollout_of_best_theta_and_rollouts_counts_every_one(name: str) -> None:
    evaluate = Counted([])
    result = new_run(name).run(evaluate)
    again = bowl_evaluate(*LAYOUT.unflatten(result.best_theta[None]))[0]
    kept = result.best_result
    assert kept.cost == again.cost == result.best_cost and np.array_equal(kept.segment_costs, again.segment_costs)
    assert (result.best_placed, result.best_reason) == (again.placed, "")
    assert result.rollouts == sum(evaluate.calls)  # every rollout the search made, and no other


def test_a_checkpoint_keeps_the_best_outcome_but_not_its_sample_result() -> None:
    run = new_run("thesis")
    run.start(bowl_evaluate)
    run.step(bowl_evaluate)
    restored = LearnRun.from_bytes(run.to_bytes(b"key"), b"key")
    assert restored.best_result is None and run.best_result is not None  # the caller's run keeps it
    assert (restored.best_placed, restored.best_reason) == (run.best_placed, run.best_reason)
    assert np.array_equal(restored.best_theta, run.best_theta)


def test_a_run_checkpointed_before_its_first_rollout_says_it_does_not_know_the_best_outcome() -> None:
    old = LearnRun.from_bytes(new_run("thesis").to_bytes())
    assert not old.started and old.result().best_placed is None and old.result().best_reason == ""


def test_run_job_reports_the_search_s_own_rollout_of_the_learned_parameters() -> None:
    from placectl.schemas.convert_sim import result_to_model
    from placectl.search.job import THESIS_SPEC, run_job
    from placectl.search.local_eval import LocalEvaluator
    from placectl.search.loop import LearnConfig
    from placectl.search.params import ParamLayout

    spec = replace(THESIS_SPEC, config=LearnConfig(optimizer="thesis", max_iterations=2, stop_on_placed=False))
    outcome = run_job(DEMO, spec)
    layout = ParamLayout.of(outcome.problem.sequence)
    again = LocalEvaluator(outcome.problem)(*layout.unflatten(outcome.result.best_theta[None]))[0]
    kept = msgpack.packb(result_to_model(outcome.learned_rollout).model_dump())
    assert kept == msgpack.packb(result_to_model(again).model_dump())  # bit for bit
    assert outcome.result.rollouts == 1 + 2 * 2  # iteration 0, then 2 iterations of 2 samples: nothing more
