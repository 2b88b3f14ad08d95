"""The MuJoCo UR5 (placectl/sim/robot_model.py) and tracking on it (tracking.py)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from placectl.errors import OptionError
from placectl.sim import robot_model as rm
from placectl.sim.kinematics import Ur5Kinematics
from placectl.sim.tracking import servo_controls, track_joint_trajectory
from placectl.sim.ur5_description import JOINT_NAMES

DT_PLAN_S = 0.008


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return rm.compile_ur5()


@pytest.fixture(scope="module")
def kin() -> Ur5Kinematics:
    return Ur5Kinematics()


def _warnings(data: mujoco.MjData) -> dict[str, int]:
    """Non-zero MuJoCo warning counters, by name (as Menagerie's model tests check them)."""
    kinds = [(name, int(w)) for name, w in mujoco.mjtWarning.__members__.items() if name != "mjNWARNING"]
    assert len(kinds) == len(data.warning)
    return {name: data.warning[i].number for name, i in kinds if data.warning[i].number}


def _min_jerk_plan(q_start: np.ndarray, q_goal: np.ndarray, duration_s: float) -> np.ndarray:
    """(N, 6) minimum-jerk joint motion sampled every DT_PLAN_S, at rest at both ends."""
    n = int(round(duration_s / DT_PLAN_S)) + 1
    s = np.linspace(0.0, 1.0, n)[:, None]
    return q_start + (10 * s**3 - 15 * s**4 + 6 * s**5) * (q_goal - q_start)


def _tool_down_plan() -> np.ndarray:
    # q2 + q3 + q4 stays -pi/2 and q5 = -pi/2: tool0's z axis points straight down all along.
    q_home = np.array(rm.HOME_Q_RAD)
    return _min_jerk_plan(q_home, q_home + np.array([0.6, 0.3, -0.4, 0.1, 0.0, 0.8]), 3.0)


def test_model_layout(model: mujoco.MjModel, kin: Ur5Kinematics) -> None:
    assert model.opt.timestep == 0.002
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert model.body(rm.TOOL_BODY).id > 0 and model.site(rm.TOOL_SITE).id >= 0  # fusestatic off
    assert model.nu == 12 and model.nq == 6
    pos_ids, vel_ids = rm.servo_actuator_ids(model)
    np.testing.assert_array_equal(pos_ids, np.arange(6))
    np.testing.assert_array_equal(vel_ids, np.arange(6, 12))
    joint_ids = [model.joint(n).id for n in JOINT_NAMES]
    # Joint limits and torque limits are the URDF's (read independently by Pinocchio).
    np.testing.assert_array_equal(model.jnt_range[joint_ids, 0], kin.model.lowerPositionLimit)
    np.testing.assert_array_equal(model.jnt_range[joint_ids, 1], kin.model.upperPositionLimit)
    assert model.jnt_limited[joint_ids].all() and model.jnt_actfrclimited[joint_ids].all()
    np.testing.assert_array_equal(model.jnt_actfrcrange[joint_ids, 1], kin.model.effortLimit)
    np.testing.assert_array_equal(model.actuator_forcerange[:, 1], np.tile(kin.model.effortLimit, 2))
    np.testing.assert_array_equal(model.actuator_gainprm[:6, 0], [2000, 2000, 2000, 500, 500, 500])
    np.testing.assert_array_equal(model.actuator_gainprm[6:, 0], [400, 400, 400, 100, 100, 100])
    np.testing.assert_array_equal(model.dof_armature, 0.1)
    for name in rm.ARM_BODIES:
        assert model.body_gravcomp[model.body(name).id] == 1.0
    for name, diag in rm.WRIST_DIAG_INERTIA_KGM2.items():  # the URDF's 0.11-0.22 kg m^2 are gone
        np.testing.assert_allclose(np.sort(model.body_inertia[model.body(name).id]), np.sort(diag))


def test_only_collision_meshes_are_loaded() -> None:
    files = [mesh.file for mesh in rm.ur5_spec().meshes]
    assert len(files) == 7 and all(f.endswith(".stl") and "/collision/" in f for f in files)


def test_world_is_ur_base_frame(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.body("base").xpos, 0.0, atol=1e-15)
    np.testing.assert_allclose(data.body("base").xmat.reshape(3, 3), np.eye(3), atol=1e-15)
    # base_link is ROS's frame: rotated by pi about z relative to UR's base.
    base_link_R = data.body("base_link").xmat.reshape(3, 3)
    np.testing.assert_allclose(base_link_R, np.diag([-1.0, -1.0, 1.0]), atol=1e-12)


def test_steps_without_warnings_and_holds(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    for _ in range(500):  # 1 s holding home, servos at their targets: gravity compensation carries
        mujoco.mj_step(model, data)
    assert _warnings(data) == {}
    assert np.all(np.isfinite(data.qpos))
    np.testing.assert_allclose(data.qpos, rm.HOME_Q_RAD, atol=1e-9)


def test_torque_limits_clamp_the_sum_of_both_servos(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    data.ctrl[:6] = data.qpos + 1.0  # 1 rad error: kp alone asks for 2000 / 500 N m
    data.ctrl[6:] = 3.0
    mujoco.mj_forward(model, data)
    effort = model.jnt_actfrcrange[:6, 1]
    assert np.all(np.abs(data.qfrc_actuator) <= effort + 1e-9)
    np.testing.assert_allclose(np.abs(data.qfrc_actuator), effort)


def test_mujoco_and_pinocchio_agree_on_tool0(model: mujoco.MjModel, kin: Ur5Kinematics) -> None:
    data = mujoco.MjData(model)
    rng = np.random.default_rng(7)
    for q in rng.uniform(kin.q_lower_rad, kin.q_upper_rad, size=(100, 6)):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        T = kin.T_base_tool0(q)
        np.testing.assert_allclose(data.site(rm.TOOL_SITE).xpos, T[:3, 3], rtol=0, atol=1e-12)
        R_site = data.site(rm.TOOL_SITE).xmat.reshape(3, 3)
        np.testing.assert_allclose(R_site, T[:3, :3], rtol=0, atol=1e-12)


def test_spec_takes_an_attached_tool() -> None:
    spec = rm.ur5_spec()
    child = mujoco.MjSpec()
    body = child.worldbody.add_body(name="finger", pos=[0.0, 0.0, 0.05])
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.01, 0.01, 0.05], mass=0.2)
    spec.attach(child, prefix="gripper/", site=spec.site(rm.TOOL_SITE))
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    # Tool pointing down at home: the finger hangs 5 cm below the flange.
    offset = data.body("gripper/finger").xpos - data.site(rm.TOOL_SITE).xpos
    np.testing.assert_allclose(offset, [0, 0, -0.05], atol=1e-12)


def test_servo_controls_spline() -> None:
    plan = _tool_down_plan()
    q, dq, ratio = servo_controls(plan, DT_PLAN_S, 0.002)
    assert ratio == 4 and q.shape == ((plan.shape[0] - 1) * 4 + 1, 6) and dq.shape == q.shape
    np.testing.assert_array_equal(q[::4], plan)
    np.testing.assert_allclose(dq[0], 0.0, atol=1e-3)  # minimum jerk starts at rest
    with pytest.raises(OptionError, match="whole multiple"):
        servo_controls(plan, 0.007, 0.002)
    with pytest.raises(OptionError, match="non-finite"):
        servo_controls(np.full((3, 6), np.nan), DT_PLAN_S, 0.002)


def test_tracking_tool_down_min_jerk_within_1mm(model: mujoco.MjModel, kin: Ur5Kinematics) -> None:
    plan = _tool_down_plan()
    data = mujoco.MjData(model)
    result = track_joint_trajectory(model, data, plan, DT_PLAN_S)
    assert result.pos_m.shape == (plan.shape[0], 3) and result.n_steps == (plan.shape[0] - 1) * 4 + 1
    T_cmd = np.array([kin.T_base_tool0(q) for q in plan])
    np.testing.assert_allclose(result.pos_cmd_m, T_cmd[:, :3, 3], atol=1e-12)
    np.testing.assert_allclose(T_cmd[:, 2, 2], -1.0, atol=1e-12)  # tool z axis down all along
    assert result.pos_error_m[0] < 1e-12  # starts on the plan
    assert result.max_pos_error_m < 1e-3, f"tool left the plan by {result.max_pos_error_m * 1e3:.3f} mm"
    assert result.max_rot_error_rad < 1e-3
    assert _warnings(data) == {}
    print(
        f"tracking: {result.max_pos_error_m * 1e3:.3f} mm, {result.max_rot_error_rad * 1e3:.3f} mrad, "
        f"{result.us_per_step:.1f} us/step"
    )


def test_feedforward_and_gravity_compensation_are_what_make_it_track(model: mujoco.MjModel) -> None:
    plan = _tool_down_plan()
    data = mujoco.MjData(model)
    lagging = track_joint_trajectory(model, data, plan, DT_PLAN_S, velocity_feedforward=False)
    assert lagging.max_pos_error_m > 10e-3  # docs/design.md, MuJoCo: servos without feed-forward lag > 1 cm
    sagging_model = rm.compile_ur5(rm.Ur5SimOptions(gravity_compensation=False))
    sagging = track_joint_trajectory(sagging_model, mujoco.MjData(sagging_model), plan, DT_PLAN_S)
    assert sagging.max_pos_error_m > 5e-3


def test_simulation_is_bitwise_deterministic(model: mujoco.MjModel) -> None:
    plan = _tool_down_plan()
    data = mujoco.MjData(model)
    first = track_joint_trajectory(model, data, plan, DT_PLAN_S)
    mujoco.mj_resetData(model, data)
    second = track_joint_trajectory(model, data, plan, DT_PLAN_S)
    for name in ("q_rad", "pos_m", "quat", "pos_error_m", "rot_error_rad"):
        assert np.array_equal(getattr(first, name), getattr(second, name)), name
    # A plain Python mj_step loop with the same controls lands on the very same bits.
    q_cmd, dq_cmd, ratio = servo_controls(plan, DT_PLAN_S, model.opt.timestep)
    mujoco.mj_resetData(model, data)
    data.qpos[:] = q_cmd[0]
    data.qvel[:] = dq_cmd[0]
    q_loop = [data.qpos.copy()]
    for k in range(q_cmd.shape[0]):
        data.ctrl[:6], data.ctrl[6:] = q_cmd[k], dq_cmd[k]
        mujoco.mj_step(model, data)
        if (k + 1) % ratio == 0:
            q_loop.append(data.qpos.copy())
    assert np.array_equal(np.array(q_loop[: plan.shape[0]]), first.q_rad)


def test_tracking_result_is_frozen(model: mujoco.MjModel) -> None:
    result = track_joint_trajectory(model, mujoco.MjData(model), _tool_down_plan()[:10], DT_PLAN_S)
    with pytest.raises(AttributeError):
        result.n_steps = 0  # type: ignore[misc]
    with pytest.raises(ValueError):
        result.pos_m[0, 0] = 1.0
