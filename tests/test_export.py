"""``placectl export``: the learned trajectory as URScript, joints CSV and JSON, and its refusals.

A real job's result is made offline: ``run_job`` (the learner's steps, locally) on the bundled clean
demonstration with a budget of one rollout (it places at the first), stored as the learner service stores
it (services/learner/service.py: format, job_id, summary, learned, initial, best_theta, history). Most
tests export it with ``--result PATH`` through the CLI's ``main(argv)``; one runs ``placectl learn --out``
for its file layout, one goes through a router and a gateway (real processes) with a stand-in learner.
"""

from __future__ import annotations

import csv
import io
import json
import re
import subprocess
import sys
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from placectl.cli.app import main
from placectl.dmp.plan import Planner
from placectl.errors import ExitCode
from placectl.robot_program import MOVEL_SPACING_RAD, blend_radii, pose_rotvec
from placectl.schemas.convert_dmp import sequence_to_model
from placectl.schemas.jobs import JobOptions
from placectl.search.job import run_job, spec_from_options
from placectl.sim.ik_types import Q_SEED_RAD, IkOptions
from placectl.sim.joint_trajectory import (
    UR_SERVO_DT_S,
    IkFailedError,
    JointSpeedError,
    check_joint_speeds,
    joint_trajectory,
)
from placectl.sim.kinematics import Ur5Kinematics
from placectl.sim.poses import T_from_xyzrpy
from placectl.sim.ur5_description import JOINT_NAMES

EXAMPLES = Path(__file__).resolve().parents[1] / "placectl" / "examples"
JOB_ID = "job-0123456789abcdef"
SERVOJ = re.compile(r"^  servoj\(\[([^\]]+)\], t=([0-9.]+), lookahead_time=([0-9.]+), gain=([0-9.]+)\)$")
MOVEJ = re.compile(r"^  movej\(\[([^\]]+)\], a=([0-9.]+), v=([0-9.]+)\)$")
MOVEL = re.compile(r"^  movel\(p\[([^\]]+)\], a=([0-9.]+), v=([0-9.]+), r=([0-9.]+)\)$")


def result_document(job_id: str, outcome, options: JobOptions) -> dict:
    """The learner service's result document for a run_job outcome."""
    r = outcome.result
    summary = {
        "placed": bool(outcome.learned_rollout.placed),
        "best_cost": float(r.best_cost),
        "iterations": r.iterations,
        "rollouts": r.rollouts,
        "first_placed_rollout": r.first_placed_rollout,
        "stopped_because": r.stopped_because,
        "optimizer": options.optimizer,
        "seed": options.seed,
        "reason": outcome.learned_rollout.reason,
    }
    return {
        "format": 1,
        "job_id": job_id,
        "summary": summary,
        "learned": json.loads(sequence_to_model(outcome.learned).model_dump_json()),
        "initial": json.loads(sequence_to_model(outcome.initial).model_dump_json()),
        "best_theta": [float(v) for v in r.best_theta],
        "history": [],
    }


def learn(options: JobOptions, tmp: Path, name: str) -> SimpleNamespace:
    outcome = run_job((EXAMPLES / "demo_clean.csv").read_bytes(), spec_from_options(options))
    doc = result_document(JOB_ID, outcome, options)
    path = tmp / name / "result.json"
    path.parent.mkdir()
    path.write_text(json.dumps(doc))
    return SimpleNamespace(path=path, doc=doc, outcome=outcome, seq=outcome.learned)


@pytest.fixture(scope="module")
def job(tmp_path_factory) -> SimpleNamespace:
    return learn(JobOptions(budget=1, iterations=1, seed=3), tmp_path_factory.mktemp("export"), "clean")


@pytest.fixture(scope="module")
def kin() -> Ur5Kinematics:
    return Ur5Kinematics()


def export(capsys, *args: str) -> tuple[int, str, str]:
    code = main(["export", *args])
    out, err = capsys.readouterr()
    return code, out, err


def exported(capsys, tmp_path: Path, path: Path, *args: str, name: str = "out") -> str:
    code, out, err = export(capsys, "--result", str(path), *args, "-o", str(tmp_path / name))
    assert code == 0, err
    assert out == "" and "Traceback" not in err
    return (tmp_path / name).read_text()


def one_error_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("placectl: error: ") and "Traceback" not in err, err
    return lines[0]


def numbers(text: str) -> np.ndarray:
    return np.array([float(v) for v in text.split(",")])


def body_commands(script: str) -> list[str]:
    """The statements of the program's body (no comments, no blank lines), checking the def/end layout
    and the indentation of every line on the way."""
    assert script.endswith("\n") and "\r" not in script
    lines = script[:-1].split("\n")
    name = re.fullmatch(r"def (placectl_[A-Za-z0-9_]+)\(\):", lines[0]).group(1)
    assert lines[-2] == "end" and lines[-1] == f"{name}()", lines[-2:]
    depth, statements = 1, []
    for line in lines[1:-2]:
        if not line:
            continue
        stripped = line.strip()
        if stripped == "end":
            depth -= 1
        assert line == "  " * depth + stripped, f"indentation of {line!r} (block depth {depth})"
        if re.match(r"(while|if|def) .*:$", stripped):
            depth += 1
        if not stripped.startswith("#"):
            statements.append(line)
    assert depth == 1, "unbalanced blocks"
    return statements


# ---------------------------------------------------------------- the joint trajectory


def test_the_exported_joints_are_what_the_simulator_executed(job, kin) -> None:
    from placectl.search.params import ParamLayout
    from placectl.sim.rollout import SimOptions, Simulator

    problem = job.outcome.problem
    W, G = ParamLayout.of(problem.sequence).unflatten(job.outcome.result.best_theta[None])
    pose = Planner.for_sequence(problem.sequence).plan(W, G, with_acc=False).pos[0]  # as samples.py plans it
    executed = Simulator(problem.scene).run(pose, problem.sequence.dt_s)
    traj = joint_trajectory(job.seq, kin)
    assert SimOptions().ik == IkOptions()  # the export's IK options are the simulator's
    assert executed.ik_fraction == 1.0 and executed.q_rad.shape == traj.q_rad.shape == (900, 6)
    assert np.array_equal(traj.q_rad, executed.q_rad)
    assert np.all(np.diff(traj.t_s) == pytest.approx(UR_SERVO_DT_S)) and traj.dt_s == UR_SERVO_DT_S


def test_a_moved_jig_moves_the_exported_trajectory_in_the_base_frame(job, kin, tmp_path_factory) -> None:
    shifted = learn(
        JobOptions(budget=1, iterations=1, jig_offset_m=(0.02, 0.0, 0.0)), tmp_path_factory.mktemp("jig"), "shifted"
    )
    end = {
        name: kin.T_base_tool0(joint_trajectory(j.seq, kin).q_rad[-1])[:3, 3]
        for name, j in (("here", job), ("moved", shifted))
    }
    target = {name: j.outcome.problem.target_end_pose[:3] for name, j in (("here", job), ("moved", shifted))}
    assert target["moved"] - target["here"] == pytest.approx([0.02, 0.0, 0.0], abs=1e-12)
    for name in end:  # the last exported pose is the jig's placed pose (known target), where the jig stands
        assert np.linalg.norm(end[name] - target[name]) < 1e-3, (name, end[name], target[name])


@pytest.mark.parametrize("plan_dt_s, time_scale", [(0.008, 1.0), (0.004, 1.0), (0.008, 2.0)])
def test_the_forward_kinematics_of_the_exported_joints_is_the_plan(
    job, kin, plan_dt_s: float, time_scale: float
) -> None:
    seq = replace(job.seq, dt_s=plan_dt_s)  # segment times are on the 8 ms grid: whole numbers of 4 ms steps too
    plan = Planner.for_sequence(seq).plan(with_acc=False)
    traj = joint_trajectory(seq, kin, time_scale=time_scale)
    # sample k is at k * 8 ms: plan waypoint k * 8 ms / (plan dt * time scale), where that is a whole number
    ratio = plan_dt_s * time_scale / UR_SERVO_DT_S
    if ratio <= 1:
        plan_idx, samples = np.arange(0, plan.t_s.size, round(1 / ratio)), np.arange(traj.n_samples)
    else:
        plan_idx, samples = np.arange(plan.t_s.size), np.arange(0, traj.n_samples, round(ratio))
    assert samples.size == plan_idx.size and traj.t_s[samples] == pytest.approx(plan.t_s[plan_idx] * time_scale)
    opts = IkOptions()
    target = T_from_xyzrpy(plan.pos[0][plan_idx])
    fk = np.stack([kin.T_base_tool0(q) for q in traj.q_rad[samples]])
    assert np.abs(fk[:, :3, 3] - target[:, :3, 3]).max() < opts.accept_pos_m
    cos = (np.trace(np.swapaxes(fk[:, :3, :3], 1, 2) @ target[:, :3, :3], axis1=1, axis2=2) - 1) / 2
    assert np.arccos(np.clip(cos, -1, 1)).max() < opts.accept_rot_rad
    assert np.array_equal(traj.T_base_tcp[samples], fk)


def test_a_too_fast_trajectory_is_refused_naming_the_waypoint_and_the_joint(job, kin) -> None:
    slow = joint_trajectory(job.seq, kin)
    check_joint_speeds(slow)  # as learned it is well within the limits
    fast = joint_trajectory(job.seq, kin, time_scale=0.1)
    speed = np.abs(np.diff(fast.q_rad, axis=0)) / 0.008  # measured here, independently
    limits = np.array([3.15, 3.15, 3.15, 3.2, 3.2, 3.2]).clip(max=3.15)  # the URDF's, capped at the simulator's
    assert np.array_equal(fast.speed_limit_rad_s, limits)
    ratio = speed / limits
    i = int(np.argmax(np.any(ratio > 1, axis=1))) + 1
    j = int(np.argmax(ratio[i - 1]))
    with pytest.raises(JointSpeedError) as info:
        check_joint_speeds(fast)
    e = info.value
    assert (e.waypoint, e.joint) == (i, j) and e.exit_code == ExitCode.NOT_EXECUTABLE == 9
    assert e.speed_rad_s == pytest.approx(speed[i - 1, j]) and e.speed_rad_s > 3.15
    assert f"joint {j + 1} ({JOINT_NAMES[j]})" in str(e) and f"waypoint {i} (t = {i * 0.008:.3f} s)" in str(e)
    assert f"{speed[i - 1, j]:.3f} rad/s" in str(e) and "limit of 3.150 rad/s" in str(e)
    check_joint_speeds(joint_trajectory(job.seq, kin, time_scale=e.needed_time_scale * 1.01))  # the hint is right


def unreachable(seq, dx_m: float = 1.5):
    """The learned sequence with segment 1's goal pushed dx_m along x: out of the UR5's reach."""
    s1 = seq.segments[1]
    return replace(
        seq, segments=(seq.segments[0], replace(s1, goal=s1.goal + np.array([dx_m, 0, 0, 0, 0, 0])), *seq.segments[2:])
    )


def test_an_unreachable_pose_is_refused_naming_the_waypoint(job, kin) -> None:
    seq = unreachable(job.seq)
    plan = Planner.for_sequence(seq).plan(with_acc=False)
    with pytest.raises(IkFailedError) as info:
        joint_trajectory(seq, kin)
    e = info.value
    w = e.waypoint
    assert plan.bounds[1] < w <= plan.bounds[2] and e.exit_code == 9  # in the segment that goes out of reach
    no_speed_check = IkOptions(max_speed_rad_s=np.inf)  # (going out that far, it is too fast as well)
    before = kin.solve_trajectory(T_from_xyzrpy(plan.pos[0][:w]), Q_SEED_RAD, seq.dt_s, no_speed_check)
    assert before.success  # every waypoint before it converts
    assert (
        e.pos_error_m > IkOptions().accept_pos_m
        or e.rot_error_rad > IkOptions().accept_rot_rad
        or "joint limit" in str(e)
    )
    assert f"waypoint {w} of the plan (t = {w * seq.dt_s:.3f} s)" in str(e) and f"{e.pos_error_m * 1e3:.3g} mm" in str(
        e
    )


# ---------------------------------------------------------------- the texts


def test_urscript_servoj_is_a_program_with_the_approach_first_and_one_servoj_per_sample(
    job, kin, capsys, tmp_path
) -> None:
    script = exported(capsys, tmp_path, job.path, "--format", "urscript")
    traj = joint_trajectory(job.seq, kin)
    assert script.startswith("def placectl_job_0123456789abcdef():\n") and script.endswith(
        "\nend\nplacectl_job_0123456789abcdef()\n"
    )
    statements = body_commands(script)
    approach = MOVEJ.match(statements[0])
    assert approach and numbers(approach.group(1)) == pytest.approx(traj.q_rad[0], abs=5e-9)
    assert float(approach.group(3)) <= 0.25 and float(approach.group(2)) <= 0.5
    stream = [m for m in map(SERVOJ.match, statements) if m]
    assert len(stream) == traj.n_samples == 900 and statements[1:901] == [m.group(0) for m in stream]
    assert {m.group(2) for m in stream} == {"0.008"} and {m.groups()[2:] for m in stream} == {("0.1", "300")}
    q = np.array([numbers(m.group(1)) for m in stream])
    assert np.abs(q - traj.q_rad).max() <= 5e-9
    assert all("servoj" not in s or SERVOJ.match(s) or "placectl_q_end" in s for s in statements)
    head = script.split("\n", 8)[1:7]
    assert all(line.startswith("  # ") for line in head)
    cost = f"best cost {job.doc['summary']['best_cost']:.6g},"
    assert any(
        f"job {JOB_ID}:" in line and "seed 3," in line and cost in line and "placed in simulation yes" in line
        for line in head
    )
    assert any("units:" in line and "rad" in line and " m" in line for line in head)
    assert not re.search(r"(19|20)\d\d-\d\d-\d\d|\d\d:\d\d:\d\d", script)  # no date or time of day


def test_blend_radii_are_never_over_half_the_shorter_neighbouring_segment() -> None:
    rng = np.random.default_rng(5)
    lengths = rng.choice([1e-4, 5e-4, 2e-3, 1e-2, 3e-2], size=60) * rng.uniform(0.5, 1.5, 60)
    directions = rng.normal(size=(60, 3))
    points = np.vstack(
        [np.zeros(3), np.cumsum(directions / np.linalg.norm(directions, axis=1)[:, None] * lengths[:, None], axis=0)]
    )
    for blend_max in (0.0, 0.001, 0.005, 1.0):
        r = blend_radii(points, blend_max)
        seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
        assert r[0] == r[-1] == 0.0 and np.all(r <= blend_max)
        assert np.all(r[1:-1] <= 0.5 * np.minimum(seg[:-1], seg[1:]))
        assert np.all(r[1:-1] + r[2:] <= seg[1:] * (1 + 1e-12)) and np.all(
            r[:-1] + r[1:] <= seg * (1 + 1e-12)
        )  # blends never overlap
        assert np.allclose(
            r[1:-1], np.minimum(blend_max, 0.5 * np.minimum(seg[:-1], seg[1:]))
        )  # the largest the law allows
    assert np.any(blend_radii(points, 0.005)[1:-1] < 0.005) and np.any(
        blend_radii(points, 0.005) == 0.005
    )  # both limits bind


def test_urscript_movel_waypoints_keep_the_blend_law(job, capsys, tmp_path) -> None:
    from placectl.dmp.rotations import rotvec_to_matrix

    script = exported(
        capsys, tmp_path, job.path, "--format", "urscript", "--motion", "movel", "--spacing", "0.002", "--blend", "0.01"
    )
    doc = json.loads(exported(capsys, tmp_path, job.path, "--format", "json", name="json"))
    statements = body_commands(script)
    assert statements[0] == "  set_tcp(p[0, 0, 0, 0, 0, 0])" and MOVEJ.match(statements[1])
    moves = [MOVEL.match(s) for s in statements[2:] if "movel" in s]
    assert moves and all(moves) and not any("servoj" in s for s in statements)
    pose = np.vstack([doc["tcp_pose"][0], [numbers(m.group(1)) for m in moves]])  # movej's target, then the movel's
    r = np.array([0.0] + [float(m.group(4)) for m in moves])
    seg = np.linalg.norm(np.diff(pose[:, :3], axis=0), axis=1)
    assert r[-1] == 0.0 and np.all(r <= 0.01)
    assert np.all(r[1:-1] <= 0.5 * np.minimum(seg[:-1], seg[1:]) + 1e-12)
    assert np.any(r[1:-1] > 0) and np.all(r[1:-1] < 0.01)  # the half-segment law, not the cap, decides here
    assert pose[-1] == pytest.approx(doc["tcp_pose"][-1], abs=1e-12)  # it ends at the trajectory's end
    R = rotvec_to_matrix(pose[:, 3:])
    turn = np.arccos(np.clip((np.trace(np.swapaxes(R[:-1], 1, 2) @ R[1:], axis1=1, axis2=2) - 1) / 2, -1, 1))
    assert np.all(
        (seg[:-1] >= 0.002 - 1e-7) | (turn[:-1] >= MOVEL_SPACING_RAD - 1e-6)
    )  # the spacing (the last move may be shorter)


def test_the_joints_csv_round_trips_to_the_jsons_q_rad(job, capsys, tmp_path) -> None:
    rows = list(csv.reader(io.StringIO(exported(capsys, tmp_path, job.path, "--format", "joints-csv"))))
    doc = json.loads(exported(capsys, tmp_path, job.path, "--format", "json", name="json"))
    assert rows[0] == ["time_s", *(f"{name}_rad" for name in JOINT_NAMES)]
    values = [[float(v) for v in row] for row in rows[1:]]
    assert [row[1:] for row in values] == doc["q_rad"] and [row[0] for row in values] == doc["t_s"]
    assert doc["format"] == "placectl-joint-trajectory" and doc["version"] == 1 and doc["job_id"] == JOB_ID
    assert (
        doc["dt_s"] == 0.008
        and doc["joint_names"] == list(JOINT_NAMES)
        and doc["n_samples"] == len(doc["q_rad"]) == 900
    )
    assert np.array(doc["tcp_pose"]).shape == (900, 6) and doc["units"]["q_rad"] == "rad"
    assert np.diff(doc["t_s"]) == pytest.approx(0.008)
    assert doc["seed"] == 3 and doc["placed"] is True and doc["best_cost"] == job.doc["summary"]["best_cost"]


def test_the_jsons_tcp_pose_is_the_forward_kinematics_as_a_ur_pose(job, kin, capsys, tmp_path) -> None:
    from placectl.dmp.rotations import rotvec_to_matrix

    doc = json.loads(exported(capsys, tmp_path, job.path, "--format", "json"))
    pose, q = np.array(doc["tcp_pose"]), np.array(doc["q_rad"])
    fk = np.stack([kin.T_base_tool0(qi) for qi in q])
    assert np.abs(pose[:, :3] - fk[:, :3, 3]).max() < 1e-7
    assert np.abs(rotvec_to_matrix(pose[:, 3:]) - fk[:, :3, :3]).max() < 1e-7
    assert np.abs(np.diff(pose[:, 3:], axis=0)).max() < 0.1  # continuous: no jump between r and its twin near pi
    short = pose_rotvec(fk[-1:])[0, 3:]  # alone, the last pose's short form: the tool points down, |r| near pi
    assert np.linalg.norm(short) == pytest.approx(np.pi, abs=0.01)


def test_the_same_result_gives_byte_identical_output(job, capsys, tmp_path) -> None:
    for args in (
        ["--format", "urscript"],
        ["--format", "urscript", "--motion", "movel"],
        ["--format", "joints-csv"],
        ["--format", "json"],
        ["--format", "urscript", "--time-scale", "2.5", "--gain", "500"],
    ):
        first = exported(capsys, tmp_path, job.path, *args, name="a")
        second = exported(capsys, tmp_path, job.path, *args, name="b")
        assert second == first
        assert (tmp_path / "a").read_bytes() == (tmp_path / "b").read_bytes() and first
        code, out, err = export(capsys, "--result", str(job.path), *args, "-o", "-")
        assert code == 0 and out == first and "exported job" in err, args


# ---------------------------------------------------------------- the command line


def test_refusals_are_one_line_with_exit_code_9_and_write_nothing(job, capsys, tmp_path) -> None:
    code, out, err = export(
        capsys, "--result", str(job.path), "--format", "urscript", "--time-scale", "0.1", "-o", str(tmp_path / "fast")
    )
    line = one_error_line(err)
    assert code == ExitCode.NOT_EXECUTABLE == 9 and out == "" and not (tmp_path / "fast").exists()
    assert re.search(
        r"joint \d \((shoulder|elbow|wrist)_\w+\) would move at [0-9.]+ rad/s at waypoint \d+ \(t = [0-9.]+ s\), "
        r"over its limit of 3\.150 rad/s",
        line,
    ), line
    doc = {**job.doc, "learned": json.loads(sequence_to_model(unreachable(job.seq)).model_dump_json())}
    (tmp_path / "far.json").write_text(json.dumps(doc))
    code, out, err = export(
        capsys, "--result", str(tmp_path / "far.json"), "--format", "json", "-o", str(tmp_path / "far")
    )
    line = one_error_line(err)
    assert code == 9 and out == "" and not (tmp_path / "far").exists()
    assert re.search(
        r"the IK failed at waypoint \d+ of the plan \(t = [0-9.]+ s\): position error [0-9.e+-]+ mm", line
    ), line


def test_bad_invocations_are_one_line_errors_with_their_exit_codes(job, capsys, tmp_path, zenoh_config_file) -> None:
    from zenoh_helpers import free_tcp_port

    (tmp_path / "garbage.json").write_text("{not json")
    (tmp_path / "nolearned").mkdir()
    (tmp_path / "nolearned" / "result.json").write_text(json.dumps({"placed": False, "best_cost": 1000.0}))
    (tmp_path / "badseq.json").write_text(json.dumps({**job.doc, "learned": {"dofs": ["x"]}}))
    r = str(job.path)
    cases = [
        (["--format", "json"], ExitCode.BAD_INPUT, "exactly one of JOB"),
        ([JOB_ID, "--result", r, "--format", "json"], ExitCode.BAD_INPUT, "exactly one of JOB"),
        (["--result", r], ExitCode.USAGE, "--format"),
        (["--result", r, "--format", "pdf"], ExitCode.BAD_INPUT, "--format must be one of urscript, joints-csv, json"),
        (["--result", r, "--format", "json", "--motion", "movel"], ExitCode.BAD_INPUT, "use it with --format urscript"),
        (["--result", r, "--format", "urscript", "--time-scale", "0"], ExitCode.BAD_INPUT, "--time-scale"),
        (["--result", r, "--format", "urscript", "--gain", "5"], ExitCode.BAD_INPUT, "--gain"),
        (["--result", str(tmp_path / "missing.json"), "--format", "json"], ExitCode.BAD_INPUT, "no such result file"),
        (
            ["--result", str(tmp_path / "garbage.json"), "--format", "json"],
            ExitCode.BAD_INPUT,
            "not a JSON result file",
        ),
        (["--result", str(tmp_path / "nolearned"), "--format", "json"], ExitCode.NOT_FOUND, "has no learned sequence"),
        (
            ["--result", str(tmp_path / "badseq.json"), "--format", "json"],
            ExitCode.BAD_INPUT,
            "not a valid DMP sequence",
        ),
        (["--result", r, "--format", "json", "-o", str(tmp_path)], ExitCode.BAD_INPUT, "is a directory"),
        (["job/../x", "--format", "json"], ExitCode.BAD_INPUT, "invalid job id"),
        (
            [
                JOB_ID,
                "--format",
                "json",
                "--connect",
                f"tcp/127.0.0.1:{free_tcp_port()}",
                "--config",
                str(zenoh_config_file),
            ],
            ExitCode.UNAVAILABLE,
            "cannot reach the Zenoh router",
        ),
    ]
    for args, expected, text in cases:
        code, out, err = export(capsys, *args)
        assert code == expected and out == "" and text in one_error_line(err), (args, code, err)


def test_placectl_learn_out_is_a_result_too(job, capsys, tmp_path) -> None:
    learned = subprocess.run(
        [
            sys.executable,
            "-m",
            "placectl",
            "learn",
            str(EXAMPLES / "demo_clean.csv"),
            "--budget",
            "1",
            "--seed",
            "3",
            "--out",
            str(tmp_path / "learn"),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert learned.returncode == 0, learned.stderr
    assert "learned" not in json.loads((tmp_path / "learn" / "result.json").read_text())  # learned.json lies next to it
    local = json.loads(exported(capsys, tmp_path, tmp_path / "learn", "--format", "json", name="local"))
    gateway = json.loads(exported(capsys, tmp_path, job.path, "--format", "json", name="gateway"))
    assert local["job_id"] == "local" and local["seed"] == 3 and local["placed"] is True
    assert local["q_rad"] == gateway["q_rad"]  # the same job, learned locally or on the stack
    script = exported(capsys, tmp_path, tmp_path / "learn" / "result.json", "--format", "urscript", name="script")
    assert script.startswith("def placectl_local():\n")


# ---------------------------------------------------------------- through a gateway


@pytest.mark.zenoh
def test_export_fetches_the_result_from_the_gateway(job, capsys, tmp_path, zenoh_config_file) -> None:
    from zenoh_helpers import running, running_router

    from placectl.clients import gateway as gw
    from placectl.transport.config import connect_session

    demo = (EXAMPLES / "demo_clean.csv").read_bytes()
    with running_router(zenoh_config_file) as endpoint:
        flags = ["--connect", endpoint, "--config", str(zenoh_config_file)]
        owner = ["--user", "t-export"]  # the CLI asks as the job's submitter (another user is told not_found)
        gateway = ["-m", "placectl.gateway.service", *flags, "--db", str(tmp_path / "jobs.sqlite3")]
        with running(gateway, "place-gateway serving"):
            session = connect_session([endpoint], config_path=zenoh_config_file)
            try:
                queued = gw.submit_job(session, demo, client="t-export", filename="demo_clean.csv").job_id
                code, out, err = export(capsys, queued, "--format", "json", *flags, *owner)
                assert code == ExitCode.NOT_FOUND and f"job {queued} is queued: not finished" in one_error_line(err)
                gw.cancel_job(session, queued)
                code, out, err = export(capsys, queued, "--format", "json", *flags, *owner)
                assert code == ExitCode.NOT_FOUND and "is cancelled and has no result" in one_error_line(err)
                done = gw.submit_job(session, demo, client="t-export", filename="demo_clean.csv").job_id
                assert gw.claim_job(session, "stand-in").job_id == done
                doc = {**job.doc, "job_id": done}
                gw.finish_job(
                    session, done, "stand-in", "placed", result=json.dumps(doc).encode(), summary=doc["summary"]
                )
                via_gateway = tmp_path / "via-gateway.script"
                code, out, err = export(capsys, done, "--format", "urscript", "-o", str(via_gateway), *flags, *owner)
                assert code == 0, err
            finally:
                session.close()
    capsys.readouterr()  # the services' logs
    (tmp_path / "doc.json").write_text(json.dumps(doc))
    offline = exported(capsys, tmp_path, tmp_path / "doc.json", "--format", "urscript")
    assert via_gateway.read_text() == offline and f"def placectl_{done.replace('-', '_')}():" in offline


def test_a_compliant_program_turns_force_mode_on_for_its_final_approach_and_off_after_the_release(job, kin):
    from placectl.robot_program import ProgramInfo, urscript_servoj

    traj = joint_trajectory(job.seq, kin)
    rigid = urscript_servoj(traj, ProgramInfo(JOB_ID))
    assert "force_mode" not in rigid
    lines = [line.strip() for line in urscript_servoj(traj, ProgramInfo(JOB_ID, compliant_s=2.0)).splitlines()]
    on = next(i for i, line in enumerate(lines) if line.startswith("force_mode(tool_pose(), [1, 1, 0, 0, 0, 0]"))
    servoj_before = sum(1 for line in lines[:on] if line.startswith("servoj(["))
    assert servoj_before == traj.n_samples - round(2.0 / traj.dt_s)  # the last 2 s of the stream are compliant
    assert lines[on - 1] == "zero_ftsensor()"
    off = lines.index("end_force_mode()")
    assert off > lines.index("sleep(0.6)") > on  # off only after the release
    assert [line for line in lines if not line.startswith(("force_mode", "zero_ft", "end_force", "#"))] == [
        line for line in (x.strip() for x in rigid.splitlines()) if not line.startswith("#")
    ]
