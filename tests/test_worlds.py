"""Worlds: drawn from the declared uncertainty with common random numbers, applied to the compiled model
exactly as a compile of that cell would be, and restored bitwise."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from placectl.errors import OptionError
from placectl.sim.cost import CostWeights, force_penalty
from placectl.sim.placement_path import operator_keyframes, part_poses_in_jig, sample_keyframes, tool_poses
from placectl.sim.rollout import Simulator
from placectl.sim.scene import JigPose, SceneConfig
from placectl.sim.world_model import moved_jig
from placectl.sim.worlds import (
    NOMINAL_WORLD,
    Uncertainty,
    describe_world,
    training_worlds,
    validation_worlds,
)

DT = 0.008
U = Uncertainty(jig_xy_m=0.002, jig_z_m=0.0005, jig_yaw_rad=math.radians(1.0), friction=0.3, mass=0.2)


@pytest.fixture(scope="module")
def sim() -> Simulator:
    return Simulator()


def _hook(jig: JigPose, geo) -> np.ndarray:
    keys = operator_keyframes(geo)
    t = np.arange(0.0, keys[-1].t_s + 1.0 + 1e-9, DT)
    return tool_poses(jig, part_poses_in_jig(geo, sample_keyframes(keys, t)))


def _same_outcome(a, b) -> None:
    assert a.placed == b.placed and a.evaluation.reason == b.evaluation.reason
    np.testing.assert_array_equal(a.tool_pos_m, b.tool_pos_m)
    np.testing.assert_array_equal(a.evaluation.pose_error, b.evaluation.pose_error)
    assert a.evaluation.peak_force_n == b.evaluation.peak_force_n


def test_worlds_lie_within_the_uncertainty_and_are_common_to_a_generation():
    a = training_worlds(U, 64, seed=7, iteration=3)
    assert a.shape == (64, 6)
    assert np.all(np.abs(a - NOMINAL_WORLD) <= U.half_widths() + 1e-15)
    np.testing.assert_array_equal(a, training_worlds(U, 64, seed=7, iteration=3))  # any process, any order
    assert not np.array_equal(a, training_worlds(U, 64, seed=7, iteration=4))
    assert not np.array_equal(a, training_worlds(U, 64, seed=8, iteration=3))
    assert not np.array_equal(a, validation_worlds(U, 64, seed=7, scale_index=3))  # disjoint streams
    np.testing.assert_array_equal(training_worlds(Uncertainty(), 3, 7, 0), np.repeat(NOMINAL_WORLD[None], 3, 0))


@pytest.mark.parametrize(
    "kwargs",
    [{"jig_xy_m": -0.001}, {"jig_z_m": math.nan}, {"jig_yaw_rad": math.inf}, {"friction": 0.95}, {"mass": -0.1}],
)
def test_an_impossible_uncertainty_is_refused_naming_the_field(kwargs):
    with pytest.raises(OptionError, match=next(iter(kwargs))):
        Uncertainty(**kwargs)


def test_scaled_uncertainty_widens_every_half_width():
    np.testing.assert_allclose(U.scaled(2.0).half_widths(), 2 * U.half_widths())
    assert U.scaled(0.0).nominal and not U.nominal
    assert Uncertainty(friction=0.8).scaled(2).friction == 0.9  # never a zero or negative coefficient


def test_a_moved_jig_in_the_model_is_the_compiled_scene_of_that_cell(sim):
    world = np.array([0.0015, -0.001, 0.0003, math.radians(0.8), 1.0, 1.0])
    moved = moved_jig(sim.config.jig_pose, world)
    compiled = Simulator(SceneConfig(jig_pose=moved))
    trajectory = _hook(moved, sim.config.scene)  # the program that knows where the jig is
    perturbed = sim.run(trajectory, DT, world)
    _same_outcome(perturbed, compiled.run(trajectory, DT))
    assert perturbed.placed and perturbed.warnings == 0


def test_the_model_is_restored_bitwise_after_any_world(sim):
    geo = sim.config.scene
    nominal_traj = _hook(sim.config.jig_pose, geo)
    before = sim.run(nominal_traj, DT)
    fields = ("body_pos", "body_quat", "geom_friction", "body_mass", "body_inertia", "body_invweight0")
    saved = {f: getattr(sim.model, f).copy() for f in fields}
    for world in training_worlds(U, 3, seed=1, iteration=1):
        outcome = sim.run(nominal_traj, DT, world)
        assert outcome.warnings == 0 and np.all(np.isfinite(outcome.tool_pos_m))
    for f in fields:
        np.testing.assert_array_equal(getattr(sim.model, f), saved[f], err_msg=f)
    _same_outcome(sim.run(nominal_traj, DT), before)
    _same_outcome(sim.run(nominal_traj, DT, NOMINAL_WORLD), before)


def test_friction_and_mass_reach_the_physics(sim):
    traj = _hook(sim.config.jig_pose, sim.config.scene)
    nominal = sim.run(traj, DT)
    for world in ([0, 0, 0, 0, 1.6, 1.0], [0, 0, 0, 0, 1.0, 1.8]):
        changed = sim.run(traj, DT, np.array(world, dtype=float))
        assert not np.array_equal(changed.evaluation.pose_error, nominal.evaluation.pose_error), world


def test_a_jig_the_program_does_not_know_about_is_missed(sim):
    traj = _hook(sim.config.jig_pose, sim.config.scene)
    far = sim.run(traj, DT, np.array([0.0, 0.006, 0.0, 0.0, 1.0, 1.0]))
    assert not far.placed and far.evaluation.reason


def test_every_world_steps_without_warnings():
    sim = Simulator()
    m, d = sim.model, mujoco.MjData(sim.model)
    for world in training_worlds(U.scaled(2.0), 4, seed=3, iteration=0):
        sim.worlds.apply(world)
        mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
        for _ in range(300):
            mujoco.mj_step(m, d)
        assert [w.number for w in d.warning] == [0] * len(d.warning), describe_world(world)
        sim.worlds.restore()


def test_the_force_penalty_is_zero_up_to_the_limit_then_grows_with_the_excess():
    w = CostWeights(force_limit_n=60.0, force_weight=10.0)
    np.testing.assert_allclose(force_penalty(np.array([0.0, 59.0, 60.0, 90.0, 120.0]), w), [0, 0, 0, 5.0, 10.0])
    assert not force_penalty(np.array([500.0]), CostWeights()).any()  # off unless weighted


def test_a_world_is_described_in_mm_and_degrees():
    line = describe_world(np.array([0.001, -0.002, 0.0, math.radians(1.5), 1.1, 0.9]))
    assert line == "jig +1.00 -2.00 +0.00 mm +1.50 deg, friction x1.100, mass x0.900"
