"""A compiled scene put in a state without running a rollout: the part at a given pose, released or held.

For checking a scene (scene_check.py: the part resting at its placed pose, the arm at home) and for pictures of
it (``placectl scene render``: the arm holding the part where it is, by the UR5's closed-form IK).
"""

from __future__ import annotations

import mujoco
import numpy as np

from placectl.sim.ik_types import Q_SEED_RAD
from placectl.sim.robot_model import arm_qpos_ids
from placectl.sim.scene import PART, WELD, SceneConfig
from placectl.ur5.analytic_ik import solve_trajectory


def placed_part_pose(config: SceneConfig) -> np.ndarray:
    """(4, 4) T_base_part [m]: the part at the scene's placed pose in the fixture where the config stands it."""
    return config.jig_pose.T_base_jig() @ np.asarray(config.scene.T_fixture_placed)


def holding_q(config: SceneConfig, T_base_part: np.ndarray) -> np.ndarray | None:
    """(6,) the arm's joints [rad] whose gripper holds the part at T_base_part (4, 4) [m] through the grasp: the
    closed-form IK branch nearest the rollout's seed; None when the UR5 cannot reach it."""
    T_base_tool0 = T_base_part @ np.linalg.inv(config.T_tool0_part())
    q = solve_trajectory(T_base_tool0[None], Q_SEED_RAD).q_rad[0]
    return q if np.all(np.isfinite(q)) else None


def part_state(model: mujoco.MjModel, config: SceneConfig, T_base_part: np.ndarray, *, hold: bool) -> mujoco.MjData:
    """The arm at home and the part's free joint at T_base_part (4, 4) [m], released (the gripper's weld off),
    forward-computed. hold: the arm's joints instead at the IK solution nearest the rollout's seed whose gripper
    holds the part there through the grasp (at home when the UR5 cannot reach it)."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    data.eq_active[model.equality(WELD).id] = 0
    adr = model.jnt_qposadr[model.body(PART).jntadr[0]]
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(T_base_part[:3, :3]).ravel())
    data.qpos[adr : adr + 3] = T_base_part[:3, 3]
    data.qpos[adr + 3 : adr + 7] = quat
    q = holding_q(config, T_base_part) if hold else None
    if q is not None:
        data.qpos[arm_qpos_ids(model)] = q
    mujoco.mj_forward(model, data)
    return data
