"""Cost core (placectl/sim/cost.py, precheck.py): Eq. 7-10, credit of Fig. 5-5, Table 7-1, Eq. 5-1."""

from __future__ import annotations

import numpy as np
import pytest

from placectl.errors import OptionError
from placectl.sim.cost import (
    CostWeights,
    cost_7_10,
    credit,
    demo_scale,
    jerk_per_segment,
    segment_starts,
    tracking_cost_5_1,
)
from placectl.sim.precheck import MARGINS, Margins, end_within_margins, explain_margin_failure, wrap_rad

T = 101
DT_S = 0.01
BOUNDS = np.array([0, 30, 60, 100])  # 3 segments; owned samples 0..30, 31..60, 61..100; K = 61
K = 61
X_RANGE_M = 0.2  # scale of x; y and pitch do not move (their floors apply)
YAW_RANGE_RAD = 0.5


def _demo() -> np.ndarray:
    """(T, 6) demonstration: x 0.3 -> 0.5 m, y constant, z 0.2 -> 0.1 m, roll 3.0 -> 3.3 rad (past pi,
    unwrapped), pitch constant, yaw 0 -> 0.5 rad; smooth (min-jerk profile)."""
    s = np.linspace(0.0, 1.0, T)
    h = 10 * s**3 - 15 * s**4 + 6 * s**5
    return np.column_stack(
        [0.3 + X_RANGE_M * h, np.full(T, -0.4), 0.2 - 0.1 * h, 3.0 + 0.3 * h, np.zeros(T), YAW_RANGE_RAD * h]
    )


DEMO = _demo()


def _with(i: int, d: int, delta: float, base: np.ndarray = DEMO) -> np.ndarray:
    pos = base.copy()
    pos[i, d] += delta
    return pos[None]


DEFAULT_WEIGHTS = CostWeights()


def _total(pos: np.ndarray, placed: bool = True, weights: CostWeights = DEFAULT_WEIGHTS) -> float:
    return float(cost_7_10(pos, DEMO, BOUNDS, np.array([placed]), weights).total[0])


def test_zero_cost_when_plan_is_demo_and_placed() -> None:
    c = cost_7_10(DEMO[None], DEMO, BOUNDS, np.array([True]))
    assert c.total.tolist() == [0.0]
    assert np.all(c.per_segment == 0.0) and c.per_segment.shape == (1, 3)
    assert c.final_start == K
    assert segment_starts(BOUNDS).tolist() == [0, 31, 61]


def test_not_placed_costs_kappa_plus_lam_end_error() -> None:
    assert _total(DEMO[None], placed=False) == pytest.approx(1000.0)
    # 2 mm end error in x: below delta_b's 5 % of 0.2 m = 10 mm, so only the placement term counts
    pos = _with(T - 1, 0, 0.002)
    c = cost_7_10(pos, DEMO, BOUNDS, np.array([False]))
    assert c.tracking_a[0] == 0.0 and c.tracking_b[0] == 0.0
    assert c.placement[0] == pytest.approx(1000.0 + 300.0 * 0.002**2)
    assert c.total[0] == pytest.approx(1000.0 + 300.0 * 0.002**2)
    w = CostWeights(kappa=50.0, lam=2.0)
    assert _total(pos, placed=False, weights=w) == pytest.approx(50.0 + 2.0 * 0.002**2)
    assert _total(pos, placed=True) == 0.0


@pytest.mark.parametrize(("i", "fraction", "term"), [(10, 0.15, "tracking_a"), (80, 0.05, "tracking_b")])
def test_deviation_threshold_switches_delta(i: int, fraction: float, term: str) -> None:
    threshold = fraction * X_RANGE_M
    below = cost_7_10(_with(i, 0, 0.99 * threshold), DEMO, BOUNDS, np.array([True]))
    above = cost_7_10(_with(i, 0, -1.01 * threshold), DEMO, BOUNDS, np.array([True]))
    assert below.total[0] == 0.0
    assert getattr(above, term)[0] == pytest.approx((1.01 * threshold) ** 2)
    assert above.total[0] == pytest.approx((1.01 * threshold) ** 2)


def test_final_segment_is_stricter_and_fractions_configurable() -> None:
    dev = 0.10 * X_RANGE_M  # 10 %: allowed before the final segment, counts in it
    assert _total(_with(10, 0, dev)) == 0.0
    assert _total(_with(80, 0, dev)) == pytest.approx(dev**2)
    assert _total(_with(10, 0, dev), weights=CostWeights(delta_a_fraction=0.05)) == pytest.approx(dev**2)
    assert _total(_with(80, 0, dev), weights=CostWeights(delta_b_fraction=0.2)) == 0.0
    # the join sample bounds[-2] = 60 belongs to segment 1 (15 %), 61 to the final segment (5 %)
    assert _total(_with(60, 0, dev)) == 0.0
    assert _total(_with(61, 0, dev)) == pytest.approx(dev**2)


def test_scale_floor_for_a_dof_that_does_not_move() -> None:
    scale = demo_scale(DEMO)
    assert scale == pytest.approx([X_RANGE_M, 0.01, 0.1, 0.3, 0.05, YAW_RANGE_RAD])
    # y is constant: threshold 15 % of the 0.01 m floor = 1.5 mm, not 0
    assert _total(_with(10, 1, 0.001)) == 0.0
    assert _total(_with(10, 1, 0.002)) == pytest.approx(0.002**2)
    # pitch is constant: threshold 15 % of 0.05 rad = 7.5 mrad
    assert _total(_with(10, 4, 0.007)) == 0.0
    assert _total(_with(10, 4, 0.008)) == pytest.approx(0.008**2)
    floor = (0.01, 0.001, 0.01, 0.05, 0.05, 0.05)
    assert _total(_with(10, 1, 0.001), weights=CostWeights(scale_floor=floor)) == pytest.approx(0.001**2)


def _random_batch(rng: np.random.Generator, batch: int) -> tuple[np.ndarray, np.ndarray]:
    noise = rng.normal(scale=[0.02, 0.002, 0.01, 0.02, 0.01, 0.03], size=(batch, T, 6))
    return DEMO[None] + noise, rng.random(batch) < 0.5


def test_per_segment_sums_to_total_and_components() -> None:
    pos, placed = _random_batch(np.random.default_rng(1), 9)
    c = cost_7_10(pos, DEMO, BOUNDS, placed, CostWeights(jerk_weight=1e-9), dt_s=DT_S)
    assert c.per_segment.shape == (9, 3)
    np.testing.assert_array_equal(c.per_segment.sum(axis=1), c.total)
    np.testing.assert_allclose(c.tracking_a + c.tracking_b + c.placement + c.jerk, c.total, rtol=1e-12)
    assert np.all(c.jerk > 0) and np.all(c.tracking_a > 0) and np.all(c.tracking_b > 0)
    assert np.all((c.placement > 0) == ~placed)
    # the placement term is in the last segment only
    no_place = cost_7_10(pos, DEMO, BOUNDS, np.ones(9, bool), CostWeights(jerk_weight=1e-9), dt_s=DT_S)
    np.testing.assert_allclose(c.per_segment[:, :2], no_place.per_segment[:, :2], rtol=0, atol=0)
    np.testing.assert_allclose(c.per_segment[:, 2] - no_place.per_segment[:, 2], c.placement, rtol=1e-12)
    with pytest.raises(ValueError):
        c.total[0] = 1.0  # read-only


def test_credit_hand_made_three_segments() -> None:
    per_segment = np.array([[1.0, 10.0, 100.0], [4.0, 0.0, 0.5]])
    weights_cost, goals_cost = credit(per_segment)
    np.testing.assert_array_equal(weights_cost, per_segment)
    np.testing.assert_array_equal(goals_cost, [[111.0, 110.0, 100.0], [4.5, 0.5, 0.5]])
    # a cost in one segment reaches that segment's weights and the goals of it and the earlier ones only
    for k in range(3):
        one = np.zeros((1, 3))
        one[0, k] = 7.0
        w, g = credit(one)
        assert w[0].tolist() == [7.0 if j == k else 0.0 for j in range(3)]
        assert g[0].tolist() == [7.0 if j <= k else 0.0 for j in range(3)]


def test_credit_of_a_real_cost_and_the_placement_term() -> None:
    c = cost_7_10(_with(40, 0, 0.05), DEMO, BOUNDS, np.array([False]))  # deviation in segment 1, not placed
    assert c.per_segment[0].tolist() == pytest.approx([0.0, 0.05**2, 1000.0])
    w, g = credit(c.per_segment)
    assert w[0].tolist() == pytest.approx([0.0, 0.05**2, 1000.0])
    assert g[0].tolist() == pytest.approx([1000.0 + 0.05**2, 1000.0 + 0.05**2, 1000.0])


def test_angle_wrapping_in_cost() -> None:
    assert wrap_rad(np.pi) == np.pi and wrap_rad(-np.pi) == np.pi and wrap_rad(0.0) == 0.0
    assert wrap_rad(2 * np.pi - 0.01) == pytest.approx(-0.01)
    strict = CostWeights(delta_a_fraction=0.0, delta_b_fraction=0.0)  # every deviation counts
    for d in (3, 4, 5):  # roll (near pi), pitch, yaw
        assert _total(_with(10, d, 2 * np.pi - 0.01), weights=strict) == pytest.approx(0.01**2)
        assert _total(_with(80, d, -(2 * np.pi - 0.01)), weights=strict) == pytest.approx(0.01**2)
        # with the default thresholds too, a full turn minus 0.01 rad is the same as -0.01 rad
        assert _total(_with(10, d, 2 * np.pi - 0.01)) == pytest.approx(_total(_with(10, d, -0.01)), abs=1e-15)
    assert _total(_with(10, 5, 2 * np.pi - 0.01)) == 0.0  # yaw: 0.01 < 15 % of 0.5 rad
    assert _total(_with(10, 4, 2 * np.pi - 0.01)) == pytest.approx(0.01**2)  # pitch: > 15 % of the 0.05 floor
    # the end-point error of the placement term is wrapped too
    end = _with(T - 1, 5, 2 * np.pi - 0.01)
    assert _total(end, placed=False, weights=strict) == pytest.approx(0.01**2 + 1000.0 + 300.0 * 0.01**2)
    # positions are not wrapped
    assert _total(_with(10, 0, 2 * np.pi - 0.01), weights=strict) == pytest.approx((2 * np.pi - 0.01) ** 2)


def test_roll_range_past_pi_is_unwrapped_for_the_scale() -> None:
    wrapped = DEMO.copy()
    wrapped[:, 3] = wrap_rad(wrapped[:, 3])  # 3.0 -> 3.3 rad stored across +-pi
    assert demo_scale(wrapped)[3] == pytest.approx(0.3)


@pytest.mark.parametrize("d", range(6))
def test_precheck_margin_per_dof(d: int) -> None:
    target = DEMO[-1]
    margin = MARGINS[d]
    inside, outside = target.copy(), target.copy()
    inside[d] += 0.99 * margin
    outside[d] -= 1.01 * margin
    result = end_within_margins(np.stack([target, inside, outside]), target)
    assert result.tolist() == [True, True, False]
    assert explain_margin_failure(inside, target) is None
    name = ("x", "y", "z", "roll", "pitch", "yaw")[d]
    assert explain_margin_failure(outside, target).startswith(f"end point {name} off by")


def test_precheck_yaw_margin_and_wrapping() -> None:
    target = np.array([0.4, -0.4, 0.1, np.pi - 0.01, 0.0, np.pi - 0.02])
    end = target.copy()
    end[5] += 0.065  # inside yaw's 0.07 rad (outside roll/pitch's 0.05), crosses +pi
    assert end_within_margins(end, target).tolist() == [True]
    end[5] = target[5] + 0.075
    assert end_within_margins(end, target).tolist() == [False]
    assert explain_margin_failure(end, target) == "end point yaw off by 0.075 rad > 0.07 rad margin"
    end = target.copy()
    end[3] = -np.pi + 0.02  # 0.03 rad from pi - 0.01 the short way round
    assert end_within_margins(end, target).tolist() == [True]
    end[3] = target[3] + 2 * np.pi + 0.06  # a full turn plus 0.06 rad > 0.05
    assert explain_margin_failure(end, target) == "end point roll off by 0.060 rad > 0.05 rad margin"
    assert end_within_margins(end, target, Margins(roll_rad=0.07)).tolist() == [True]


def test_precheck_explains_in_one_line() -> None:
    target = np.array([0.4, -0.4, 0.1, 0.0, 0.0, 0.0])
    end = target + np.array([0.0213, 0.0, -0.014, 0.0, 0.0, 0.09])
    msg = explain_margin_failure(end, target)
    assert msg == (
        "end point x off by 21.3 mm > 13 mm margin, z off by 14.0 mm > 13 mm margin, "
        "yaw off by 0.090 rad > 0.07 rad margin"
    )
    assert "\n" not in msg


def test_jerk_zero_for_constant_velocity_positive_for_min_jerk() -> None:
    t = np.arange(T) * DT_S
    line = np.column_stack([0.3 + 0.2 * t, -0.4 - 0.1 * t, 0.2 + 0 * t, 3.0 + 0.3 * t, 0 * t, -0.5 * t])
    assert np.all(jerk_per_segment(line[None], BOUNDS, DT_S) < 1e-12)
    c = cost_7_10(line[None], DEMO, BOUNDS, np.array([True]), CostWeights(jerk_weight=1.0), dt_s=DT_S)
    assert c.jerk[0] < 1e-12
    # min-jerk over 1 s on a 1 ms grid: integral of squared jerk = 720 D^2 / T^5
    s = np.linspace(0.0, 1.0, 1001)[:, None]
    min_jerk = X_RANGE_M * (10 * s**3 - 15 * s**4 + 6 * s**5)
    jerk = jerk_per_segment(min_jerk[None], np.array([0, 1000]), 0.001)
    assert jerk[0, 0] == pytest.approx(720 * X_RANGE_M**2, rel=0.02)
    assert np.all(jerk_per_segment(DEMO[None], BOUNDS, DT_S) > 0)
    w = CostWeights(jerk_weight=0.5)
    c = cost_7_10(DEMO[None], DEMO, BOUNDS, np.array([True]), w, dt_s=DT_S)
    np.testing.assert_allclose(c.per_segment, 0.5 * jerk_per_segment(DEMO[None], BOUNDS, DT_S), rtol=1e-12)
    assert cost_7_10(DEMO[None], DEMO, BOUNDS, np.array([True]), dt_s=DT_S).jerk[0] == 0.0  # off by default


def test_jerk_stencils_do_not_straddle_joins() -> None:
    j_demo = jerk_per_segment(DEMO[None], BOUNDS, DT_S)

    def kinked_at(i: int) -> np.ndarray:
        pos = DEMO.copy()
        pos[i + 1 :, 0] += 0.01 * np.arange(1, T - i)  # velocity jump at sample i
        return jerk_per_segment(pos[None], BOUNDS, DT_S)[0]

    # a kink at the join 30 is in no stencil of either segment (segment 0: points 0..30, segment 1: 30..60)
    np.testing.assert_allclose(kinked_at(30), j_demo[0], rtol=1e-9)
    # a kink inside segment 1 is seen by segment 1 only
    inside = kinked_at(40)
    assert inside[1] > 10 * j_demo[0, 1]
    np.testing.assert_allclose(inside[[0, 2]], j_demo[0, [0, 2]], rtol=1e-9)


def test_batch_equals_one_by_one() -> None:
    pos, placed = _random_batch(np.random.default_rng(2), 7)
    w = CostWeights(jerk_weight=1e-9)
    batch = cost_7_10(pos, DEMO, BOUNDS, placed, w, dt_s=DT_S)
    for i in range(7):
        one = cost_7_10(pos[i], DEMO, BOUNDS, placed[i : i + 1], w, dt_s=DT_S)
        for name in ("total", "per_segment", "tracking_a", "tracking_b", "placement", "jerk"):
            np.testing.assert_array_equal(getattr(one, name)[0], getattr(batch, name)[i])
    np.testing.assert_allclose(
        tracking_cost_5_1(pos, DEMO), [tracking_cost_5_1(p, DEMO)[0] for p in pos], rtol=1e-14, atol=0
    )


def test_cost_5_1_values_and_typo_fix() -> None:
    demo = np.column_stack([np.linspace(0, 1, 11), np.linspace(0, 0.5, 11)])
    assert tracking_cost_5_1(demo, demo).tolist() == [0.0]
    pos = demo.copy()
    pos[3] += [0.1, -0.2]
    assert tracking_cost_5_1(pos, demo)[0] == pytest.approx(0.05)
    pos = demo.copy()
    pos[-1, 1] += 0.1  # a y error at the goal costs kappa times its square (the printed sign would reward it)
    assert tracking_cost_5_1(pos, demo)[0] == pytest.approx(1000.0 * 0.01)
    assert tracking_cost_5_1(pos, demo, kappa=10.0)[0] == pytest.approx(0.1)


def test_cost_5_1_is_convex() -> None:
    rng = np.random.default_rng(3)
    demo = np.column_stack([np.linspace(0, 1, 50), np.sin(np.linspace(0, 3, 50))])
    a = demo + rng.normal(scale=0.1, size=(200, 50, 2))
    b = demo + rng.normal(scale=0.1, size=(200, 50, 2))
    mid = tracking_cost_5_1(0.5 * (a + b), demo)
    mean = 0.5 * (tracking_cost_5_1(a, demo) + tracking_cost_5_1(b, demo))
    assert np.all(mid <= mean + 1e-12)
    assert np.all(mid >= 0)


@pytest.mark.parametrize(
    ("call", "words"),
    [
        (lambda: cost_7_10(DEMO[None, :, :5], DEMO[:, :5], BOUNDS, np.array([True])), "pos must have shape (B, T, 6)"),
        (lambda: cost_7_10(DEMO[None], DEMO[:-1], BOUNDS, np.array([True])), "demo must have shape"),
        (lambda: cost_7_10(DEMO[None], DEMO, np.array([0, 30, 99]), np.array([True])), "bounds must be"),
        (lambda: cost_7_10(DEMO[None], DEMO, np.array([0, 30, 30, 100]), np.array([True])), "bounds must be"),
        (lambda: cost_7_10(DEMO[None], DEMO, BOUNDS.astype(float), np.array([True])), "bounds must be"),
        (lambda: cost_7_10(DEMO[None], DEMO, BOUNDS, np.array([1])), "placed must be a bool array of shape (1,)"),
        (lambda: cost_7_10(DEMO[None], DEMO, BOUNDS, np.array([True, False])), "placed must be"),
        (lambda: cost_7_10(_with(3, 0, np.nan), DEMO, BOUNDS, np.array([True])), "must be finite"),
        (lambda: cost_7_10(DEMO[None], DEMO, BOUNDS, np.array([True]), CostWeights(jerk_weight=1.0)), "dt_s"),
        (lambda: CostWeights(kappa=-1.0), "CostWeights.kappa must be a finite number >= 0"),
        (lambda: CostWeights(scale_floor=(0.01, 0.01)), "CostWeights.scale_floor must be 6"),
        (lambda: credit(np.zeros(3)), "per_segment must have shape (B, n_seg)"),
        (lambda: tracking_cost_5_1(np.zeros((2, 5, 2)), np.zeros((5, 3))), "demo must have shape (T, D)"),
        (lambda: end_within_margins(np.zeros((2, 5)), np.zeros(6)), "end_pose must have shape (B, 6) or (6,)"),
        (lambda: end_within_margins(np.zeros(6), np.zeros(3)), "target_pose must have shape (6,)"),
        (lambda: explain_margin_failure(np.zeros((2, 6)), np.zeros(6)), "takes one end point"),
        (lambda: Margins(yaw_rad=0.0), "Margins must be 6 finite values > 0"),
    ],
)
def test_bad_input_is_an_option_error_in_one_line(call, words: str) -> None:
    with pytest.raises(OptionError) as err:
        call()
    assert words in str(err.value)
    assert "\n" not in str(err.value)
