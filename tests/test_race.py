"""The robust search's choice of its best (race.py): paired in common worlds, promoted only when confirmed."""

from __future__ import annotations

import numpy as np

from placectl.search import race
from placectl.sim.sample_result import SampleResult


def r(cost: float, placed: bool = False) -> SampleResult:
    reason = "" if placed else "x"
    return SampleResult(placed, True, 1.0, reason, np.zeros(6), 0.0, cost, np.array([cost]), np.zeros((1, 6)))


THETA = np.arange(6.0).reshape(3, 2)  # three candidates
INCUMBENT = np.array([9.0, 9.0])


def test_the_batch_is_the_candidates_then_the_incumbent_then_the_contender():
    assert race.asked(THETA, INCUMBENT, None).shape == (4, 2)
    batch = race.asked(THETA, INCUMBENT, np.array([7.0, 7.0]))
    assert batch.shape == (5, 2) and (batch[3] == INCUMBENT).all() and (batch[4] == 7.0).all()


def test_a_candidate_that_beats_the_incumbent_once_is_only_a_contender():
    ours, s = race.settle(THETA, [r(5), r(2), r(8), r(3)], INCUMBENT, None)
    assert [x.cost for x in ours] == [5, 2, 8]
    assert (s.best_theta == INCUMBENT).all() and s.best_result.cost == 3  # the incumbent, re-scored
    assert (s.contender == THETA[1]).all() and not s.confirmed


def test_a_contender_that_wins_again_is_promoted_and_one_that_loses_is_dropped():
    contender = np.array([7.0, 7.0])
    _, won = race.settle(THETA, [r(50), r(60), r(70), r(4), r(1)], INCUMBENT, contender)
    assert (won.best_theta == contender).all() and won.best_result.cost == 1 and won.contender is None
    _, lost = race.settle(THETA, [r(50), r(60), r(70), r(4, True), r(6)], INCUMBENT, contender)
    assert (lost.best_theta == INCUMBENT).all() and lost.contender is None and lost.confirmed


def test_the_incumbent_placing_in_new_worlds_confirms_the_search():
    _, s = race.settle(THETA, [r(5), r(6), r(7), r(1, True)], INCUMBENT, None)
    assert s.confirmed and s.contender is None
