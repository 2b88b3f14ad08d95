"""Laws of the DMP maths (thesis chapter 3, 5.2): fitting, plan, goal and time scaling, sequences."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from placectl.dmp.dmp import (
    DmpConstants,
    DmpSegment,
    DmpSequence,
    basis_centers_widths,
    forcing_features,
    sequence_digest,
)
from placectl.dmp.fit import fit_sequence
from placectl.dmp.plan import Planner
from placectl.dmp.segment import auto_split, manual_split

DT = 0.008
DOFS = ("x", "y", "z", "roll", "pitch", "yaw")


def min_jerk(t: np.ndarray, t0: float, t1: float) -> np.ndarray:
    u = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
    return 10 * u**3 - 15 * u**4 + 6 * u**5


def placement_like(duration_s: float = 10.0) -> np.ndarray:
    """(P, 6) four minimum-jerk sub-movements separated by short hesitations, tool pointing down."""
    t = np.arange(0.0, duration_s + 1e-9, DT)
    pose = np.tile([0.45, -0.15, 0.25, math.pi - 0.05, 0.02, 0.3], (t.size, 1))
    moves = [
        (0.5, 3.0, [0.05, 0.08, -0.06, 0, 0, 0]),
        (3.3, 5.0, [0, 0, 0, 0, 0, 0.4]),
        (5.3, 7.0, [0.01, 0, -0.02, -0.3, 0, 0]),
        (7.2, 8.8, [0.0, 0.01, -0.01, 0.25, 0.05, 0]),
    ]
    for t0, t1, d in moves:
        pose += np.outer(min_jerk(t, t0 * duration_s / 10, t1 * duration_s / 10), d)
    return pose


def fit(pose, bounds, method="traj", **kw) -> DmpSequence:
    return fit_sequence(
        pose,
        DT,
        bounds,
        DmpConstants(**kw),
        method,
        dofs=DOFS[: pose.shape[1]],
        units=("m",) * pose.shape[1],
        frame="test",
        source_sha256="0" * 64,
    )


def rollout(seq: DmpSequence, weights=None, goals=None) -> np.ndarray:
    return Planner.for_sequence(seq).plan(weights, goals).pos


def single_segment(weights: np.ndarray, x0, goal, tau_s: float, **kw) -> DmpSequence:
    c = DmpConstants(**kw)
    centers, widths = basis_centers_widths(c)
    x0, goal = np.atleast_1d(np.asarray(x0, float)), np.atleast_1d(np.asarray(goal, float))
    seg = DmpSegment(0.0, tau_s, tau_s, x0, goal, weights, centers, widths, c.K, c.D, c.alpha)
    n = x0.size
    return DmpSequence((seg,), x0, np.zeros(n), tau_s / round(tau_s / DT), DOFS[:n], ("m",) * n, "t", "traj", "0" * 64)


def test_defaults_are_critically_damped_and_appendix_e_pair_is_not():
    assert DmpConstants().damping_ratio == pytest.approx(1.0)
    assert DmpConstants(K=20.0, D=100.0).damping_ratio > 10  # appendix E as printed


def test_phase_spaced_bases_intersect_at_the_intersection_height():
    c = DmpConstants(basis_spacing="phase", intersection_height=0.5)
    centers, widths = basis_centers_widths(c)
    mid = 0.5 * (centers[3] + centers[4])

    def psi(i):
        return math.exp(-0.5 * (mid - centers[i]) ** 2 / widths[i] ** 2)

    assert psi(3) == pytest.approx(0.5) and psi(4) == pytest.approx(0.5)


@pytest.mark.parametrize("method, limit_m", [("traj", 1e-4), ("lsq", 2e-4), ("lwr", 2e-3)])
def test_a_sequence_reproduces_its_demonstration(method, limit_m):
    pose = placement_like()
    bounds = auto_split(pose, DT, min_segment_s=0.4, max_segments=6)
    pos = rollout(fit(pose, bounds, method))[0]
    rms = np.sqrt(np.mean((pos - pose) ** 2, axis=0))
    assert rms.max() < limit_m, rms


def test_trajectory_fit_beats_the_thesis_lwr_on_the_same_bases():
    pose = placement_like()
    bounds = auto_split(pose, DT, min_segment_s=0.4, max_segments=6)
    err = {m: np.sqrt(np.mean((rollout(fit(pose, bounds, m))[0] - pose) ** 2)) for m in ("traj", "lsq", "lwr")}
    assert err["traj"] < err["lsq"] < err["lwr"]


def test_plan_matches_a_fine_runge_kutta_integration_of_eq_3_1():
    rng = np.random.default_rng(3)
    seq = single_segment(rng.normal(size=(2, 15)), [0.1, 0.2], [0.5, -0.1], 2.0)
    seg = seq.segments[0]
    pos = rollout(seq)[0]

    def deriv(t, z):
        x, v = z[:2], z[2:]
        s = math.exp(-seg.alpha * t / seg.tau_s)
        f = forcing_features(np.array([s]), seg.centers, seg.widths)[0] @ seg.weights.T
        vd = (seg.K * (seg.goal - x) - seg.D * v - seg.K * (seg.goal - seg.x0) * s + seg.K * f) / seg.tau_s
        return np.concatenate([v / seg.tau_s, vd])

    h, z, t, ref = DT / 20, np.concatenate([seg.x0, [0.0, 0.0]]), 0.0, [seg.x0.copy()]
    for _ in range(pos.shape[0] - 1):
        for _ in range(20):
            k1 = deriv(t, z)
            k2 = deriv(t + h / 2, z + h / 2 * k1)
            k3 = deriv(t + h / 2, z + h / 2 * k2)
            k4 = deriv(t + h, z + h * k3)
            z, t = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), t + h
        ref.append(z[:2].copy())
    err = np.abs(pos - np.array(ref)).max()
    assert err < 1e-6 * np.ptp(np.array(ref), axis=0).max()


def test_shifting_start_and_goal_together_translates_the_movement():
    w = np.random.default_rng(4).normal(size=(1, 15))
    a = rollout(single_segment(w, 0.2, 0.5, 1.5))[0]
    b = rollout(single_segment(w, 1.2, 1.5, 1.5))[0]
    np.testing.assert_allclose(b - a, 1.0, atol=1e-12)


def test_goal_change_scales_the_spring_part_and_moves_the_end_by_the_change():
    w = np.random.default_rng(5).normal(size=(1, 15))
    base = rollout(single_segment(np.zeros((1, 15)), 0.0, 0.3, 2.0))[0, :, 0]
    scaled = rollout(single_segment(np.zeros((1, 15)), 0.0, 0.6, 2.0))[0, :, 0]
    np.testing.assert_allclose(scaled, 2.0 * base, atol=1e-12)  # no forcing: the movement scales
    shaped = rollout(single_segment(w, 0.0, 0.3, 2.0))[0, :, 0]
    moved = rollout(single_segment(w, 0.0, 0.32, 2.0))[0, :, 0]
    delta = moved - shaped  # the goal's effect does not depend on the weights (Eq. 3-1 is linear)
    np.testing.assert_allclose(delta, 0.02 / 0.3 * base, atol=1e-12)
    assert delta[0] == 0.0 and abs(delta[-1] - 0.02) < 0.02 * 0.05
    assert np.all(np.diff(delta) >= -1e-15)  # the shift grows monotonically towards the new goal


def test_temporal_scaling_reproduces_the_same_path_slower():
    w = np.random.default_rng(6).normal(size=(2, 15))
    fast = single_segment(w, [0, 0], [0.3, -0.2], 1.0)
    slow = single_segment(w, [0, 0], [0.3, -0.2], 2.0)
    a, b = rollout(fast)[0], rollout(slow)[0]
    # slow has twice the samples: its every other sample is the fast path (the plan is exact in tau/dt)
    np.testing.assert_allclose(b[::2], a, atol=5e-6)


def test_start_equal_to_goal_does_not_blow_up():
    t = np.arange(0, 3 + 1e-9, DT)
    loop = 0.05 * np.sin(np.pi * t / 3) ** 2  # out and back: start == goal
    pose = np.column_stack([0.4 + loop, -0.2 + 0 * t, 0.3 + 0.5 * loop])
    seq = fit(pose, [0, t.size - 1])
    pos = rollout(seq)[0]
    assert np.all(np.isfinite(seq.weights())) and np.abs(seq.weights()).max() < 1e3
    assert np.sqrt(np.mean((pos - pose) ** 2)) < 1e-3
    assert np.all(np.isfinite(rollout(single_segment(np.zeros((1, 15)), 0.1, 0.1, 1.0))))


def test_segment_joins_carry_position_and_velocity_without_spikes():
    pose = placement_like()
    bounds = auto_split(pose, DT, min_segment_s=0.4, max_segments=6)
    plan = Planner.for_sequence(fit(pose, bounds)).plan()
    vel = plan.vel[0]
    for b in plan.bounds[1:-1]:
        jump = np.abs(vel[b + 1] - vel[b]) + np.abs(vel[b] - vel[b - 1])
        typical = np.abs(np.diff(vel, axis=0)).max(axis=0)
        assert np.all(jump <= 2.5 * typical + 1e-9)


def test_batched_plan_equals_one_by_one():
    pose = placement_like()
    seq = fit(pose, auto_split(pose, DT, min_segment_s=0.4, max_segments=6))
    rng = np.random.default_rng(7)
    W = seq.weights()[None] + 0.02 * rng.normal(size=(5,) + seq.weights().shape)
    G = seq.goals()[None] + 0.01 * rng.normal(size=(5,) + seq.goals().shape)
    planner = Planner.for_sequence(seq)
    batch = planner.plan(W, G)
    for i in range(5):
        one = planner.plan(W[i], G[i])
        np.testing.assert_allclose(batch.pos[i], one.pos[0], atol=1e-13)
        np.testing.assert_allclose(batch.acc[i], one.acc[0], atol=1e-9)


def test_automatic_split_lands_in_the_hesitations():
    pose = placement_like()
    bounds = auto_split(pose, DT, min_segment_s=0.4, max_segments=6)
    t_split = np.array(bounds[1:-1]) * DT
    assert len(t_split) == 3
    for t, (lo, hi) in zip(t_split, [(3.0, 3.3), (5.0, 5.3), (7.0, 7.2)]):
        assert lo - 0.1 <= t <= hi + 0.1


def test_manual_split_snaps_to_grid_and_refuses_times_outside():
    assert manual_split([2.1, 4.5], 1251, DT) == [0, 262, 562, 1250]
    from placectl.errors import OptionError

    with pytest.raises(OptionError, match="outside"):
        manual_split([12.0], 1251, DT)


def test_the_digest_of_a_sequence_is_its_content():
    pose = placement_like()
    bounds = auto_split(pose, DT, min_segment_s=0.4, max_segments=6)
    seq, again = fit(pose, bounds), fit(pose, bounds)  # two objects with equal content
    assert again is not seq and sequence_digest(again) == sequence_digest(seq)
    first = seq.segments[0]
    nudged_weights = first.weights.copy()
    nudged_weights[0, 0] += 1e-12
    changes = [
        replace(seq, dt_s=seq.dt_s * (1 + 1e-12)),
        replace(seq, start_vel=seq.start_vel + 1e-12),
        replace(seq, segments=(replace(first, weights=nudged_weights), *seq.segments[1:])),
        replace(seq, segments=(replace(first, tau_s=first.tau_s + 1e-9), *seq.segments[1:])),
        replace(seq, segments=seq.segments[:-1]),
    ]
    digests = {sequence_digest(s) for s in changes} | {sequence_digest(seq)}
    assert len(digests) == len(changes) + 1  # every change, however small, gives another digest
