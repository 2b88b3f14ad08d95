"""Rollout request and reply of a sim worker, and the worker's self-report.

    place/worker/<worker_id>/rollout   RolloutRequest -> RolloutReply (each worker its own key)
    place/worker/<worker_id>/info      (any payload)  -> WorkerInfo

A request carries one batch of B samples (1 <= B <= 256) of one job's problem (schemas/problem.py: the
DMP sequence, the demonstration, the scene, the cost options), which it names by ``problem_digest``
and carries in ``problem`` only when the worker may not hold it yet. Each sample is its learned
parameters, ``params`` (B, n_learned) float64 (problem.py says which entries and in which order), and
its world, ``worlds`` (B, 6) float64 (placectl/sim/worlds.py: jig dx, dy, dz [m], dyaw [rad], friction
and mass scales; None: every sample in the nominal world). Samples that share their parameters (a
robust generation is each candidate in K worlds) may share a row: then ``params`` holds the U distinct
rows and ``sample_rows`` (B,) says which row each sample takes (:meth:`RolloutRequest.sample_params`).
A worker that does not hold the named problem and was not sent it answers with the error code
``needs_problem`` and the sender sends the same request again with ``problem`` attached; a problem whose
content does not hash to ``problem_digest`` is refused (``bad_message``). NaN or infinite parameters
are let through on purpose: the worker answers them with a failed result whose ``reason`` says so (a
learner's bad sample is a result, not a protocol error). The reply has one :class:`SampleResultModel`
per sample, in order; sample ``b`` of the reply is item ``first_sample + b`` of the learner's
generation ``iteration``.

Registration: these message types are listed in ``schemas/messages.py:MESSAGE_TYPES``.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from placectl.frozen import FLOAT64, REAL_KINDS, shape_text
from placectl.schemas.arrays import NDArray
from placectl.schemas.ids import JobId, WorkerId
from placectl.schemas.keys import worker_info_key, workers_info_selector  # noqa: F401 - key functions re-exported
from placectl.schemas.problem import DIGEST_PATTERN, RolloutProblemModel
from placectl.sim.sample_result import result_arrays, result_shapes_fit
from placectl.sim.worlds import N_WORLD

MAX_SAMPLES = 256
PARAM_DTYPE = "float64"
MAX_REASON_CHARS = 4000


def check_samples(
    params: np.ndarray,
    worlds: np.ndarray | None,
    n_learned: int | None = None,
    max_samples: int | None = MAX_SAMPLES,
    sample_rows: np.ndarray | None = None,
) -> None:
    """The law of a request's samples; ValueError naming what is wrong. B samples (1 <= B <= ``max_samples``;
    None: any B >= 1): ``params`` (B, n_learned) float64 with ``n_learned`` entries per sample (None: any),
    or, with ``sample_rows`` (B,) int32 / int64 in [0, U), (U, n_learned) with U <= B; ``worlds`` None or
    (B, 6) float64, finite, with friction and mass scales > 0."""
    p = params
    rows = p.shape[0] if p.ndim == 2 else 0
    if sample_rows is not None and sample_rows.ndim != 1:
        raise ValueError(f"sample_rows must have shape (B,), got {shape_text(sample_rows.shape)}")
    B = rows if sample_rows is None else sample_rows.shape[0]
    if p.ndim != 2 or not 1 <= B <= (max_samples or B) or not _float64(p):
        limit = "B >= 1" if max_samples is None else f"1 <= B <= {max_samples}"
        shape = "(B, n_learned)" if sample_rows is None else "(U, n_learned) with U <= B"
        raise ValueError(
            f"params must be {PARAM_DTYPE} of shape {shape} with {limit}, got {p.dtype.name} {shape_text(p.shape)}"
        )
    if n_learned is not None and p.shape[1] != n_learned:
        raise ValueError(
            f"params must have {n_learned} entries per sample (the problem's learned entries), got {p.shape[1]}"
        )
    if sample_rows is not None:
        r = sample_rows
        if r.dtype.kind != "i" or r.dtype.itemsize < 4 or not rows <= B or r.min() < 0 or r.max() >= rows:
            got = f"values {int(r.min())}..{int(r.max())}" if r.dtype.kind == "i" else "values"
            raise ValueError(
                f"sample_rows must be int32 or int64, each a row of params in [0, {rows}), with params holding at "
                f"most B = {B} rows; got {r.dtype.name} {got}"
            )
    w = worlds
    if w is not None:
        if w.shape != (B, N_WORLD) or not _float64(w):
            raise ValueError(
                f"worlds must be float64 of shape ({B}, {N_WORLD}) (one per sample), got {w.dtype.name} "
                f"{shape_text(w.shape)}"
            )
        if not np.all(np.isfinite(w)) or np.any(w[:, 4:] <= 0.0):
            raise ValueError("worlds must be finite, with friction_scale and mass_scale > 0")


def _float64(arr: np.ndarray) -> bool:
    return arr.dtype == FLOAT64 or arr.dtype.name == PARAM_DTYPE  # the comparison first: .name is slow


class RolloutRequest(BaseModel):
    """Simulate B samples of one problem, each its learned parameters in its world."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    job_id: JobId = Field(description="the job the samples belong to")
    iteration: int = Field(ge=0, description="the learner's generation (iteration) number")
    first_sample: int = Field(ge=0, description="index in the generation of the batch's first sample")
    problem_digest: str = Field(pattern=DIGEST_PATTERN, description="sha256 of the problem's canonical encoding")
    problem: RolloutProblemModel | None = Field(
        default=None, description="the problem itself, when the worker may not hold it (else None)"
    )
    params: NDArray = Field(
        description="(B, n_learned) float64: each sample's learned weights, then goals; NaN allowed (failed result); "
        "with sample_rows: (U, n_learned), the batch's U distinct rows"
    )
    sample_rows: NDArray | None = Field(
        default=None,
        description="(B,) int32: sample b takes the parameters params[sample_rows[b]]; None: one row per sample",
    )
    worlds: NDArray | None = Field(
        default=None, description="(B, 6) float64: each sample's world (worlds.py); None: all nominal"
    )
    include_trajectories: bool = Field(default=False, description="send each sample's (T, 6) tool pose back")

    @model_validator(mode="after")
    def _consistent(self) -> RolloutRequest:
        n_learned = None if self.problem is None else self.problem.n_learned
        check_samples(self.params, self.worlds, n_learned, sample_rows=self.sample_rows)
        return self

    @classmethod
    def of_checked(cls, **fields: object) -> RolloutRequest:
        """A request whose fields the caller built and checked itself: ``params`` and ``worlds`` read-only
        float64 slices of arrays that passed :func:`check_samples`, the rest of the right types. Built
        without validating again (``model_construct``): the learner checks a generation's arrays once,
        not each of its hundreds of requests (the receiver validates every request it decodes)."""
        defaults = {"problem": None, "sample_rows": None, "worlds": None, "include_trajectories": False}
        return cls.model_construct(**{**defaults, **fields})

    @property
    def n_samples(self) -> int:
        return int(self.params.shape[0] if self.sample_rows is None else self.sample_rows.shape[0])

    def sample_params(self) -> np.ndarray:
        """(B, n_learned) each sample's learned parameters (``params`` itself, or its rows by ``sample_rows``)."""
        return self.params if self.sample_rows is None else self.params[self.sample_rows]


# The wire form of placectl.sim.sample_result.SampleResult, whose shape law it applies when decoded;
# schemas/convert_sim.py maps one to the other. (The docstring is in the checked-in JSON Schema.)
class SampleResultModel(BaseModel):
    """One sample's rollout (mirrors ``sim_worker.samples.SampleResult``)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    placed: bool = Field(description="the part ended up latched in the jig")
    executed: bool = Field(description="simulated (False: refused by the plan or the end-point pre-check)")
    ik_fraction: float = Field(ge=0, le=1, description="fraction of the plan's waypoints IK reached")
    reason: str = Field(max_length=MAX_REASON_CHARS, description="why it failed ('' when placed)")
    pose_error: NDArray = Field(description="(6,) part in the jig frame minus placed [m, rad]; NaN if not simulated")
    peak_force_n: float = Field(description="largest contact force on the part [N]")
    cost: float = Field(description="Eq. 7-10 cost, the sum of segment_costs")
    segment_costs: NDArray = Field(description="(n_seg,) each segment's share of the cost")
    tool_pose: NDArray | None = Field(
        default=None, description="(T, 6) executed tool0 pose; only with include_trajectories"
    )

    @model_validator(mode="after")
    def _shapes(self) -> SampleResultModel:
        pe, sc, tp = self.pose_error, self.segment_costs, self.tool_pose
        real = pe.dtype.kind in REAL_KINDS and sc.dtype.kind in REAL_KINDS
        real = real and (tp is None or tp.dtype.kind in REAL_KINDS)
        if not (real and result_shapes_fit(pe, sc, tp)):  # the common case checked without copies; else why not
            result_arrays(pe, sc, tp, "SampleResultModel")
        return self


class RolloutReply(BaseModel):
    """The results of one RolloutRequest, in the request's sample order."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    job_id: JobId
    iteration: int = Field(ge=0)
    first_sample: int = Field(ge=0)
    worker_id: WorkerId = Field(description="the worker that simulated the batch")
    results: list[SampleResultModel] = Field(min_length=1, max_length=MAX_SAMPLES)
    elapsed_s: float = Field(ge=0, description="worker time from receiving the request to encoding the reply [s]")


class WorkerInfo(BaseModel):
    """A sim worker's self-report: where it runs and how loaded it is."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    worker_id: WorkerId
    host: str = Field(max_length=255, description="host name of the machine the worker runs on")
    pid: int = Field(ge=1)
    busy: bool = Field(description="a request is being simulated now")
    served: int = Field(ge=0, description="requests answered with results")
    failed: int = Field(ge=0, description="requests answered with an error (bad message, internal error)")
    refused: int = Field(ge=0, description="requests refused because the queue was full")
    queued: int = Field(ge=0, description="requests waiting behind the one in progress")
    max_queued: int = Field(ge=0, description="requests that may wait before new ones are refused")
    problems: int = Field(default=0, ge=0, description="problems held by digest (schemas/problem.py)")
    started_at: float = Field(description="when the worker started, Unix time [s]")
    load_1m: float | None = Field(default=None, description="the host's 1-minute load average (None where unknown)")
