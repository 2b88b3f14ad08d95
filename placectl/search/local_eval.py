"""Evaluating samples locally: in this process, or in a pool of processes (one model per process).

Both return results in the order of the samples, and every rollout is deterministic, so a learning
run gives the same result whatever the number of processes. The pool's processes get the Problem as
msgpack (problem_state.py, the checkpoint's form) and send each SampleResult back as its plain field
values, which the SampleResult checks and freezes again here: no core object crosses as itself.
"""

from __future__ import annotations

import multiprocessing as mp
from dataclasses import astuple

import msgpack
import numpy as np

from placectl.search.problem import Problem
from placectl.search.problem_state import problem_from_doc, problem_to_doc
from placectl.search.state_fields import Fields
from placectl.sim.sample_result import SampleResult
from placectl.sim.samples import SampleEvaluator, evaluator_options


class LocalEvaluator:
    """Rollouts in this process."""

    def __init__(self, problem: Problem) -> None:
        self.problem = problem
        self.evaluator = SampleEvaluator(problem.scene, evaluator_options(problem))

    def __call__(self, weights: np.ndarray, goals: np.ndarray, worlds: np.ndarray | None = None) -> list:
        """weights (B, ...), goals (B, ...), worlds (B, 6) or None (nominal): B SampleResults in order."""
        p = self.problem
        return self.evaluator.evaluate(p.sequence, p.demo_pose, weights, goals, p.target_end_pose, worlds)

    def close(self) -> None:
        pass


_WORKER: LocalEvaluator | None = None


def _init(problem_bytes: bytes) -> None:
    global _WORKER
    _WORKER = LocalEvaluator(problem_from_doc(Fields(msgpack.unpackb(problem_bytes), "problem")))


def _one(args: tuple[np.ndarray, np.ndarray, np.ndarray | None]) -> tuple:
    """One sample's SampleResult as its field values (bool, float, str and arrays), in field order."""
    weights, goals, world = args
    return astuple(_WORKER(weights[None], goals[None], None if world is None else world[None])[0])


class PoolEvaluator:
    """Rollouts spread over ``processes`` spawned processes (fork after importing MuJoCo is unsafe)."""

    def __init__(self, problem: Problem, processes: int) -> None:
        problem_bytes = msgpack.packb(problem_to_doc(problem), use_bin_type=True)
        self.pool = mp.get_context("spawn").Pool(processes, initializer=_init, initargs=(problem_bytes,))

    def __call__(self, weights: np.ndarray, goals: np.ndarray, worlds: np.ndarray | None = None) -> list:
        items = [(weights[i], goals[i], None if worlds is None else worlds[i]) for i in range(weights.shape[0])]
        return [SampleResult(*values) for values in self.pool.map(_one, items, chunksize=1)]

    def close(self) -> None:
        self.pool.close()
        self.pool.join()


def make_evaluator(problem: Problem, workers: int = 1):
    return LocalEvaluator(problem) if workers <= 1 else PoolEvaluator(problem, workers)
