"""Smoothing a noisy recording before encoding (an input from vision, thesis 8.2.3 and 9.2).

A Savitzky-Golay filter (cubic, window ``smooth_s``) keeps the shape of each sub-movement and its end
points while white sensor noise is averaged out; without it the noise reaches the DMPs' start
velocity, their goals and their fitted shapes (the spikes of the thesis's Fig. 8-12 and 8-14).
"""

from __future__ import annotations

import numpy as np
from scipy.signal import savgol_filter


def smooth_pose(pose: np.ndarray, dt_s: float, window_s: float) -> np.ndarray:
    """(P, n_dof) samples every dt_s [s] -> the same, smoothed over window_s [s]."""
    window = int(round(window_s / dt_s)) | 1
    if window < 5 or pose.shape[0] <= window:
        return pose.copy()
    return savgol_filter(pose, window, 3, axis=0, mode="interp")
