"""Did the part click into place? Evaluated on the settled final state of a rollout.

placed = all of
- pose: the part's pose in the jig frame is within Table 7-1's margins of the placed pose
  (x, y, z 13 mm; roll, pitch 0.05 rad; yaw 0.07 rad; the margins only pre-filter: the capture
  window of the latch is about +-1-2 mm);
- captured: the latch is back at rest (its slide within ``LATCH_REST_TOL_M`` of the stop) and the
  part's back edge is under the tooth: at least ``TOOTH_GRIP_M`` of overlap in y and the top corners of
  the back edge below the tooth's underside (plus ``PENETRATION_TOL_M`` of contact softness);
- force: the peak contact force on the part stayed below the bound (100 N by default).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from placectl.dmp.pose import POSE_DOFS, is_angle
from placectl.dmp.rotations import matrix_to_rpy
from placectl.sim.precheck import MARGINS
from placectl.sim.scene import JIG, PART, SceneConfig

LATCH_REST_TOL_M = 0.0005
TOOTH_GRIP_M = 0.0005
PENETRATION_TOL_M = 0.0003


@dataclass(frozen=True)
class Evaluation:
    """placed, and why not (reason '' when placed); pose_error (6,) part in the jig frame minus the placed
    pose: x, y, z [m], roll, pitch, yaw [rad]; peak_force_n [N]; latch_m: the latch's slide [m]."""

    placed: bool
    reason: str
    pose_error: np.ndarray
    within_margins: bool
    captured: bool
    peak_force_n: float
    latch_m: float


def evaluate_final_state(
    m: mujoco.MjModel, d: mujoco.MjData, config: SceneConfig, peak_force_n: float, force_bound_n: float
) -> Evaluation:
    geo = config.geometry
    T_base_jig = config.jig_pose.T_base_jig()
    body = m.body(PART).id
    T_base_part = np.eye(4)
    T_base_part[:3, :3] = d.xmat[body].reshape(3, 3)
    T_base_part[:3, 3] = d.xpos[body]
    T_jig_part = np.linalg.inv(T_base_jig) @ T_base_part
    err = np.concatenate(
        [T_jig_part[:3, 3] - (0.0, 0.0, 0.5 * geo.part_thickness_m), matrix_to_rpy(T_jig_part[:3, :3])]
    )
    over = np.abs(err) > np.asarray(MARGINS)
    latch_m = float(d.qpos[m.joint(f"{JIG}_latch").qposadr[0]])

    L, W, T = geo.part_length_m, geo.part_width_m, geo.part_thickness_m
    back_top = T_jig_part[:3, :3] @ np.array([[-W / 2, L / 2, T / 2], [W / 2, L / 2, T / 2]]).T + T_jig_part[:3, 3:4]
    tooth_tip_y = L / 2 + geo.latch_clearance_m - geo.tooth_overhang_m
    under_tooth = bool(
        np.all(back_top[1] >= tooth_tip_y + TOOTH_GRIP_M)
        and np.all(back_top[2] <= geo.tooth_underside_m + PENETRATION_TOL_M)
    )
    latch_at_rest = latch_m <= LATCH_REST_TOL_M
    captured = under_tooth and latch_at_rest
    reasons = []
    if over.any():
        i = int(np.flatnonzero(over)[0])
        unit, scale = ("rad", 1.0) if is_angle(i) else ("mm", 1e3)
        reasons.append(f"part {POSE_DOFS[i]} off by {err[i] * scale:.3g} {unit} (margin {MARGINS[i] * scale:g} {unit})")
    if not latch_at_rest:
        reasons.append(f"latch held open by {latch_m * 1e3:.2f} mm")
    elif not under_tooth:
        reasons.append("part not under the latch tooth")
    if peak_force_n >= force_bound_n:
        reasons.append(f"peak contact force {peak_force_n:.0f} N >= {force_bound_n:g} N")
    return Evaluation(
        placed=not reasons,
        reason="; ".join(reasons),
        pose_error=err,
        within_margins=not over.any(),
        captured=captured,
        peak_force_n=peak_force_n,
        latch_m=latch_m,
    )
