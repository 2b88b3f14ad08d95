"""The learning loop: ask the optimiser, evaluate the samples, tell it the costs, report, stop.

Stops at the rollout budget, the iteration budget, a target (the first successful placement, or a cost
at or below ``target_cost``), or when ``should_stop()`` says so. After every iteration a ``Progress``
goes to ``on_progress``. The evaluation is a callback, so the loop does not care whether rollouts run
in this process, in a pool, or on sim workers over Zenoh; the result depends only on the inputs and
the seed (the callback must return results in the order of the samples).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from placectl.learner.params import ParamLayout

Evaluate = Callable[[np.ndarray, np.ndarray], list]  # (weights, goals) -> [SampleResult]


@dataclass(frozen=True)
class LearnConfig:
    optimizer: str = "thesis"
    max_iterations: int = 150
    max_rollouts: int | None = None
    stop_on_placed: bool = True
    target_cost: float | None = None
    popsize: int = 10


@dataclass(frozen=True)
class Progress:
    iteration: int
    rollouts: int
    best_cost: float
    current_cost: float  # mean cost of this iteration's samples
    placed: bool  # any sample placed so far
    first_placed_rollout: int | None
    executed: int  # samples of this iteration that passed the pre-check
    sigma_norms: dict[str, float]


@dataclass(frozen=True)
class LearnResult:
    best_theta: np.ndarray
    best_cost: float
    placed: bool
    iterations: int
    rollouts: int
    first_placed_rollout: int | None
    stopped_because: str
    history: tuple[Progress, ...] = field(default_factory=tuple)


def learn(
    layout: ParamLayout, theta0: np.ndarray, optimizer, evaluate: Evaluate, config: LearnConfig, rng: np.random.Generator,
    *, on_progress: Callable[[Progress], None] | None = None, should_stop: Callable[[], bool] | None = None,
    initial_results: list | None = None,
) -> LearnResult:
    """Run policy search from theta0 (the encoder's fit). ``initial_results``: the fit's own rollout,
    if already done; otherwise it is evaluated first (iteration 0: did the demonstration place?)."""
    history: list[Progress] = []
    first = initial_results if initial_results is not None else evaluate(*layout.unflatten(theta0[None]))
    rollouts = 1
    best_theta, best_cost = theta0.copy(), float(first[0].cost)
    placed = bool(first[0].placed)
    first_placed = 1 if placed else None
    progress = Progress(0, rollouts, best_cost, best_cost, placed, first_placed, int(first[0].executed), optimizer.sigma_norms())
    history.append(progress)
    if on_progress:
        on_progress(progress)
    iteration, why = 0, ""
    while True:
        if placed and config.stop_on_placed:
            why = "placed"
        elif config.target_cost is not None and best_cost <= config.target_cost:
            why = "target cost reached"
        elif iteration >= config.max_iterations:
            why = "iteration budget"
        elif config.max_rollouts is not None and rollouts >= config.max_rollouts:
            why = "rollout budget"
        elif should_stop is not None and should_stop():
            why = "stopped on request"
        if why:
            break
        iteration += 1
        theta = optimizer.ask(rng)
        results = evaluate(*layout.unflatten(theta))
        costs = np.array([r.cost for r in results])
        segment_costs = np.stack([r.segment_costs for r in results])
        optimizer.tell(theta, costs, segment_costs)
        for i, r in enumerate(results):
            if r.placed and first_placed is None:
                first_placed = rollouts + i + 1
            if costs[i] < best_cost or (r.placed and not placed):
                best_cost, best_theta = float(costs[i]), theta[i].copy()
            placed = placed or r.placed
        rollouts += len(results)
        progress = Progress(
            iteration, rollouts, best_cost, float(costs.mean()), placed, first_placed,
            int(sum(r.executed for r in results)), optimizer.sigma_norms(),
        )
        history.append(progress)
        if on_progress:
            on_progress(progress)
    return LearnResult(best_theta, best_cost, placed, iteration, rollouts, first_placed, why, tuple(history))
