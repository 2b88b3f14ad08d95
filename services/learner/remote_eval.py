"""The learning loop's ``evaluate(weights, goals)`` on sim workers over Zenoh (through a Dispatcher).

:func:`problem_models` turns a prepared :class:`~placectl.search.problem.Problem` into the parts of a
RolloutRequest that every request of the job shares (the sequence after the switches, the cost's
reference trajectory, the scene, the pre-check's target); :class:`RemoteEvaluator` adds each call's
samples and returns ``SampleResult`` objects, as the local evaluators do, in sample order.

The cost options a worker needs (``Problem.shaping``, ``jerk_weight``) travel in every RolloutRequest,
so workers cost samples exactly as the local evaluators do. :func:`problem_models` refuses only what a
request cannot carry (UnsupportedByWorkersError): a scene that differs from the default in more than
the jig's pose.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from placectl.errors import OptionError
from placectl.learner.dispatch import Dispatcher
from placectl.schemas.convert_dmp import pose_trajectory_to_model, sequence_to_model
from placectl.schemas.convert_sim import result_from_model, scene_config_from_model, scene_to_model
from placectl.schemas.dmp import DmpSequenceModel, TrajectoryModel
from placectl.schemas.rollout import RolloutRequest
from placectl.schemas.scene import SceneModel
from placectl.search.problem import Problem
from placectl.sim.sample_result import SampleResult

COST_FIELDS = ("shaping", "jerk_weight")  # Problem attributes the worker's cost depends on


class UnsupportedByWorkersError(OptionError):
    """The problem needs something the rollout request cannot tell a sim worker."""


@dataclass(frozen=True)
class ProblemModels:
    """What every RolloutRequest of one job shares."""

    sequence: DmpSequenceModel
    demo: TrajectoryModel
    scene: SceneModel
    target_end_pose: np.ndarray
    extra: dict = field(default_factory=dict)  # cost fields, when RolloutRequest has them

    def request(
        self, job_id: str, iteration: int, first_sample: int, weights: np.ndarray, goals: np.ndarray
    ) -> RolloutRequest:
        return RolloutRequest(
            job_id=job_id,
            iteration=iteration,
            first_sample=first_sample,
            sequence=self.sequence,
            demo=self.demo,
            scene=self.scene,
            weights=np.ascontiguousarray(weights, dtype=np.float64),
            goals=np.ascontiguousarray(goals, dtype=np.float64),
            target_end_pose=self.target_end_pose,
            **self.extra,
        )


def problem_models(problem: Problem) -> ProblemModels:
    """The shared request parts of a prepared problem; UnsupportedByWorkersError if workers cannot cost it alike."""
    extra = {}
    for name in COST_FIELDS:
        value = float(getattr(problem, name))
        if name in RolloutRequest.model_fields:
            extra[name] = value
        elif value != 0.0:
            raise UnsupportedByWorkersError(
                f"the job's {name} is {value:g}, but a rollout request cannot carry it (RolloutRequest has no "
                f"{name!r} field) and sim workers cost with {name} 0; run it with {name} 0, or locally"
            )
    scene = scene_to_model(problem.scene)
    if scene_config_from_model(scene) != problem.scene:
        raise UnsupportedByWorkersError(
            "the job's scene differs from the default one in more than the jig's pose: "
            "a rollout request carries only the jig's pose"
        )
    seq = sequence_to_model(problem.sequence)
    demo = pose_trajectory_to_model(problem.demo_pose, seq.dt_s)
    return ProblemModels(seq, demo, scene, np.asarray(problem.target_end_pose, dtype=np.float64), extra)


class RemoteEvaluator:
    """``evaluate(weights (B, n_seg, n_dof, n_basis), goals (B, n_seg, n_dof)) -> [SampleResult]`` on sim workers.

    Each call is one generation on the wire, numbered ``first_iteration``, +1, ... (a run resumed after
    iteration k starts at k + 1, so the numbers match the learner's iterations).
    """

    def __init__(
        self,
        dispatcher: Dispatcher,
        models: ProblemModels,
        job_id: str,
        *,
        first_iteration: int = 0,
        should_abort: Callable[[], bool] | None = None,
    ) -> None:
        self.dispatcher, self.models, self.job_id = dispatcher, models, job_id
        self.iteration = first_iteration
        self.should_abort = should_abort
        self.rollouts = 0

    def __call__(self, weights: np.ndarray, goals: np.ndarray) -> list[SampleResult]:
        weights, goals = np.asarray(weights, dtype=np.float64), np.asarray(goals, dtype=np.float64)
        iteration = self.iteration

        def factory(first: int, n: int) -> RolloutRequest:
            return self.models.request(
                self.job_id, iteration, first, weights[first : first + n], goals[first : first + n]
            )

        models = self.dispatcher.evaluate(
            self.job_id, iteration, factory, weights.shape[0], should_abort=self.should_abort
        )
        self.iteration += 1
        self.rollouts += len(models)
        return [result_from_model(m) for m in models]

    def close(self) -> None:
        """The dispatcher belongs to the caller: nothing to do (same interface as local_eval's evaluators)."""
