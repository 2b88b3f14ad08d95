"""Pinocchio kinematics of the UR5 (placectl/sim/kinematics.py): FK frame, IK and its checks."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from placectl.errors import OptionError
from placectl.sim.ik_types import IkOptions
from placectl.sim.kinematics import Ur5Kinematics
from placectl.sim.poses import T_from_xyzrpy
from placectl.sim.ur5_description import UR5_MAX_JOINT_SPEED_RAD_S

DT_S = 0.008
Q_HOME = np.array([0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0])
# UR's published DH parameters of the UR5 (standard DH; the frame they end in is UR's TCP at zero offset).
UR5_DH_D_M = (0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823)
UR5_DH_A_M = (0.0, -0.425, -0.39225, 0.0, 0.0, 0.0)
UR5_DH_ALPHA_RAD = (np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0)


@pytest.fixture(scope="module")
def kin() -> Ur5Kinematics:
    return Ur5Kinematics()


def _dh_T_base_tool(q: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    for theta, d, a, alpha in zip(q, UR5_DH_D_M, UR5_DH_A_M, UR5_DH_ALPHA_RAD, strict=True):
        ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
        T = T @ np.array(
            [[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]]
        )
    return T


def _random_q(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 6) configurations away from the folded elbow (|q3| near pi is the arm inside itself)."""
    q = rng.uniform(-np.pi, np.pi, size=(n, 6))
    q[:, 2] = rng.uniform(-2.8, 2.8, size=n)
    return q


def test_T_base_tool0_is_ur_controller_frame(kin: Ur5Kinematics) -> None:
    # The URDF's base -> tool0 equals UR's own DH kinematics: UR's base frame, UR's joint zeros.
    for q in _random_q(np.random.default_rng(3), 50):
        np.testing.assert_allclose(kin.T_base_tool0(q), _dh_T_base_tool(q), rtol=0, atol=1e-10)
    T_home = kin.T_base_tool0(Q_HOME)
    np.testing.assert_allclose(T_home[:3, 2], [0.0, 0.0, -1.0], atol=1e-10)  # down (URDF's pi is rounded)
    np.testing.assert_allclose(T_home[:3, 3], [-0.4869, -0.10915, 0.431859], atol=1e-6)


def test_T_from_xyzrpy_convention() -> None:
    pose = np.array([[0.1, -0.2, 0.3, 0.4, -0.5, 2.9], [0.0, 0.0, 0.0, np.pi, 0.0, 0.0]])
    T = T_from_xyzrpy(pose)
    assert T.shape == (2, 4, 4)
    for p, t in zip(pose, T, strict=True):
        np.testing.assert_allclose(t[:3, :3], pin.rpy.rpyToMatrix(*p[3:]), atol=1e-15)  # Rz Ry Rx
        np.testing.assert_array_equal(t[:3, 3], p[:3])
        np.testing.assert_array_equal(t[3], [0, 0, 0, 1])
    with pytest.raises(OptionError, match="6 values"):
        T_from_xyzrpy(np.zeros(5))


def test_ik_round_trip(kin: Ur5Kinematics) -> None:
    rng = np.random.default_rng(11)
    for q in _random_q(rng, 200):
        target = kin.T_base_tool0(q)
        result = kin.solve(target, q + rng.normal(0.0, 0.1, 6))
        assert result.ok, result.reason
        reached = kin.T_base_tool0(result.q_rad)
        assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) < 1e-6
        assert np.linalg.norm(pin.log3(reached[:3, :3].T @ target[:3, :3])) < 1e-6
        assert result.pos_error_m < 1e-9 and result.iterations < IkOptions().max_iters  # converged


def test_ik_unreachable_pose_fails_with_reason(kin: Ur5Kinematics) -> None:
    far = T_from_xyzrpy(np.array([1.5, 0.0, 0.3, np.pi, 0.0, 0.0]))  # UR5 reach is 0.85 m
    result = kin.solve(far, Q_HOME)
    assert not result.ok and "unreachable" in result.reason and result.pos_error_m > 0.5
    bad = kin.solve(np.full((4, 4), np.nan), Q_HOME)
    assert not bad.ok and "not a finite" in bad.reason
    with pytest.raises(OptionError):
        kin.solve(far, np.zeros(5))  # a wrong shape is a programming error, not an IK failure


def test_trajectory_reports_first_unreachable_waypoint(kin: Ur5Kinematics) -> None:
    # Tool pointing down, moving out along x of the base: reach runs out on the way.
    start = kin.T_base_tool0(Q_HOME)
    n = 101
    targets = np.repeat(start[None], n, axis=0)
    targets[:, 0, 3] = np.linspace(start[0, 3], -1.2, n)
    result = kin.solve_trajectory(targets, Q_HOME, DT_S)
    assert not result.success and result.first_failure is not None
    i = result.first_failure
    assert 0 < i < n - 1 and result.ik_fraction == i / n
    assert result.reason.startswith(f"waypoint {i}: ")
    assert result.ok[:i].all() and not result.ok[i:].any()
    assert np.all(np.isnan(result.q_rad[i + 1 :]))  # stopped at the first failure
    assert np.nanmax(result.pos_error_m[:i]) < 1e-9
    whole = kin.solve_trajectory(targets, Q_HOME, DT_S, stop_at_failure=False)
    assert whole.first_failure == i and whole.reason == result.reason and not np.isnan(whole.q_rad).any()


def test_trajectory_near_wrist_singularity_is_flagged_by_speed(kin: Ur5Kinematics) -> None:
    # At wrist_2 = 0 the wrist_1 and wrist_3 axes line up and the Jacobian loses one direction. Move the
    # tool along that lost twist, passing 0.02 rad from the singularity: a slow, smooth Cartesian motion
    # (0.35 rad/s joint speed far from it) that needs the wrist to spin at about 20 rad/s near it.
    q_singular = np.array([0.3, -1.2, 1.6, -1.9, 0.0, 0.4])
    jac = pin.computeFrameJacobian(kin.model, kin.data, q_singular, kin.tool_frame_id, pin.LOCAL)
    u, s, _ = np.linalg.svd(jac)
    assert s[-1] < 1e-12
    q_near = q_singular + np.array([0.0, 0.0, 0.0, 0.0, 0.02, 0.0])
    T_near = kin.T_base_tool0(q_near)
    twists = np.linspace(-1.0, 1.0, 201)[:, None] * 0.15 * u[:, -1]
    targets = np.array([T_near @ pin.exp6(pin.Motion(tw)).homogeneous for tw in twists])
    start = kin.solve(targets[0], q_near)
    assert start.ok
    result = kin.solve_trajectory(targets, start.q_rad, DT_S)
    assert not result.success
    assert "speed" in result.reason and "wrist singularity?" in result.reason, result.reason
    assert f"> {UR5_MAX_JOINT_SPEED_RAD_S:.3g} rad/s" in result.reason
    assert result.speed_rad_s[result.first_failure] > UR5_MAX_JOINT_SPEED_RAD_S
    assert result.speed_rad_s[1:20].max() < 1.0  # calm far from the singularity
    # A slower speed limit check is only a threshold: raising it lets the same path through.
    relaxed = kin.solve_trajectory(targets, start.q_rad, DT_S, IkOptions(max_speed_rad_s=100.0))
    assert relaxed.success and relaxed.ik_fraction == 1.0


def test_trajectory_joint_limit_is_flagged(kin: Ur5Kinematics) -> None:
    # Spin the tool about its own axis from wrist_3 = 6.0 rad: wrist_3 runs past its +2 pi limit.
    q0 = Q_HOME.copy()
    q0[5] = 6.0
    spin = np.linspace(0.0, 0.6, 61)
    targets = np.array([kin.T_base_tool0(q0 + np.array([0, 0, 0, 0, 0, a])) for a in spin])
    result = kin.solve_trajectory(targets, q0, DT_S)
    assert not result.success and "wrist_3_joint" in result.reason and "joint limit" in result.reason


def test_trajectory_timing_and_result_shape(kin: Ur5Kinematics) -> None:
    q_a = np.array([0.1, -1.4, 1.5, -1.6, -1.57, 0.2])
    s = np.linspace(0.0, 1.0, 1251)[:, None]  # 10 s at 125 Hz
    targets = np.array([kin.T_base_tool0(q) for q in q_a + s * 0.5])
    runs = [kin.solve_trajectory(targets, q_a, DT_S) for _ in range(3)]
    result = min(runs, key=lambda r: r.us_per_waypoint)
    assert result.success and result.reason == "" and result.ik_fraction == 1.0
    assert result.q_rad.shape == (1251, 6) and result.ok.all()
    assert np.nanmax(result.pos_error_m) < 1e-9
    print(f"IK: {result.us_per_waypoint:.1f} us per waypoint")
    assert result.us_per_waypoint < 2000.0  # generous: shared CI machines; docs/design.md, MuJoCo: 45-72 us
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.reason = "changed"  # type: ignore[misc]
    with pytest.raises(ValueError):
        result.q_rad[0, 0] = 0.0


def test_bad_trajectory_arguments_raise(kin: Ur5Kinematics) -> None:
    with pytest.raises(OptionError, match="shape"):
        kin.solve_trajectory(np.zeros((3, 3, 3)), Q_HOME, DT_S)
    with pytest.raises(OptionError, match="dt_s"):
        kin.solve_trajectory(np.repeat(np.eye(4)[None], 2, axis=0), Q_HOME, 0.0)
    with pytest.raises(OptionError):
        IkOptions(max_iters=0)


def test_xyzrpy_line_with_roll_flipping_between_plus_and_minus_pi(kin: Ur5Kinematics) -> None:
    # docs/design.md, MuJoCo: with the tool pointing down, base-frame roll jumps between -pi and +pi. Both are the
    # same rotation; as matrices the IK never sees the jump.
    n = 126  # 1 s at 125 Hz, 10 cm along y
    pose = np.zeros((n, 6))
    pose[:, 0], pose[:, 1], pose[:, 2] = -0.45, np.linspace(-0.15, -0.05, n), 0.35
    pose[:, 3] = np.where(np.arange(n) % 2 == 0, np.pi, -np.pi)
    pose[:, 5] = 0.3
    seed = kin.solve(T_from_xyzrpy(pose[0]), Q_HOME)
    assert seed.ok, seed.reason
    result = kin.solve_trajectory(T_from_xyzrpy(pose), seed.q_rad, DT_S)
    assert result.success, result.reason
    assert result.speed_rad_s.max() < 0.5
    reached = np.array([kin.T_base_tool0(q) for q in result.q_rad])
    np.testing.assert_allclose(reached[:, :3, 3], pose[:, :3], atol=1e-9)
