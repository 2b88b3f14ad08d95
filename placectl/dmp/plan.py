"""Rollout ("plan") of a DMP sequence, exact and batched over many parameter vectors.

With the phase s(t) known in closed form (Eq. 3-3), Eq. 3-1 is a linear time-invariant system
driven by a known input, and its position is affine in (start state, goal, x0, weights):

    x(t) = x_free(t) @ [x_start, v_start] + x_in(t) @ [g, x0, w_1 .. w_N]

We discretise it exactly on the plan grid (state transition e^{A dt} in closed form; the input
between grid points as the quadratic through its start, middle and end values, whose response is
exact, so the plan is fourth-order accurate in dt) and compute the responses once per segment with
second-order IIR recurrences (``scipy.signal.lfilter``). A plan
of B parameter vectors is then a few small matrix products per segment.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm
from scipy.signal import lfilter

from placectl.dmp.dmp import DmpSegment, DmpSequence, acceleration, forcing_features, phase


def _expm2(A: np.ndarray, t: np.ndarray) -> np.ndarray:
    """e^{A t} for a real 2x2 matrix A and times t (T,), by Cayley-Hamilton. Returns (T, 2, 2)."""
    t = np.asarray(t, dtype=float)
    (a, b), (c_, d) = A
    mu = 0.5 * (a + d)
    delta = mu * mu - (a * d - b * c_)  # eigenvalues mu +- sqrt(delta)
    n00, n11 = a - mu, d - mu
    t_max = float(t[-1]) if t.size else 0.0
    if abs(delta) * t_max**2 < 1e-10:  # (near-)critically damped: series of sinh(qt)/q to second order
        t2 = t * t
        cosh_q = 1.0 + 0.5 * delta * t2
        sinhc_q = t * (1.0 + delta * t2 / 6.0)
    elif delta > 0:
        q = np.sqrt(delta)
        cosh_q, sinhc_q = np.cosh(q * t), np.sinh(q * t) / q
    else:
        q = np.sqrt(-delta)
        cosh_q, sinhc_q = np.cos(q * t), np.sin(q * t) / q
    e = np.exp(mu * t)
    out = np.empty(t.shape + (2, 2))
    out[:, 0, 0] = e * (cosh_q + sinhc_q * n00)
    out[:, 0, 1] = e * (sinhc_q * b)
    out[:, 1, 0] = e * (sinhc_q * c_)
    out[:, 1, 1] = e * (cosh_q + sinhc_q * n11)
    return out


@dataclass(frozen=True)
class SegmentResponse:
    """Responses of one segment on its grid of steps + 1 points (shared by all DoF).

    x_free, v_free: (steps+1, 2) response of x and v (= tau dx/dt) to [x_start, v_start].
    x_in, v_in: (steps+1, n_basis+2) zero-state response to unit inputs [g, x0, w_1..w_N].
    s: (steps+1,) phase; phi: (steps+1, n_basis) forcing features at the grid points.
    """

    steps: int
    tau_s: float
    s: np.ndarray
    phi: np.ndarray
    x_free: np.ndarray
    v_free: np.ndarray
    x_in: np.ndarray
    v_in: np.ndarray


def _step_maps(A: np.ndarray, b: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Ad = e^{A dt} and F (2, 3): the state change over one step caused by an input u(sigma) =
    p0 + p1 sigma + p2 sigma^2 / 2 is F @ [p0, p1, p2] (Van Loan's augmented exponential)."""
    M = np.zeros((5, 5))
    M[:2, :2], M[:2, 2] = A, b
    M[2, 3] = M[3, 4] = 1.0
    Mh = M * dt_s
    if np.abs(Mh).sum(axis=1).max() < 1.0:  # Taylor series converges fast: |term k| <= norm^k / k!
        E, term = np.eye(5), np.eye(5)
        for k in range(1, 30):
            term = term @ Mh / k
            E += term
            if np.abs(term).max() < 1e-17:
                break
    else:
        E = expm(Mh)
    return E[:2, :2], E[:2, 2:]


def segment_response(seg: DmpSegment, dt_s: float, steps: int) -> SegmentResponse:
    """Exact discrete responses of Eq. 3-1 for one segment (see module docstring).

    The input is taken as the quadratic through its values at the start, middle and end of each
    step (Simpson), whose response is exact: the plan's error is fourth order in dt.
    """
    tau = seg.tau_s
    A = np.array([[0.0, 1.0 / tau], [-seg.K / tau, -seg.D / tau]])
    b = np.array([0.0, 1.0 / tau])
    Ad, F = _step_maps(A, b, dt_s)
    # phase and features at the grid points and the step midpoints, in one evaluation
    t_half = np.arange(2 * steps + 1) * (0.5 * dt_s)
    s_half = phase(t_half, tau, seg.alpha)
    phi_half = forcing_features(s_half, seg.centers, seg.widths)
    U = seg.K * np.column_stack([1.0 - s_half, s_half, phi_half])  # unit inputs [g, x0, w]
    u0, u_mid, u1 = U[0:-1:2], U[1::2], U[2::2]
    # The quadratic through u0, u_mid, u1 is p0 + p1 sigma + p2 sigma^2 / 2 with p0 = u0,
    # p1 = (-3 u0 + 4 u_mid - u1) / h, p2 = 4 (u0 - 2 u_mid + u1) / h^2; the state increment of a
    # step is e_n = F @ [p0, p1, p2], regrouped here by sample: e_n = c0 u0 + c1 u_mid + c2 u1.
    h = dt_s
    c0 = F[:, 0] - 3.0 * F[:, 1] / h + 4.0 * F[:, 2] / h**2
    c1 = 4.0 * F[:, 1] / h - 8.0 * F[:, 2] / h**2
    c2 = -F[:, 1] / h + 4.0 * F[:, 2] / h**2
    e = np.concatenate([c0[0] * u0 + c1[0] * u_mid + c2[0] * u1, c0[1] * u0 + c1[1] * u_mid + c2[1] * u1], axis=1)
    # z_{n+1} = Ad z_n + e_n, z_0 = 0. With y = e filtered by 1/den,
    # x_n = y_x[n-1] - a22 y_x[n-2] + a12 y_v[n-2] (and v likewise).
    (a11, a12), (a21, a22) = Ad
    y = lfilter([1.0], [1.0, -(a11 + a22), a11 * a22 - a12 * a21], e, axis=0)
    m = u0.shape[1]
    y1 = np.vstack([np.zeros((1, 2 * m)), y])  # y[n-1] for n = 0..P
    y2 = np.vstack([np.zeros((2, 2 * m)), y[:-1]])  # y[n-2]
    x_in = y1[:, :m] - a22 * y2[:, :m] + a12 * y2[:, m:]
    v_in = y1[:, m:] - a11 * y2[:, m:] + a21 * y2[:, :m]
    t_grid, s, phi = t_half[::2], s_half[::2], phi_half[::2]

    E = _expm2(A, t_grid)  # (P+1, 2, 2) state transition from the segment start
    return SegmentResponse(
        steps=steps, tau_s=tau, s=s, phi=phi, x_free=E[:, 0, :], v_free=E[:, 1, :], x_in=x_in, v_in=v_in
    )


@dataclass(frozen=True)
class Plan:
    """A planned trajectory for B parameter vectors on the sequence grid of T points.

    t_s: (T,) [s]; pos: (B, T, n_dof); vel: (B, T, n_dof) [unit/s]; acc: (B, T, n_dof) [unit/s^2]
    or None; bounds: (n_segments + 1,) grid index where each segment starts (last = T - 1).
    """

    t_s: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    acc: np.ndarray | None
    bounds: np.ndarray


@dataclass(frozen=True)
class Planner:
    """Plans one DMP sequence for any number of (weights, goals) parameter vectors."""

    sequence: DmpSequence
    responses: tuple[SegmentResponse, ...]

    @classmethod
    def for_sequence(cls, seq: DmpSequence) -> Planner:
        return cls(seq, tuple(segment_response(seg, seq.dt_s, n) for seg, n in zip(seq.segments, seq.steps)))

    @property
    def n_points(self) -> int:
        return sum(self.sequence.steps) + 1

    def plan(
        self, weights: np.ndarray | None = None, goals: np.ndarray | None = None, *, with_acc: bool = True
    ) -> Plan:
        """Roll out the sequence for a batch of parameter vectors.

        weights: (B, n_segments, n_dof, n_basis) or (n_segments, n_dof, n_basis); goals:
        (B, n_segments, n_dof) or (n_segments, n_dof). None takes the sequence's own values.
        Segment k starts from the state where k-1 ended: position continuous, and dx/dt carried
        over (thesis 3.3), so joins have no velocity jump; its x0 is goal k-1 (thesis 5.2).
        """
        seq = self.sequence
        W = seq.weights() if weights is None else np.asarray(weights, dtype=float)
        G = seq.goals() if goals is None else np.asarray(goals, dtype=float)
        if W.ndim == 3:
            W = W[None]
        if G.ndim == 2:
            G = G[None]
        B = max(W.shape[0], G.shape[0])
        W = np.broadcast_to(W, (B,) + W.shape[1:])
        G = np.broadcast_to(G, (B,) + G.shape[1:])
        n_dof = seq.n_dof

        x_start = np.broadcast_to(seq.start_pos, (B, n_dof))
        xd_start = np.broadcast_to(seq.start_vel, (B, n_dof))
        pos_parts, vel_parts, acc_parts = [], [], []
        for k, (seg, resp) in enumerate(zip(seq.segments, self.responses)):
            x0 = x_start if k == 0 else G[:, k - 1]
            inputs = np.concatenate([G[:, k, :, None], x0[..., None], W[:, k]], axis=-1)  # (B, dof, N+2)
            state = np.stack([x_start, xd_start * resp.tau_s], axis=-1)  # (B, dof, 2)
            # (B, dof, M) @ (M, P+1) -> (B, dof, P+1) -> (B, P+1, dof)
            X = (inputs @ resp.x_in.T + state @ resp.x_free.T).transpose(0, 2, 1)
            V = (inputs @ resp.v_in.T + state @ resp.v_free.T).transpose(0, 2, 1)
            first = 0 if k == 0 else 1  # the join point belongs to the segment that ends there
            pos_parts.append(X[:, first:])
            vel_parts.append(V[:, first:] / resp.tau_s)
            if with_acc:
                f = (W[:, k] @ resp.phi.T).transpose(0, 2, 1)
                s_k = resp.s[None, :, None]
                acc_parts.append(acceleration(X, V, s_k, f, seg, x0[:, None, :], G[:, k, None, :])[:, first:])
            x_start, xd_start = X[:, -1], V[:, -1] / resp.tau_s
        bounds = np.concatenate([[0], np.cumsum(seq.steps)])
        return Plan(
            t_s=np.arange(self.n_points) * seq.dt_s,
            pos=np.concatenate(pos_parts, axis=1),
            vel=np.concatenate(vel_parts, axis=1),
            acc=np.concatenate(acc_parts, axis=1) if with_acc else None,
            bounds=bounds,
        )
