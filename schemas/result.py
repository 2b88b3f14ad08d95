"""The result document of a learning job: written by ``placectl learn --out`` and by the learner service,
read by ``placectl result`` and ``placectl export``.

The learner finishes a job with it as the result's bytes (JSON, opaque to the gateway: FinishRequest.result);
``placectl result JOB --out DIR`` keeps those bytes as ``DIR/result.json``. ``placectl learn --out DIR``
writes the same document split in files (placectl/cli/result_files.py): ``result.json`` without the two
DMP sequences and the history, which lie next to it as ``learned.json``, ``initial.json`` and
``history.json``. JSON Schema: schemas/json/files/job_result.json (scripts/export_schemas.py).

Readers take documents of other producers too: unknown fields are ignored and every field may be missing
(a document without a learned sequence has nothing to export). Writers set every field they know; dumping
with ``exclude_unset`` gives back exactly the keys a document had.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

from placectl.schemas.arrays import NDArray
from placectl.schemas.dmp import DmpSequenceModel
from placectl.schemas.encode import FitReport
from placectl.schemas.scene_bundle import SceneBundleModel

RESULT_FORMAT = 1
RESULT_FILE = "result.json"


class _Document(BaseModel):
    model_config = ConfigDict(frozen=True, extra="ignore")


class ResultSummary(_Document):
    """What came of the search: the job's summary (also the gateway's ``finished`` event and job summary)."""

    placed: bool | None = Field(default=None, description="the learned parameters place the part")
    best_cost: float | None = Field(default=None, description="the best cost found (Eq. 7-10); None if not finite")
    iterations: int | None = Field(default=None, description="iterations run, iteration 0 (the fit) not counted")
    rollouts: int | None = Field(default=None, description="rollouts simulated, the fit's included")
    first_placed_rollout: int | None = Field(default=None, description="number of the first placing rollout")
    stopped_because: str | None = Field(default=None, description="why the search stopped")
    optimizer: str | None = None
    seed: int | None = None
    reason: str | None = Field(default=None, description="why the learned parameters do not place ('' if they do)")
    claims: int | None = Field(default=None, description="learner service: how many learners claimed the job")
    resumed_from: int | None = Field(default=None, description="learner service: the checkpoint it resumed from")
    evaluator: str | None = Field(default=None, description="learner service: where the rollouts ran")
    learner_id: str | None = Field(default=None, description="learner service: who finished the job")


class HistoryRow(_Document):
    """One iteration of the search (search/loop.py Progress)."""

    iteration: int
    rollouts: int | None = None
    best_cost: float
    current_cost: float | None = Field(default=None, description="mean cost of the iteration's samples")
    placed: bool | None = Field(default=None, description="any sample placed so far")
    first_placed_rollout: int | None = None
    executed: int | None = Field(default=None, description="samples of the iteration that passed the pre-check")
    sigma_norms: dict[str, float] | None = Field(default=None, description="exploration: weights, goals")


class EnvelopeRow(_Document):
    """The learned program replayed in worlds drawn from ``scale`` times the declared uncertainty."""

    scale: float
    placed_share: float = Field(description="share of those worlds it placed in")


class Robustness(_Document):
    """How the learned program of a robust job fares outside its training worlds (search/validation.py)."""

    train_placed_share: float | None = Field(
        default=None, description="share of its training worlds the learned program placed in"
    )
    validation_placed_share: float | None = Field(
        default=None, description="share of the fresh validation worlds it placed in (None: no validation)"
    )
    validation_worlds: int = Field(default=0, description="number of validation worlds")
    envelope: list[EnvelopeRow] = Field(default=[], description="placed share at 0.5, 1, 1.5, 2 x the tolerance")
    peak_force_n_p95: float | None = Field(
        default=None, description="95th percentile of the peak contact force [N] over the validation worlds"
    )

    def describe(self) -> str:
        """One line for a terminal: the shares, the envelope and the force."""

        def share(v: float | None) -> str:
            return "-" if v is None else f"{v:.2f}"

        line = f"robustness: placed in training {share(self.train_placed_share)}"
        if self.validation_worlds:
            envelope = ", ".join(f"{row.scale:g}x {row.placed_share:.2f}" for row in self.envelope)
            line += (
                f", in {self.validation_worlds} fresh worlds {share(self.validation_placed_share)}; "
                f"envelope {envelope}; peak force p95 {self.peak_force_n_p95:.0f} N"
            )
        return line + ("" if self.validation_worlds else " (no validation)")


class JobResult(_Document):
    """A learning job's result: the learned and the initial DMP sequence, the summary, the history."""

    format: int | str = Field(default=RESULT_FORMAT, description="the document's format (1)")
    job_id: str | None = Field(default=None, description="the gateway's job id; None for a local run")
    summary: ResultSummary = ResultSummary()
    learned: DmpSequenceModel | None = Field(default=None, description="the DMP sequence learned")
    initial: DmpSequenceModel | None = Field(default=None, description="the DMP sequence the search started from")
    best_theta: list[float] | None = Field(default=None, description="the learned parameters, flattened (ParamLayout)")
    history: list[HistoryRow] = []
    demo_pose: NDArray | None = Field(
        default=None, description="(T, n_dof) the cost's reference trajectory on the plan grid [m, rad]"
    )
    target_end_pose: NDArray | None = Field(
        default=None, description="(n_dof,) the pre-check's target end pose [m, rad] (placectl simulate --result)"
    )
    jig_offset_m: tuple[float, float, float] | None = Field(
        default=None, description="DX,DY,DZ [m]: where the job's jig stood, moved from the demonstration's"
    )
    compliant_s: float | None = Field(
        default=None, gt=0, description="the compliant final approach it was learned with [s]; None: a rigid tool"
    )
    scene: SceneBundleModel | None = Field(
        default=None, description="the scene file it was learned in, with its files; None: the bundled cover"
    )
    robustness: Robustness | None = Field(default=None, description="a robust job's validation; None: nominal")
    fit: FitReport | None = Field(
        default=None, description="the encoder's fit check of the demonstration(s) the search started from"
    )

    def to_json(self, **dump) -> str:
        """The document's JSON text (only the fields it was given: ``exclude_unset``)."""
        return self.model_dump_json(exclude_unset=True, **dump)
