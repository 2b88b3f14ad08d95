"""The policy parameters of a DMP sequence as one flat vector, and its blocks (thesis 5.1.1, 7.2.1).

theta = [w_1 (n_dof * n_basis), g_1 (n_dof), w_2, g_2, ...]: per segment its weights, then its goal.
The thesis learns each block with its own PGPE instance (two per DMP, 7.2.1); the modern optimisers
take the whole vector at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from placectl.dmp.dmp import DmpSequence

SIGMA_WEIGHTS = 0.02  # appendix E: t_sigma
SIGMA_GOALS = 0.01  # appendix E: g_sigma
SPREAD_FLOOR = 0.25  # several demonstrations: sigma_0 at least this share of appendix E's (never frozen)
SPREAD_CAP = 4.0  # ... and at most this multiple of it (noise-fitted weights spread by metres)


@dataclass(frozen=True)
class ParamLayout:
    """Index slices of each segment's weights and goal in the flat vector."""

    n_segments: int
    n_dof: int
    n_basis: int

    @classmethod
    def of(cls, seq: DmpSequence) -> ParamLayout:
        return cls(len(seq.segments), seq.n_dof, seq.segments[0].n_basis)

    @property
    def block(self) -> int:
        return self.n_dof * self.n_basis + self.n_dof

    @property
    def size(self) -> int:
        return self.n_segments * self.block

    def weights_slice(self, k: int) -> slice:
        start = k * self.block
        return slice(start, start + self.n_dof * self.n_basis)

    def goals_slice(self, k: int) -> slice:
        start = k * self.block + self.n_dof * self.n_basis
        return slice(start, start + self.n_dof)

    def flatten(self, weights: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """(n_seg, n_dof, n_basis), (n_seg, n_dof) -> (size,)."""
        return np.concatenate([np.concatenate([weights[k].ravel(), goals[k]]) for k in range(self.n_segments)])

    def unflatten(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(B, size) -> weights (B, n_seg, n_dof, n_basis), goals (B, n_seg, n_dof)."""
        theta = np.atleast_2d(theta)
        blocks = theta.reshape(theta.shape[0], self.n_segments, self.block)
        weights = blocks[:, :, : self.n_dof * self.n_basis].reshape(
            theta.shape[0], self.n_segments, self.n_dof, self.n_basis
        )
        return weights, blocks[:, :, self.n_dof * self.n_basis :]

    def initial(self, seq: DmpSequence) -> np.ndarray:
        """The encoder's fit as the starting mean (thesis 5.1.1: mu_init = w_init)."""
        return self.flatten(seq.weights(), seq.goals())

    def sigma(self, sigma_weights: float, sigma_goals: float) -> np.ndarray:
        """(size,) per-parameter sigma: appendix E's t_sigma for weights, g_sigma for goals."""
        s = np.empty(self.size)
        for k in range(self.n_segments):
            s[self.weights_slice(k)] = sigma_weights
            s[self.goals_slice(k)] = sigma_goals
        return s


def initial_sigma(
    layout: ParamLayout, spread: np.ndarray | None = None, goal_step: tuple[float, float] | None = None
) -> np.ndarray:
    """(size,) the search's initial per-parameter sigma_0: appendix E's t_sigma / g_sigma, or, from several
    demonstrations, the std of each parameter across them (multi_demo.py, as a ProMP's prior: Paraschos et
    al., NeurIPS 2013) clipped to [SPREAD_FLOOR, SPREAD_CAP] times appendix E's value. The optimisers search
    z = (theta - theta_0) / sigma_0, so CMA-ES gets it as cma's ScaleCoordinates would give it (cma 4.6's
    ``CMA_stds`` option, the other way, multiplies sigma0 per coordinate outside its covariance C).
    ``goal_step`` (position [m], angle [rad]): a scene's own first goal step instead of g_sigma (the scene
    file's ``search.goal_step``: a tight capture window), for the three position and the angle DoFs of a pose."""
    default = layout.sigma(SIGMA_WEIGHTS, SIGMA_GOALS)
    if goal_step is not None:
        per_dof = np.where(np.arange(layout.n_dof) < 3, float(goal_step[0]), float(goal_step[1]))
        for k in range(layout.n_segments):
            default[layout.goals_slice(k)] = per_dof
    if spread is None:
        return default
    return np.clip(np.asarray(spread, dtype=float), SPREAD_FLOOR * default, SPREAD_CAP * default)
