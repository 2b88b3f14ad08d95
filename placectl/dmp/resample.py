"""Duplicate time stamps, resampling to a uniform grid and trimming the still ends (thesis 3.2).

Pure numpy. Times are seconds, positions metres, orientations unit quaternions (w, x, y, z) that are
already hemisphere-continuous (see rotations.quat_hemisphere_continuous).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from placectl.dmp.rotations import quat_normalize

SMOOTH_WINDOW_S = 0.1  # white noise averages out over this window before it can count as motion
M_PER_RAD = 0.1  # weight of angular speed [rad/s] in the combined speed [m/s]
SPEED_THRESHOLD = 0.02  # of the peak combined speed (thesis 3.2: 2 % of the maximum velocity)
PAD_FRACTION = 0.025  # of the moved duration, on each side: thesis 3.2's tau = 1.05 x thresholded duration


@dataclass(frozen=True)
class TimeStats:
    """Sampling of the input after duplicates were dropped.

    median_dt_s, max_gap_s: median and largest step [s]; max_gap_at_s: start of the largest step on
    the input's time axis [s]; uniform: every step within 1 % of the median.
    """

    median_dt_s: float
    max_gap_s: float
    max_gap_at_s: float
    uniform: bool


@dataclass(frozen=True)
class TrimBounds:
    """Kept samples ``start:stop`` of a uniform grid, the peak combined speed, and the trimmed seconds."""

    start: int
    stop: int
    peak_speed: float
    trimmed_start_s: float
    trimmed_end_s: float


def first_of_each_time(t_s: np.ndarray) -> np.ndarray:
    """(N,) non-decreasing times -> (N,) bool mask keeping the first row of each run of equal times."""
    keep = np.ones(t_s.shape[0], dtype=bool)
    keep[1:] = np.diff(t_s) > 0
    return keep


def time_stats(t_s: np.ndarray) -> TimeStats:
    """(N,) strictly increasing times, N >= 2 -> median step, largest gap and where it is."""
    dt = np.diff(t_s)
    median = float(np.median(dt))
    i = int(np.argmax(dt))
    uniform = bool(np.all(np.abs(dt - median) <= 0.01 * median))
    return TimeStats(median_dt_s=median, max_gap_s=float(dt[i]), max_gap_at_s=float(t_s[i] - t_s[0]), uniform=uniform)


def uniform_grid(duration_s: float, rate_hz: float) -> np.ndarray:
    """(M,) times k / rate_hz from 0 up to duration_s (inclusive, allowing 1 us of time stamp rounding)."""
    n = int(np.floor((duration_s + 1e-6) * rate_hz)) + 1
    return np.arange(n) / rate_hz


def resample_linear(t_s: np.ndarray, values: np.ndarray, t_grid_s: np.ndarray) -> np.ndarray:
    """Linear interpolation of (N, k) values at (N,) times onto (M,) grid times -> (M, k)."""
    return np.stack([np.interp(t_grid_s, t_s, values[:, j]) for j in range(values.shape[1])], axis=1)


def resample_quat(t_s: np.ndarray, quat: np.ndarray, t_grid_s: np.ndarray) -> np.ndarray:
    """Normalised linear interpolation (nlerp) of (N, 4) hemisphere-continuous quaternions -> (M, 4).

    Between neighbours a few milliseconds apart nlerp and slerp differ by far less than sensor noise.
    """
    k = np.clip(np.searchsorted(t_s, t_grid_s, side="right") - 1, 0, t_s.shape[0] - 2)
    span = t_s[k + 1] - t_s[k]
    alpha = np.clip((t_grid_s - t_s[k]) / span, 0.0, 1.0)[:, None]
    return quat_normalize((1.0 - alpha) * quat[k] + alpha * quat[k + 1])


def box_smooth(values: np.ndarray, window: int) -> np.ndarray:
    """Centred moving average of (M, ...) along axis 0 over ``window`` samples (odd), edges held."""
    if window <= 1 or values.shape[0] < 2:
        return np.array(values, dtype=np.float64)
    half = window // 2
    padded = np.concatenate([np.repeat(values[:1], half, axis=0), values, np.repeat(values[-1:], half, axis=0)])
    csum = np.cumsum(padded, axis=0)
    csum = np.concatenate([np.zeros_like(csum[:1]), csum])
    return (csum[window:] - csum[:-window]) / window


def combined_speed(pos_m: np.ndarray, quat: np.ndarray, dt_s: float, window_s: float = SMOOTH_WINDOW_S) -> np.ndarray:
    """(M,) smoothed |v| [m/s] + M_PER_RAD * |omega| [rad/s] on a uniform grid of step dt_s.

    pos_m (M, 3) and hemisphere-continuous quat (M, 4) are box-smoothed over window_s before
    differentiating and the speed is smoothed again, so noise does not look like motion.
    For a unit quaternion |dq/dt| = |omega| / 2.
    """
    window = max(1, int(round(window_s / dt_s)) | 1)
    pos = box_smooth(pos_m, window)
    q = box_smooth(quat, window)
    lin = np.linalg.norm(np.gradient(pos, dt_s, axis=0), axis=1)
    ang = 2.0 * np.linalg.norm(np.gradient(q, dt_s, axis=0), axis=1)
    return box_smooth(lin + M_PER_RAD * ang, window)


def still_trim_bounds(
    speed: np.ndarray,
    dt_s: float,
    threshold: float = SPEED_THRESHOLD,
    pad_fraction: float = PAD_FRACTION,
) -> TrimBounds:
    """Keep from the first to the last sample above threshold x peak, padded (thesis 3.2), clipped.

    speed: (M,) combined speed on a uniform grid of step dt_s with a positive peak.
    """
    peak = float(speed.max())
    moving = np.flatnonzero(speed > threshold * peak)
    first, last = int(moving[0]), int(moving[-1])
    pad = int(np.ceil(pad_fraction * (last - first)))
    start, stop = max(0, first - pad), min(speed.shape[0], last + pad + 1)
    m = speed.shape[0]
    return TrimBounds(
        start=start, stop=stop, peak_speed=peak, trimmed_start_s=start * dt_s, trimmed_end_s=(m - stop) * dt_s
    )
