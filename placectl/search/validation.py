"""Honest validation: the learned program replayed in fresh worlds, and how far its robustness reaches.

The search chose its best candidate by its cost in the training worlds, so its training placed share is
optimistic. After the search the best parameters are replayed in M fresh worlds,
``validation_worlds(u, M, seed, 0)`` (a stream disjoint from training's), and in M worlds at each scale
of :data:`ENVELOPE_SCALES` times the declared uncertainty (``u.scaled(s)``, scale index 1..4; the scale
1 row is the M validation worlds themselves): the envelope says whether the program still places when
the cell is off by more than was declared. All 4 M rollouts go to the evaluator in one call. They are
not part of the search (its rollout budget does not count them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from placectl.search.robust import Inner, RobustSpec, evaluate_in_worlds
from placectl.sim.worlds import validation_worlds

ENVELOPE_SCALES = (0.5, 1.0, 1.5, 2.0)  # scale index = position + 1 (index 0: the validation worlds)
VALIDATION_SCALE_INDEX = 0


@dataclass(frozen=True)
class Robustness:
    """train_placed_share: the learned candidate's placed share in its training worlds (None if not known:
    a run resumed from a checkpoint that did not keep it); validation_placed_share over
    ``validation_worlds`` fresh worlds (None when there were none); envelope: (scale, placed share) per
    scale of the declared uncertainty; peak_force_n_p95 [N]: the 95th percentile of the peak contact force
    over the validation worlds."""

    train_placed_share: float | None
    validation_placed_share: float | None
    validation_worlds: int
    envelope: tuple[tuple[float, float], ...]
    peak_force_n_p95: float | None
    rollouts: int  # rollouts the validation simulated


def validation_sets(spec: RobustSpec, seed: int) -> list[tuple[float, np.ndarray]]:
    """(scale, worlds (M, 6)) per envelope scale; scale 1 holds the validation worlds."""
    m = spec.validation_worlds
    sets = []
    for index, scale in enumerate(ENVELOPE_SCALES, start=1):
        if scale == 1.0:
            sets.append((scale, validation_worlds(spec.uncertainty, m, seed, VALIDATION_SCALE_INDEX)))
        else:
            sets.append((scale, validation_worlds(spec.uncertainty.scaled(scale), m, seed, index)))
    return sets


def validate(
    inner: Inner,
    weights: np.ndarray,
    goals: np.ndarray,
    spec: RobustSpec,
    seed: int,
    train_placed_share: float | None,
) -> Robustness:
    """Replay one candidate, weights (1, ...) and goals (1, ...), in the validation worlds and the
    envelope's (4 M rollouts in one ``inner`` call); M = 0: no replay."""
    m = spec.validation_worlds
    if m == 0:
        return Robustness(train_placed_share, None, 0, (), None, 0)
    sets = validation_sets(spec, seed)
    results = evaluate_in_worlds(inner, weights, goals, np.concatenate([w for _, w in sets]))
    envelope, validation = [], []
    for i, (scale, _) in enumerate(sets):
        chunk = results[i * m : (i + 1) * m]
        envelope.append((scale, sum(r.placed for r in chunk) / m))
        if scale == 1.0:
            validation = chunk
    peaks = np.array([r.peak_force_n for r in validation])
    return Robustness(
        train_placed_share=train_placed_share,
        validation_placed_share=sum(r.placed for r in validation) / m,
        validation_worlds=m,
        envelope=tuple(envelope),
        peak_force_n_p95=float(np.percentile(peaks, 95)),
        rollouts=len(results),
    )
