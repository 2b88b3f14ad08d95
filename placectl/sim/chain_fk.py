"""Forward kinematics of a serial chain of revolute joints, vectorised over waypoints (pure numpy).

The same products pinocchio.forwardKinematics forms, for N joint vectors at once: the IK checks the
closed-form solutions of a whole trajectory with it (placectl.sim.kinematics).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from placectl.errors import OptionError


def serial_chain(model: pin.Model, frame_id: int, oMbase: pin.SE3) -> tuple:
    """The model's kinematic chain base -> frame as constants for :func:`chain_fk`.

    Per joint (a serial chain of revolute joints, as in ur5_robot.urdf): the joint placement's rotation
    P and the Rodrigues terms P K, P K^2 of its axis (P Rot(a, q) = P + sin q P K + (1 - cos q) P K^2),
    and its translation; then base's inverse placement first and the frame's placement last.
    """
    frame = model.frames[frame_id]
    axes = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0), "JointModelRZ": (0.0, 0.0, 1.0)}
    joints = []
    for j in range(1, model.njoints):
        kind = model.joints[j].shortname()
        if model.parents[j] != j - 1 or kind not in axes:
            raise OptionError(f"not a serial chain of revolute joints: joint {model.names[j]} ({kind})")
        a = np.array(axes[kind])
        K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
        P = model.jointPlacements[j]
        joints.append((P.rotation.copy(), P.rotation @ K, P.rotation @ K @ K, P.translation.copy()))
    if frame.parentJoint != model.njoints - 1:
        raise OptionError(f"frame {frame.name} is not on the chain's last joint")
    base_inv = oMbase.inverse()
    return (
        base_inv.rotation.copy(),
        base_inv.translation.copy(),
        joints,
        frame.placement.rotation.copy(),
        frame.placement.translation.copy(),
    )


def chain_fk(chain: tuple, q_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N, 6) joints [rad] -> rotations (N, 3, 3) and positions (N, 3) [m] of the chain's frame in base:
    the products pinocchio.forwardKinematics forms, for all waypoints at once."""
    R0, p0, joints, Rf, pf = chain
    n = q_rad.shape[0]
    R, p = np.broadcast_to(R0, (n, 3, 3)), np.broadcast_to(p0, (n, 3))
    c, s = np.cos(q_rad), np.sin(q_rad)
    for j, (P, PK, PK2, t) in enumerate(joints):
        p = p + R @ t
        R = R @ (P + s[:, j, None, None] * PK + (1.0 - c[:, j, None, None]) * PK2)
    return R @ Rf, p + R @ pf
