"""Policy search over a DMP sequence behind one ask/tell interface.

- ``thesis`` / ``thesis-basic``: the thesis's PGPE (symmetric, Algorithm 4.2; or basic, 4.1) with two
  instances per DMP, one for its weights and one for its goal (7.2.1), and the credit assignment of
  Fig. 5-5: the weights learn from their own segment's cost, the goals from their own and all later
  segments' costs. sigma_init 0.02 for weights, 0.01 for goals (appendix E); one symmetric pair per
  iteration, as on the robot.
- ``pgpe``: PGPE as in pgpelib / EvoTorch: symmetric sampling of the whole vector, centred-rank
  fitness shaping, the ClipUp optimiser for mu, sigma changes capped at 20 % a step.
- ``cma``: CMA-ES (the ``cma`` package) on the whole vector, sampling from our own generator.

All work in normalised coordinates z = (theta - theta_0) / sigma_0, so weights and goals (different
units) explore on the same scale. ``ask(rng)`` returns (n, d) parameter vectors; ``tell`` takes their
total costs (n,) and per-segment costs (n, n_seg).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from placectl.search.params import SIGMA_GOALS as SIGMA_GOALS
from placectl.search.params import SIGMA_WEIGHTS as SIGMA_WEIGHTS
from placectl.search.params import ParamLayout, initial_sigma
from placectl.search.pgpe_thesis import PgpeConfig, basic_update, draw_perturbations, init_state, symmetric_update

OPTIMIZERS = ("thesis", "thesis-basic", "pgpe", "cma")


class ThesisPgpe:
    """Two thesis PGPE instances per segment with the credit assignment of Fig. 5-5."""

    def __init__(
        self,
        layout: ParamLayout,
        theta0: np.ndarray,
        *,
        symmetric: bool = True,
        config: PgpeConfig = PgpeConfig(),
        samples_per_iteration: int = 2,
        scale: np.ndarray | None = None,
    ) -> None:
        self.layout, self.symmetric, self.config = layout, symmetric, config
        sigma0 = initial_sigma(layout) if scale is None else scale
        self.n = max(1, samples_per_iteration // 2) if symmetric else samples_per_iteration
        self.blocks = []  # (slice, segment, kind)
        for k in range(layout.n_segments):
            self.blocks.append((layout.weights_slice(k), k, "weights"))
            self.blocks.append((layout.goals_slice(k), k, "goals"))
        self.states = [init_state(theta0[sl], sigma0[sl]) for sl, _, _ in self.blocks]
        self._eps: list[np.ndarray] = []

    @property
    def samples_per_ask(self) -> int:
        return 2 * self.n if self.symmetric else self.n

    @property
    def mean(self) -> np.ndarray:
        theta = np.empty(self.layout.size)
        for (sl, _, _), st in zip(self.blocks, self.states):
            theta[sl] = st.mu
        return theta

    def sigma_norms(self) -> dict[str, float]:
        w = [np.linalg.norm(st.sigma) for (_, _, kind), st in zip(self.blocks, self.states) if kind == "weights"]
        g = [np.linalg.norm(st.sigma) for (_, _, kind), st in zip(self.blocks, self.states) if kind == "goals"]
        return {"weights": float(np.linalg.norm(w)), "goals": float(np.linalg.norm(g))}

    def ask(self, rng: np.random.Generator) -> np.ndarray:
        self._eps = [draw_perturbations(st.sigma, self.n, rng) for st in self.states]
        theta = np.repeat(self.mean[None], self.n, axis=0)
        if self.symmetric:
            theta = np.concatenate([theta, theta])
            for (sl, _, _), eps in zip(self.blocks, self._eps):
                theta[: self.n, sl] += eps
                theta[self.n :, sl] -= eps
        else:
            for (sl, _, _), eps in zip(self.blocks, self._eps):
                theta[:, sl] += eps
        return theta

    def tell(self, theta: np.ndarray, costs: np.ndarray, segment_costs: np.ndarray) -> None:
        goals_cost = np.cumsum(segment_costs[:, ::-1], axis=1)[:, ::-1]  # Fig. 5-5
        new_states = []
        for (sl, k, kind), st, eps in zip(self.blocks, self.states, self._eps):
            reward = -(segment_costs[:, k] if kind == "weights" else goals_cost[:, k])
            if self.symmetric:
                new_states.append(symmetric_update(st, eps, reward[: self.n], reward[self.n :], self.config))
            else:
                new_states.append(basic_update(st, theta[:, sl], reward, self.config))
        self.states = new_states


def centred_ranks(costs: np.ndarray) -> np.ndarray:
    """Utilities in [-0.5, 0.5], the lowest cost getting +0.5 (ties share their mean rank)."""
    order = np.argsort(np.argsort(costs, kind="stable"), kind="stable").astype(float)
    for c in np.unique(costs):
        same = costs == c
        order[same] = order[same].mean()
    n = costs.size
    return 0.5 - order / max(n - 1, 1)


@dataclass(frozen=True)
class ClipUpState:
    velocity: np.ndarray


@dataclass(frozen=True)
class ClipUp:
    """ClipUp's settings (Toklu et al. 2020), in normalised coordinates. ``max_speed`` None: 0.1 sqrt(number
    of learned parameters), measured on a bowl (0.5 oscillates); the step is half the largest speed."""

    max_speed: float | None = None
    momentum: float = 0.9
    sigma_lr: float = 0.1  # learning rate of the exploration sigma
    sigma_max_change: float = 0.2  # largest relative change of sigma in one update


class _WholeVectorSearch:
    """What the modern optimisers share: theta_0 (d,), the parameters they learn (``active``, (d,) bool)
    and the scale sigma_0 (d,) of appendix E that makes the normalised coordinates z."""

    def __init__(
        self, layout: ParamLayout, theta0: np.ndarray, active: np.ndarray | None, scale: np.ndarray | None = None
    ) -> None:
        self.layout, self.theta0 = layout, theta0.copy()
        self.active = np.ones(layout.size, dtype=bool) if active is None else np.asarray(active, dtype=bool)
        self.scale = initial_sigma(layout) if scale is None else np.asarray(scale, dtype=float)

    def _norms(self, sigma: np.ndarray) -> dict[str, float]:
        """Norms of a whole vector's (d,) exploration over the weights and over the goals."""
        w = np.concatenate([sigma[self.layout.weights_slice(k)] for k in range(self.layout.n_segments)])
        g = np.concatenate([sigma[self.layout.goals_slice(k)] for k in range(self.layout.n_segments)])
        return {"weights": float(np.linalg.norm(w)), "goals": float(np.linalg.norm(g))}


class ModernPgpe(_WholeVectorSearch):
    """PGPE with centred ranks and ClipUp (Toklu et al. 2020), in normalised coordinates."""

    def __init__(
        self,
        layout: ParamLayout,
        theta0: np.ndarray,
        *,
        popsize: int = 10,
        clipup: ClipUp = ClipUp(),
        active: np.ndarray | None = None,
        scale: np.ndarray | None = None,
    ) -> None:
        super().__init__(layout, theta0, active, scale)
        self.scale = self.scale * self.active
        d = layout.size
        self.z = np.zeros(d)
        self.sigma = np.ones(d)
        self.pairs = max(1, popsize // 2)
        self.max_speed = 0.1 * np.sqrt(self.active.sum()) if clipup.max_speed is None else clipup.max_speed
        self.step = 0.5 * self.max_speed
        self.momentum, self.sigma_lr, self.sigma_max_change = clipup.momentum, clipup.sigma_lr, clipup.sigma_max_change
        self.clipup = ClipUpState(np.zeros(d))
        self._eps = np.zeros((self.pairs, d))

    @property
    def samples_per_ask(self) -> int:
        return 2 * self.pairs

    @property
    def mean(self) -> np.ndarray:
        return self.theta0 + self.scale * self.z

    def sigma_norms(self) -> dict[str, float]:
        return self._norms(self.scale * self.sigma)

    def ask(self, rng: np.random.Generator) -> np.ndarray:
        self._eps = rng.standard_normal((self.pairs, self.z.size)) * self.sigma
        z = np.concatenate([self.z + self._eps, self.z - self._eps])
        return self.theta0 + self.scale * z

    def tell(self, theta: np.ndarray, costs: np.ndarray, segment_costs: np.ndarray) -> None:
        u = centred_ranks(np.asarray(costs, dtype=float))
        up, um = u[: self.pairs], u[self.pairs :]
        grad_mu = self._eps.T @ (0.5 * (up - um)) / self.pairs
        grad_sigma = ((self._eps**2 - self.sigma**2) / self.sigma).T @ (0.5 * (up + um) - u.mean()) / self.pairs
        norm = np.linalg.norm(grad_mu)
        v = self.momentum * self.clipup.velocity + (self.step * grad_mu / norm if norm > 0 else 0.0)
        speed = np.linalg.norm(v)
        if speed > self.max_speed:
            v = v * (self.max_speed / speed)
        self.clipup = replace(self.clipup, velocity=v)
        self.z = self.z + v
        change = np.clip(
            self.sigma_lr * grad_sigma, -self.sigma_max_change * self.sigma, self.sigma_max_change * self.sigma
        )
        self.sigma = self.sigma + change


class CmaEs(_WholeVectorSearch):
    """CMA-ES on the whole vector in normalised coordinates, drawing from the caller's generator."""

    def __init__(
        self,
        layout: ParamLayout,
        theta0: np.ndarray,
        *,
        popsize: int = 10,
        sigma0: float = 1.0,
        seed: int = 1,
        active: np.ndarray | None = None,
        scale: np.ndarray | None = None,
    ) -> None:
        import cma

        super().__init__(layout, theta0, active, scale)
        self.popsize, self.seed, self.sigma0 = int(popsize), int(seed), float(sigma0)  # kept for a checkpoint
        self._rng: np.random.Generator | None = None
        opts = {"popsize": popsize, "seed": seed, "verbose": -9, "randn": self._randn, "CMA_diagonal": False}
        self.es = cma.CMAEvolutionStrategy(np.zeros(int(self.active.sum())), sigma0, opts)
        self._z = np.zeros((0, int(self.active.sum())))

    def _theta(self, z: np.ndarray) -> np.ndarray:
        theta = np.repeat(self.theta0[None], z.shape[0], axis=0)
        theta[:, self.active] += self.scale[self.active] * z
        return theta

    def _randn(self, *shape):
        return self._rng.standard_normal(shape)

    @property
    def samples_per_ask(self) -> int:
        return int(self.es.popsize)

    @property
    def mean(self) -> np.ndarray:
        return self._theta(np.asarray(self.es.mean)[None])[0]

    def sigma_norms(self) -> dict[str, float]:
        s = np.zeros(self.layout.size)
        s[self.active] = self.scale[self.active] * self.es.sigma * np.sqrt(np.diag(self.es.C))
        return self._norms(s)

    def ask(self, rng: np.random.Generator) -> np.ndarray:
        self._rng = rng
        self._z = np.asarray(self.es.ask())
        return self._theta(self._z)

    def tell(self, theta: np.ndarray, costs: np.ndarray, segment_costs: np.ndarray) -> None:
        self.es.tell(list(self._z), [float(c) for c in costs])


SUBSPACES = ("all", "goals", "last")


def active_mask(layout: ParamLayout, subspace: str) -> np.ndarray:
    """Which parameters a modern optimiser learns: all, every segment's goal, or the last segment."""
    if subspace not in SUBSPACES:
        raise ValueError(f"subspace must be one of {', '.join(SUBSPACES)}, got {subspace!r}")
    mask = np.zeros(layout.size, dtype=bool)
    if subspace == "all":
        mask[:] = True
    for k in range(layout.n_segments):
        if subspace == "goals" or (subspace == "last" and k == layout.n_segments - 1):
            mask[layout.goals_slice(k)] = True
        if subspace == "last" and k == layout.n_segments - 1:
            mask[layout.weights_slice(k)] = True
    return mask


def make_optimizer(
    name: str,
    layout: ParamLayout,
    theta0: np.ndarray,
    *,
    seed: int = 0,
    popsize: int = 10,
    subspace: str = "all",
    sigma0: float = 1.0,
    spread: np.ndarray | None = None,
    goal_step: tuple[float, float] | None = None,
):
    """sigma0: the modern optimisers' initial exploration in units of their per-parameter scale, which is
    :func:`params.initial_sigma` of ``spread`` ((size,) std across several demonstrations; None: appendix E's)
    and of a scene's ``goal_step`` (position [m], angle [rad]; None: appendix E's g_sigma)."""
    scale = initial_sigma(layout, spread, goal_step)
    if name == "thesis":
        return ThesisPgpe(layout, theta0, symmetric=True, scale=scale)
    if name == "thesis-basic":
        return ThesisPgpe(layout, theta0, symmetric=False, samples_per_iteration=2, scale=scale)
    if name == "pgpe":
        return ModernPgpe(layout, theta0, popsize=popsize, active=active_mask(layout, subspace), scale=scale)
    if name == "cma":
        active = active_mask(layout, subspace)
        return CmaEs(layout, theta0, popsize=popsize, seed=seed + 1, active=active, sigma0=sigma0, scale=scale)
    raise ValueError(f"optimizer must be one of {', '.join(OPTIMIZERS)}, got {name!r}")
