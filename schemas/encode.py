"""Options, request and reply of encoding a demonstration (``placectl encode``, the encoder service)."""

from __future__ import annotations

import math
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from placectl.schemas.dmp import DmpSequenceModel, TrajectoryModel

DemoFormat = Literal["auto", "ur", "rtde", "rpy", "quat"]
FitMethod = Literal["lwr", "lsq", "traj"]
BasisSpacing = Literal["time", "phase"]


class ReadOptions(BaseModel):
    """How to read a demonstration file (thesis 7.1.1-7.1.3)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    format: DemoFormat = "auto"
    length_unit: Literal["m", "mm"] = "m"
    angle_unit: Literal["rad", "deg"] = "rad"
    time_unit: Literal["s", "ms"] = "s"
    rate_hz: float | None = Field(
        default=None, gt=0, le=10_000, description="sample rate of a file without a time column"
    )
    columns: list[str] | None = Field(
        default=None, max_length=1000, description="column names of a file without a header"
    )
    resample_hz: float = Field(
        default=125.0, ge=1, le=2000, description="uniform grid the demonstration is resampled to"
    )
    trim: bool = Field(default=True, description="trim the still start and the still tail")


class EncodeOptions(BaseModel):
    """How to encode a demonstration into a DMP sequence (chapters 3 and 5.2, 7.1.4, appendix E)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    read: ReadOptions = ReadOptions()
    split_s: list[float] | None = Field(
        default=None, max_length=100, description="manual split times [s] on the trimmed time axis; None = automatic"
    )
    max_segments: int = Field(default=6, ge=1, le=50)
    min_segment_s: float = Field(default=0.4, gt=0, le=60)
    n_basis: int = Field(default=15, ge=2, le=200)
    fit: FitMethod = "traj"
    basis_spacing: BasisSpacing = "time"
    smooth_s: float | None = Field(
        default=None,
        gt=0,
        le=5.0,
        description="Savitzky-Golay window [s] applied before encoding (noisy recordings); None = off",
    )
    K: float = Field(default=100.0, gt=0, le=1e6)
    D: float = Field(default=20.0, gt=0, le=1e6)

    @field_validator("split_s")
    @classmethod
    def _finite_sorted(cls, v: list[float] | None) -> list[float] | None:
        if v is None:
            return v
        if not all(math.isfinite(x) and x > 0 for x in v):
            raise ValueError("split times must be finite and positive")
        if any(b <= a for a, b in zip(v, v[1:])):
            raise ValueError("split times must be strictly increasing")
        return v


class ReadReport(BaseModel):
    """What reading did to the file, so the user can see it."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    format: str
    rows: int
    duplicates_dropped: int
    median_rate_hz: float
    max_gap_s: float
    resampled_hz: float
    trimmed_start_s: float
    trimmed_end_s: float
    rotvec_flips: int
    notes: list[str] = []


class EncodeResult(BaseModel):
    """The encoder's answer: the DMP sequence, the demonstration on the plan grid, and fit quality."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    sequence: DmpSequenceModel
    demo: TrajectoryModel
    rms: dict[str, float] = Field(description="per-DoF RMS of demo minus DMP reproduction on the same grid")
    read: ReadReport
