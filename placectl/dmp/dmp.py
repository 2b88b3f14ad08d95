"""Dynamic Movement Primitives of the thesis, chapter 3 (pure numpy).

Transformation system (Eq. 3-1), one per DoF::

    tau * dv/dt = K (g - x) - D v - K (g - x0) s + K f(s)
    tau * dx/dt = v

forcing term (Eq. 3-2) ``f(s) = sum_i w_i psi_i(s) s / sum_i psi_i(s)`` with Gaussian bases
(Eq. 7-6) ``psi_i(s) = exp(-0.5 (s - c_i)^2 / w_i^2)`` and the canonical system (Eq. 3-3)
``tau ds/dt = -alpha s``, shared by all DoF of a segment, so ``s(t) = exp(-alpha t / tau)``.

Constants: appendix E prints D = 100 and K = 20. With Eq. 3-1 the damping ratio is
D / (2 sqrt(K)), so that pair would be over-damped (ratio 11); section 3.1 requires a critically
damped system, which the pair K = 100, D = 20 gives (ratio 1). We use K = 100, D = 20.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np

from placectl.dmp.orientation import QUAT_DOFS, check_orientation
from placectl.errors import ShapeError
from placectl.frozen import frozen_array

K_DEFAULT = 100.0  # appendix E's D (swapped, see module docstring)
D_DEFAULT = 20.0  # appendix E's K
ALPHA_DEFAULT = -math.log(0.01)  # appendix E: s(tau) = 0.01
N_BASIS_DEFAULT = 15  # appendix E
INTERSECTION_HEIGHT_DEFAULT = 0.5  # appendix E


@dataclass(frozen=True)
class DmpConstants:
    """Meta-parameters shared by all segments of a sequence."""

    K: float = K_DEFAULT
    D: float = D_DEFAULT
    alpha: float = ALPHA_DEFAULT
    n_basis: int = N_BASIS_DEFAULT
    intersection_height: float = INTERSECTION_HEIGHT_DEFAULT
    basis_spacing: str = "time"  # "time": centres equally spaced in time; "phase": in s (dmpbbo)

    @property
    def damping_ratio(self) -> float:
        return self.D / (2.0 * math.sqrt(self.K))


@dataclass(frozen=True)
class DmpSegment:
    """One DMP: start/goal (n_dof,), weights (n_dof, n_basis), bases in phase, tau [s].

    Built, it checks its shapes (:func:`segment_arrays`) and holds read-only float64 arrays; a changed
    segment is a new one (``dataclasses.replace``), which checks again.
    """

    start_s: float
    end_s: float
    tau_s: float
    x0: np.ndarray
    goal: np.ndarray
    weights: np.ndarray
    centers: np.ndarray
    widths: np.ndarray
    K: float
    D: float
    alpha: float

    def __post_init__(self) -> None:
        arrays = segment_arrays(self.x0, self.goal, self.weights, self.centers, self.widths)
        for name, value in zip(SEGMENT_ARRAYS, arrays):
            object.__setattr__(self, name, value)
        for name in ("start_s", "end_s", "tau_s", "K", "D", "alpha"):
            object.__setattr__(self, name, float(getattr(self, name)))

    @property
    def n_dof(self) -> int:
        return int(self.weights.shape[0])

    @property
    def n_basis(self) -> int:
        return int(self.weights.shape[1])


@dataclass(frozen=True)
class DmpSequence:
    """Segments run back to back (thesis 5.2); x0 of segment k is the goal of segment k-1.

    start_pos: (n_dof,) where the first segment starts; start_vel: (n_dof,) [unit/s].
    dt_s: plan grid step; every segment spans a whole number of steps. tcp: for tool poses, the TCP
    (x, y, z [m], rotation vector [rad] in the flange's frame) they are of; None: the flange's (tool0).
    Built, it checks that every segment, ``units``, ``start_pos`` and ``start_vel`` have one entry per
    DoF of ``dofs`` (:func:`check_sequence_dofs`); its arrays are read-only float64.
    orientation: how a tool-pose sequence writes its angles (orientation.py): 'rpy' (the thesis; also any
    sequence that is not a tool pose) or 'quat' (dofs x, y, z, rx, ry, rz: the rotation vector from q_ref);
    q_ref: (4,) the quat chart's reference orientation (w, x, y, z); the identity for 'rpy'.
    """

    segments: tuple[DmpSegment, ...]
    start_pos: np.ndarray
    start_vel: np.ndarray
    dt_s: float
    dofs: tuple[str, ...]
    units: tuple[str, ...]
    frame: str
    fit_method: str
    source_sha256: str
    tcp: tuple[float, ...] | None = None  # the TCP the poses are of (placectl.ur5.tcp); None: the flange
    orientation: str = "rpy"
    q_ref: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.tcp is not None:
            object.__setattr__(self, "tcp", tuple(float(v) for v in frozen_array(self.tcp, "DmpSequence.tcp", (6,))))
        object.__setattr__(self, "q_ref", check_orientation(self.orientation, self.q_ref))
        if self.orientation == "quat" and tuple(self.dofs) != QUAT_DOFS:
            raise ShapeError(f"a quat DmpSequence has dofs {', '.join(QUAT_DOFS)}, got {', '.join(self.dofs)}")
        segments = tuple(self.segments)
        object.__setattr__(self, "segments", segments)
        object.__setattr__(self, "dofs", tuple(self.dofs))
        object.__setattr__(self, "units", tuple(self.units))
        if not all(isinstance(seg, DmpSegment) for seg in segments):
            raise ShapeError(
                f"DmpSequence.segments must be DmpSegments, got {[type(seg).__name__ for seg in segments]}"
            )
        n_dof = check_sequence_dofs(self.dofs, self.units, [seg.weights for seg in segments])
        object.__setattr__(self, "start_pos", frozen_array(self.start_pos, "DmpSequence.start_pos", (n_dof,)))
        object.__setattr__(self, "start_vel", frozen_array(self.start_vel, "DmpSequence.start_vel", (n_dof,)))
        object.__setattr__(self, "dt_s", float(self.dt_s))

    @property
    def n_dof(self) -> int:
        return len(self.dofs)

    @property
    def steps(self) -> tuple[int, ...]:
        """Plan steps of each segment."""
        return tuple(int(round((seg.end_s - seg.start_s) / self.dt_s)) for seg in self.segments)

    @property
    def duration_s(self) -> float:
        return sum(self.steps) * self.dt_s

    def weights(self) -> np.ndarray:
        """(n_segments, n_dof, n_basis) weights of all segments."""
        return np.stack([seg.weights for seg in self.segments])

    def goals(self) -> np.ndarray:
        """(n_segments, n_dof) goals of all segments."""
        return np.stack([seg.goal for seg in self.segments])


SEGMENT_ARRAYS = ("x0", "goal", "weights", "centers", "widths")


def segment_arrays(
    x0: object, goal: object, weights: object, centers: object, widths: object, owner: str = "DmpSegment"
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The shape law of one DMP (Eq. 3-1, 3-2, 7-6): weights (n_dof, n_basis) with n_dof, n_basis >= 1,
    x0 and goal (n_dof,), centers and widths (n_basis,). Returns the five as read-only float64 arrays;
    :class:`ShapeError` names the first field that is wrong (``owner.field``), what it got and what it needs.
    """
    w = frozen_array(weights, f"{owner}.weights", ("n_dof", "n_basis"))
    n_dof, n_basis = w.shape
    if n_dof < 1 or n_basis < 1:
        raise ShapeError(f"{owner}.weights must have shape (n_dof, n_basis) with n_dof, n_basis >= 1, got {w.shape}")
    return (
        frozen_array(x0, f"{owner}.x0", (n_dof,)),
        frozen_array(goal, f"{owner}.goal", (n_dof,)),
        w,
        frozen_array(centers, f"{owner}.centers", (n_basis,)),
        frozen_array(widths, f"{owner}.widths", (n_basis,)),
    )


def check_sequence_dofs(
    dofs: Sequence[str], units: Sequence[str], segment_weights: Sequence[np.ndarray], owner: str = "DmpSequence"
) -> int:
    """The shape law of a sequence: at least one segment, one unit per DoF and every segment's weights
    (n_dof, n_basis) with n_dof = len(dofs). Returns n_dof; :class:`ShapeError` names the field."""
    n_dof = len(dofs)
    if not segment_weights:
        raise ShapeError(f"{owner}.segments must hold at least one segment, got none")
    if len(units) != n_dof:
        raise ShapeError(f"{owner}.units must name one unit per DoF ({n_dof}), got {len(units)}")
    for k, weights in enumerate(segment_weights):
        if weights.shape[0] != n_dof:
            raise ShapeError(
                f"{owner}.segments[{k}].weights must have shape ({n_dof}, n_basis) (one row per DoF), "
                f"got {weights.shape}"
            )
    return n_dof


def sequence_digest(seq: DmpSequence) -> bytes:
    """A 16-byte digest of everything in a sequence (every field, arrays by dtype, shape and bytes):
    equal digests mean equal sequences, so plans made for one serve the other (a worker's planner
    cache across requests of one job)."""
    h = hashlib.blake2b(digest_size=16)

    def add(value: object) -> None:
        if isinstance(value, np.ndarray):
            h.update(f"{value.dtype.str}{value.shape}".encode())
            h.update(np.ascontiguousarray(value).tobytes())
        elif isinstance(value, DmpSegment):
            for f in fields(value):
                add(getattr(value, f.name))
        elif isinstance(value, tuple):
            h.update(f"tuple{len(value)}".encode())
            for item in value:
                add(item)
        else:
            h.update(repr(value).encode())

    for f in fields(seq):
        h.update(f.name.encode())
        add(getattr(seq, f.name))
    return h.digest()


def basis_centers_widths(constants: DmpConstants) -> tuple[np.ndarray, np.ndarray]:
    """Centres c_i and widths w_i (Eq. 7-7) of the Gaussian bases in phase s.

    The centres are linearly spaced between a min and a max value (thesis 7.1.4, dmpbbo): in time
    (``basis_spacing="time"``: t_i = i/(N-1) tau mapped through s = exp(-alpha t / tau)) or in phase
    (``"phase"``: between s(tau) and 1). Eq. 7-7 uses each centre's gap to its neighbour, so that
    neighbouring Gaussians intersect at ``intersection_height``; the last reuses the previous gap.
    Returns (n_basis,), (n_basis,), centres in decreasing s (increasing time).
    """
    n = constants.n_basis
    if constants.basis_spacing == "time":
        centers = np.exp(-constants.alpha * np.linspace(0.0, 1.0, n))
    elif constants.basis_spacing == "phase":
        centers = np.linspace(1.0, math.exp(-constants.alpha), n)
    else:
        raise ValueError(f"basis_spacing must be 'time' or 'phase', got {constants.basis_spacing!r}")
    gaps = np.abs(np.diff(centers))
    gaps = np.append(gaps, gaps[-1])
    widths = np.sqrt(gaps**2 / (-8.0 * math.log(constants.intersection_height)))
    return centers, widths


def phase(t_s: np.ndarray, tau_s: float, alpha: float) -> np.ndarray:
    """s(t) = exp(-alpha t / tau), the solution of Eq. 3-3 with s(0) = 1. Same shape as t_s."""
    return np.exp(-alpha * np.asarray(t_s, dtype=float) / tau_s)


def forcing_features(s: np.ndarray, centers: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """phi_i(s) = psi_i(s) s / sum_j psi_j(s) (Eq. 3-2, 4-3, bases of Eq. 7-6).

    s: (P,) phase; returns (P, n_basis) so that f(s) = phi(s) @ w. Gaussians below e^-300 are set
    to exactly 0: with time-spaced bases the exponent reaches -1e5, and exp() of such values yields
    subnormal numbers that make it (and everything downstream) 100x slower.
    """
    s = np.asarray(s, dtype=float)
    a = np.subtract(s[:, None], centers[None, :])
    np.square(a, out=a)
    a *= -0.5 / widths[None, :] ** 2
    negligible = a < -300.0
    np.maximum(a, -300.0, out=a)
    np.exp(a, out=a)
    a[negligible] = 0.0
    a *= (s / np.maximum(a.sum(axis=1), 1e-300))[:, None]
    return a


def acceleration(
    x: np.ndarray,
    v: np.ndarray,
    s: np.ndarray,
    f: np.ndarray,
    seg: DmpSegment,
    x0: np.ndarray | None = None,
    goal: np.ndarray | None = None,
) -> np.ndarray:
    """d2x/dt2 from Eq. 3-1: (K(g-x) - D v - K(g-x0)s + K f) / tau^2, broadcasting over samples.

    x, f: (..., n_dof) [unit]; v: (..., n_dof) DMP velocity (tau dx/dt); s: broadcastable phase.
    x0, goal: broadcastable to x, in place of seg.x0 / seg.goal (a batch of samples' parameters).
    """
    x0 = seg.x0 if x0 is None else x0
    goal = seg.goal if goal is None else goal
    tau_vdot = seg.K * (goal - x) - seg.D * v - seg.K * (goal - x0) * s + seg.K * f
    return tau_vdot / seg.tau_s**2
