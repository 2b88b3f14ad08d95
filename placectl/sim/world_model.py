"""A world (worlds.py) applied to a compiled scene: its ``mjModel`` fields changed in place, then restored.

- the jig: ``body_pos`` and ``body_quat`` of the jig body (a child of the world body, so its pose is
  the model's), moved by (dx, dy, dz) and turned by dyaw about the base z axis through its origin;
- friction: every geom's ``geom_friction`` (sliding, torsional, rolling) times ``friction_scale``
  (MuJoCo takes the larger of two geoms' coefficients, so every contact's friction scales alike);
- the part's mass: ``body_mass`` and ``body_inertia`` of the part body times ``mass_scale``, then
  ``mj_setConst`` so that the constants derived from the masses (``body_invweight0`` and the rest,
  which scale the constraints' softness) are those of the new mass, as a compile would make them.

Restoring writes the nominal values back and runs ``mj_setConst`` again, so the model is bitwise the
compiled one (tested): a nominal rollout after any number of perturbed ones is the nominal rollout.
No compile: applying a world costs microseconds (benchmarks/bench_worlds.py prints it against a compile).
"""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np

from placectl.sim.scene import JIG, PART, JigPose, SceneConfig
from placectl.sim.worlds import NOMINAL_WORLD, check_worlds


def is_nominal(world: np.ndarray | None) -> bool:
    return world is None or bool(np.array_equal(np.asarray(world, dtype=float), NOMINAL_WORLD))


def moved_jig(pose: JigPose, world: np.ndarray) -> JigPose:
    """Where the jig of ``world`` really stands: moved by (dx, dy, dz) [m], turned by dyaw [rad]."""
    dx, dy, dz, dyaw = (float(v) for v in world[:4])
    return JigPose(tuple(p + d for p, d in zip(pose.pos_m, (dx, dy, dz))), pose.yaw_rad + dyaw)


class WorldModel:
    """Applies worlds to one compiled scene ``model`` of ``config``; one world at a time."""

    def __init__(self, model: mujoco.MjModel, config: SceneConfig) -> None:
        self.model, self.config = model, config
        self._jig = model.body(JIG).id
        self._part = model.body(PART).id
        self._nominal = {
            "body_pos": model.body_pos[self._jig].copy(),
            "body_quat": model.body_quat[self._jig].copy(),
            "geom_friction": model.geom_friction.copy(),
            "body_mass": float(model.body_mass[self._part]),
            "body_inertia": model.body_inertia[self._part].copy(),
        }
        self._scratch = mujoco.MjData(model)  # mj_setConst's workspace, never the simulation's data
        self.applied = False

    def apply(self, world: np.ndarray) -> SceneConfig:
        """Change the model to ``world`` (6,); return the scene config whose jig pose is the world's
        (what the evaluation measures the part against)."""
        w = check_worlds(np.asarray(world, dtype=float)[None], 1, "world")[0]
        m, n = self.model, self._nominal
        pose = moved_jig(self.config.jig_pose, w)
        m.body_pos[self._jig] = pose.pos_m
        m.body_quat[self._jig] = pose.quat_wxyz()
        m.geom_friction[:] = n["geom_friction"] * w[4]
        m.body_mass[self._part] = n["body_mass"] * w[5]
        m.body_inertia[self._part] = n["body_inertia"] * w[5]
        if w[5] != 1.0:
            mujoco.mj_setConst(m, self._scratch)
        self.applied = True
        return replace(self.config, jig_pose=pose)

    def restore(self) -> None:
        """Back to the compiled model, bitwise."""
        if not self.applied:
            return
        m, n = self.model, self._nominal
        mass_changed = float(m.body_mass[self._part]) != n["body_mass"]
        m.body_pos[self._jig] = n["body_pos"]
        m.body_quat[self._jig] = n["body_quat"]
        m.geom_friction[:] = n["geom_friction"]
        m.body_mass[self._part] = n["body_mass"]
        m.body_inertia[self._part] = n["body_inertia"]
        if mass_changed:
            mujoco.mj_setConst(m, self._scratch)
        self.applied = False
