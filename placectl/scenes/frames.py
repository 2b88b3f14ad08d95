"""Frames of a scene file: (pos, rpy) -> 4 x 4 transforms, with right angles exact. Pure numpy.

cos and sin of a multiple of 90 degrees are snapped to 0, +-1 (``math.cos(math.pi)`` is -1 but
``math.sin(math.pi)`` is 1.2e-16), so a gripper "turned over by 180 deg" is exactly diag(1, -1, -1).
"""

from __future__ import annotations

import math

import numpy as np

SNAP = 1e-15


def _cs(angle_rad: float) -> tuple[float, float]:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return (0.0 if abs(c) < SNAP else c), (0.0 if abs(s) < SNAP else s)


def rpy_matrix(rpy_rad) -> np.ndarray:
    """(3,) roll, pitch, yaw [rad] -> (3, 3) R = Rz(yaw) Ry(pitch) Rx(roll) (about fixed axes)."""
    cr, sr = _cs(float(rpy_rad[0]))
    cp, sp = _cs(float(rpy_rad[1]))
    cy, sy = _cs(float(rpy_rad[2]))
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    Ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    Rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    return Rz @ (Ry @ Rx)


def pose_matrix(pos_m, rpy_rad) -> np.ndarray:
    """(4, 4) the frame at pos_m (3,) [m] turned by rpy_rad (3,) [rad]."""
    T = np.eye(4)
    T[:3, :3] = rpy_matrix(rpy_rad)
    T[:3, 3] = np.asarray(pos_m, dtype=np.float64)
    return T
