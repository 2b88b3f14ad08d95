"""How a robust search chooses its best: paired comparisons in common worlds, and a promotion only once
confirmed.

Each generation draws new worlds (robust.py), so costs from different generations are not comparable: a
candidate scored in a lucky draw would win and keep winning. And within one generation a K-world score
is noisy: measured (docs/experiments.md, robust learning), replacing the best whenever a candidate beat
it in one draw of 6 worlds swapped a program that places in 70 % of fresh worlds for one that places in
none. So:

1. the best so far (the *incumbent*) is evaluated again with every generation, in its worlds;
2. a candidate that beats it there becomes the *contender* (the cheapest such candidate of the
   generation), and is evaluated again with the next generation as well;
3. the contender replaces the incumbent only if it beats it again in those new worlds; otherwise it is
   dropped (and the new generation may name another).

A generation is therefore popsize + 1 (+ 1 while there is a contender) candidates. The search counts as
placed once the incumbent places in a generation's worlds after it was chosen (it is then placed in two
independent draws). Pure: fed results, returns decisions; :class:`~placectl.search.loop.LearnRun` drives it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Settled:
    """One generation's outcome: the best (its parameters and its result in this generation's worlds),
    the contender for the next one (None: none), and whether the best placed here."""

    best_theta: np.ndarray
    best_result: object
    contender: np.ndarray | None
    confirmed: bool


def asked(theta: np.ndarray, incumbent: np.ndarray, contender: np.ndarray | None) -> np.ndarray:
    """The generation's batch: the optimiser's candidates (B, d), then the incumbent, then the contender."""
    extra = [incumbent[None]] + ([] if contender is None else [contender[None]])
    return np.vstack([theta, *extra])


def settle(
    theta: np.ndarray, results: list, incumbent: np.ndarray, contender: np.ndarray | None
) -> tuple[list, Settled]:
    """Split the batch's ``results`` (as :func:`asked` laid it out) and decide: returns the optimiser's
    results (B,) and the :class:`Settled` outcome."""
    b = theta.shape[0]
    ours, mine = results[:b], results[b]
    best_theta, best = incumbent, mine
    if contender is not None and results[b + 1].cost < mine.cost:
        best_theta, best = contender, results[b + 1]  # beaten twice, in two draws: promoted
    costs = np.array([r.cost for r in ours])
    challenger = int(np.argmin(costs)) if b else -1
    next_contender = theta[challenger].copy() if b and costs[challenger] < best.cost else None
    confirmed = bool(mine.placed) and best_theta is incumbent
    return ours, Settled(best_theta.copy(), best, next_contender, confirmed)
