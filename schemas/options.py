"""The options of a learning job: what to learn, how, and how to read the demonstration.

:class:`JobOptions` is the one source of these options and of their defaults:

- ``placectl learn`` and ``placectl submit`` declare a flag per field (placectl/cli/option_flags.py: the
  flag's help is the field's description, its default the field's default);
- the gateway stores them with the job (schemas/jobs.py: SubmitRequest, ShowReply, ClaimedJob);
- the search's internal types take their defaults from :data:`DEFAULTS` (search/loop.py LearnConfig,
  search/problem.py Switches, search/job.py JobSpec) and are built from a JobOptions by one function,
  ``placectl.search.job.spec_from_options``, for a local run and a job alike: the same options and seed
  give the same result.

The bounds are what any gateway could accept; each gateway refuses more than its own limits
(gateway/settings.py) and fills in its maximum for a budget or wall time left None.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field

from placectl.schemas.read_options import DemoFormat, ReadOptions

MAX_JIG_OFFSET_M = 0.2
MAX_ITERATIONS = 100_000
MAX_BUDGET = 1_000_000
MAX_WALL_S = 30 * 86400.0  # the most any gateway may allow one job (its own limit: PLACE_GATEWAY_MAX_WALL_S)
MAX_SEED = 2**63 - 1  # SQLite's INTEGER: larger numbers would not reach the store

OffsetM = Annotated[float, Field(ge=-MAX_JIG_OFFSET_M, le=MAX_JIG_OFFSET_M, allow_inf_nan=False)]
SplitS = Annotated[float, Field(gt=0, allow_inf_nan=False)]
ColumnName = Annotated[str, Field(min_length=1, max_length=100)]


def _check_split(v: list[float] | None) -> list[float] | None:
    if v is not None and any(b <= a for a, b in zip(v, v[1:])):
        raise ValueError("split times must be strictly increasing")
    return v


class JobOptions(BaseModel):
    """What to learn and how (the flags of ``placectl learn`` and ``placectl submit``, --workers aside: a
    job's sim workers are shared). Immutable, unknown fields refused."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    optimizer: Literal["thesis", "thesis-basic", "pgpe", "cma"] = Field(
        default="cma", description="the policy search (thesis: Algorithm 4.2, thesis-basic: 4.1)"
    )
    iterations: int = Field(default=150, ge=0, le=MAX_ITERATIONS, description="iteration budget")
    budget: int | None = Field(
        default=300,
        ge=1,
        le=MAX_BUDGET,
        description="rollout budget (the search never exceeds it); none: the gateway's maximum",
    )
    seed: int = Field(
        default=0, ge=0, le=MAX_SEED, description="seed of the search: the same seed gives the same result"
    )
    jig_offset_m: tuple[OffsetM, OffsetM, OffsetM] = Field(
        default=(0.0, 0.0, 0.0), description="DX,DY,DZ [m]: the jig moved since the demonstration"
    )
    split_s: Annotated[list[SplitS] | None, AfterValidator(_check_split)] = Field(
        default=None, max_length=100, description="manual split times [s], e.g. 2.1,4.5,7.0 (default: automatic)"
    )
    smooth_s: float | None = Field(
        default=0.6,
        ge=0,
        le=5.0,
        allow_inf_nan=False,
        description="Savitzky-Golay window [s] before encoding; 0 = off",
    )
    jig_frame: bool = Field(default=True, description="goals move with the jig")
    known_target: bool = Field(default=True, description="the last goal is the jig's placed pose")
    shaping: float = Field(
        default=1.0,
        ge=0,
        le=1e6,
        allow_inf_nan=False,
        description="weight of the dense placement cost; 0 = the thesis's binary cost",
    )
    subspace: Literal["all", "goals", "last"] = Field(default="goals", description="what pgpe / cma learn")
    keep_going: bool = Field(default=False, description="do not stop at the first placement")
    target_cost: float | None = Field(
        default=None, ge=0, allow_inf_nan=False, description="stop once the best cost is at or below this"
    )
    max_wall_s: float | None = Field(
        default=None,
        gt=0,
        le=MAX_WALL_S,
        allow_inf_nan=False,
        description="stop the search after this many seconds, checked after every iteration "
        "(default: no limit locally, the gateway's limit for a job)",
    )
    format: DemoFormat = Field(default="auto", description="format of the demonstration file")
    length_unit: Literal["m", "mm"] = Field(default="m", description="length unit of the demonstration")
    angle_unit: Literal["rad", "deg"] = Field(default="rad", description="angle unit of the demonstration")
    time_unit: Literal["s", "ms"] = Field(default="s", description="time unit of the demonstration")
    rate_hz: float | None = Field(
        default=None,
        gt=0,
        le=10_000,
        allow_inf_nan=False,
        description="sample rate [Hz] of a file without a time column",
    )
    columns: list[ColumnName] | None = Field(
        default=None, max_length=1000, description="column names of a file without a header (_ skips a column)"
    )

    def read_options(self) -> ReadOptions:
        """How to read the demonstration (the encoder's defaults for the rest: 125 Hz grid, trimmed)."""
        shared = ReadOptions.model_fields.keys() & type(self).model_fields.keys()
        return ReadOptions(**{name: getattr(self, name) for name in shared})


DEFAULTS = JobOptions()
"""The user-facing defaults, which the search's internal types take as theirs."""
