"""One simulated execution of a tool trajectory: IK, physics with release and settling, evaluation.

1. IK (Pinocchio, kinematics.py) of every waypoint, warm-started from the previous one; at the first
   waypoint that fails (residual, joint limit, joint speed) the robot executes only the converted
   prefix, as MoveIt's computeCartesianPath did in the thesis (``ik_fraction``).
2. Physics (MuJoCo, one ``mujoco.rollout`` call): the servos follow the joint plan (tracking.py), the
   part welded to the gripper; at the end of the plan the weld is switched off (the gripper lets go,
   via the rollout's per-step EQ_ACTIVE control) and the arm holds still for ``settle_s``.
3. Evaluation (evaluate.py) of the final state: placed = part pose in the jig frame within Table 7-1's
   margins AND part captured under the latch tooth with the latch back at rest AND peak contact force
   on the part below ``force_bound_n``.

A scene with touch-offs (``locate``: locate.py) first probes where the fixture stands in the world, and
the trajectory is shifted by what the probes read before step 1 (``Outcome.located_m``).

Deterministic: the model is built once, ``mj_resetData`` before every run, the solver's warm start
zeroed, so the same trajectory gives bitwise the same outcome in any process.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import mujoco
import mujoco.rollout
import numpy as np

from placectl.dmp.orientation import RPY_CHART, PoseChart
from placectl.sim.compliance import lock_ids, unlock_step
from placectl.sim.evaluate import Evaluation, evaluate_final_state
from placectl.sim.ik_types import Q_SEED_RAD, IkOptions  # noqa: F401 (Q_SEED_RAD re-exported)
from placectl.sim.kinematics import Ur5Kinematics
from placectl.sim.robot_model import TOOL_POS_SENSOR, TOOL_QUAT_SENSOR, arm_qpos_ids, servo_actuator_ids
from placectl.sim.scene import (
    PART,
    WELD,
    SceneConfig,
    compile_scene,
    touch_sensor_adrs,
)
from placectl.sim.tool_poses import tcp_of_tool0, tool0_transforms
from placectl.sim.tracking import servo_controls
from placectl.sim.world_model import WorldModel, is_nominal

STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS
CONTROL_SPEC = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_EQ_ACTIVE


@dataclass(frozen=True)
class SimOptions:
    settle_s: float = 0.6  # after release [s]
    force_bound_n: float | None = None  # peak contact force on the part for a placement to count [N]; None: the scene's
    ik: IkOptions = field(default_factory=IkOptions)


@dataclass(frozen=True)
class Outcome:
    """What one execution did. Arrays are read-only.

    ik_fraction: share of waypoints converted to joints; ik_reason: '' or why IK stopped.
    q_rad (n, 6): the executed joint plan (n = converted waypoints); tool_pos_m (n, 3), tool_quat (n, 4):
    the TCP's position [m] and unit quaternion (w, x, y, z) as MuJoCo executed them (tool0's without a
    TCP), at the plan's sample times. evaluation: placed, why not, pose error, peak force, latch state.
    warnings: MuJoCo warnings raised (0 expected).
    """

    ik_fraction: float
    ik_reason: str
    q_rad: np.ndarray
    tool_pos_m: np.ndarray
    tool_quat: np.ndarray
    evaluation: Evaluation
    warnings: int
    located_m: tuple[float | None, ...] | None = None  # the touch-offs' readings (locate.py); None: no probes

    @property
    def placed(self) -> bool:
        return self.evaluation.placed


class Simulator:
    """One compiled scene per process; ``run`` any number of trajectories on it."""

    def __init__(self, config: SceneConfig | None = None, options: SimOptions | None = None) -> None:
        self.config = config or SceneConfig()
        self.options = options or SimOptions()
        self.model = compile_scene(self.config)
        self.data = mujoco.MjData(self.model)
        self.kinematics = Ur5Kinematics()
        self._pos_ids, self._vel_ids = servo_actuator_ids(self.model)
        self._qpos_ids = arm_qpos_ids(self.model)
        self._part_qpos = self.model.joint(PART).qposadr[0]
        self._weld = self.model.equality(WELD).id
        self._locks = lock_ids(self.model)
        self.worlds = WorldModel(self.model, self.config)
        self.locator = None
        if self.config.scene.locate:
            from placectl.sim.locate import Locator

            self.locator = Locator(self)

    def run(
        self, tool_pose: np.ndarray, dt_s: float, world: np.ndarray | None = None, chart: PoseChart = RPY_CHART
    ) -> Outcome:
        """Execute (N, 6) TCP poses (the scene's ``tcp``; tool0's without) x, y, z [m], roll, pitch, yaw
        [rad] (or a plan's coordinates in ``chart``, dmp/orientation.py) sampled every dt_s [s], in ``world``
        (6,) (worlds.py; None: the nominal model). The model is restored afterwards."""
        if is_nominal(world):
            return self._located(tool_pose, dt_s, self.config, chart, None)
        try:
            return self._located(tool_pose, dt_s, self.worlds.apply(world), chart, world)
        finally:
            self.worlds.restore()

    def _located(
        self, tool_pose: np.ndarray, dt_s: float, config: SceneConfig, chart: PoseChart, world: np.ndarray | None
    ) -> Outcome:
        """The scene's touch-offs first (none: as is), then the trajectory shifted by what they read."""
        if self.locator is None:
            return self._run(tool_pose, dt_s, config, chart)
        offsets = self.locator.offsets_m(world)
        shifted = np.array(tool_pose, dtype=np.float64)
        shifted[:, :3] += self.locator.shift_base_m(offsets)[None]
        return replace(self._run(shifted, dt_s, config, chart), located_m=offsets)

    def _run(self, tool_pose: np.ndarray, dt_s: float, config: SceneConfig, chart: PoseChart) -> Outcome:
        ik = self.kinematics.solve_trajectory(
            tool0_transforms(tool_pose, config.tcp, chart), Q_SEED_RAD, dt_s, self.options.ik
        )
        n_ok = len(tool_pose) if ik.first_failure is None else ik.first_failure
        q_plan = np.asarray(ik.q_rad[: max(n_ok, 1)]) if n_ok else np.asarray(ik.q_rad[:1])
        if not np.all(np.isfinite(q_plan)):
            q_plan = Q_SEED_RAD[None].copy()
        state, sensordata, r = self._simulate(q_plan, dt_s)
        m = self.model
        rows = np.arange(0, q_plan.shape[0] * r, r)
        pos_adr, quat_adr = m.sensor(TOOL_POS_SENSOR).adr[0], m.sensor(TOOL_QUAT_SENSOR).adr[0]
        touch = sensordata[:, touch_sensor_adrs(m)].sum(axis=1)
        mujoco.mj_setState(m, self.data, state[-1], STATE_SPEC)
        mujoco.mj_forward(m, self.data)
        bound = config.scene.force_bound_n if self.options.force_bound_n is None else self.options.force_bound_n
        evaluation = evaluate_final_state(m, self.data, config, float(touch.max()), bound)
        warnings = int(sum(w.number for w in self.data.warning))
        executed = tcp_of_tool0(
            sensordata[rows, pos_adr : pos_adr + 3], sensordata[rows, quat_adr : quat_adr + 4], config.tcp
        )
        arrays = [np.ascontiguousarray(a) for a in (q_plan, *executed)]
        for a in arrays:
            a.flags.writeable = False
        return Outcome(ik.ik_fraction, ik.reason, arrays[0], arrays[1], arrays[2], evaluation, warnings)

    def _simulate(self, q_plan: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray, int]:
        m = self.model
        q_cmd, dq_cmd, r = servo_controls(q_plan, dt_s, m.opt.timestep)
        n_settle = int(round(self.options.settle_s / m.opt.timestep))
        n_move = q_cmd.shape[0]
        unlock = unlock_step(n_move, m.opt.timestep, self.config.compliance)
        control = self.controls(q_cmd, dq_cmd, n_move + n_settle, held_steps=n_move, locked_steps=unlock)
        state, sensordata = self.play(control, q_cmd[0], dq_cmd[0])
        return state, sensordata, r

    def controls(
        self, q_cmd: np.ndarray, dq_cmd: np.ndarray, n_steps: int, *, held_steps: int, locked_steps: int
    ) -> np.ndarray:
        """(n_steps, nu + neq) physics-step controls: the servo commands q_cmd, dq_cmd (S, n_joints) [rad,
        rad/s], then q_cmd[-1] held still with zero velocity feed-forward; the gripper holding the part for
        the first ``held_steps``, a compliant tool locked for the first ``locked_steps``."""
        m = self.model
        n_move = q_cmd.shape[0]
        control = np.zeros((n_steps, m.nu + m.neq))
        control[:n_move, self._pos_ids] = q_cmd
        control[:n_move, self._vel_ids] = dq_cmd
        control[n_move:, self._pos_ids] = q_cmd[-1]
        control[:held_steps, m.nu + self._weld] = 1.0
        control[:locked_steps, m.nu + self._locks] = 1.0
        return control

    def play(self, control: np.ndarray, q0_rad: np.ndarray, dq0_rad_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The physics under ``control`` (:meth:`controls`) from the arm at q0, dq0 with the part held at its
        grasp (:meth:`start_state`), warm start zeroed: (state (steps, n), sensordata (steps, n_sensors))."""
        m, d = self.model, self.data
        initial = self.start_state(q0_rad, dq0_rad_s)
        state, sensordata = mujoco.rollout.rollout(
            m, d, initial, control, control_spec=CONTROL_SPEC, initial_warmstart=np.zeros(m.nv)
        )
        return state[0], sensordata[0]

    def start_state(self, q0_rad: np.ndarray, dq0_rad_s: np.ndarray) -> np.ndarray:
        """The full physics state at rest-or-moving arm joints q0, dq0 with the part held at its grasp."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[self._qpos_ids] = q0_rad
        d.qvel[self._qpos_ids] = dq0_rad_s
        mujoco.mj_kinematics(m, d)
        T_base_part = _tool0_pose(m, d) @ self.config.T_tool0_part()
        d.qpos[self._part_qpos : self._part_qpos + 3] = T_base_part[:3, 3]
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, T_base_part[:3, :3].ravel())
        d.qpos[self._part_qpos + 3 : self._part_qpos + 7] = quat
        initial = np.empty(mujoco.mj_stateSize(m, STATE_SPEC))
        mujoco.mj_getState(m, d, initial, STATE_SPEC)
        return initial


def _tool0_pose(m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
    from placectl.sim.robot_model import TOOL_SITE

    site = m.site(TOOL_SITE).id
    T = np.eye(4)
    T[:3, :3] = d.site_xmat[site].reshape(3, 3)
    T[:3, 3] = d.site_xpos[site]
    return T
