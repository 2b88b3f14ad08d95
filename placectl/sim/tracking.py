"""Execute a joint trajectory on the simulated UR5 and measure how well tool0 follows it.

The plan q (N, 6), sampled every ``dt_plan_s`` (e.g. 8 ms, 125 Hz like UR's RTDE), is interpolated
to the physics step by a cubic spline (C2, so the velocity feed-forward dq/dt is continuous). During
physics step k (t_k to t_k+1) the position servos get q(t_k) and the velocity servos dq/dt(t_k): the
velocity feed-forward of :mod:`.robot_model`. Measured on a 3 s minimum-jerk joint motion with the
tool pointing down (tests/test_robot_model.py): 0.18 mm largest tool error with the feed-forward,
41 mm without it (the servos alone lag), 13.7 mm without gravity compensation.

The physics runs in C through ``mujoco.rollout`` (no Python per step); everything else is computed
afterwards on the recorded arrays (docs/design.md, MuJoCo: per-step Python metrics cost as much as the
physics). ``sensordata`` row k of a rollout is evaluated in ``mj_forward`` at the start of step k, so
it describes t_k: with one step more than the plan spans, rows 0, r, 2r, ... (r = dt_plan / timestep)
are the executed tool poses at the plan's sample times, row 0 being the initial state.

The commanded tool pose is the forward kinematics of the plan's q (computed with MuJoCo on a scratch
``MjData``, not the caller's), so the error isolates tracking from IK.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import mujoco
import mujoco.rollout
import numpy as np
from scipy.interpolate import CubicSpline

from placectl.errors import OptionError
from placectl.sim.robot_model import (
    TOOL_POS_SENSOR,
    TOOL_QUAT_SENSOR,
    TOOL_SITE,
    arm_qpos_ids,
    servo_actuator_ids,
)
from placectl.sim.ur5_description import N_JOINTS


@dataclass(frozen=True)
class TrackingResult:
    """Executed vs commanded tool0 at the plan's N sample times. Arrays are read-only.

    t_s (N,) [s]; q_cmd_rad, q_rad (N, 6) commanded and executed joints [rad]; pos_cmd_m, pos_m (N, 3)
    tool0 position in UR's base frame [m]; quat_cmd, quat (N, 4) tool0 orientation (w, x, y, z);
    pos_error_m, rot_error_rad (N,) distance [m] and rotation angle [rad] between executed and commanded;
    n_steps physics steps run; us_per_step wall time of the physics alone [us].
    """

    t_s: np.ndarray
    q_cmd_rad: np.ndarray
    q_rad: np.ndarray
    pos_cmd_m: np.ndarray
    pos_m: np.ndarray
    quat_cmd: np.ndarray
    quat: np.ndarray
    pos_error_m: np.ndarray
    rot_error_rad: np.ndarray
    n_steps: int
    us_per_step: float

    @property
    def max_pos_error_m(self) -> float:
        return float(self.pos_error_m.max())

    @property
    def max_rot_error_rad(self) -> float:
        return float(self.rot_error_rad.max())


def servo_controls(
    q_plan_rad: np.ndarray, dt_plan_s: float, timestep_s: float, velocity_feedforward: bool = True
) -> tuple[np.ndarray, np.ndarray, int]:
    """Spline the (N, 6) plan to the physics step: (q (M, 6) [rad], dq (M, 6) [rad/s], ratio r).

    M = (N - 1) r + 1 samples at t = k * timestep_s, k = 0 .. M - 1; dt_plan_s must be an integer
    multiple r of timestep_s (so plan samples fall on physics steps). With one waypoint the arm holds.
    """
    q_plan = np.asarray(q_plan_rad, dtype=np.float64)
    if q_plan.ndim != 2 or q_plan.shape[1] != N_JOINTS or q_plan.shape[0] < 1:
        raise OptionError(f"q_plan_rad must have shape (N, {N_JOINTS}) with N >= 1, got {q_plan.shape}")
    if not np.all(np.isfinite(q_plan)):
        raise OptionError("q_plan_rad has non-finite values (a failed IK waypoint?)")
    ratio = dt_plan_s / timestep_s
    r = int(round(ratio)) if np.isfinite(ratio) else 0
    if r < 1 or abs(ratio - r) > 1e-9 * ratio:
        raise OptionError(f"dt_plan_s ({dt_plan_s} s) must be a whole multiple of the timestep ({timestep_s} s)")
    n = q_plan.shape[0]
    m = (n - 1) * r + 1
    if n == 1:
        return np.repeat(q_plan, m, axis=0), np.zeros((m, N_JOINTS)), r
    t_plan = np.arange(n) * dt_plan_s
    spline = CubicSpline(t_plan, q_plan, axis=0)  # not-a-knot ends (a line for N = 2)
    t_phys = np.minimum(np.arange(m) * timestep_s, t_plan[-1])
    dq = spline(t_phys, 1) if velocity_feedforward else np.zeros((m, N_JOINTS))
    q = spline(t_phys)
    q[::r] = q_plan  # exact at the plan's samples
    return q, dq, r


def track_joint_trajectory(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    q_plan_rad: np.ndarray,
    dt_plan_s: float,
    velocity_feedforward: bool = True,
) -> TrackingResult:
    """Simulate the plan from q_plan[0] (after ``mj_resetData``; initial joint velocity = the spline's)
    and compare executed with commanded tool0 poses at the plan's sample times.

    ``data`` is reset and used as the rollout's scratch; the same inputs give bitwise identical results.
    Actuators other than the arm's servos (a later gripper) keep ctrl 0.
    """
    q_cmd, dq_cmd, r = servo_controls(q_plan_rad, dt_plan_s, model.opt.timestep, velocity_feedforward)
    m = q_cmd.shape[0]
    pos_ids, vel_ids = servo_actuator_ids(model)
    qpos_ids = arm_qpos_ids(model)
    ctrl = np.zeros((m, model.nu))
    ctrl[:, pos_ids] = q_cmd
    ctrl[:, vel_ids] = dq_cmd

    mujoco.mj_resetData(model, data)  # also clears the solver warm start (docs/design.md, MuJoCo: determinism)
    data.qpos[qpos_ids] = q_cmd[0]
    data.qvel[qpos_ids] = dq_cmd[0]
    state_spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    initial_state = np.empty(mujoco.mj_stateSize(model, state_spec))
    mujoco.mj_getState(model, data, initial_state, state_spec)

    t0 = time.perf_counter()
    state, sensordata = mujoco.rollout.rollout(model, data, initial_state, ctrl, initial_warmstart=np.zeros(model.nv))
    us_per_step = (time.perf_counter() - t0) * 1e6 / m
    state, sensordata = state[0], sensordata[0]

    plan_rows = np.arange(0, m, r)  # row k describes t_k (see module docstring)
    pos_adr = model.sensor(TOOL_POS_SENSOR).adr[0]
    quat_adr = model.sensor(TOOL_QUAT_SENSOR).adr[0]
    pos = sensordata[plan_rows, pos_adr : pos_adr + 3]
    quat = sensordata[plan_rows, quat_adr : quat_adr + 4]
    # state row k is after step k, i.e. at t_k+1; FULLPHYSICS = [time, qpos, qvel, act, ...]
    qpos_exec = np.vstack([initial_state[1 : 1 + model.nq], state[plan_rows[1:] - 1, 1 : 1 + model.nq]])
    q_exec = qpos_exec[:, qpos_ids]

    q_plan = q_cmd[plan_rows]
    pos_cmd, quat_cmd = _tool_poses(model, q_plan, qpos_ids)
    pos_error = np.linalg.norm(pos - pos_cmd, axis=1)
    rot_error = _quat_angle(quat_cmd, quat)
    t_s = plan_rows * model.opt.timestep
    fields = (t_s, q_plan, q_exec, pos_cmd, pos, quat_cmd, quat, pos_error, rot_error)
    arrays = [np.ascontiguousarray(a) for a in fields]
    for a in arrays:
        a.flags.writeable = False
    return TrackingResult(*arrays, n_steps=m, us_per_step=us_per_step)


def _tool_poses(model: mujoco.MjModel, q_rad: np.ndarray, qpos_ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N, 6) joints -> tool0 site (N, 3) position [m] and (N, 4) quaternion, by MuJoCo kinematics."""
    scratch = mujoco.MjData(model)
    site = model.site(TOOL_SITE).id
    pos = np.empty((q_rad.shape[0], 3))
    quat = np.empty((q_rad.shape[0], 4))
    for i, q in enumerate(q_rad):
        scratch.qpos[qpos_ids] = q
        mujoco.mj_kinematics(model, scratch)
        pos[i] = scratch.site_xpos[site]
        mujoco.mju_mat2Quat(quat[i], scratch.site_xmat[site])
    return pos, quat


def _quat_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, 4), (N, 4) unit quaternions (w, x, y, z) -> (N,) angle [rad] of the rotation between them."""
    w = np.abs(np.einsum("ij,ij->i", a, b))  # |scalar part of conj(a) b|, sign-blind
    aw, av = a[:, :1], a[:, 1:]
    bw, bv = b[:, :1], b[:, 1:]
    vec = aw * bv - bw * av - np.cross(av, bv)  # vector part of conj(a) b
    return 2.0 * np.arctan2(np.linalg.norm(vec, axis=1), w)
