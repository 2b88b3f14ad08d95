"""Did the part click into place? Evaluated on the settled final state of a rollout, as the scene file says.

placed = all of
- pose: the part's pose in the fixture frame is within the scene's margins of its placed pose (Table 7-1 for
  the cover: x, y, z 13 mm; roll, pitch 0.05 rad; yaw 0.07 rad; the margins only pre-filter: the cover's
  latch captures within about +-1-2 mm);
- captured: every capture condition of the scene holds (placectl/scenes/description.py): a joint back at rest
  (the cover's latch within 0.5 mm of its stop), points of the part inside a box of the fixture frame (the
  cover's back edge under the latch tooth), two geoms in contact;
- force: the peak contact force on the part stayed below the bound (the scene's, 100 N for the cover).

The reason names the first failed margin, then the first failed capture condition (in the file's order), then
the force.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from placectl.dmp.pose import POSE_DOFS, is_angle
from placectl.dmp.rotations import matrix_to_rpy
from placectl.scenes.description import ContactCondition, JointCondition, PointsCondition
from placectl.sim.scene import PART, SceneConfig
from placectl.sim.scene_build import FIXTURE_PREFIX, PART_PREFIX


@dataclass(frozen=True)
class Evaluation:
    """placed, and why not (reason '' when placed); pose_error (6,) part in the fixture frame minus the placed
    pose: x, y, z [m], roll, pitch, yaw [rad]; peak_force_n [N]; latch_m: how far the capture joints are open
    (the largest displacement from rest in the direction the condition bounds, in m or rad; 0 without any)."""

    placed: bool
    reason: str
    pose_error: np.ndarray
    within_margins: bool
    captured: bool
    peak_force_n: float
    latch_m: float


def element_id(m: mujoco.MjModel, objtype: mujoco.mjtObj, name: str) -> int:
    """The id of the fixture's (else the part's) MJCF element ``name`` (scene_build.py prefixes them); -1 if none."""
    for prefix in (FIXTURE_PREFIX, PART_PREFIX):
        found = mujoco.mj_name2id(m, objtype, prefix + name)
        if found >= 0:
            return found
    return -1


def _joint(m, d, c: JointCondition) -> tuple[bool, float, str]:
    jid = element_id(m, mujoco.mjtObj.mjOBJ_JOINT, c.joint)
    slide = m.jnt_type[jid] == mujoco.mjtJoint.mjJNT_SLIDE
    scale, unit, shown = (c.length_scale, "mm", 1e3) if slide else (c.angle_scale, "deg", 180.0 / np.pi)
    q = float(d.qpos[m.jnt_qposadr[jid]])
    dev = q - c.rest * scale
    above = None if c.above is None else c.above * scale
    below = None if c.below is None else c.below * scale
    ok = (above is None or dev <= above) and (below is None or -dev <= below)
    opened = dev if below is None else (-dev if above is None else abs(dev))
    what = c.reason or f"joint {c.joint} not at rest"
    return ok, opened, f"{what} ({c.joint} {dev * shown:+.2f} {unit} from rest)"


def _points(T_jig_part: np.ndarray, c: PointsCondition) -> tuple[bool, str]:
    pts = T_jig_part[:3, :3] @ np.asarray(c.points_m, dtype=float).T + T_jig_part[:3, 3:4]
    ok = True
    for axis in range(3):
        if c.min_m[axis] is not None:
            ok = ok and bool(np.all(pts[axis] >= c.min_m[axis]))
        if c.max_m[axis] is not None:
            ok = ok and bool(np.all(pts[axis] <= c.max_m[axis]))
    return ok, c.reason or "part's points outside their box"


def _contact(m, d, c: ContactCondition) -> tuple[bool, str]:
    a, b = (element_id(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in c.geoms)
    pairs = {(int(d.contact.geom1[i]), int(d.contact.geom2[i])) for i in range(d.ncon)}
    ok = (a, b) in pairs or (b, a) in pairs
    return ok, c.reason or f"{c.geoms[0]} not touching {c.geoms[1]}"


def evaluate_final_state(
    m: mujoco.MjModel, d: mujoco.MjData, config: SceneConfig, peak_force_n: float, force_bound_n: float
) -> Evaluation:
    scene = config.scene
    body = m.body(PART).id
    T_base_part = np.eye(4)
    T_base_part[:3, :3] = d.xmat[body].reshape(3, 3)
    T_base_part[:3, 3] = d.xpos[body]
    T_jig_part = np.linalg.inv(config.jig_pose.T_base_jig()) @ T_base_part
    placed = scene.T_fixture_placed
    err = np.concatenate([T_jig_part[:3, 3] - placed[:3, 3], matrix_to_rpy(placed[:3, :3].T @ T_jig_part[:3, :3])])
    margins = np.asarray(scene.margins)
    over = np.abs(err) > margins
    reasons = []
    if over.any():
        i = int(np.flatnonzero(over)[0])
        unit, scale = ("rad", 1.0) if is_angle(i) else ("mm", 1e3)
        reasons.append(f"part {POSE_DOFS[i]} off by {err[i] * scale:.3g} {unit} (margin {margins[i] * scale:g} {unit})")
    captured, opened, capture_reason = True, [], ""
    for c in scene.capture:
        if isinstance(c, JointCondition):
            ok, open_by, why = _joint(m, d, c)
            opened.append(open_by)
        elif isinstance(c, PointsCondition):
            ok, why = _points(T_jig_part, c)
        else:
            ok, why = _contact(m, d, c)
        if not ok and captured:
            captured, capture_reason = False, why
    if not captured:
        reasons.append(capture_reason)
    if peak_force_n >= force_bound_n:
        reasons.append(f"peak contact force {peak_force_n:.0f} N >= {force_bound_n:g} N")
    return Evaluation(
        placed=not reasons,
        reason="; ".join(reasons),
        pose_error=err,
        within_margins=not over.any(),
        captured=captured,
        peak_force_n=peak_force_n,
        latch_m=max(opened) if opened else 0.0,
    )
