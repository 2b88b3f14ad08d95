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

Robust learning (README, "Robust learning"): the uncertainty a job declares (:class:`Tolerances`, also
``placectl simulate``'s flags), the worlds every candidate is evaluated in (``worlds``, ``risk``,
``placed_share``), the final replay in fresh worlds (``validation_worlds``) and the peak-force bound of
the cost (``force_limit_n``, ``force_weight``). A budget not given is :data:`DEFAULT_BUDGET` rollouts per
training world: the budget counts every simulated world, so a robust job gets as many candidate
evaluations as a nominal one.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, model_validator

from placectl.schemas.fit_options import DenoiseOption, RmsTargetOption
from placectl.schemas.orientation import ORIENTATION_HELP, Orientation
from placectl.schemas.read_options import (
    EULER_ORDER_HELP,
    DemoFormat,
    EulerOrder,
    ReadOptions,
    TcpOption,
    TimeUnit,
)
from placectl.schemas.scene_bundle import SceneBundleModel

MAX_JIG_OFFSET_M = 0.2
MAX_ITERATIONS = 100_000
MAX_BUDGET = 1_000_000
MAX_WALL_S = 30 * 86400.0  # the most any gateway may allow one job (its own limit: PLACE_GATEWAY_MAX_WALL_S)
MAX_SEED = 2**63 - 1  # SQLite's INTEGER: larger numbers would not reach the store
DEFAULT_BUDGET = 300  # rollouts per training world when the budget is not given
# The uncertainty a job may declare (placectl/sim/worlds.py MAX_*, in the units of the flags).
MAX_JIG_XY_MM = 20.0
MAX_JIG_Z_MM = 20.0
MAX_JIG_YAW_DEG = 10.0
MAX_RELATIVE = 0.9
MAX_WORLDS = 1024  # the most any gateway may allow (its own limit: PLACE_GATEWAY_MAX_WORLDS)
MAX_VALIDATION_WORLDS = 10_000
MAX_FORCE_N = 1000.0

OffsetM = Annotated[float, Field(ge=-MAX_JIG_OFFSET_M, le=MAX_JIG_OFFSET_M, allow_inf_nan=False)]
SplitS = Annotated[float, Field(gt=0, allow_inf_nan=False)]
ColumnName = Annotated[str, Field(min_length=1, max_length=100)]


def _check_split(v: list[float] | None) -> list[float] | None:
    if v is not None and any(b <= a for a, b in zip(v, v[1:])):
        raise ValueError("split times must be strictly increasing")
    return v


JIG_TOLERANCE_RANGE = (
    f"XY_MM,Z_MM,YAW_DEG with XY and Z from 0 to {MAX_JIG_XY_MM:g} mm and YAW from 0 to {MAX_JIG_YAW_DEG:g} deg"
)


def _check_jig_tolerance(v: tuple[float, float, float]) -> tuple[float, float, float]:
    highs = (MAX_JIG_XY_MM, MAX_JIG_Z_MM, MAX_JIG_YAW_DEG)
    if not all(math.isfinite(x) and 0.0 <= x <= high for x, high in zip(v, highs)):
        raise ValueError(f"must be {JIG_TOLERANCE_RANGE}")
    return v


RISK_RANGE = "mean or cvar:A with 0 < A <= 1 (cvar:0.2 = the mean of the worst 20 % of the worlds)"


def risk_alpha(text: str) -> float | None:
    """The CVaR level A of a risk measure 'cvar:A' (0 < A <= 1), None for 'mean'; ValueError otherwise."""
    if text == "mean":
        return None
    kind, _, level = text.partition(":")
    try:
        alpha = float(level)
    except ValueError:
        alpha = math.nan
    if kind != "cvar" or not 0.0 < alpha <= 1.0:  # NaN fails the comparison
        raise ValueError(f"must be {RISK_RANGE}")
    return alpha


def _check_risk(v: str) -> str:
    risk_alpha(v)
    return v


JigTolerance = Annotated[
    tuple[float, float, float],
    AfterValidator(_check_jig_tolerance),
    Field(
        description="XY_MM,Z_MM,YAW_DEG: the jig uniformly within +-XY in x and y, +-Z in z, +-YAW about z",
        json_schema_extra={"range": JIG_TOLERANCE_RANGE},
    ),
]
FrictionTolerance = Annotated[
    float, Field(ge=0, le=MAX_RELATIVE, allow_inf_nan=False, description="friction scaled within 1 +- F")
]
MassTolerance = Annotated[
    float, Field(ge=0, le=MAX_RELATIVE, allow_inf_nan=False, description="the part's mass scaled within 1 +- F")
]
Risk = Annotated[str, AfterValidator(_check_risk), Field(max_length=40)]
Share = Annotated[float, Field(gt=0, le=1, allow_inf_nan=False)]


class Tolerances(BaseModel):
    """The uncertainty of the cell a job declares (``placectl simulate``'s flags, part of JobOptions); all
    zero: the nominal model. placectl.search.robust.uncertainty_of makes the simulator's Uncertainty."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    jig_tolerance: JigTolerance = (0.0, 0.0, 0.0)
    friction_tolerance: FrictionTolerance = 0.0
    mass_tolerance: MassTolerance = 0.0


class JobOptions(BaseModel):
    """What to learn and how (the flags of ``placectl learn`` and ``placectl submit``, --workers aside: a
    job's sim workers are shared). Immutable, unknown fields refused."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    optimizer: Literal["thesis", "thesis-basic", "pgpe", "cma"] = Field(
        default="cma", description="the policy search (thesis: Algorithm 4.2, thesis-basic: 4.1)"
    )
    iterations: int = Field(default=150, ge=0, le=MAX_ITERATIONS, description="iteration budget")
    budget: int | None = Field(
        default=DEFAULT_BUDGET,
        ge=1,
        le=MAX_BUDGET,
        description=f"rollout budget, every simulated world counted (the search never exceeds it); "
        f"not given: {DEFAULT_BUDGET} per training world; none: the gateway's maximum",
    )
    seed: int = Field(
        default=0, ge=0, le=MAX_SEED, description="seed of the search: the same seed gives the same result"
    )
    jig_offset_m: tuple[OffsetM, OffsetM, OffsetM] = Field(
        default=(0.0, 0.0, 0.0), description="DX,DY,DZ [m]: the jig moved since the demonstration"
    )
    jig_tolerance: JigTolerance = (0.0, 0.0, 0.0)
    scene: SceneBundleModel | None = Field(
        default=None,
        description="FILE: the scene file (YAML or JSON) with the part, fixture, grasp and placed pose; "
        "none: the bundled cover and jig",
    )
    friction_tolerance: FrictionTolerance = 0.0
    mass_tolerance: MassTolerance = 0.0
    worlds: int = Field(
        default=1, ge=1, le=MAX_WORLDS, description="training worlds: every candidate is evaluated in the same K"
    )
    risk: Risk = Field(default="mean", description=f"cost over the training worlds: {RISK_RANGE}")
    placed_share: Share = Field(
        default=1.0, description="share of its training worlds a candidate must place in to count as placed"
    )
    validation_worlds: int = Field(
        default=50,
        ge=0,
        le=MAX_VALIDATION_WORLDS,
        description="fresh worlds the learned program is replayed in after a robust search; 0 = no validation",
    )
    force_limit_n: float = Field(
        default=60.0,
        gt=0,
        le=MAX_FORCE_N,
        allow_inf_nan=False,
        description="peak contact force [N] above which the cost adds --force-weight times the relative excess "
        "(placing needs under 100 N anyway)",
    )
    force_weight: float = Field(
        default=0.0, ge=0, le=1e6, allow_inf_nan=False, description="weight of the peak-force term; 0 = off"
    )
    compliant_s: float | None = Field(
        default=None,
        gt=0.1,
        le=60.0,
        allow_inf_nan=False,
        description="a compliant final approach: the tool's x and y give way for the plan's last S seconds "
        "(URScript: force_mode); none: a rigid tool",
    )
    split_s: Annotated[list[SplitS] | None, AfterValidator(_check_split)] = Field(
        default=None, max_length=100, description="manual split times [s], e.g. 2.1,4.5,7.0 (default: automatic)"
    )
    align: Literal["dtw", "segments"] = Field(
        default="dtw", description="several demonstrations: aligned in time by dtw or by their segmentations"
    )
    combine: Literal["matched", "mean"] = Field(
        default="matched",
        description="several demonstrations: their mean smoothed to the noise measured across them while "
        "--smooth is 0, or their plain mean",
    )
    smooth_s: float | None = Field(
        default=0.6,
        ge=0,
        le=5.0,
        allow_inf_nan=False,
        description="Savitzky-Golay window [s] before encoding; 0 = off",
    )
    orientation: Orientation = Field(default="auto", description=ORIENTATION_HELP)
    rms_target: RmsTargetOption = None
    denoise: DenoiseOption = True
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
    time_unit: TimeUnit = Field(default="s", description="time unit of the demonstration")
    euler_order: EulerOrder = Field(default="zyx", description=EULER_ORDER_HELP)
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
    tcp: TcpOption = None

    @model_validator(mode="before")
    @classmethod
    def _budget_per_world(cls, data: Any) -> Any:
        """A budget not given: DEFAULT_BUDGET rollouts per training world."""
        if not isinstance(data, dict) or "budget" in data:
            return data
        try:
            k = int(data.get("worlds", 1))
        except (TypeError, ValueError):
            return data  # the field's own check says what is wrong
        return {**data, "budget": DEFAULT_BUDGET * min(max(k, 1), MAX_WORLDS)}

    @property
    def robust(self) -> bool:
        """More than one training world or an uncertainty declared (search/robust.py RobustSpec.nominal)."""
        return self.worlds > 1 or self.tolerances() != Tolerances()

    def tolerances(self) -> Tolerances:
        return Tolerances(**{name: getattr(self, name) for name in Tolerances.model_fields})

    def read_options(self) -> ReadOptions:
        """How to read the demonstration (the encoder's defaults for the rest: 125 Hz grid, trimmed)."""
        shared = ReadOptions.model_fields.keys() & type(self).model_fields.keys()
        return ReadOptions(**{name: getattr(self, name) for name in shared})


DEFAULTS = JobOptions()
"""The user-facing defaults, which the search's internal types take as theirs."""
