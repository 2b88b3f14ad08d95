"""What every rollout of one job shares, and which of the DMP parameters its samples change.

A job's rollouts differ only in their parameters and their world; everything else (the DMP sequence,
the demonstration the cost compares with, the pre-check's target, the scene, the cost options) is one
:class:`RolloutProblem`, sent to a sim worker once (schemas/problem.py) and kept there by digest
(problem_cache.py). Its sequence holds the base parameters; ``learned_weights`` (n_seg, n_dof, n_basis)
and ``learned_goals`` (n_seg, n_dof) say which entries the samples change (an optimiser that learns only
the goals, or only the last segment, leaves the rest at the fit). A sample then travels as its learned
entries only, ``params`` (n_learned,): the learned weights in C order (segment, DoF, basis), then the
learned goals in C order (segment, DoF). :meth:`RolloutProblem.expand` puts them back into full
weights and goals, bit for bit the sampled ones (:meth:`RolloutProblem.learned_params` takes a sample
only when its other entries are the base's, bit for bit).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from placectl.dmp.dmp import DmpSequence
from placectl.errors import ShapeError
from placectl.frozen import frozen_array, shape_text
from placectl.sim.cost import CostWeights
from placectl.sim.samples import EvaluatorOptions, evaluator_options
from placectl.sim.scene import SceneConfig


def _mask(value: object, where: str, shape: tuple[int, ...]) -> np.ndarray:
    arr = np.asarray(value)
    if arr.dtype != np.bool_ or arr.shape != shape:
        raise ShapeError(
            f"{where} must be a bool array of shape {shape_text(shape)}, got {arr.dtype.name} {shape_text(arr.shape)}"
        )
    out = np.array(arr, dtype=bool)
    out.setflags(write=False)
    return out


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Bitwise equal float64 arrays (unlike ==: -0.0 is not 0.0, and a NaN equals only the same NaN)."""
    return a.shape == b.shape and bool(
        np.array_equal(
            np.ascontiguousarray(a, np.float64).view(np.uint64), np.ascontiguousarray(b, np.float64).view(np.uint64)
        )
    )


@dataclass(frozen=True, eq=False)
class RolloutProblem:
    """sequence: the DMPs and the base parameters; demo_pose (T, 6): the cost's reference on the plan grid;
    target_end_pose (6,): the pre-check's target [m, rad]; scene: where the jig stands; the cost options
    (shaping, jerk_weight, force_limit_n [N], force_weight: cost.CostWeights); learned_weights
    (n_seg, n_dof, n_basis) and learned_goals (n_seg, n_dof): the entries the samples change (default:
    all)."""

    sequence: DmpSequence
    demo_pose: np.ndarray
    target_end_pose: np.ndarray
    scene: SceneConfig = field(default_factory=SceneConfig)
    shaping: float = 0.0
    jerk_weight: float = 0.0
    force_limit_n: float = CostWeights.force_limit_n
    force_weight: float = CostWeights.force_weight
    learned_weights: np.ndarray | None = None
    learned_goals: np.ndarray | None = None

    def __post_init__(self) -> None:
        seq = self.sequence
        n_seg, n_dof, n_basis = len(seq.segments), seq.n_dof, seq.segments[0].n_basis
        rows = sum(seq.steps) + 1
        object.__setattr__(self, "demo_pose", frozen_array(self.demo_pose, "RolloutProblem.demo_pose", (rows, n_dof)))
        object.__setattr__(
            self, "target_end_pose", frozen_array(self.target_end_pose, "RolloutProblem.target_end_pose", (n_dof,))
        )
        for name, shape in (("learned_weights", (n_seg, n_dof, n_basis)), ("learned_goals", (n_seg, n_dof))):
            value = getattr(self, name)
            object.__setattr__(
                self, name, _mask(np.ones(shape, bool) if value is None else value, f"RolloutProblem.{name}", shape)
            )
        for name in ("shaping", "jerk_weight", "force_limit_n", "force_weight"):
            object.__setattr__(self, name, float(getattr(self, name)))

    @property
    def n_learned(self) -> int:
        return int(self.learned_weights.sum() + self.learned_goals.sum())

    @property
    def learns_everything(self) -> bool:
        return bool(self.learned_weights.all() and self.learned_goals.all())

    def options(self) -> EvaluatorOptions:
        """The evaluator options every rollout of this problem is costed with."""
        return evaluator_options(self)

    def expand(self, params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """params (B, n_learned) -> weights (B, n_seg, n_dof, n_basis), goals (B, n_seg, n_dof): the base's
        entries where nothing is learned."""
        params = np.asarray(params)
        if params.ndim != 2 or params.shape[1] != self.n_learned or params.dtype != np.float64:
            raise ShapeError(
                f"params must be float64 of shape (B, {self.n_learned}) (the learned entries of this problem), "
                f"got {params.dtype.name} {shape_text(params.shape)}"
            )
        n = params.shape[0]
        weights = np.repeat(self.sequence.weights()[None], n, axis=0)
        goals = np.repeat(self.sequence.goals()[None], n, axis=0)
        n_w = int(self.learned_weights.sum())
        weights[:, self.learned_weights] = params[:, :n_w]
        goals[:, self.learned_goals] = params[:, n_w:]
        return weights, goals

    def learned_params(self, weights: np.ndarray, goals: np.ndarray) -> np.ndarray | None:
        """(B, n_learned) the learned entries of samples weights (B, n_seg, n_dof, n_basis), goals (B, n_seg,
        n_dof); None when a sample differs from the base in an entry this problem does not learn."""
        weights, goals = np.asarray(weights, dtype=np.float64), np.asarray(goals, dtype=np.float64)
        base_w, base_g = self.sequence.weights(), self.sequence.goals()
        if weights.shape[1:] != base_w.shape or goals.shape[1:] != base_g.shape or weights.shape[0] != goals.shape[0]:
            raise ShapeError(
                f"samples must be weights {shape_text(('B', *base_w.shape))} and goals "
                f"{shape_text(('B', *base_g.shape))}, got {shape_text(weights.shape)} and {shape_text(goals.shape)}"
            )
        n = weights.shape[0]
        parts = []
        for samples, base, learned in ((weights, base_w, self.learned_weights), (goals, base_g, self.learned_goals)):
            flat, mask = samples.reshape(n, -1), learned.ravel()  # one axis of entries: cheaper to index
            if mask.all():
                parts.append(flat)
                continue
            fixed = ~mask
            if not _same_bits(flat[:, fixed], np.broadcast_to(base.ravel()[fixed], (n, int(fixed.sum())))):
                return None
            parts.append(flat[:, np.flatnonzero(mask)])
        return np.ascontiguousarray(np.concatenate(parts, axis=1))
