"""The thesis's PGPE, exactly (chapter 4): basic (Algorithm 4.1) and symmetric sampling (Algorithm 4.2).

Rewards are r = -cost. Shared parts:

- perturbations eps ~ N(0, sigma^2) per parameter, redrawn while outside +-3 sigma (7.2.1);
- m: the best reward received so far; b: baseline, b <- 0.9 b + 0.1 mean(r) (Alg. 4.1 / 4.2),
  initialised with the first iteration's mean reward;
- basic (4.2): mu += alpha T r~, sigma += alpha S r~ with T = theta - mu, S = (T^2 - sigma^2) / sigma
  and the scaled reward r~ = (r - b) / (m - b) of "Limiting the randomness";
- symmetric (Eq. 4-12): mu += alpha eps (r+ - r-) / (2m - r+ - r-),
  sigma += alpha (1 / (m - b)) ((r+ + r-) / 2 - b) (eps^2 - sigma^2) / sigma;
- the reset of 4.4: a sigma_delta = ((r+ + r-) / 2 - b) / (m - b) larger than 20 in magnitude is set to
  0 (the thesis writes "higher than 20.0" but its own example is -332: we take the magnitude).
  ``sigma_guard="positive_only"`` is the original PGPE code's guard instead (sigma updated only when
  sigma_delta > 0, docs/design.md, Thesis); ``"none"`` leaves the update unguarded (the 4.4 failure).

Learning rates: the thesis gives none; PyBrain's PGPE (the thesis's [11]) uses 0.2 for mu and 0.1 for
sigma. sigma is kept at least ``SIGMA_FLOOR_FRACTION`` of its initial value so it stays positive.
Pure numpy; the random generator is passed in; states are frozen and every update returns a new one.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

SIGMA_DELTA_MAX = 20.0  # appendix E: max delta_sigma
TRUNCATE_SIGMAS = 3.0  # appendix E: max random_number mu +- 3 sigma
SIGMA_FLOOR_FRACTION = 1e-3
SIGMA_GUARDS = ("thesis_reset", "positive_only", "none")


@dataclass(frozen=True)
class PgpeConfig:
    alpha_mu: float = 0.2
    alpha_sigma: float = 0.1
    sigma_guard: str = "thesis_reset"

    def __post_init__(self) -> None:
        if self.sigma_guard not in SIGMA_GUARDS:
            raise ValueError(f"sigma_guard must be one of {', '.join(SIGMA_GUARDS)}, got {self.sigma_guard!r}")


@dataclass(frozen=True)
class PgpeState:
    """mu, sigma (d,); best: m (the best reward so far); baseline: b; both NaN before the first tell."""

    mu: np.ndarray
    sigma: np.ndarray
    sigma_init: np.ndarray
    best: float = float("nan")
    baseline: float = float("nan")


def init_state(mu: np.ndarray, sigma: np.ndarray) -> PgpeState:
    mu = np.asarray(mu, dtype=float).copy()
    sigma = np.broadcast_to(np.asarray(sigma, dtype=float), mu.shape).copy()
    return PgpeState(mu=mu, sigma=sigma, sigma_init=sigma.copy())


def draw_perturbations(sigma: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """(n, d) eps ~ N(0, sigma^2), each entry redrawn while |eps| > 3 sigma (7.2.1)."""
    z = rng.standard_normal((n, sigma.size))
    bad = np.abs(z) > TRUNCATE_SIGMAS
    while bad.any():
        z[bad] = rng.standard_normal(int(bad.sum()))
        bad = np.abs(z) > TRUNCATE_SIGMAS
    return z * sigma[None, :]


def _track(state: PgpeState, rewards: np.ndarray) -> tuple[float, float]:
    best = float(np.max(rewards)) if np.isnan(state.best) else max(state.best, float(np.max(rewards)))
    baseline = float(np.mean(rewards)) if np.isnan(state.baseline) else state.baseline
    return best, baseline


def _guard(sigma_delta: np.ndarray, guard: str) -> np.ndarray:
    if guard == "thesis_reset":
        return np.where(np.abs(sigma_delta) > SIGMA_DELTA_MAX, 0.0, sigma_delta)
    if guard == "positive_only":
        return np.where(sigma_delta > 0.0, sigma_delta, 0.0)
    return sigma_delta


def _safe_ratio(num: np.ndarray, den: np.ndarray | float) -> np.ndarray:
    den = np.broadcast_to(np.asarray(den, dtype=float), np.shape(num))
    out = np.zeros(np.shape(num))
    ok = np.abs(den) > 1e-300
    out[ok] = np.asarray(num)[ok] / den[ok]
    return out


def _new_sigma(state: PgpeState, sigma: np.ndarray) -> np.ndarray:
    return np.maximum(sigma, SIGMA_FLOOR_FRACTION * state.sigma_init)


def symmetric_update(
    state: PgpeState, eps: np.ndarray, r_plus: np.ndarray, r_minus: np.ndarray, config: PgpeConfig
) -> PgpeState:
    """Algorithm 4.2 / Eq. 4-12 for N pairs: eps (N, d), rewards of mu + eps and mu - eps (N,)."""
    r_plus, r_minus = np.asarray(r_plus, dtype=float), np.asarray(r_minus, dtype=float)
    best, baseline = _track(state, np.concatenate([r_plus, r_minus]))
    r_t = _safe_ratio(r_plus - r_minus, 2.0 * best - r_plus - r_minus)
    r_s = _guard(_safe_ratio(0.5 * (r_plus + r_minus) - baseline, best - baseline), config.sigma_guard)
    S = (eps**2 - state.sigma**2) / state.sigma
    mu = state.mu + config.alpha_mu * eps.T @ r_t
    sigma = _new_sigma(state, state.sigma + config.alpha_sigma * S.T @ r_s)
    baseline = 0.9 * baseline + 0.1 * float(np.mean(np.concatenate([r_plus, r_minus])))
    return replace(state, mu=mu, sigma=sigma, best=best, baseline=baseline)


def basic_update(state: PgpeState, theta: np.ndarray, rewards: np.ndarray, config: PgpeConfig) -> PgpeState:
    """Algorithm 4.1 with the scaled reward (r - b) / (m - b) of 4.2: theta (N, d), rewards (N,)."""
    rewards = np.asarray(rewards, dtype=float)
    best, baseline = _track(state, rewards)
    T = theta - state.mu[None, :]
    S = (T**2 - state.sigma**2) / state.sigma
    r = _safe_ratio(rewards - baseline, best - baseline)
    r_sigma = _guard(r, config.sigma_guard)
    mu = state.mu + config.alpha_mu * T.T @ r
    sigma = _new_sigma(state, state.sigma + config.alpha_sigma * S.T @ r_sigma)
    baseline = 0.9 * baseline + 0.1 * float(np.mean(rewards))
    return replace(state, mu=mu, sigma=sigma, best=best, baseline=baseline)
