"""The placement scene: it compiles and steps cleanly, the placement depends on the movement, the
demonstration variants behave as in the thesis (8.2.2-8.2.5), rollouts are deterministic and bad
samples come back explained."""

from __future__ import annotations

import multiprocessing as mp

import mujoco
import numpy as np
import pytest

from placectl.dmp.pipeline import encode_demo
from placectl.dmp.plan import Planner
from placectl.dmp.synthetic import write_demo
from placectl.schemas.convert_dmp import sequence_from_model
from placectl.schemas.encode import EncodeOptions
from placectl.sim.demo_gen import VARIANTS, generate
from placectl.sim.kinematics import Ur5Kinematics
from placectl.sim.placement_path import (
    operator_keyframes,
    part_poses_in_jig,
    sample_keyframes,
    straight_keyframes,
    tool_poses,
)
from placectl.sim.robot_model import TOOL_SITE, arm_qpos_ids
from placectl.sim.rollout import Q_SEED_RAD, Simulator
from placectl.sim.samples import SampleEvaluator
from placectl.sim.scene import JigPose, SceneConfig, compile_scene

DT = 0.008


@pytest.fixture(scope="module")
def evaluator() -> SampleEvaluator:
    return SampleEvaluator()


@pytest.fixture(scope="module")
def encoded_variants() -> dict:
    sim = Simulator()
    out = {}
    for variant in VARIANTS:
        g = generate(variant, np.random.default_rng(0), simulator=sim)
        result = encode_demo(
            write_demo(g.t_s, g.pose, fmt="ur", rng=np.random.default_rng(1), quirks={"flip"}),
            EncodeOptions(denoise=False),  # the thesis's variants (8.2.2-8.2.5): the recording fitted as it is
        )
        out[variant] = (g, sequence_from_model(result.sequence), np.asarray(result.demo.positions))
    return out


@pytest.mark.parametrize("jig", [JigPose(), JigPose().moved((0.02, 0, 0)), JigPose((0.4, -0.25, 0.12), 0.4)])
def test_every_scene_compiles_and_steps_without_warnings(jig):
    model = compile_scene(SceneConfig(jig_pose=jig))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    for _ in range(500):
        mujoco.mj_step(model, data)
    assert [w.number for w in data.warning] == [0] * len(data.warning)
    assert np.all(np.isfinite(data.qpos))


def test_mujoco_and_pinocchio_agree_on_the_tool_pose_in_the_scene():
    model = compile_scene()
    data = mujoco.MjData(model)
    kin = Ur5Kinematics()
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = Q_SEED_RAD + rng.uniform(-0.5, 0.5, 6)
        data.qpos[arm_qpos_ids(model)] = q
        mujoco.mj_kinematics(model, data)
        T = kin.T_base_tool0(q)
        np.testing.assert_allclose(data.site_xpos[model.site(TOOL_SITE).id], T[:3, 3], atol=1e-12)
        np.testing.assert_allclose(data.site_xmat[model.site(TOOL_SITE).id].reshape(3, 3), T[:3, :3], atol=1e-12)


DEFAULT_JIG = JigPose()


def _commanded(keys, geo, jig=DEFAULT_JIG):
    t = np.arange(0.0, keys[-1].t_s + 1.0 + 1e-9, DT)
    return tool_poses(jig, part_poses_in_jig(geo, sample_keyframes(keys, t)))


def test_hook_then_turn_places_and_a_straight_approach_does_not(evaluator):
    sim = evaluator.simulator
    geo = sim.config.scene
    hook = sim.run(_commanded(operator_keyframes(geo), geo), DT)
    assert hook.placed, hook.evaluation.reason
    assert hook.evaluation.peak_force_n < 50 and hook.warnings == 0
    straight = sim.run(_commanded(straight_keyframes(geo), geo), DT)
    assert not straight.placed
    assert "not under the latch tooth" in straight.evaluation.reason


def test_the_clean_demonstration_places_and_the_others_do_not(encoded_variants):
    expected = {"clean": True, "noisy": False, "partial": False, "shifted": False}
    for variant, (g, seq, demo) in encoded_variants.items():
        scene = SceneConfig(jig_pose=JigPose().moved(g.jig_offset_m))
        result = SampleEvaluator(scene).evaluate(seq, demo, seq.weights()[None], seq.goals()[None])[0]
        assert result.placed is expected[variant], f"{variant}: {result.reason}"
        assert result.reason or result.placed
        assert result.segment_costs.sum() == pytest.approx(result.cost)
        if variant == "clean":
            assert result.executed and result.ik_fraction == 1.0 and result.cost < 1.0
        else:
            assert result.cost >= 1000.0  # kappa: the part was not placed


def test_the_noisy_demonstration_denoised_by_default_places(encoded_variants):
    """Issue 13, point 5: the encoder's default denoising takes out what kept the thesis's noisy variant
    (8.2.3) from placing without a search."""
    g = encoded_variants["noisy"][0]
    result = encode_demo(write_demo(g.t_s, g.pose, fmt="ur"), EncodeOptions())
    assert result.fit.against == "denoised"
    seq, demo = sequence_from_model(result.sequence), np.asarray(result.demo.positions)
    placed = SampleEvaluator(SceneConfig()).evaluate(seq, demo, seq.weights()[None], seq.goals()[None])[0]
    assert placed.placed, placed.reason


def _evaluate_in_child(args):
    (variant_seed,) = args
    g = generate("clean", np.random.default_rng(variant_seed))
    result = encode_demo(write_demo(g.t_s, g.pose, fmt="ur"), EncodeOptions())
    seq = sequence_from_model(result.sequence)
    rng = np.random.default_rng(5)
    W = seq.weights()[None] + 0.02 * rng.standard_normal((2,) + seq.weights().shape)
    G = seq.goals()[None] + 0.002 * rng.standard_normal((2,) + seq.goals().shape)
    res = SampleEvaluator().evaluate(seq, np.asarray(result.demo.positions), W, G)
    return [(r.placed, r.cost, r.pose_error.tobytes(), r.tool_pose.tobytes(), r.peak_force_n) for r in res]


def test_results_are_bitwise_identical_across_processes():
    ctx = mp.get_context("spawn")
    with ctx.Pool(2) as pool:
        a, b = pool.map(_evaluate_in_child, [(0,), (0,)])
    assert a == b
    assert a == _evaluate_in_child((0,))


def test_bad_samples_come_back_failed_and_explained(evaluator, encoded_variants):
    _, seq, demo = encoded_variants["clean"]
    W = np.repeat(seq.weights()[None], 3, axis=0)
    G = np.repeat(seq.goals()[None], 3, axis=0)
    W[0, 1, 2, 3] = np.nan
    G[1, -1, 0] += 1.5  # a goal 1.5 m away: beyond the UR5's reach
    results = evaluator.evaluate(seq, demo, W, G)
    assert not results[0].placed and "not finite" in results[0].reason
    assert not results[1].executed and "end point x off by" in results[1].reason  # the pre-check: no simulation
    # with the pre-check aimed at the far goal the arm stretches out until the IK gives up, explained
    far_end = Planner.for_sequence(seq).plan(W[1:2], G[1:2], with_acc=False).pos[0, -1]
    stretched = evaluator.evaluate(seq, demo, W[1:2], G[1:2], target_end_pose=far_end)[0]
    assert stretched.executed and not stretched.placed and 0.0 < stretched.ik_fraction < 1.0
    assert "IK stopped at waypoint" in stretched.reason
    ok = evaluator.evaluate(seq, demo, W[2:3], G[2:3])[0]
    assert ok.placed  # the evaluator is unharmed by the bad samples before


def test_a_path_through_a_wrist_singularity_is_refused_with_the_waypoint(evaluator):
    # As tests/test_kinematics.py: near wrist_2 = 0 move the tool along the twist the Jacobian loses;
    # the executed prefix ends where the wrist would have to spin faster than the UR5 can.
    import pinocchio as pin

    from placectl.dmp.rotations import matrix_to_rpy

    kin = evaluator.simulator.kinematics
    q_singular = np.array(Q_SEED_RAD)
    q_singular[4] = 0.0
    jac = pin.computeFrameJacobian(kin.model, kin.data, q_singular, kin.tool_frame_id, pin.LOCAL)
    u = np.linalg.svd(jac)[0]
    q_near = q_singular + np.array([0.0, 0.0, 0.0, 0.0, 0.02, 0.0])
    T_near = kin.T_base_tool0(q_near)
    targets = [
        T_near @ pin.exp6(pin.Motion(tw)).homogeneous for tw in np.linspace(-1, 1, 201)[:, None] * 0.15 * u[:, -1]
    ]
    path = np.unwrap(np.array([np.concatenate([T[:3, 3], matrix_to_rpy(T[:3, :3])]) for T in targets]), axis=0)
    outcome = evaluator.simulator.run(path, DT)
    assert not outcome.placed and 0.0 < outcome.ik_fraction < 1.0
    assert "speed" in outcome.ik_reason and "waypoint" in outcome.ik_reason, outcome.ik_reason
    assert outcome.warnings == 0
