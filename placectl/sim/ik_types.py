"""Options and results of the UR5 IK (placectl.sim.kinematics): thresholds, one pose's and a trajectory's result.

Joint angles [rad] in the URDF's order (ur5_description.JOINT_NAMES), residuals in metres and radians.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from placectl.errors import OptionError
from placectl.sim.ur5_description import UR5_MAX_JOINT_SPEED_RAD_S

IK_METHODS = ("auto", "dls")
# An elbow-up configuration over the jig (IK of the placed pose from the home pose gives an elbow-down
# branch that lays the upper arm on the table): the seed of every trajectory's first waypoint, in the
# simulator (rollout.py) and in the export to the robot (joint_trajectory.py).
Q_SEED_RAD = np.array([2.59, -1.48, 2.06, -2.16, -1.57, -2.13])


@dataclass(frozen=True)
class IkOptions:
    """Convergence, acceptance and safety thresholds of the IK."""

    max_iters: int = 100  # per pose; a warm-started waypoint typically needs 1-3
    converge_pos_m: float = 1e-10  # stop iterating below both of these
    converge_rot_rad: float = 1e-10
    accept_pos_m: float = 1e-5  # a waypoint whose residual exceeds either of these fails
    accept_rot_rad: float = 1e-4
    damping: float = 1e-8  # lambda^2 floor [rad^2 scale]
    max_step_rad: float = 0.5  # per iteration, largest joint change
    max_speed_rad_s: float = UR5_MAX_JOINT_SPEED_RAD_S
    method: Literal["auto", "dls"] = "auto"  # trajectories: closed form checked, DLS from a failure on

    def __post_init__(self) -> None:
        if self.method not in IK_METHODS:
            raise OptionError(f"IkOptions: method must be one of {IK_METHODS}, got {self.method!r}")
        positive = ("converge_pos_m", "converge_rot_rad", "accept_pos_m", "accept_rot_rad")
        if self.max_iters < 1 or min(getattr(self, n) for n in positive) <= 0.0:
            raise OptionError("IkOptions: max_iters must be >= 1 and tolerances > 0")
        if self.damping < 0.0 or self.max_step_rad <= 0.0 or self.max_speed_rad_s <= 0.0:
            raise OptionError("IkOptions: damping must be >= 0, max_step_rad and max_speed_rad_s > 0")


@dataclass(frozen=True)
class IkResult:
    """One pose: joint solution (6,) [rad], residuals, iterations, ok, reason ('' when ok)."""

    q_rad: np.ndarray
    pos_error_m: float
    rot_error_rad: float
    iterations: int
    ok: bool
    reason: str


@dataclass(frozen=True)
class IkTrajectoryResult:
    """A trajectory of N poses. Arrays are read-only.

    q_rad (N, 6) [rad], NaN after the first failure if solving stopped there; ok (N,); pos_error_m,
    rot_error_rad (N,) residuals (NaN where not solved); speed_rad_s (N,) largest |dq| / dt (0 at
    waypoint 0); first_failure: index or None; reason: one line ('' when all passed); ik_fraction:
    share of waypoints before the first failure (MoveIt computeCartesianPath's fraction);
    us_per_waypoint: wall time [us] per solved waypoint.
    """

    q_rad: np.ndarray
    ok: np.ndarray
    pos_error_m: np.ndarray
    rot_error_rad: np.ndarray
    speed_rad_s: np.ndarray
    first_failure: int | None
    reason: str
    ik_fraction: float
    us_per_waypoint: float

    @property
    def success(self) -> bool:
        return self.first_failure is None
