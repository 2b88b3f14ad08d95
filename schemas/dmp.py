"""The encoded demonstration: a sequence of DMPs (thesis 3.1, 5.2) and the trajectory it came from.

The wire form of ``placectl.dmp.dmp``'s DmpSegment and DmpSequence (``schemas/convert_dmp.py`` maps
one to the other). Their shape laws are the core's (``segment_arrays``, ``check_sequence_dofs``),
applied here too so that a message with bad shapes is refused when it is decoded; the wire adds its
own rules: finite values (positions, goals and velocities within +-MAX_POSE_ABS), a segment that ends
after it starts.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from placectl.dmp.dmp import check_sequence_dofs, segment_arrays
from placectl.dmp.orientation import QUAT_DOFS, check_orientation
from placectl.frozen import frozen_array
from placectl.schemas.arrays import NDArray, bounded, finite
from placectl.schemas.read_options import TcpOption

MAX_POSE_ABS = 1e6
"""Bound of every position, goal and velocity [m, rad, per s]: larger ones are no pose, and their squares in the
cost (placectl/sim/cost.py) would overflow (found by fuzzing: x0 = 1e300 made the cost infinite)."""

MAX_PHASE_ABS = 1e3  # bound of basis centres and widths (phase s is in (0, 1]; 200 bases: widths ~1e-4)
MIN_WIDTH = 1e-9  # beyond these widths the features' 1 / width**2 overflows (found by fuzzing: widths 1e300)

MAX_TIME_S = 1e6  # a segment's end and tau [s]: a demonstration is seconds to minutes
MIN_DT_S = 1e-6  # a time step [s]: with MAX_TIME_S the plan's step count stays an integer (found by fuzzing:
# end_s = 1e308 made it infinite, an OverflowError)


def _check_dt(dt_s: float) -> None:
    if dt_s < MIN_DT_S:
        raise ValueError(f"dt_s must be at least {MIN_DT_S:g} s, got {dt_s:g}")


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)  # every float field finite


class DmpSegmentModel(_Frozen):
    """One DMP of Eq. 3-1 with the forcing term of Eq. 3-2 and Gaussian bases of Eq. 7-6 / 7-7."""

    start_s: float = Field(ge=0, description="segment start on the demonstration's time axis [s]")
    end_s: float = Field(gt=0, description="segment end [s]")
    tau_s: float = Field(gt=0, description="temporal scaling tau of Eq. 3-1 / 3-3 [s]")
    x0: NDArray = Field(description="(n_dof,) start position x_0 of Eq. 3-1")
    goal: NDArray = Field(description="(n_dof,) goal g of Eq. 3-1")
    weights: NDArray = Field(description="(n_dof, n_basis) forcing-term weights w_i of Eq. 3-2")
    centers: NDArray = Field(description="(n_basis,) basis centres c_i in phase s")
    widths: NDArray = Field(description="(n_basis,) basis widths w_i of Eq. 7-7 (in phase s)")
    K: float = Field(gt=0, description="spring constant")
    D: float = Field(gt=0, description="damping constant")
    alpha: float = Field(gt=0, description="canonical system constant of Eq. 3-3")

    @model_validator(mode="after")
    def _shapes(self) -> DmpSegmentModel:
        arrays = segment_arrays(self.x0, self.goal, self.weights, self.centers, self.widths, "DmpSegmentModel")
        for name, arr in zip(("x0", "goal"), arrays[:2]):
            bounded(arr, name, MAX_POSE_ABS)
        finite(arrays[2], "weights")
        bounded(arrays[3], "centers", MAX_PHASE_ABS)
        if not np.all((arrays[4] >= MIN_WIDTH) & (arrays[4] <= MAX_PHASE_ABS)):
            raise ValueError(f"widths must be within {MIN_WIDTH:g} to {MAX_PHASE_ABS:g} (a basis width in phase s)")
        if self.end_s <= self.start_s:
            raise ValueError("end_s must be after start_s")
        if max(self.end_s, self.tau_s) > MAX_TIME_S:
            raise ValueError(f"end_s and tau_s must be at most {MAX_TIME_S:g} s")
        return self


class DmpSequenceModel(_Frozen):
    """DMPs run one after another; each segment's x_0 is the previous goal, velocity carries over (3.3)."""

    dofs: list[str] = Field(description="names of the degrees of freedom, e.g. x, y, z, roll, pitch, yaw")
    units: list[str] = Field(description="unit of each DoF, e.g. m or rad")
    frame: str = Field(description="frame the positions are expressed in")
    dt_s: float = Field(gt=0, description="plan grid step [s]")
    start_velocity: NDArray = Field(description="(n_dof,) velocity at the start [unit/s]")
    segments: list[DmpSegmentModel] = Field(min_length=1)
    fit_method: str
    source_sha256: str = Field(pattern=r"^[0-9a-f]{64}$")
    tcp: TcpOption = None
    orientation: Literal["rpy", "quat"] = Field(
        default="rpy",
        description="how the angles are written: rpy = roll, pitch, yaw; quat = rx, ry, rz, the rotation vector "
        "Log(q * q_ref^-1) of the orientation q relative to q_ref (placectl/dmp/orientation.py)",
    )
    q_ref: NDArray | None = Field(
        default=None, description="(4,) the quat chart's reference orientation (w, x, y, z); none for rpy"
    )

    @model_validator(mode="after")
    def _consistent(self) -> DmpSequenceModel:
        _check_dt(self.dt_s)
        n_dof = check_sequence_dofs(self.dofs, self.units, [s.weights for s in self.segments], "DmpSequenceModel")
        frozen_array(self.start_velocity, "DmpSequenceModel.start_velocity", (n_dof,))
        bounded(self.start_velocity, "start_velocity", MAX_POSE_ABS)
        if self.orientation == "quat" and self.q_ref is None:
            raise ValueError("a quat sequence needs its q_ref")
        check_orientation(self.orientation, self.q_ref, "DmpSequenceModel")
        if self.orientation == "quat" and tuple(self.dofs) != QUAT_DOFS:
            raise ValueError(f"a quat sequence has dofs {', '.join(QUAT_DOFS)}, got {', '.join(self.dofs)}")
        return self


class TrajectoryModel(_Frozen):
    """Samples on a uniform time grid: t = t0_s + k * dt_s."""

    t0_s: float
    dt_s: float = Field(gt=0)
    dofs: list[str]
    positions: NDArray = Field(description="(n_samples, n_dof)")

    @model_validator(mode="after")
    def _shape(self) -> TrajectoryModel:
        _check_dt(self.dt_s)
        if self.positions.ndim != 2 or self.positions.shape[1] != len(self.dofs):
            raise ValueError("positions must be (n_samples, n_dof)")
        bounded(self.positions, "positions", MAX_POSE_ABS)
        return self
