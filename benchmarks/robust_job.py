"""A robust job's generation for the dispatch benchmarks (bench_farm.py, bench_dispatch.py --worlds K).

Each of the popsize candidates is evaluated in the same K worlds (common random numbers), drawn by
``placectl.sim.worlds.training_worlds`` for the generation's index, and the rollouts are tiled
candidate-major: rollout c * K + k is candidate c in world k. The worlds reach an evaluator only if its
``__call__`` takes ``worlds`` (the rollout wire of issue 12 carries one world per sample); an evaluator
without it simulates the nominal cell, so the dispatch figures are the same either way.
"""

from __future__ import annotations

import inspect
import math

import numpy as np

from placectl.sim.worlds import Uncertainty, training_worlds

UNCERTAINTY = Uncertainty(jig_xy_m=0.002, jig_z_m=0.001, jig_yaw_rad=math.radians(1.0), friction=0.2, mass=0.2)


def robust_generation(
    weights: np.ndarray, goals: np.ndarray, worlds: int, seed: int, iteration: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(weights, goals, worlds (popsize * K, 6)) of popsize candidates (weights (popsize, ...), goals
    (popsize, ...)) in the K worlds of ``iteration``, candidate-major."""
    drawn = training_worlds(UNCERTAINTY, worlds, seed, iteration)
    n = weights.shape[0]
    return np.repeat(weights, worlds, axis=0), np.repeat(goals, worlds, axis=0), np.tile(drawn, (n, 1))


def evaluate(evaluator, weights: np.ndarray, goals: np.ndarray, worlds: np.ndarray | None) -> list:
    """``evaluator(weights, goals, worlds=worlds)`` when it takes worlds and there are some, else
    ``evaluator(weights, goals)``."""
    if worlds is not None and "worlds" in inspect.signature(evaluator.__call__).parameters:
        return evaluator(weights, goals, worlds=worlds)
    return evaluator(weights, goals)
