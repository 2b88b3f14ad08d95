"""Fitting the weights of a DMP sequence to a demonstration (thesis 3.2, 7.1.4).

Three methods, all on the same Gaussian bases:

- ``lwr``: the thesis's per-basis locally weighted regression (Eq. 7-9) of the target forcing term
  f_target of Eq. 3-4, each basis fitted on its own with weight matrix diag(psi_i).
- ``lsq``: regularised global least squares of f_target on all bases at once (Eq. 7-8 + ridge).
- ``traj``: regularised least squares directly on the trajectory. The rollout is affine in the
  weights (plan.py), so the weights that minimise the squared reproduction error are one linear
  solve. It needs no numerical derivatives of the demonstration (Eq. 3-4 needs the second), so it
  is also the robust choice for noisy recordings. Segments are fitted in order, each from the state
  in which the already fitted previous segment really ends, so errors do not accumulate.

benchmarks/bench_encoder.py measures the three; ``traj`` is the default by those numbers.
"""

from __future__ import annotations

import numpy as np

from placectl.dmp.dmp import DmpConstants, DmpSegment, DmpSequence, basis_centers_widths
from placectl.dmp.plan import segment_response

FIT_METHODS = ("lwr", "lsq", "traj")
RIDGE = 1e-9  # relative ridge: lambda = RIDGE * mean squared column norm of the design matrix


def _ridge_solve(H: np.ndarray, Y: np.ndarray, ridge: float = RIDGE) -> np.ndarray:
    """argmin_w ||H w - Y||^2 + lam ||w||^2 for H (P, N), Y (P, k); returns (N, k)."""
    gram = H.T @ H
    lam = ridge * np.trace(gram) / H.shape[1]
    return np.linalg.solve(gram + lam * np.eye(H.shape[1]), H.T @ Y)


def _start_velocity(pose: np.ndarray, dt_s: float, n: int = 5) -> np.ndarray:
    """Slope of a least-squares line through the first n samples: (n_dof,) [unit/s]."""
    n = min(n, pose.shape[0])
    t = np.arange(n) * dt_s
    t = t - t.mean()
    return (t @ (pose[:n] - pose[:n].mean(axis=0))) / max(float(t @ t), 1e-300)


def _forcing_target(x: np.ndarray, dt_s: float, tau_s: float, s: np.ndarray, K: float, D: float) -> np.ndarray:
    """f_target of Eq. 3-4 for one segment: x (P, n_dof) -> (P, n_dof)."""
    xd = np.gradient(x, dt_s, axis=0, edge_order=2)
    xdd = np.gradient(xd, dt_s, axis=0, edge_order=2)
    g, x0 = x[-1], x[0]
    return (tau_s**2 * xdd + D * tau_s * xd) / K - (g - x) + (g - x0) * s[:, None]


def fit_sequence(
    pose: np.ndarray,
    dt_s: float,
    bounds: list[int],
    constants: DmpConstants,
    method: str,
    *,
    dofs: tuple[str, ...],
    units: tuple[str, ...],
    frame: str,
    source_sha256: str,
) -> DmpSequence:
    """Fit one DMP per segment [bounds[k], bounds[k+1]] of pose (P, n_dof) sampled every dt_s.

    Goals are the demonstration at each segment's end and x0 the previous goal (thesis 3.2, 5.2).
    """
    if method not in FIT_METHODS:
        raise ValueError(f"fit method must be one of {', '.join(FIT_METHODS)}, got {method!r}")
    centers, widths = basis_centers_widths(constants)
    start_vel = _start_velocity(pose, dt_s)
    x_state, xd_state = pose[0].copy(), start_vel.copy()
    segments: list[DmpSegment] = []
    for i0, i1 in zip(bounds[:-1], bounds[1:]):
        steps = i1 - i0
        tau = steps * dt_s
        x_seg = pose[i0 : i1 + 1]
        x0, goal = pose[i0].copy(), pose[i1].copy()
        proto = DmpSegment(
            i0 * dt_s,
            i1 * dt_s,
            tau,
            x0,
            goal,
            np.zeros((pose.shape[1], constants.n_basis)),
            centers,
            widths,
            constants.K,
            constants.D,
            constants.alpha,
        )
        resp = segment_response(proto, dt_s, steps)
        if method == "traj":
            state = np.stack([x_state, xd_state * tau])  # (2, dof)
            known = resp.x_free @ state + np.outer(resp.x_in[:, 0], goal) + np.outer(resp.x_in[:, 1], x0)
            W = _ridge_solve(resp.x_in[1:, 2:], (x_seg - known)[1:]).T
        elif method == "lsq":
            f_target = _forcing_target(x_seg, dt_s, tau, resp.s, constants.K, constants.D)
            W = _ridge_solve(resp.phi, f_target).T
        else:
            f_target = _forcing_target(x_seg, dt_s, tau, resp.s, constants.K, constants.D)
            W = _lwr(resp.s, centers, widths, f_target)
        seg = DmpSegment(
            i0 * dt_s, i1 * dt_s, tau, x0, goal, W, centers, widths, constants.K, constants.D, constants.alpha
        )
        segments.append(seg)
        # the next segment starts where this one really ends
        inputs = np.concatenate([goal[:, None], x0[:, None], W], axis=1)  # (dof, N+2)
        state = np.stack([x_state, xd_state * tau], axis=1)  # (dof, 2)
        x_state = inputs @ resp.x_in[-1] + state @ resp.x_free[-1]
        xd_state = (inputs @ resp.v_in[-1] + state @ resp.v_free[-1]) / tau
    return DmpSequence(
        segments=tuple(segments),
        start_pos=pose[0].copy(),
        start_vel=start_vel,
        dt_s=dt_s,
        dofs=dofs,
        units=units,
        frame=frame,
        fit_method=method,
        source_sha256=source_sha256,
    )


def _lwr(s: np.ndarray, centers: np.ndarray, widths: np.ndarray, f_target: np.ndarray) -> np.ndarray:
    """Per-basis LWR (Eq. 7-9) with regressor s and weights psi_i: w_i = sum psi s f / sum psi s^2.

    Returns (n_dof, n_basis).
    """
    psi = np.exp(-0.5 * (s[:, None] - centers[None, :]) ** 2 / widths[None, :] ** 2)  # (P, N)
    num = (psi * s[:, None]).T @ f_target  # (N, dof)
    den = np.maximum((psi * s[:, None] ** 2).sum(axis=0), 1e-300)  # (N,)
    return (num / den[:, None]).T
