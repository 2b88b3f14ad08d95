"""``--tcp`` (issue 13, point 2): the recorded poses are TCP poses; the DMPs encode them, the simulation
and the export turn them into flange poses (T_base_tool0 = T_base_tcp inv(T_tool0_tcp)), the gripper in
the scene follows the TCP and the URScript sets it.

The laws: the bundled clean demonstration (tool0 poses) rewritten as the poses of the suction cup's tip
(the TCP of the default gripper) reads back to the same flange poses to 1e-9, encodes to DMPs that drive
the flange along the same path (to the fit's error) and places as the original; declared with a TCP
tilted 3 degrees about x (the same cup tip, the flange turned against it) the part is placed the same,
so the rotation is applied where it should be."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
import pytest
from pydantic import ValidationError
from scipy.spatial.transform import Rotation

from placectl.cli.option_flags import flag_of, options_from_flags
from placectl.dmp.dmp import sequence_digest
from placectl.dmp.pipeline import encode_demo
from placectl.dmp.plan import Planner
from placectl.dmp.reach_check import ur5_reach_check
from placectl.dmp.reading import load_demo
from placectl.errors import OptionError
from placectl.robot_program import ProgramInfo, trajectory_json, urscript_movel, urscript_servoj
from placectl.scenes.description import default_scene
from placectl.schemas.convert_dmp import sequence_from_model, sequence_to_model
from placectl.schemas.convert_problem import problem_from_model, problem_to_model
from placectl.schemas.convert_sim import scene_config_from_model, scene_to_model
from placectl.schemas.encode import EncodeOptions, ReadOptions
from placectl.schemas.options import JobOptions
from placectl.search.job import encode_options_of, problem_of, spec_from_options
from placectl.search.problem import PRESS_M
from placectl.sim.joint_trajectory import joint_trajectory
from placectl.sim.kinematics import Ur5Kinematics
from placectl.sim.placement_path import placed_tool_pose
from placectl.sim.poses import T_from_xyzrpy
from placectl.sim.rollout import Simulator
from placectl.sim.rollout_problem import RolloutProblem
from placectl.sim.scene import JigPose, SceneConfig, T_tool0_part, compile_scene
from placectl.sim.tool_poses import tcp_of_tool0, tool0_transforms
from placectl.ur5.tcp import T_tool0_tcp, tcp_from_tool0, tool0_from_tcp

DEFAULT_CUP_TIP_M = default_scene().gripper_tcp[2]

DEMO = Path(__file__).resolve().parents[1] / "placectl" / "examples" / "demo_clean.csv"
CUP_TIP = (0.0, 0.0, DEFAULT_CUP_TIP_M, 0.0, 0.0, 0.0)  # the default gripper's cup tip: 0.0565 m below tool0
TILTED = (0.0, 0.0, DEFAULT_CUP_TIP_M, np.radians(3.0), 0.0, 0.0)
TCPS = {"cup tip": CUP_TIP, "tilted 3 deg about x": TILTED}


def transforms(xyz: np.ndarray, rotvec: np.ndarray) -> np.ndarray:
    T = np.zeros((xyz.shape[0], 4, 4))
    T[:, :3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    T[:, :3, 3] = xyz
    T[:, 3, 3] = 1.0
    return T


@pytest.fixture(scope="module")
def cup_tip_demo() -> tuple[bytes, np.ndarray]:
    """demo_clean.csv's tool0 poses as the cup tip's (T_base_tool0 T_tool0_tcp, written at full precision),
    and the original flange poses (N, 4, 4)."""
    rows = np.loadtxt(DEMO.read_text().splitlines()[1:], delimiter=",")
    flange = transforms(rows[:, 1:4], rows[:, 4:])
    tip = tcp_from_tool0(flange, CUP_TIP)
    rotvec = Rotation.from_matrix(tip[:, :3, :3]).as_rotvec()
    lines = ["timestamp,x,y,z,rx,ry,rz"]
    lines += [",".join(repr(float(v)) for v in (t, *p, *r)) for t, p, r in zip(rows[:, 0], tip[:, :3, 3], rotvec)]
    return ("\n".join(lines) + "\n").encode(), flange


def test_the_tcp_option_is_checked_and_reaches_every_command() -> None:
    assert ReadOptions().tcp is None and ReadOptions(tcp=TILTED).tcp == TILTED
    for bad in [(0, 0, 0.6, 0, 0, 0), (0.3, 0.3, 0.3, 0, 0, 0), (0, 0, 0.1, 3.2, 0, 0), (0, 0, float("nan"), 0, 0, 0)]:
        with pytest.raises(ValidationError, match=r"\|X,Y,Z\| <= 0.5 m, \|RX,RY,RZ\| <= pi"):
            ReadOptions(tcp=bad)
    assert JobOptions(tcp=TILTED).read_options().tcp == TILTED  # learn and submit read with it
    flags = {n: flag_of(n, i) for n, i in JobOptions.model_fields.items()}
    assert options_from_flags(JobOptions, flags, {"tcp": "0, 0, 0.1, 0, 0, 0.5"}).tcp == (0, 0, 0.1, 0, 0, 0.5)
    with pytest.raises(
        OptionError, match=r"^--tcp: must be X,Y,Z,RX,RY,RZ: the TCP in the flange.s frame .* \(got \[0.0, 0.0, 0.6, "
    ):
        options_from_flags(JobOptions, flags, {"tcp": "0,0,0.6,0,0,0"})
    with pytest.raises(OptionError, match=r"^--tcp expects 6 comma-separated numbers"):
        options_from_flags(JobOptions, flags, {"tcp": "0,0,0.1"})


def test_tcp_transforms_are_inverse_and_the_flange_is_untouched() -> None:
    pose = np.array([[0.4, -0.2, 0.3, 3.0, 0.1, -0.4], [0.5, 0.1, 0.2, -2.9, 0.3, 1.0]])
    np.testing.assert_array_equal(tool0_transforms(pose, None), T_from_xyzrpy(pose))  # bit for bit
    T = T_from_xyzrpy(pose)
    np.testing.assert_allclose(tool0_from_tcp(tcp_from_tool0(T, TILTED), TILTED), T, atol=1e-15)
    np.testing.assert_allclose(T_tool0_tcp(TILTED)[:3, :3], Rotation.from_rotvec(TILTED[3:]).as_matrix(), atol=1e-15)
    quat = Rotation.from_matrix(T[:, :3, :3]).as_quat(scalar_first=True)
    pos_tcp, quat_tcp = tcp_of_tool0(T[:, :3, 3], quat, TILTED)
    expect = tcp_from_tool0(T, TILTED)
    np.testing.assert_allclose(pos_tcp, expect[:, :3, 3], atol=1e-15)
    np.testing.assert_allclose(
        Rotation.from_quat(quat_tcp, scalar_first=True).as_matrix(), expect[:, :3, :3], atol=1e-14
    )


def test_the_gripper_follows_the_tcp_and_the_default_is_the_cup_tip() -> None:
    np.testing.assert_allclose(T_tool0_part(None, CUP_TIP), T_tool0_part(), rtol=0, atol=1e-15)
    T_tcp_part = np.linalg.inv(T_tool0_tcp(TILTED)) @ T_tool0_part(
        None, TILTED
    )  # the part hangs from the TCP as always
    np.testing.assert_allclose(T_tcp_part, np.linalg.inv(T_tool0_tcp(CUP_TIP)) @ T_tool0_part(), atol=1e-15)
    model = compile_scene(SceneConfig(tcp=TILTED))
    cup = model.geom("gripper_cup")  # a cylinder: its axis is its frame's z, half its length size[1]
    axis = Rotation.from_quat(cup.quat, scalar_first=True).as_matrix()[:, 2] * float(cup.size[1])
    assert min(np.abs(cup.pos + sign * axis - TILTED[:3]).max() for sign in (1, -1)) < 1e-9  # its tip at the TCP
    np.testing.assert_allclose(abs(axis @ T_tool0_tcp(TILTED)[:3, 2]) * 2, DEFAULT_CUP_TIP_M, atol=1e-12)  # along z
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data)
    assert [w.number for w in data.warning] == [0] * len(data.warning)


def test_the_known_target_is_the_tcps_pose_of_the_same_placed_part() -> None:
    geo, jig = default_scene(), JigPose(default_scene().fixture_pos_m)
    part = T_from_xyzrpy(placed_tool_pose(geo, jig)) @ T_tool0_part()
    for tcp in TCPS.values():
        target = placed_tool_pose(geo, jig, tcp)
        np.testing.assert_allclose(tool0_transforms(target, tcp) @ T_tool0_part(None, tcp), part, atol=1e-12)


def test_the_tcp_crosses_the_wire_with_the_sequence_and_the_scene(cup_tip_demo) -> None:
    result = encode_demo(cup_tip_demo[0], EncodeOptions(read=ReadOptions(tcp=TILTED)))
    seq = sequence_from_model(result.sequence)
    assert seq.tcp == TILTED and sequence_digest(sequence_from_model(sequence_to_model(seq))) == sequence_digest(seq)
    assert sequence_digest(replace(seq, tcp=None)) != sequence_digest(seq)
    config = SceneConfig(tcp=TILTED)
    assert scene_config_from_model(scene_to_model(config)) == config != SceneConfig()


def test_a_job_learns_with_the_tcp_its_gripper_and_target(cup_tip_demo) -> None:
    """JobOptions.tcp -> the encoding -> the problem (its scene, the known target) -> the sim worker's wire."""
    spec = spec_from_options(JobOptions(tcp=TILTED))
    problem = problem_of(encode_demo(cup_tip_demo[0], encode_options_of(spec)), spec)
    assert problem.sequence.tcp == problem.scene.tcp == TILTED
    target = placed_tool_pose(problem.scene.scene, problem.scene.jig_pose, TILTED)
    np.testing.assert_allclose(problem.target_end_pose, target - [0, 0, PRESS_M, 0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(problem.sequence.segments[-1].goal, problem.target_end_pose, atol=0)
    core = RolloutProblem(problem.sequence, problem.demo_pose, problem.target_end_pose, problem.scene)
    sent = problem_from_model(problem_to_model(core))
    assert sent.scene == problem.scene and sent.sequence.tcp == TILTED


@pytest.mark.parametrize("name", TCPS)
def test_cup_tip_poses_read_back_to_the_flange_to_1e_9(cup_tip_demo, name: str) -> None:
    """Read without the still-trim (which measures the TCP's own speed, so its bounds can move by a
    sample), the TCP poses read with --tcp give the flange the file implies: the original's for the cup
    tip, the original's turned about the cup tip for the tilted TCP."""
    data, flange = cup_tip_demo
    tcp = TCPS[name]
    read = ReadOptions(tcp=tcp, trim=False)
    demo = load_demo(data, read, pose_check=ur5_reach_check(tcp))
    original = load_demo(DEMO.read_bytes(), ReadOptions(trim=False))
    expect = T_from_xyzrpy(original.pose) @ T_tool0_tcp(CUP_TIP) @ np.linalg.inv(T_tool0_tcp(tcp))
    np.testing.assert_allclose(tool0_transforms(demo.pose, tcp), expect, rtol=0, atol=1e-9)
    np.testing.assert_allclose(T_from_xyzrpy(original.pose)[0], flange[0], atol=1e-9)
    seq_tcp = sequence_from_model(encode_demo(data, EncodeOptions(read=read)).sequence)
    seq = sequence_from_model(encode_demo(DEMO.read_bytes(), EncodeOptions(read=ReadOptions(trim=False))).sequence)
    assert [s.end_s for s in seq_tcp.segments] == [s.end_s for s in seq.segments]
    plan_tcp = Planner.for_sequence(seq_tcp).plan(with_acc=False).pos[0]
    plan = Planner.for_sequence(seq).plan(with_acc=False).pos[0]
    flange_error = tool0_transforms(plan_tcp, tcp) - T_from_xyzrpy(plan) @ T_tool0_tcp(CUP_TIP) @ np.linalg.inv(
        T_tool0_tcp(tcp)
    )
    assert np.abs(flange_error).max() < 2e-5  # the two fits' errors (measured 5.2e-6 m)


@pytest.fixture(scope="module")
def placements(cup_tip_demo) -> dict:
    """One short simulation each: the original, and the cup tip's poses with each TCP."""
    out = {}
    for name, data, tcp in [("original", DEMO.read_bytes(), None)] + [(n, cup_tip_demo[0], t) for n, t in TCPS.items()]:
        seq = sequence_from_model(encode_demo(data, EncodeOptions(read=ReadOptions(tcp=tcp))).sequence)
        plan = Planner.for_sequence(seq).plan(with_acc=False).pos[0]
        out[name] = (seq, Simulator(SceneConfig(tcp=tcp)).run(plan, seq.dt_s), plan)
    return out


@pytest.mark.parametrize("name", TCPS)
def test_the_same_placement_with_the_tcp(placements, name: str) -> None:
    _, original, _ = placements["original"]
    seq, outcome, plan = placements[name]
    assert original.placed and outcome.placed and outcome.ik_fraction == 1.0
    error, error_0 = outcome.evaluation.pose_error, original.evaluation.pose_error
    np.testing.assert_allclose(error[:3], error_0[:3], atol=1e-5)  # the part in the jig frame [m]
    np.testing.assert_allclose(error[3:], error_0[3:], atol=1e-4)  # [rad]
    np.testing.assert_allclose(outcome.tool_pos_m[-1], plan[-1, :3], atol=1e-3)  # the executed pose is the TCP's
    q_0, q = placements["original"][1].q_rad, outcome.q_rad
    turned = Rotation.from_matrix(
        tool0_transforms(plan[-1:], seq.tcp)[0, :3, :3].T @ T_from_xyzrpy(placements["original"][2][-1])[:3, :3]
    ).magnitude()
    assert turned == pytest.approx(np.linalg.norm(seq.tcp[3:]), abs=1e-3)  # the flange turned by the TCP's tilt
    assert (np.abs(q[-1] - q_0[-1]).max() > 0.01) == (name != "cup tip")


def test_the_export_sets_the_tcp_and_writes_its_poses(placements) -> None:
    seq, _, plan = placements["tilted 3 deg about x"]
    kin = Ur5Kinematics()
    traj = joint_trajectory(seq, kin, dt_s=seq.dt_s)
    assert traj.tcp == TILTED
    np.testing.assert_allclose(traj.T_base_tcp[:, :3, 3], plan[:, :3], atol=1e-6)  # the TCP's, not the flange's
    np.testing.assert_allclose(traj.T_base_tcp, T_from_xyzrpy(plan), atol=1e-6)
    tcp_text = "0.00000000, 0.00000000, 0.05650000, 0.05235988, 0.00000000, 0.00000000"
    movel = urscript_movel(traj, ProgramInfo("j1"))
    assert f"  set_tcp(p[{tcp_text}])" in movel.splitlines()
    assert f"poses are the TCP p[{tcp_text}] (in the flange's frame)" in movel
    servoj = urscript_servoj(traj, ProgramInfo("j1"))
    assert "set_tcp" not in servoj and f"the TCP p[{tcp_text}]" in servoj  # joints: the TCP only in comments
    assert f'"tcp": "the TCP p[{tcp_text}] (in the flange\'s frame)"' in trajectory_json(traj, ProgramInfo("j1"))
