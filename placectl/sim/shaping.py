"""A dense "how far from placed" for the samples that did not place: a switch beyond the thesis.

The thesis's final cost (Eq. 7-10, :mod:`placectl.sim.cost`) is binary, kappa when not placed; its 9.1
names that as a reason the learning failed. :func:`placement_shaping` orders the failed samples, for
``EvaluatorOptions.shaping`` (samples.py) to add to their last segment's cost. Pure numpy.
"""

from __future__ import annotations

import numpy as np

CAPTURE_TOL = (0.001, 0.001, 0.001, 0.02, 0.02, 0.02)  # about the latch's capture window [m, rad]
LATCH_TOL_M = 0.001
SHAPING_CAP = 30.0  # a normalised error counts at most this much


def placement_shaping(
    pose_error: np.ndarray, latch_open_m: np.ndarray, end_error: np.ndarray, margins: np.ndarray
) -> np.ndarray:
    """A dense "how far from placed" for samples that did not place (a switch beyond the thesis).

    The thesis's final cost is binary (kappa when not placed), which its 9.1 names as a reason the
    learning failed: nearly every failed sample costs the same. This term orders them: for a simulated
    sample, sum_d min(|pose_error_d| / CAPTURE_TOL_d, 30)^2 + min(latch_open / 1 mm, 30)^2 (pose_error
    (B, 6): the part in the jig frame minus placed; latch_open_m (B,)); for a sample the pre-check
    refused (pose_error NaN), 6 * 30^2 + 30^2 plus sum_d (end_error_d / margin_d)^2 (end_error (B, 6):
    the planned end point minus the target), so a refused sample always ranks below a simulated one.
    Returns (B,) >= 0.
    """
    pose_error = np.asarray(pose_error, dtype=float)
    simulated = np.all(np.isfinite(pose_error), axis=1)
    tol = np.asarray(CAPTURE_TOL)
    pose_term = np.minimum(np.abs(np.nan_to_num(pose_error)) / tol, SHAPING_CAP) ** 2
    latch_term = np.minimum(np.maximum(np.asarray(latch_open_m, dtype=float), 0.0) / LATCH_TOL_M, SHAPING_CAP) ** 2
    refused = 7 * SHAPING_CAP**2 + np.sum((np.asarray(end_error, dtype=float) / np.asarray(margins)) ** 2, axis=1)
    return np.where(simulated, pose_term.sum(axis=1) + np.nan_to_num(latch_term), refused)
