"""Evaluating samples locally: in this process, or in a pool of processes (one model per process).

Both return results in the order of the samples, and every rollout is deterministic, so a learning
run gives the same result whatever the number of processes.
"""

from __future__ import annotations

import multiprocessing as mp

import numpy as np

from placectl.search.problem import Problem
from placectl.sim.cost import CostWeights
from placectl.sim.samples import EvaluatorOptions, SampleEvaluator


class LocalEvaluator:
    """Rollouts in this process."""

    def __init__(self, problem: Problem) -> None:
        self.problem = problem
        options = EvaluatorOptions(shaping=problem.shaping, cost=CostWeights(jerk_weight=problem.jerk_weight))
        self.evaluator = SampleEvaluator(problem.scene, options)

    def __call__(self, weights: np.ndarray, goals: np.ndarray) -> list:
        p = self.problem
        return self.evaluator.evaluate(p.sequence, p.demo_pose, weights, goals, p.target_end_pose)

    def close(self) -> None:
        pass


_WORKER: LocalEvaluator | None = None


def _init(problem: Problem) -> None:
    global _WORKER
    _WORKER = LocalEvaluator(problem)


def _one(args: tuple[np.ndarray, np.ndarray]) -> object:
    weights, goals = args
    return _WORKER(weights[None], goals[None])[0]


class PoolEvaluator:
    """Rollouts spread over ``processes`` spawned processes (fork after importing MuJoCo is unsafe)."""

    def __init__(self, problem: Problem, processes: int) -> None:
        self.pool = mp.get_context("spawn").Pool(processes, initializer=_init, initargs=(problem,))

    def __call__(self, weights: np.ndarray, goals: np.ndarray) -> list:
        return self.pool.map(_one, [(weights[i], goals[i]) for i in range(weights.shape[0])], chunksize=1)

    def close(self) -> None:
        self.pool.close()
        self.pool.join()


def make_evaluator(problem: Problem, workers: int = 1):
    return LocalEvaluator(problem) if workers <= 1 else PoolEvaluator(problem, workers)
