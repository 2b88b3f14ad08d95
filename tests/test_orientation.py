"""Unit-quaternion orientation (``--orientation quat``, placectl/dmp/orientation.py): the laws of the chart
r = Log(q q_ref^-1) and of DMPs in it, beside the thesis's roll-pitch-yaw.

Pure numpy but for one short learning job (the bundled noisy demonstration places at its first rollout)."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from placectl.cli.app import main
from placectl.dmp.dmp import DmpConstants, DmpSegment, DmpSequence, basis_centers_widths
from placectl.dmp.orientation import MAX_CHART_ANGLE_RAD, QUAT_DOFS, RPY_CHART, PoseChart, chart_of
from placectl.dmp.pipeline import demo_chart, encode_demo, encode_pose, reference_pose, reproduction_rms
from placectl.dmp.plan import Planner
from placectl.dmp.pose import ANGLE_DOFS, POSE_UNITS
from placectl.dmp.reading import load_demo
from placectl.dmp.rotations import quat_angle, quat_multiply, quat_normalize, rotvec_to_quat
from placectl.dmp.synthetic import human_like_pose, write_demo
from placectl.errors import DemoError, ExitCode, ShapeError
from placectl.robot_program import ProgramInfo, urscript_servoj
from placectl.schemas.convert_dmp import sequence_from_model, sequence_to_model
from placectl.schemas.convert_problem import problem_from_model, problem_to_model
from placectl.schemas.dmp import DmpSequenceModel
from placectl.schemas.encode import EncodeOptions
from placectl.schemas.options import JobOptions
from placectl.schemas.read_options import ReadOptions
from placectl.search import checkpoint
from placectl.search.job import problem_of, run_job, spec_from_options
from placectl.search.problem_state import problem_from_doc, problem_to_doc
from placectl.search.state_fields import Fields
from placectl.sim.joint_trajectory import executable_joint_trajectory
from placectl.sim.kinematics import Ur5Kinematics
from placectl.sim.poses import T_base_tool_of, T_from_xyzrpy
from placectl.sim.rollout_problem import RolloutProblem

EXAMPLES = Path(__file__).resolve().parents[1] / "placectl" / "examples"
QUAT = EncodeOptions(orientation="quat")
RPY = EncodeOptions(orientation="rpy")


def _random_quats(rng: np.random.Generator, n: int) -> np.ndarray:
    return quat_normalize(rng.normal(size=(n, 4)))


def _geodesic_error(data: bytes, options: EncodeOptions) -> np.ndarray:
    """(P,) angle [rad] between the demonstration's orientations and its DMP reproduction's."""
    demo = load_demo(data, options.read)
    result = encode_demo(data, options)
    seq = sequence_from_model(result.sequence)
    plan = Planner.for_sequence(seq).plan(with_acc=False).pos[0]
    return quat_angle(demo.quat, chart_of(seq).quat_of(plan))


def _through_pitch(pitch_from_deg: float, pitch_to_deg: float) -> bytes:
    """A 6 s placement whose tool turns about base y through pitch_from..pitch_to (past +-90 deg), with a
    little roll and yaw, as a quaternion file."""
    t, pose = human_like_pose(np.random.default_rng(3), duration_s=6.0)
    u = t / t[-1]
    s = u**3 * (10 - 15 * u + 6 * u**2)
    pose[:, 3] = 0.2 * np.sin(2 * np.pi * u)
    pose[:, 4] = np.radians(pitch_from_deg + (pitch_to_deg - pitch_from_deg) * s)
    pose[:, 5] = 0.3 * s
    return write_demo(t, pose, fmt="quat")


def test_chart_maps_back_and_forth() -> None:
    rng = np.random.default_rng(0)
    q_ref = _random_quats(rng, 1)[0]
    chart = PoseChart("quat", q_ref)
    rotvec = rng.normal(size=(50, 3))
    rotvec *= (rng.uniform(0, MAX_CHART_ANGLE_RAD, 50) / np.linalg.norm(rotvec, axis=1))[:, None]
    q = quat_multiply(rotvec_to_quat(rotvec), q_ref)
    coords = chart.from_quat(rng.normal(size=(50, 3)), q)
    np.testing.assert_allclose(coords[:, ANGLE_DOFS], rotvec, atol=1e-12)
    assert np.all(quat_angle(chart.quat_of(coords), q) < 1e-12)
    np.testing.assert_allclose(np.linalg.norm(coords[:, ANGLE_DOFS], axis=1), quat_angle(q, q_ref[None]), atol=1e-12)
    # the rpy chart is T_from_xyzrpy, bit for bit; the quat chart builds the same transform of the same pose
    pose = np.column_stack([rng.normal(size=(50, 3)), rng.uniform(-3, 3, (50, 3))])
    assert np.array_equal(T_base_tool_of(pose, RPY_CHART), T_from_xyzrpy(pose))
    np.testing.assert_allclose(T_base_tool_of(chart.from_xyzrpy(pose), chart), T_from_xyzrpy(pose), atol=1e-12)


def test_chart_distance_is_the_rotation_angle_to_first_order_and_never_less() -> None:
    rng = np.random.default_rng(1)
    chart = PoseChart("quat", _random_quats(rng, 1)[0])
    qa, qb = _random_quats(rng, 400), _random_quats(rng, 400)
    ra = chart.from_quat(np.zeros((400, 3)), qa)[:, ANGLE_DOFS]
    rb = chart.from_quat(np.zeros((400, 3)), qb)[:, ANGLE_DOFS]
    near = np.linalg.norm(ra, axis=1) < MAX_CHART_ANGLE_RAD
    assert np.all(np.linalg.norm(ra - rb, axis=1)[near] >= quat_angle(qa, qb)[near] - 1e-12)
    small = quat_multiply(rotvec_to_quat(1e-4 * rng.normal(size=(400, 3))), qa)  # a small turn of each qa
    rs = chart.from_quat(np.zeros((400, 3)), small)[:, ANGLE_DOFS]
    ratio = np.linalg.norm(rs - ra, axis=1) / quat_angle(qa, small)
    bound = (np.linalg.norm(ra, axis=1) / 2) / np.sin(np.linalg.norm(ra, axis=1) / 2)  # Exp's largest stretch
    assert np.all(ratio[near] >= 1 - 1e-3) and np.all(ratio[near] <= bound[near] * (1 + 1e-3))


def _one_dmp(x0: np.ndarray, goal: np.ndarray, q_ref: np.ndarray, weights: np.ndarray, tau_s: float, end_s: float):
    constants = DmpConstants()
    centers, widths = basis_centers_widths(constants)
    seg = DmpSegment(0.0, end_s, tau_s, x0, goal, weights, centers, widths, constants.K, constants.D, constants.alpha)
    return DmpSequence(
        (seg,),
        x0,
        np.zeros(6),
        0.008,
        QUAT_DOFS,
        POSE_UNITS,
        "ur_base",
        "traj",
        "0" * 64,
        orientation="quat",
        q_ref=q_ref,
    )


def test_a_quat_dmp_converges_to_its_goal_quaternion_and_a_new_goal_turns_its_end() -> None:
    rng = np.random.default_rng(2)
    for q_ref, q_start, q_goal in zip(*(_random_quats(rng, 5) for _ in range(3))):
        q_goal = quat_multiply(rotvec_to_quat(0.8 * quat_normalize(rng.normal(size=4))[1:]), q_ref)
        q_start = quat_multiply(rotvec_to_quat(1.2 * quat_normalize(rng.normal(size=4))[1:]), q_ref)
        chart = PoseChart("quat", q_ref)
        x0, goal = chart.from_quat(np.zeros(3), q_start), chart.from_quat(np.ones(3), q_goal)
        weights = 20.0 * rng.normal(size=(6, 15))  # any forcing term: it vanishes with the phase
        seq = _one_dmp(x0, goal, q_ref, weights, tau_s=1.0, end_s=6.0)  # s(6 tau) = 1e-12
        plan = Planner.for_sequence(seq).plan(with_acc=False).pos[0]
        assert quat_angle(chart.quat_of(plan[-1]), q_goal) < 1e-8
        assert quat_angle(chart.quat_of(plan[0]), q_start) < 1e-12
        # the goal turned by 0.1 rad about base z: the movement ends turned so, and starts where it did
        turn = rotvec_to_quat(np.array([0.0, 0.0, 0.1]))
        new_goal = goal.copy()
        new_goal[ANGLE_DOFS] = chart.from_quat(np.zeros(3), quat_multiply(turn, q_goal))[ANGLE_DOFS]
        moved = Planner.for_sequence(seq).plan(goals=new_goal[None]).pos[0]
        assert quat_angle(chart.quat_of(moved[-1]), quat_multiply(turn, q_goal)) < 1e-8
        assert abs(quat_angle(chart.quat_of(moved[-1]), chart.quat_of(plan[-1])) - 0.1) < 1e-8
        np.testing.assert_array_equal(moved[0], plan[0])


def test_a_quat_encoding_reproduces_its_demonstration() -> None:
    t, pose = human_like_pose(np.random.default_rng(0))
    data = write_demo(t, pose, fmt="ur")
    result = encode_demo(data, QUAT)
    assert result.sequence.dofs == list(QUAT_DOFS) and result.sequence.orientation == "quat"
    assert max(result.rms.values()) < 1e-3
    error = _geodesic_error(data, QUAT)
    assert float(np.sqrt(np.mean(error**2))) < 1e-4 and float(error.max()) < 1e-3
    # its q_ref is the placement: the demonstration's end is the chart's origin
    np.testing.assert_allclose(np.asarray(result.demo.positions)[-1, ANGLE_DOFS], 0.0, atol=1e-12)
    assert float(np.sqrt(np.mean(_geodesic_error(data, RPY) ** 2))) < 1e-4  # far from pitch 90: both fit


@pytest.mark.parametrize(("pitch_from", "pitch_to"), [(60.0, 120.0), (-60.0, -120.0), (80.0, 95.0)])
def test_through_pitch_90_quat_encodes_with_small_geodesic_error_where_rpy_does_not(pitch_from, pitch_to) -> None:
    data = _through_pitch(pitch_from, pitch_to)
    quat_err = _geodesic_error(data, QUAT)
    rpy_err = _geodesic_error(data, RPY)
    assert float(np.sqrt(np.mean(quat_err**2))) < 5e-4 and float(quat_err.max()) < 2e-3
    assert float(rpy_err.max()) > 10 * float(quat_err.max())


def test_roll_crossing_pi_encodes_in_quat_mode_no_worse_than_rpy() -> None:
    t, pose = human_like_pose(np.random.default_rng(5))
    pose[:, 3] = np.pi + 0.25 * np.sin(2 * np.pi * t / t[-1])  # the tool down, roll across +-pi and back
    data = write_demo(t, pose, fmt="ur")
    quat_err, rpy_err = _geodesic_error(data, QUAT), _geodesic_error(data, RPY)
    assert float(np.sqrt(np.mean(quat_err**2))) < 5e-4
    assert float(np.sqrt(np.mean(quat_err**2))) <= 1.5 * float(np.sqrt(np.mean(rpy_err**2)))


def test_a_demonstration_turning_beyond_the_chart_is_refused_in_one_line() -> None:
    t, pose = human_like_pose(np.random.default_rng(0), duration_s=4.0)
    pose[:, 5] = np.linspace(0.0, np.radians(170.0), t.size)  # yaw through 170 deg: over 0.9 pi from the end
    with pytest.raises(DemoError, match=r"demo.csv: at t = 0.000 s the tool is turned 1[67]\d.\d deg") as err:
        encode_demo(write_demo(t, pose, fmt="ur"), QUAT, source="demo.csv")
    assert "\n" not in str(err.value) and err.value.exit_code == 3
    encode_demo(write_demo(t, pose, fmt="ur"), RPY)  # roll-pitch-yaw has no such limit


def test_the_wire_keeps_mode_and_q_ref_and_refuses_what_does_not_fit() -> None:
    data = (EXAMPLES / "demo_clean.csv").read_bytes()
    model = encode_demo(data, QUAT).sequence
    seq = sequence_from_model(DmpSequenceModel.model_validate_json(model.model_dump_json()))
    assert seq.orientation == "quat" and seq.dofs == QUAT_DOFS
    assert np.array_equal(seq.q_ref, model.q_ref) and abs(np.linalg.norm(seq.q_ref) - 1) < 1e-12
    assert sequence_to_model(seq).model_dump_json() == model.model_dump_json()
    rpy = sequence_from_model(encode_demo(data, RPY).sequence)
    assert rpy.orientation == "rpy" and sequence_to_model(rpy).q_ref is None
    fields = model.model_dump()
    for bad in ({"q_ref": None}, {"q_ref": np.array([1.0, 0.0, 0.0, 0.1])}, {"orientation": "euler"}):
        with pytest.raises(ValueError):
            DmpSequenceModel(**{**fields, **bad})
    with pytest.raises(ShapeError, match="dofs x, y, z, rx, ry, rz"):
        replace(rpy, orientation="quat")
    with pytest.raises(ShapeError, match="identity"):
        replace(rpy, q_ref=seq.q_ref)
    # a rollout problem of a quat job crosses the wire with its chart and its chart-coordinate demo
    problem = problem_of(encode_demo(data, QUAT), spec_from_options(JobOptions(orientation="quat")))
    rollout = RolloutProblem(problem.sequence, problem.demo_pose, problem.target_end_pose)
    back = problem_from_model(problem_to_model(rollout))
    assert back.sequence.orientation == "quat" and np.array_equal(back.sequence.q_ref, seq.q_ref)
    assert np.array_equal(back.demo_pose, rollout.demo_pose)
    doc = checkpoint.loads(checkpoint.dumps({"problem": problem_to_doc(problem)}))  # as a learner's checkpoint holds it
    resumed = problem_from_doc(Fields(doc["problem"], "problem"))
    assert resumed.sequence.orientation == "quat" and np.array_equal(resumed.sequence.q_ref, seq.q_ref)


def test_the_known_target_is_the_same_pose_in_both_charts() -> None:
    data = (EXAMPLES / "demo_noisy.csv").read_bytes()
    problems = {
        o: problem_of(encode_demo(data, EncodeOptions(orientation=o, smooth_s=0.6)), spec_from_options(JobOptions()))
        for o in ("rpy", "quat")
    }
    T_rpy = T_base_tool_of(problems["rpy"].target_end_pose, RPY_CHART)
    T_quat = T_base_tool_of(problems["quat"].target_end_pose, chart_of(problems["quat"].sequence))
    np.testing.assert_allclose(T_quat, T_rpy, atol=1e-12)
    goal = problems["quat"].sequence.segments[-1].goal
    assert np.array_equal(goal, problems["quat"].target_end_pose)
    assert float(np.linalg.norm(goal[ANGLE_DOFS])) < math.radians(5)  # the placement is near q_ref


def test_learn_with_quat_places_the_noisy_demonstration_and_exports_it() -> None:
    options = JobOptions(orientation="quat", budget=20, seed=0)
    outcome = run_job((EXAMPLES / "demo_noisy.csv").read_bytes(), spec_from_options(options))
    assert outcome.learned_rollout.placed and outcome.result.first_placed_rollout is not None
    learned = outcome.learned
    assert learned.orientation == "quat" and np.array_equal(learned.q_ref, outcome.initial.q_ref)
    # the export's joints reach the plan's poses, mapped by the one plan-to-transform function
    kin = Ur5Kinematics()
    traj = executable_joint_trajectory(learned, kin)
    plan = Planner.for_sequence(learned).plan(with_acc=False).pos[0]
    np.testing.assert_allclose(traj.T_base_tcp[-1], T_base_tool_of(plan[-1], chart_of(learned)), atol=1e-6)
    script = urscript_servoj(traj, ProgramInfo(job_id="quat"))
    assert script.count("servoj([") == traj.n_samples  # one per sample, then the hold on placectl_q_end


def test_the_orientation_flag_of_encode_and_learn(capsys) -> None:
    demo = str(EXAMPLES / "demo_clean.csv")
    assert main(["encode", demo, "--orientation", "quat", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["dofs"] == list(QUAT_DOFS) and set(summary["rms"]) == set(QUAT_DOFS)
    assert summary["orientation"] == "quat" and len(summary["q_ref"]) == 4
    assert main(["encode", demo, "--orientation", "euler"]) == ExitCode.BAD_INPUT
    assert "orientation" in capsys.readouterr().err
    assert main(["learn", demo, "--orientation", "euler"]) == ExitCode.BAD_INPUT
    assert "--orientation must be one of auto, rpy, quat" in capsys.readouterr().err


def test_the_real_meca500_recording_through_pitch_90_fits_in_quat_mode() -> None:
    """tests/data/recordings/meca500_movejoints.csv (source and licence: tests/test_real_recordings.py), whose tool
    passes within 10 deg of pitch 90 deg: roll and yaw miss 0.01 rad RMS in rpy (0.27 rad); in quat every DoF
    meets it and the geodesic error is 30x smaller. Its poses are a Meca500's, in its own base frame, which
    ``encode`` refuses as out of a UR5's reach: read and fitted here without the reach check, as
    tests/test_real_recordings.py does."""
    data = (Path(__file__).parent / "data" / "recordings" / "meca500_movejoints.csv").read_bytes()
    columns = ["timestamp", "x", "y", "z", "roll", "pitch", "yaw", "_", "_", "_"]
    read = ReadOptions(columns=columns, length_unit="mm", angle_unit="deg", time_unit="us", euler_order="xyz")
    demo = load_demo(data, read)
    rms, error = {}, {}
    for orientation in ("quat", "rpy"):
        options = EncodeOptions(read=read, orientation=orientation)
        chart = demo_chart(demo, options)
        seq = encode_pose(demo, options, chart)
        rms[orientation] = reproduction_rms(seq, reference_pose(demo, options, chart))
        error[orientation] = quat_angle(demo.quat, chart.quat_of(Planner.for_sequence(seq).plan().pos[0]))
    assert rms["quat"].max() < 0.01 and rms["rpy"][[3, 5]].min() > 0.1  # roll and yaw miss in rpy
    assert float(np.sqrt(np.mean(error["quat"] ** 2))) * 10 < float(np.sqrt(np.mean(error["rpy"] ** 2)))


def test_a_quat_job_with_a_tcp_places_the_cup_tips_demonstration() -> None:
    """The clean demonstration's tool0 poses written as the default cup tip's (TCP 0, 0, 0.0565 m: the gripper the
    scene has anyway), learned with --tcp and --orientation quat: the TCP and the chart meet in one conversion
    (sim/tool_poses.py tool0_transforms) and the job places at its first rollout, as its rpy twin does."""
    from scipy.spatial.transform import Rotation

    from placectl.scenes.description import default_scene

    DEFAULT_CUP_TIP_M = default_scene().gripper_tcp[2]
    from placectl.ur5.tcp import tcp_from_tool0

    cup_tip = (0.0, 0.0, DEFAULT_CUP_TIP_M, 0.0, 0.0, 0.0)
    rows = np.loadtxt((EXAMPLES / "demo_clean.csv").read_text().splitlines()[1:], delimiter=",")
    flange = np.tile(np.eye(4), (rows.shape[0], 1, 1))
    flange[:, :3, :3], flange[:, :3, 3] = Rotation.from_rotvec(rows[:, 4:]).as_matrix(), rows[:, 1:4]
    tip = tcp_from_tool0(flange, cup_tip)
    rotvec = Rotation.from_matrix(tip[:, :3, :3]).as_rotvec()
    lines = ["timestamp,x,y,z,rx,ry,rz"] + [
        ",".join(repr(float(v)) for v in (t, *p, *r)) for t, p, r in zip(rows[:, 0], tip[:, :3, 3], rotvec)
    ]
    data = ("\n".join(lines) + "\n").encode()
    outcome = run_job(data, spec_from_options(JobOptions(tcp=cup_tip, orientation="quat", budget=5)))
    assert outcome.learned.tcp == cup_tip and outcome.learned.orientation == "quat"
    assert outcome.learned_rollout.placed and outcome.result.first_placed_rollout == 1


def test_auto_writes_quaternions_only_where_pitch_comes_near_90_deg() -> None:
    """--orientation auto (the default): a recording whose pitch stays far from +-90 deg is encoded exactly
    as rpy encodes it; one that comes within 10 deg is encoded exactly as quat does, and a note says so."""
    assert EncodeOptions().orientation == "auto" and JobOptions().orientation == "auto"
    far = write_demo(*human_like_pose(np.random.default_rng(4), duration_s=6.0), fmt="ur")
    auto_far, rpy_far = encode_demo(far, EncodeOptions()), encode_demo(far, RPY)
    assert (
        auto_far.sequence.orientation == "rpy"
        and auto_far.sequence.model_dump_json() == rpy_far.sequence.model_dump_json()
    )
    assert not any(n.startswith("--orientation auto") for n in auto_far.read.notes)
    near = _through_pitch(75.0, 85.0)
    auto_near, quat_near = encode_demo(near, EncodeOptions()), encode_demo(near, QUAT)
    assert (
        auto_near.sequence.orientation == "quat"
        and auto_near.sequence.model_dump_json() == quat_near.sequence.model_dump_json()
    )
    assert "--orientation auto: quaternion DMPs (pitch reaches 85.0 deg)" in auto_near.read.notes
    below = _through_pitch(60.0, 79.0)
    assert encode_demo(below, EncodeOptions()).sequence.orientation == "rpy"
