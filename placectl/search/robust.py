"""Robust search: every candidate of a generation evaluated in the same K worlds, its results aggregated.

A program learned in the nominal model fails when the real jig stands a few mm off (docs/design.md,
"Robustness of the learned programs"). A robust job declares its uncertainty (schemas/options.py
Tolerances) and a number K of training worlds; :class:`RobustEvaluator` wraps the job's evaluator:

- the worlds of iteration i are ``placectl.sim.worlds.training_worlds(u, K, seed, i)``: the same K for
  every candidate of the generation (common random numbers: candidates are compared on equal terms),
  other worlds in the next generation (the search cannot fit one draw);
- B candidates x K worlds are tiled candidate-major (candidate 0 in worlds 0..K-1, then candidate 1, ...)
  into ONE call of the inner evaluator ``inner(weights (N, ...), goals (N, ...), worlds (N, 6))``, so a
  pool or the sim workers spread all B K rollouts;
- each candidate's K results are aggregated into one (:func:`aggregate`): the risk measure's cost (the
  mean, or CVaR_A: the mean of the worst ceil(A K) worlds), placed when it placed in at least the
  required share of the worlds.

The iteration number is the wrapper's count of its calls from ``first_iteration`` (iteration 0 is the
fit's own rollout; a resumed run starts at its iteration + 1), as the learner's RemoteEvaluator numbers
its generations. A job with one world and no uncertainty is not wrapped at all (:meth:`RobustSpec.nominal`):
its results are bitwise those of a search without this module.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from placectl.errors import OptionError
from placectl.schemas.options import DEFAULTS, Tolerances, risk_alpha
from placectl.sim.sample_result import SampleResult
from placectl.sim.worlds import Uncertainty, training_worlds

Inner = Callable[..., list]  # (weights (N, ...), goals (N, ...), worlds (N, 6) | None) -> [SampleResult] * N


@dataclass(frozen=True)
class Risk:
    """How a candidate's costs in its K worlds become one: the mean (``alpha`` None) or CVaR_alpha, the
    mean of the worst ceil(alpha K) worlds (0 < alpha <= 1; CVaR_1 is the mean)."""

    alpha: float | None = None

    @classmethod
    def parse(cls, text: str) -> Risk:
        """'mean' or 'cvar:A' (schemas/options.py risk_alpha); OptionError otherwise."""
        try:
            return cls(risk_alpha(text))
        except ValueError as err:
            raise OptionError(f"risk {text!r}: {err}") from None

    def weights(self, costs: np.ndarray) -> np.ndarray:
        """(K,) weights of the K worlds' ``costs`` (K,), summing to 1: 1/K each for the mean; 1/n on the n
        costliest worlds for CVaR (ties broken by world order, so the choice is deterministic)."""
        costs = np.asarray(costs, dtype=float)
        k = costs.shape[0]
        if self.alpha is None:
            return np.full(k, 1.0 / k)
        n = min(k, max(1, math.ceil(self.alpha * k - 1e-9)))
        worst = np.argsort(-costs, kind="stable")[:n]
        w = np.zeros(k)
        w[worst] = 1.0 / n
        return w


@dataclass(frozen=True)
class RobustSpec:
    """A job's robust learning: its ``uncertainty``, ``worlds`` (K) per candidate, ``risk``, the share of
    the worlds a candidate must place in (``placed_share``), and the fresh worlds the result is replayed
    in (``validation_worlds``, 0 = none). The defaults are the user's (nominal)."""

    uncertainty: Uncertainty = field(default_factory=Uncertainty)
    worlds: int = DEFAULTS.worlds
    risk: Risk = field(default_factory=Risk)
    placed_share: float = DEFAULTS.placed_share
    validation_worlds: int = DEFAULTS.validation_worlds

    def __post_init__(self) -> None:
        if self.worlds < 1:
            raise OptionError(f"the number of training worlds must be at least 1, got {self.worlds}")
        if not 0.0 < self.placed_share <= 1.0:
            raise OptionError(f"the placed share must be more than 0 and at most 1, got {self.placed_share}")

    @property
    def nominal(self) -> bool:
        """One world and no uncertainty: the search runs unwrapped, exactly as without robust learning."""
        return self.worlds == 1 and self.uncertainty.nominal

    def required(self, k: int) -> int:
        """How many of ``k`` worlds a candidate must place in."""
        return min(k, max(1, math.ceil(self.placed_share * k - 1e-9)))


def uncertainty_of(t: Tolerances) -> Uncertainty:
    """The simulator's Uncertainty [m, rad] of the declared tolerances [mm, deg, relative]."""
    xy_mm, z_mm, yaw_deg = t.jig_tolerance
    return Uncertainty(xy_mm * 1e-3, z_mm * 1e-3, math.radians(yaw_deg), t.friction_tolerance, t.mass_tolerance)


@dataclass(frozen=True)
class WorldsResult(SampleResult):
    """A candidate's K results as one (:func:`aggregate`): ``placed_share`` of its ``n_worlds`` worlds."""

    placed_share: float = 1.0
    n_worlds: int = 1


def aggregate(results: Sequence[SampleResult], risk: Risk, required: int) -> WorldsResult:
    """One candidate's results in its K worlds as one: cost and segment costs weighted by ``risk`` (the
    segment costs with the same weights, so they still sum to the cost: the thesis's PGPE learns per
    segment), placed when at least ``required`` worlds placed, the peak force the largest, executed when
    every world ran, the smallest IK fraction; pose error and reason of the worst world (the costliest of
    those that did not place), the executed tool pose of the first world. Reason '' when placed."""
    k = len(results)
    costs = np.array([r.cost for r in results])
    w = risk.weights(costs)
    segment_costs = w @ np.stack([r.segment_costs for r in results])
    placed = np.array([r.placed for r in results])
    n_placed = int(placed.sum())
    failed = np.flatnonzero(~placed)
    worst = int(failed[np.argmax(costs[failed])]) if failed.size else int(np.argmax(costs))
    ok = n_placed >= required
    first = results[0]
    return WorldsResult(
        placed=ok,
        executed=all(r.executed for r in results),
        ik_fraction=min(r.ik_fraction for r in results),
        reason="" if ok else f"placed in {n_placed} of {k} worlds; worst: {results[worst].reason}",
        pose_error=results[worst].pose_error,
        peak_force_n=max(r.peak_force_n for r in results),
        cost=float(segment_costs.sum()),
        segment_costs=segment_costs,
        tool_pose=first.tool_pose,
        placed_share=n_placed / k,
        n_worlds=k,
    )


def tile(weights: np.ndarray, goals: np.ndarray, worlds: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """B candidates x K worlds, candidate-major: weights (B K, ...), goals (B K, ...), worlds (B K, 6), item
    b K + j being candidate b in world j."""
    b, k = weights.shape[0], worlds.shape[0]
    return np.repeat(weights, k, axis=0), np.repeat(goals, k, axis=0), np.tile(worlds, (b, 1))


def evaluate_in_worlds(inner: Inner, weights: np.ndarray, goals: np.ndarray, worlds: np.ndarray) -> list:
    """Every one of B candidates in every one of K ``worlds`` (K, 6), in one inner call: B K SampleResults,
    candidate-major."""
    tiled = tile(np.asarray(weights, dtype=float), np.asarray(goals, dtype=float), np.asarray(worlds, dtype=float))
    results = inner(*tiled)
    if len(results) != tiled[2].shape[0]:
        raise RuntimeError(f"the evaluator returned {len(results)} results for {tiled[2].shape[0]} rollouts")
    return results


class RobustEvaluator:
    """``evaluate(weights (B, ...), goals (B, ...)) -> [WorldsResult] * B``: each candidate in the same K
    training worlds of the call's iteration (``first_iteration``, +1, ...), aggregated."""

    def __init__(self, inner: Inner, spec: RobustSpec, seed: int, *, first_iteration: int = 0) -> None:
        self.inner, self.spec, self.seed = inner, spec, int(seed)
        self.iteration = int(first_iteration)

    def worlds(self, iteration: int) -> np.ndarray:
        """(K, 6) the training worlds of ``iteration``."""
        return training_worlds(self.spec.uncertainty, self.spec.worlds, self.seed, iteration)

    def __call__(self, weights: np.ndarray, goals: np.ndarray) -> list[WorldsResult]:
        k = self.spec.worlds
        results = evaluate_in_worlds(self.inner, weights, goals, self.worlds(self.iteration))
        self.iteration += 1
        required = self.spec.required(k)
        return [aggregate(results[i : i + k], self.spec.risk, required) for i in range(0, len(results), k)]

    def close(self) -> None:
        close = getattr(self.inner, "close", None)
        if close is not None:
            close()


def robust_evaluator(inner: Inner, spec: RobustSpec, seed: int, *, first_iteration: int = 0):
    """The search's evaluator: ``inner`` itself for a nominal spec (bitwise today's search), else wrapped."""
    return inner if spec.nominal else RobustEvaluator(inner, spec, seed, first_iteration=first_iteration)
