"""The bundled clip-on-rail scene (placectl/scenes/data/clip/): it compiles and steps without MuJoCo warnings,
the operator's straight press snaps both spring arms under the rail's edges with a push of tens of newtons, a
generated clean demonstration places (and its encoded DMPs do), and a press that stops 1.5 mm short of the click
leaves the arms held open on the edges (the joint condition fails)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from placectl.dmp.pipeline import encode_demo
from placectl.dmp.synthetic import write_demo
from placectl.scenes.description import JointCondition, Keyframe, PointsCondition, bundled_scene
from placectl.schemas.convert_dmp import sequence_from_model
from placectl.schemas.encode import EncodeOptions
from placectl.sim import placement_path as path
from placectl.sim.demo_gen import generate
from placectl.sim.rollout import Outcome, Simulator
from placectl.sim.samples import SampleEvaluator
from placectl.sim.scene import SceneConfig

DT_S = 0.008  # the recordings' 125 Hz
ARMS = ("part:arm_left", "part:arm_right")


@pytest.fixture(scope="module")
def sim() -> Simulator:
    return Simulator(SceneConfig(scene=bundled_scene("clip")))


def _click_above_seat_m(sim: Simulator) -> float:
    """How far above its seat [m] the clip clicks: the hooks' tops (the points condition's points) pass the
    flanges' underside (its box's top)."""
    (points,) = [c for c in sim.config.scene.capture if isinstance(c, PointsCondition)]
    return points.max_m[2] - points.points_m[0][2]


def _arm_angles_rad(sim: Simulator) -> np.ndarray:
    m, d = sim.model, sim.data
    return np.array([d.qpos[m.joint(name).qposadr[0]] for name in ARMS])


def _operator_run(sim: Simulator, end_above_seat_m: float | None = None) -> Outcome:
    """The operator's keyframes at their nominal timing, executed; the last keyframe pressed by the scene's
    ``press`` (None), or ending ``end_above_seat_m`` above the seat instead."""
    scene = sim.config.scene
    keys = path.operator_keyframes(scene, path.nominal_timing(path.operator_of(scene)), start_s=0.5)
    last = list(keys[-1].values)
    last[2] += -path.operator_of(scene).press_m if end_above_seat_m is None else end_above_seat_m
    keys[-1] = Keyframe(keys[-1].t_s, tuple(last))
    t_s = np.arange(0.0, keys[-1].t_s + 0.2 + 1e-9, DT_S)
    poses = path.tool_poses(
        sim.config.jig_pose, path.part_poses_in_jig(scene, path.sample_keyframes(keys, t_s)), scene=scene
    )
    return sim.run(poses, DT_S)


def test_clip_compiles_and_steps_1_s_without_warnings_arms_on_their_stops(sim):
    scene = sim.config.scene
    assert sorted(c.joint for c in scene.capture if isinstance(c, JointCondition)) == ["arm_left", "arm_right"]
    start = path.operator_keyframes(scene)[0]
    t_s = np.arange(0.0, 1.0 + 1e-9, DT_S)
    held = path.tool_poses(
        sim.config.jig_pose, path.part_poses_in_jig(scene, path.sample_keyframes([start], t_s)), scene=scene
    )
    out = sim.run(held, DT_S)  # 1 s held in the gripper 60 mm over the rail, then let go of (0.6 s more)
    assert out.warnings == 0
    # preloaded against their stops: the arms stay at rest (within the stop's softness)
    assert np.all(np.abs(_arm_angles_rad(sim)) < math.radians(0.2))


def test_operator_press_snaps_both_arms_under_the_edges(sim):
    out = _operator_run(sim)
    assert out.placed, out.evaluation.reason
    assert out.warnings == 0
    assert np.all(np.abs(_arm_angles_rad(sim)) < math.radians(0.2))  # snapped back onto their stops
    assert abs(out.evaluation.pose_error[2]) < 2e-4  # seated on the flanges
    assert 10.0 < out.evaluation.peak_force_n < 40.0  # the snap takes a push of tens of newtons


def test_generated_clean_demonstration_places_encoded(sim):
    demo = generate("clean", np.random.default_rng(3), sim.config, sim)  # refuses a recording that does not place
    # the recording (of the flange) ends with the clip seated: 56.5 mm (the TCP) + 6.5 mm (the grasp) over the
    # rail's top face, pointing down
    assert demo.pose[-1, 2] - sim.config.jig_pose.pos_m[2] == pytest.approx(0.063, abs=5e-4)
    assert abs(abs(demo.pose[-1, 3]) - math.pi) < 0.02
    encoded = encode_demo(write_demo(demo.t_s, demo.pose, fmt="ur"), EncodeOptions())
    seq = sequence_from_model(encoded.sequence)
    evaluator = SampleEvaluator(sim.config, simulator=sim)
    (result,) = evaluator.evaluate(seq, np.asarray(encoded.demo.positions), seq.weights()[None], seq.goals()[None])
    assert result.placed, result.reason


def test_press_short_of_the_click_leaves_the_arms_held_open(sim):
    out = _operator_run(sim, end_above_seat_m=_click_above_seat_m(sim) + 0.0015)
    assert not out.placed
    assert out.evaluation.within_margins  # the clip stays on the rail, near its place
    assert "held open" in out.evaluation.reason
    assert np.all(_arm_angles_rad(sim) > math.radians(5.0))  # both hooks' lands against the edges
