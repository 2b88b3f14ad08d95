"""Splitting a demonstration into sub-movements, one DMP each (thesis 5.2, 7.1.5).

The thesis split by hand "such that resulting sub-trajectories can be easily approximated" and
names automatic splitting as required before industrial use (9.2). Our automatic criterion:

1. speed(t) = |dp/dt| + 0.1 m/rad * |d(rpy)/dt|, from a Savitzky-Golay derivative over 0.25 s (so
   white sensor noise does not create minima);
2. candidate splits are the local minima of speed where it drops to at most 40 % of the smaller of
   the two neighbouring peaks (relative depth ``MIN_DEPTH``, so a slow rotation between fast
   translations counts as much as a fast one): the pauses and hesitations between sub-movements,
   where a human changes what they are doing (velocity-based segmentation);
3. each segment lasts at least ``min_segment_s``; of the candidates, the deepest are kept, at most
   ``max_segments - 1`` splits.

A movement without such pauses stays one DMP.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import find_peaks, savgol_filter

from placectl.dmp.pose import ANGLE_DOFS, POSITION_DOFS
from placectl.errors import OptionError

ANGULAR_LENGTH_M = 0.1  # metres per radian when adding angular to linear speed
SMOOTH_S = 0.25
NOISE_PROMINENCE = 0.02  # minima shallower than this share of the peak speed are noise
MIN_DEPTH = 0.6  # a split point's speed is at most 40 % of the smaller neighbouring peak


def combined_speed(pose: np.ndarray, dt_s: float) -> np.ndarray:
    """(P,) speed [m/s] of pose (P, 6): linear plus ANGULAR_LENGTH_M times angular."""
    window = max(5, int(round(SMOOTH_S / dt_s)) | 1)
    if pose.shape[0] <= window:
        vel = np.gradient(pose, dt_s, axis=0)
    else:
        vel = savgol_filter(pose, window, 2, deriv=1, delta=dt_s, axis=0)
    return np.linalg.norm(vel[:, POSITION_DOFS], axis=1) + ANGULAR_LENGTH_M * np.linalg.norm(vel[:, ANGLE_DOFS], axis=1)


def auto_split(pose: np.ndarray, dt_s: float, *, min_segment_s: float, max_segments: int) -> list[int]:
    """Segment boundaries [0, ..., P-1] as grid indices, by the criterion of the module docstring."""
    n = pose.shape[0]
    speed = combined_speed(pose, dt_s)
    min_len = max(2, int(round(min_segment_s / dt_s)))
    if max_segments <= 1 or n < 2 * min_len or speed.max() <= 0:
        return [0, n - 1]
    minima, _ = find_peaks(-speed, prominence=NOISE_PROMINENCE * speed.max())
    depth = np.array([_relative_depth(speed, minima, k) for k in range(minima.size)])
    keep = (depth >= MIN_DEPTH) & (minima >= min_len) & (minima <= n - 1 - min_len)
    chosen: list[int] = []
    for k in np.flatnonzero(keep)[np.argsort(-depth[keep], kind="stable")]:
        if len(chosen) == max_segments - 1:
            break
        if all(abs(int(minima[k]) - j) >= min_len for j in chosen):
            chosen.append(int(minima[k]))
    return [0, *sorted(chosen), n - 1]


def _relative_depth(speed: np.ndarray, minima: np.ndarray, k: int) -> float:
    """1 - speed at minimum k / the smaller of the highest speeds between it and its neighbours."""
    lo = 0 if k == 0 else minima[k - 1]
    hi = speed.size if k == minima.size - 1 else minima[k + 1] + 1
    i = minima[k]
    peak = min(speed[lo : i + 1].max(), speed[i:hi].max())
    return 0.0 if peak <= 0 else 1.0 - speed[i] / peak


def manual_split(split_s: list[float], n_points: int, dt_s: float) -> list[int]:
    """Boundaries from user split times [s] (snapped to the grid), validated against the duration."""
    duration = (n_points - 1) * dt_s
    idx = [int(round(t / dt_s)) for t in split_s]
    for t, i in zip(split_s, idx):
        if not 2 <= i <= n_points - 3:
            raise OptionError(
                f"--split {t:g} s is outside the trimmed demonstration; split times must lie strictly "
                f"between 0 and {duration:.3f} s (with at least {2 * dt_s:.3f} s on each side)"
            )
    bounds = [0, *idx, n_points - 1]
    for a, b in zip(bounds, bounds[1:]):
        if b - a < 2:
            raise OptionError(f"--split times {a * dt_s:.3f} and {b * dt_s:.3f} s are closer than 2 samples")
    return bounds
