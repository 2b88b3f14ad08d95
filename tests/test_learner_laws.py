"""Laws of the policy search (thesis chapter 4, 5.2) on problems whose answer is known."""

from __future__ import annotations

import numpy as np
import pytest

from placectl.search.loop import LearnConfig, learn
from placectl.search.optimizers import ThesisPgpe, active_mask, centred_ranks, make_optimizer
from placectl.search.params import ParamLayout
from placectl.search.pgpe_thesis import PgpeConfig, draw_perturbations, init_state, symmetric_update

LAYOUT = ParamLayout(n_segments=2, n_dof=2, n_basis=3)
TARGET = np.random.default_rng(42).normal(0.0, 0.05, LAYOUT.size)


def bowl(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A quadratic bowl around TARGET; per-segment costs split by the layout's blocks."""
    err2 = (theta - TARGET) ** 2
    seg = np.stack(
        [err2[:, k * LAYOUT.block : (k + 1) * LAYOUT.block].sum(axis=1) for k in range(LAYOUT.n_segments)], axis=1
    )
    return seg.sum(axis=1), seg


def descend(name: str, seed: int, rollouts: int = 1500) -> tuple[float, float]:
    opt = make_optimizer(name, LAYOUT, np.zeros(LAYOUT.size), seed=seed)
    rng = np.random.default_rng(seed)
    start = bowl(opt.mean[None])[0][0]
    used = 0
    while used < rollouts:
        theta = opt.ask(rng)
        cost, seg = bowl(theta)
        opt.tell(theta, cost, seg)
        used += len(theta)
    return start, bowl(opt.mean[None])[0][0]


@pytest.mark.parametrize("name", ["thesis", "thesis-basic", "cma", "pgpe"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_every_optimiser_descends_a_quadratic_bowl(name, seed):
    start, end = descend(name, seed)
    assert end < 0.5 * start, f"{name} seed {seed}: {start:.4f} -> {end:.4f}"


def test_symmetric_pgpe_beats_basic_pgpe_on_the_bowl():
    sym = np.median([descend("thesis", s)[1] for s in range(5)])
    basic = np.median([descend("thesis-basic", s)[1] for s in range(5)])
    assert sym < basic  # thesis 4.3: "more robust and needs less samples"


def binary_final_cost(theta: np.ndarray, center: np.ndarray) -> np.ndarray:
    """Small costs everywhere plus a big binary final cost outside a small region (thesis 4.4)."""
    d = np.linalg.norm(theta - center, axis=1)
    return 0.01 * d**2 + 1000.0 * (d > 0.01)


@pytest.mark.parametrize("seed", range(5))
def test_sigma_stays_finite_on_a_binary_final_cost_with_the_thesis_reset(seed):
    rng = np.random.default_rng(seed)
    center = rng.normal(0.0, 0.02, 8)
    state = init_state(np.zeros(8), 0.02)
    for _ in range(300):
        eps = draw_perturbations(state.sigma, 1, rng)
        r_plus = -binary_final_cost(state.mu[None] + eps, center)
        r_minus = -binary_final_cost(state.mu[None] - eps, center)
        state = symmetric_update(state, eps, r_plus, r_minus, PgpeConfig(sigma_guard="thesis_reset"))
    assert np.all(np.isfinite(state.mu)) and np.all(np.isfinite(state.sigma))
    assert state.sigma.max() < 1.0  # no explosion of the exploration (the failure of 4.4)


def test_without_a_guard_the_sigma_update_of_eq_4_12_explodes_on_the_thesis_example():
    # Thesis 4.4's numbers: small costs, then r+ = -100, r- = -0.01 with b = -0.2, m = -0.05.
    state = init_state(np.zeros(1), 0.02)
    state = state.__class__(state.mu, state.sigma, state.sigma_init, best=-0.05, baseline=-0.2)
    eps = np.array([[0.03]])
    grow = symmetric_update(state, eps, np.array([-100.0]), np.array([-0.01]), PgpeConfig(sigma_guard="none"))
    reset = symmetric_update(state, eps, np.array([-100.0]), np.array([-0.01]), PgpeConfig(sigma_guard="thesis_reset"))
    sigma_delta = (0.5 * (-100.0 - 0.01) - (-0.2)) / (-0.05 - (-0.2))  # the thesis's sigma_delta
    assert abs(sigma_delta) > 20  # -332 with the thesis's rounding of m - b
    assert abs(grow.sigma[0] - 0.02) > 10 * abs(reset.sigma[0] - 0.02)
    assert reset.sigma[0] == pytest.approx(0.02)  # reset: sigma unchanged this iteration


def test_perturbations_are_redrawn_inside_three_sigma():
    sigma = np.array([0.02, 0.01, 1.0])
    eps = draw_perturbations(sigma, 20000, np.random.default_rng(0))
    assert np.all(np.abs(eps) <= 3.0 * sigma)
    np.testing.assert_allclose(eps.std(axis=0) / sigma, 0.986, atol=0.02)  # std of N(0,1) truncated at 3


@pytest.mark.parametrize("name", ["thesis", "cma", "pgpe"])
def test_the_same_seed_gives_the_same_history(name):
    def history(seed):
        opt = make_optimizer(name, LAYOUT, np.zeros(LAYOUT.size), seed=seed)
        rng = np.random.default_rng(seed)
        out = []
        for _ in range(30):
            theta = opt.ask(rng)
            cost, seg = bowl(theta)
            opt.tell(theta, cost, seg)
            out.append(opt.mean.copy())
        return np.array(out)

    np.testing.assert_array_equal(history(7), history(7))
    assert not np.array_equal(history(7), history(8))


def test_credit_assignment_sends_later_costs_to_earlier_goals_only():
    # Fig. 5-5: with a cost only in segment 1, segment 0's goal learns and its weights do not.
    layout = ParamLayout(n_segments=2, n_dof=1, n_basis=2)
    opt = ThesisPgpe(layout, np.zeros(layout.size))
    rng = np.random.default_rng(0)
    theta = opt.ask(rng)
    seg_costs = np.array([[0.0, 5.0], [0.0, 1.0]])  # pair: theta+ costs more in segment 1
    before = [st.mu.copy() for st in opt.states]
    opt.tell(theta, seg_costs.sum(axis=1), seg_costs)
    moved = [not np.allclose(st.mu, b) for st, b in zip(opt.states, before)]
    kinds = [(k, kind) for _, k, kind in opt.blocks]
    assert dict(zip(kinds, moved)) == {
        (0, "weights"): False,
        (0, "goals"): True,
        (1, "weights"): True,
        (1, "goals"): True,
    }


def test_centred_ranks_and_subspaces():
    u = centred_ranks(np.array([3.0, 1.0, 2.0, 2.0]))
    np.testing.assert_allclose(u, [-0.5, 0.5, 0.0, 0.0])
    goals = active_mask(LAYOUT, "goals")
    assert goals.sum() == LAYOUT.n_segments * LAYOUT.n_dof and goals[LAYOUT.goals_slice(1)].all()
    last = active_mask(LAYOUT, "last")
    assert last[LAYOUT.weights_slice(1)].all() and not last[LAYOUT.weights_slice(0)].any()


class _Result:
    def __init__(self, cost, placed):
        self.cost, self.placed, self.executed = cost, placed, True
        self.segment_costs = np.array([cost / 2, cost / 2])


def test_the_loop_stops_at_the_first_placement_and_at_the_budget():
    def evaluate(weights, goals):
        flat = np.stack([LAYOUT.flatten(w, g) for w, g in zip(weights, goals)])
        cost, _ = bowl(flat)
        return [_Result(float(c), bool(c < 0.004)) for c in cost]

    theta0 = np.zeros(LAYOUT.size)
    res = learn(
        LAYOUT,
        theta0,
        make_optimizer("cma", LAYOUT, theta0),
        evaluate,
        LearnConfig(optimizer="cma", max_rollouts=3000),
        np.random.default_rng(0),
    )
    assert res.placed and res.stopped_because == "placed" and res.first_placed_rollout <= res.rollouts
    assert res.history[-1].placed and not res.history[0].placed
    res = learn(
        LAYOUT,
        theta0,
        make_optimizer("thesis", LAYOUT, theta0),
        evaluate,
        LearnConfig(max_rollouts=21, stop_on_placed=False),
        np.random.default_rng(0),
    )
    assert res.stopped_because == "rollout budget" and res.rollouts == 21
    assert [p.rollouts for p in res.history] == list(range(1, 22, 2))


def test_a_scenes_goal_step_sets_the_searchs_first_goal_sigma_and_nothing_else() -> None:
    """search.goal_step (1 mm, 0.5 deg) replaces appendix E's g_sigma for the goals' positions and angles; the
    weights keep t_sigma."""
    from placectl.search.params import SIGMA_WEIGHTS, ParamLayout, initial_sigma

    layout = ParamLayout(n_segments=2, n_dof=6, n_basis=3)
    step = (0.001, np.radians(0.5))
    sigma = initial_sigma(layout, goal_step=step)
    for k in range(2):
        np.testing.assert_array_equal(sigma[layout.goals_slice(k)], [0.001] * 3 + [np.radians(0.5)] * 3)
        np.testing.assert_array_equal(sigma[layout.weights_slice(k)], SIGMA_WEIGHTS)
    assert np.array_equal(initial_sigma(layout, goal_step=None), layout.sigma(SIGMA_WEIGHTS, 0.01))
