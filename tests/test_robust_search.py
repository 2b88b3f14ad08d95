"""Robust search laws, without physics: aggregation on known numbers, common random numbers (every candidate
of a generation in the same K worlds, other worlds in the next), rollouts counting every world, the budget,
resuming, and a nominal job left unwrapped. The inner evaluator is a stand-in whose cost depends on the world."""

from __future__ import annotations

import math

import numpy as np
import pytest

from placectl.errors import OptionError
from placectl.schemas.options import DEFAULTS, JobOptions
from placectl.search.job import spec_from_options
from placectl.search.loop import LearnConfig, LearnRun
from placectl.search.optimizers import make_optimizer
from placectl.search.params import ParamLayout
from placectl.search.robust import SHARE_COST, Risk, RobustEvaluator, RobustSpec, aggregate, robust_evaluator, tile
from placectl.search.validation import ENVELOPE_SCALES, validate
from placectl.sim import worlds as sim_worlds
from placectl.sim.sample_result import SampleResult

LAYOUT = ParamLayout(n_segments=2, n_dof=2, n_basis=3)
TARGET = np.random.default_rng(42).normal(0.0, 0.05, LAYOUT.size)
U = sim_worlds.Uncertainty(jig_xy_m=0.003, jig_z_m=0.001, jig_yaw_rad=0.01, friction=0.2, mass=0.1)


def result(cost: float, placed: bool, *, seg: tuple[float, ...] | None = None, reason: str = "", force: float = 0.0):
    seg_costs = np.array(seg if seg is not None else (cost / 2, cost / 2))
    return SampleResult(
        placed=placed,
        executed=True,
        ik_fraction=1.0,
        reason="" if placed else reason or f"cost {cost:g}",
        pose_error=np.full(6, cost),
        peak_force_n=force,
        cost=float(seg_costs.sum()),
        segment_costs=seg_costs,
        tool_pose=np.full((3, 6), cost),
    )


class BowlInWorlds:
    """cost = |theta - TARGET - 0.1 dx|^2 per segment block, placed when under 2e-3; records every call."""

    def __init__(self) -> None:
        self.calls: list[tuple[np.ndarray, np.ndarray]] = []

    def __call__(self, weights, goals, worlds=None):
        n = weights.shape[0]
        worlds = np.tile(sim_worlds.NOMINAL_WORLD, (n, 1)) if worlds is None else np.asarray(worlds)
        theta = np.stack([LAYOUT.flatten(weights[i], goals[i]) for i in range(n)])
        self.calls.append((theta, worlds.copy()))
        err2 = (theta - TARGET - 0.1 * worlds[:, :1]) ** 2
        b = LAYOUT.block
        seg = np.stack([err2[:, k * b : (k + 1) * b].sum(axis=1) for k in range(LAYOUT.n_segments)], axis=1)
        return [
            result(float(s.sum()), bool(s.sum() < 2e-3), seg=tuple(s), force=100 * worlds[i, 4])
            for i, s in enumerate(seg)
        ]


def test_aggregation_on_known_numbers() -> None:
    rs = [result(1.0, True), result(2.0, True), result(3.0, False, reason="latch"), result(10.0, False, reason="hit")]
    mean = aggregate(rs, Risk(), required=4)
    share = SHARE_COST * 0.5  # half the worlds not placed in, on the last segment
    assert mean.cost == 4.0 + share and mean.segment_costs.sum() == mean.cost
    assert list(mean.segment_costs) == [2.0, 2.0 + share]
    assert not mean.placed and mean.placed_share == 0.5 and mean.n_worlds == 4
    assert mean.reason == "placed in 2 of 4 worlds; worst: hit" and mean.pose_error[0] == 10.0
    assert mean.tool_pose[0, 0] == 1.0  # the first world's executed pose
    cvar = aggregate(rs, Risk.parse("cvar:0.5"), required=2)  # the worst ceil(0.5 * 4) = 2 worlds: 10 and 3
    assert cvar.cost == 6.5 + share and cvar.placed and cvar.reason == ""
    assert aggregate(rs, Risk.parse("cvar:0.2"), required=1).cost == 10.0 + share  # ceil(0.8) = 1 world
    assert aggregate(rs, Risk.parse("cvar:1"), required=1).cost == 4.0 + share
    more = aggregate([result(9.0, True), *rs[1:]], Risk(), required=4)  # 2 of 4 placed at any cost ...
    fewer = aggregate([result(3.0, False), result(3.0, False), *rs[2:]], Risk(), required=4)  # ... beat 0 of 4
    assert more.cost < fewer.cost
    uneven = [result(0.0, True, seg=(1.0, 2.0)), result(0.0, True, seg=(5.0, 0.5))]
    worst = aggregate(uneven, Risk.parse("cvar:0.5"), required=2)
    assert list(worst.segment_costs) == [5.0, 0.5] and worst.cost == 5.5  # the worst world's segments
    assert math.isclose(aggregate(uneven, Risk(), 2).segment_costs.sum(), aggregate(uneven, Risk(), 2).cost)
    assert RobustSpec(placed_share=0.7).required(8) == 6 and RobustSpec(placed_share=1.0).required(8) == 8
    assert RobustSpec(placed_share=0.75).required(8) == 6 and RobustSpec(placed_share=0.01).required(8) == 1
    with pytest.raises(OptionError, match="risk"):
        Risk.parse("cvar:0")


def test_tiling_is_candidate_major() -> None:
    weights = np.arange(3.0)[:, None, None, None] * np.ones((3, 2, 2, 3))
    goals = np.arange(3.0)[:, None, None] * np.ones((3, 2, 2))
    worlds = sim_worlds.training_worlds(U, 4, 7, 1)
    w, g, ws = tile(weights, goals, worlds)
    assert w.shape == (12, 2, 2, 3) and g.shape == (12, 2, 2) and ws.shape == (12, 6)
    assert [int(v) for v in w[:, 0, 0, 0]] == [0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2]
    assert np.array_equal(ws[4:8], worlds) and np.array_equal(ws[8:], worlds)


def test_every_candidate_of_a_generation_sees_the_same_worlds_and_each_generation_others() -> None:
    inner = BowlInWorlds()
    spec = RobustSpec(uncertainty=U, worlds=4)
    evaluate = RobustEvaluator(inner, spec, seed=11, first_iteration=3)
    rng = np.random.default_rng(0)
    for _ in range(2):
        theta = rng.normal(size=(5, LAYOUT.size))
        out = evaluate(*LAYOUT.unflatten(theta))
        assert len(out) == 5 and all(r.n_worlds == 4 for r in out)
    (t3, w3), (t4, w4) = inner.calls
    assert t3.shape == (20, LAYOUT.size) and np.array_equal(t3[0], t3[3]) and not np.array_equal(t3[3], t3[4])
    for b in range(5):
        assert np.array_equal(w3[4 * b : 4 * b + 4], sim_worlds.training_worlds(U, 4, 11, 3))
        assert np.array_equal(w4[4 * b : 4 * b + 4], sim_worlds.training_worlds(U, 4, 11, 4))
    assert not np.any(np.all(w3[:4] == w4[:4], axis=1))  # other worlds in the next generation
    assert evaluate.iteration == 5


def test_a_nominal_job_is_not_wrapped_and_a_robust_one_is() -> None:
    inner = BowlInWorlds()
    assert robust_evaluator(inner, RobustSpec(), 0) is inner
    assert robust_evaluator(inner, spec_from_options(JobOptions()).robust, 0) is inner
    assert isinstance(robust_evaluator(inner, RobustSpec(worlds=2), 0), RobustEvaluator)  # K > 1, nominal worlds
    assert isinstance(robust_evaluator(inner, RobustSpec(uncertainty=U), 0), RobustEvaluator)  # one random world
    spec = spec_from_options(JobOptions(jig_tolerance=(2, 1, 0.5), friction_tolerance=0.2, worlds=8, risk="cvar:0.25"))
    assert spec.robust.uncertainty == sim_worlds.Uncertainty(0.002, 0.001, math.radians(0.5), 0.2, 0.0)
    assert spec.robust.risk == Risk(0.25) and spec.config.worlds_per_sample == 8
    assert spec.config.max_rollouts == 8 * DEFAULTS.budget  # a budget not given: 300 per training world
    assert JobOptions(worlds=8, budget=500).budget == 500 and JobOptions(worlds=8, budget=None).budget is None


def robust_run(k: int, budget: int, seed: int = 3) -> LearnRun:
    config = LearnConfig(optimizer="cma", max_iterations=50, max_rollouts=budget, stop_on_placed=False, popsize=6)
    config = LearnConfig(**{**config.__dict__, "worlds_per_sample": k})
    theta0 = np.zeros(LAYOUT.size)
    optimizer = make_optimizer("cma", LAYOUT, theta0, seed=seed, popsize=6, subspace="all")
    return LearnRun(LAYOUT, theta0, optimizer, config, np.random.default_rng(seed))


def test_rollouts_and_the_budget_count_every_world() -> None:
    inner = BowlInWorlds()
    run = robust_run(k=4, budget=4 + 3 * 24 + 23)  # the fourth generation would not fit
    result = run.run(RobustEvaluator(inner, RobustSpec(uncertainty=U, worlds=4), seed=3))
    assert result.rollouts == 4 + 3 * 24 == sum(t.shape[0] for t, _ in inner.calls)
    assert [p.rollouts for p in result.history] == [4, 28, 52, 76] and result.stopped_because == "rollout budget"
    assert result.best_share is not None and 0.0 <= result.best_share <= 1.0


def test_a_resumed_robust_run_goes_on_in_the_worlds_it_would_have_seen() -> None:
    spec = RobustSpec(uncertainty=U, worlds=3, risk=Risk(0.5), placed_share=0.6)
    whole_inner = BowlInWorlds()
    whole = robust_run(3, 200).run(RobustEvaluator(whole_inner, spec, seed=5))
    first = robust_run(3, 200)
    evaluate = RobustEvaluator(BowlInWorlds(), spec, seed=5)
    first.start(evaluate)
    for _ in range(3):
        first.step(evaluate)
    resumed = LearnRun.from_bytes(first.to_bytes())
    rest_inner = BowlInWorlds()
    result = resumed.run(RobustEvaluator(rest_inner, spec, seed=5, first_iteration=resumed.iteration + 1))
    assert result.history == whole.history and (result.best_theta == whole.best_theta).all()
    assert np.array_equal(rest_inner.calls[0][1], whole_inner.calls[4][1])  # iteration 4's worlds either way


def test_validation_replays_in_fresh_worlds_and_the_envelope() -> None:
    inner = BowlInWorlds()
    spec = RobustSpec(uncertainty=U, worlds=2, validation_worlds=6)
    weights, goals = LAYOUT.unflatten(TARGET[None])
    r = validate(inner, weights, goals, spec, seed=9, train_placed_share=0.5)
    ((theta, worlds),) = inner.calls  # one call: 4 M rollouts
    assert theta.shape[0] == 24 and r.rollouts == 24 and r.validation_worlds == 6 and r.train_placed_share == 0.5
    assert np.array_equal(worlds[6:12], sim_worlds.validation_worlds(U, 6, 9, 0))  # scale 1: the validation worlds
    assert np.array_equal(worlds[:6], sim_worlds.validation_worlds(U.scaled(0.5), 6, 9, 1))
    assert np.array_equal(worlds[18:], sim_worlds.validation_worlds(U.scaled(2.0), 6, 9, 4))
    assert [s for s, _ in r.envelope] == list(ENVELOPE_SCALES) and r.envelope[1][1] == r.validation_placed_share
    assert r.peak_force_n_p95 == pytest.approx(np.percentile(100 * worlds[6:12, 4], 95))
    assert validate(inner, weights, goals, RobustSpec(uncertainty=U, validation_worlds=0), 9, 1.0).envelope == ()


@pytest.mark.parametrize("name", ["thesis", "pgpe", "cma"])
def test_every_optimiser_descends_the_bowl_on_the_cost_over_worlds(name: str) -> None:
    """The thesis's PGPE (per-segment credit), PGPE and CMA-ES on the cost over worlds, the best rechecked
    in every generation's worlds: nearer the bowl's bottom than the start, the same with the same seed."""

    def run() -> tuple:
        theta0 = np.zeros(LAYOUT.size)
        optimizer = make_optimizer(name, LAYOUT, theta0, seed=1, popsize=6, subspace="all", sigma0=0.5)
        config = LearnConfig(optimizer=name, max_iterations=60, max_rollouts=None, stop_on_placed=False, popsize=6)
        config = LearnConfig(**{**config.__dict__, "worlds_per_sample": 3, "recheck_best": True})
        run = LearnRun(LAYOUT, theta0, optimizer, config, np.random.default_rng(1))
        result = run.run(RobustEvaluator(BowlInWorlds(), RobustSpec(uncertainty=U, worlds=3), seed=1))
        return result.best_cost, result.best_theta, result.rollouts, optimizer.samples_per_ask

    best, theta, rollouts, asked = run()
    assert np.linalg.norm(theta - TARGET) < 0.5 * np.linalg.norm(TARGET)
    # the best evaluated again with every generation, and a contender with the next one
    assert 3 + 60 * (asked + 1) * 3 < rollouts <= 3 + 60 * (asked + 2) * 3
    again = run()
    assert again[0] == best and np.array_equal(again[1], theta)
