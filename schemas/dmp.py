"""The encoded demonstration: a sequence of DMPs (thesis 3.1, 5.2) and the trajectory it came from."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, model_validator

from placectl.schemas.arrays import NDArray, finite


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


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
        n_dof, n_basis = self.weights.shape if self.weights.ndim == 2 else (-1, -1)
        if n_dof < 1 or n_basis < 1:
            raise ValueError("weights must be a (n_dof, n_basis) array")
        for name in ("x0", "goal"):
            if getattr(self, name).shape != (n_dof,):
                raise ValueError(f"{name} must have shape ({n_dof},)")
        for name in ("centers", "widths"):
            if getattr(self, name).shape != (n_basis,):
                raise ValueError(f"{name} must have shape ({n_basis},)")
        for name in ("x0", "goal", "weights", "centers", "widths"):
            finite(getattr(self, name), name)
        if self.end_s <= self.start_s:
            raise ValueError("end_s must be after start_s")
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

    @model_validator(mode="after")
    def _consistent(self) -> DmpSequenceModel:
        n_dof = len(self.dofs)
        if len(self.units) != n_dof:
            raise ValueError("units must name one unit per DoF")
        if self.start_velocity.shape != (n_dof,):
            raise ValueError(f"start_velocity must have shape ({n_dof},)")
        for seg in self.segments:
            if seg.weights.shape[0] != n_dof:
                raise ValueError("every segment must have one weight row per DoF")
        return self


class TrajectoryModel(_Frozen):
    """Samples on a uniform time grid: t = t0_s + k * dt_s."""

    t0_s: float
    dt_s: float = Field(gt=0)
    dofs: list[str]
    positions: NDArray = Field(description="(n_samples, n_dof)")

    @model_validator(mode="after")
    def _shape(self) -> TrajectoryModel:
        if self.positions.ndim != 2 or self.positions.shape[1] != len(self.dofs):
            raise ValueError("positions must be (n_samples, n_dof)")
        finite(self.positions, "positions")
        return self
