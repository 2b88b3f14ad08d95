"""Worlds: the cell as it may really be, drawn from the uncertainty a job declares.

A program learned in the nominal model meets a real cell whose jig stands a little elsewhere, whose
friction and whose part's mass differ. A *world* is one such cell, six numbers (:data:`WORLD_FIELDS`):

- ``jig_dx_m, jig_dy_m, jig_dz_m`` [m]: the jig's offset from where the job says it stands, in the
  UR5's base frame;
- ``jig_dyaw_rad`` [rad]: the jig turned about the base z axis through its own origin;
- ``friction_scale``: every sliding-friction coefficient of the scene multiplied by it;
- ``mass_scale``: the part's mass (and inertia) multiplied by it.

:data:`NOMINAL_WORLD` is (0, 0, 0, 0, 1, 1). An :class:`Uncertainty` declares half-widths; a world is
drawn uniformly within them (:func:`draw_worlds`). Worlds are drawn from generators derived from the
job's seed, a stream and an index (:func:`world_rng`), never from the search's own generator, so the
worlds of iteration i are the same whatever ran before, on whichever worker: common random numbers
within a generation (every candidate sees the same K worlds), disjoint streams for training and
validation.

Pure numpy; the simulator applies a world to its compiled model (rollout.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from placectl.errors import OptionError
from placectl.frozen import frozen_array
from placectl.schemas.options import MAX_RELATIVE  # friction and mass within 1 +- 0.9: never 0 or negative

WORLD_FIELDS = ("jig_dx_m", "jig_dy_m", "jig_dz_m", "jig_dyaw_rad", "friction_scale", "mass_scale")
N_WORLD = len(WORLD_FIELDS)
NOMINAL_WORLD = np.array([0.0, 0.0, 0.0, 0.0, 1.0, 1.0])
NOMINAL_WORLD.flags.writeable = False

TRAINING_STREAM = 0  # index: the iteration
VALIDATION_STREAM = 1  # index: the envelope's scale number (0 for the declared tolerance itself)

# What a job may declare is schemas/options.py's (Tolerances); the robustness envelope looks further.


@dataclass(frozen=True)
class Uncertainty:
    """Half-widths of the uniform uncertainty of a cell: the jig within +-``jig_xy_m`` in x and in y,
    +-``jig_z_m`` in z [m], +-``jig_yaw_rad`` about z [rad]; friction and the part's mass scaled within
    1 +- ``friction`` and 1 +- ``mass`` (each below 1). All zero: the nominal model."""

    jig_xy_m: float = 0.0
    jig_z_m: float = 0.0
    jig_yaw_rad: float = 0.0
    friction: float = 0.0
    mass: float = 0.0

    def __post_init__(self) -> None:
        for name in ("jig_xy_m", "jig_z_m", "jig_yaw_rad", "friction", "mass"):
            value = float(getattr(self, name))
            high = MAX_RELATIVE if name in ("friction", "mass") else math.inf
            if not (math.isfinite(value) and 0.0 <= value <= high):
                raise OptionError(f"uncertainty {name} must be a finite number from 0 to {high:g}, got {value!r}")
            object.__setattr__(self, name, value)

    @property
    def nominal(self) -> bool:
        return not np.any(self.half_widths())

    def half_widths(self) -> np.ndarray:
        """(6,) half-width of each world field (WORLD_FIELDS order)."""
        xy = self.jig_xy_m
        return np.array([xy, xy, self.jig_z_m, self.jig_yaw_rad, self.friction, self.mass])

    def scaled(self, factor: float) -> Uncertainty:
        """The same uncertainty ``factor`` (>= 0) times as wide; friction and mass capped at MAX_RELATIVE."""
        f = float(factor)
        return Uncertainty(
            self.jig_xy_m * f,
            self.jig_z_m * f,
            self.jig_yaw_rad * f,
            min(self.friction * f, MAX_RELATIVE),
            min(self.mass * f, MAX_RELATIVE),
        )


def world_rng(seed: int, stream: int, index: int) -> np.random.Generator:
    """The generator of the worlds of (job seed, stream, index): independent of every other draw."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(stream), int(index)]))


def draw_worlds(uncertainty: Uncertainty, k: int, rng: np.random.Generator) -> np.ndarray:
    """(k, 6) worlds drawn uniformly within ``uncertainty`` (all NOMINAL_WORLD when it is nominal)."""
    if k < 1:
        raise OptionError(f"the number of worlds must be at least 1, got {k}")
    u = rng.uniform(-1.0, 1.0, size=(k, N_WORLD))
    return NOMINAL_WORLD[None] + u * uncertainty.half_widths()[None]


def training_worlds(uncertainty: Uncertainty, k: int, seed: int, iteration: int) -> np.ndarray:
    """(k, 6) the worlds every candidate of ``iteration`` is evaluated in (common random numbers).
    A nominal uncertainty gives k nominal worlds."""
    return draw_worlds(uncertainty, k, world_rng(seed, TRAINING_STREAM, iteration))


def validation_worlds(uncertainty: Uncertainty, m: int, seed: int, scale_index: int = 0) -> np.ndarray:
    """(m, 6) fresh worlds for the final replay, from a stream disjoint from training's."""
    return draw_worlds(uncertainty, m, world_rng(seed, VALIDATION_STREAM, scale_index))


def check_worlds(worlds: object, n: int | None = None, what: str = "worlds") -> np.ndarray:
    """``worlds`` as a read-only (n, 6) float64 array of finite worlds with positive scales."""
    arr = frozen_array(worlds, what, ("n" if n is None else n, N_WORLD))
    if not np.all(np.isfinite(arr)):
        raise OptionError(f"{what} must be finite numbers")
    if np.any(arr[:, 4:] <= 0.0):
        raise OptionError(f"{what}: friction_scale and mass_scale must be > 0")
    return arr


def describe_world(world: np.ndarray) -> str:
    """One line: the world's jig error [mm, deg] and scales."""
    dx, dy, dz, dyaw, fs, ms = (float(v) for v in world)
    return (
        f"jig {dx * 1e3:+.2f} {dy * 1e3:+.2f} {dz * 1e3:+.2f} mm {math.degrees(dyaw):+.2f} deg, "
        f"friction x{fs:.3f}, mass x{ms:.3f}"
    )
