"""Rollout request and reply of a sim worker, and the worker's self-report.

    place/worker/<worker_id>/rollout   RolloutRequest -> RolloutReply (each worker its own key)
    place/worker/<worker_id>/info      (any payload)  -> WorkerInfo

A request carries one batch of B samples (1 <= B <= 256) of the DMP sequence's parameters: weights
(B, n_seg, n_dof, n_basis) and goals (B, n_seg, n_dof), checked against the sequence here so a worker
never sees a batch it cannot plan. NaN or infinite parameters are let through on purpose: the worker
answers them with a failed result whose ``reason`` says so (a learner's bad sample is a result, not a
protocol error). The reply has one :class:`SampleResultModel` per sample, in order; sample ``b`` of
the reply is item ``first_sample + b`` of the learner's generation ``iteration``.

Registration: these message types are listed in ``schemas/messages.py:MESSAGE_TYPES``.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from placectl.dmp.pose import POSE_DOFS
from placectl.frozen import shape_text
from placectl.schemas.arrays import NDArray, finite
from placectl.schemas.dmp import DmpSequenceModel, TrajectoryModel
from placectl.schemas.ids import JobId, WorkerId
from placectl.schemas.keys import worker_info_key, workers_info_selector  # noqa: F401 - key functions re-exported
from placectl.schemas.scene import SceneModel
from placectl.sim.sample_result import result_arrays

MAX_SAMPLES = 256
PARAM_DTYPE = "float64"
MAX_REASON_CHARS = 4000


def _plan_points(sequence: DmpSequenceModel) -> int:
    """Points of the plan grid: the steps of every segment (as DmpSequence.steps counts them), plus one."""
    return sum(int(round((s.end_s - s.start_s) / sequence.dt_s)) for s in sequence.segments) + 1


class RolloutRequest(BaseModel):
    """Simulate B parameter samples of one DMP sequence in one scene."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    job_id: JobId = Field(description="the job the samples belong to")
    iteration: int = Field(ge=0, description="the learner's generation (iteration) number")
    first_sample: int = Field(ge=0, description="index in the generation of the batch's first sample")
    sequence: DmpSequenceModel = Field(description="the encoded demonstration (6 DoF pose DMPs)")
    demo: TrajectoryModel = Field(description="the demonstration on the sequence's plan grid (T, 6)")
    scene: SceneModel = Field(default_factory=SceneModel, description="where the jig stands")
    weights: NDArray = Field(
        description="(B, n_seg, n_dof, n_basis) float64 forcing weights; NaN allowed (failed result)"
    )
    goals: NDArray = Field(description="(B, n_seg, n_dof) float64 segment goals; NaN allowed (failed result)")
    target_end_pose: NDArray | None = Field(
        default=None, description="(6,) end pose of the Table 7-1 pre-check [m, rad]; None = the demo's last pose"
    )
    include_trajectories: bool = Field(default=False, description="send each sample's (T, 6) tool pose back")
    shaping: float = Field(
        default=0.0, ge=0.0, le=1e6, description="weight of the dense placement cost (0 = the thesis's binary cost)"
    )
    jerk_weight: float = Field(default=0.0, ge=0.0, le=1e6, description="weight of the jerk term of thesis 8.2.2")

    @model_validator(mode="after")
    def _consistent(self) -> RolloutRequest:
        seq = self.sequence
        if tuple(seq.dofs) != POSE_DOFS:
            raise ValueError(
                f"sequence.dofs must be {', '.join(POSE_DOFS)} (a tool pose DMP sequence), got {', '.join(seq.dofs)}"
            )
        n_basis = sorted({s.weights.shape[1] for s in seq.segments})
        if len(n_basis) != 1:
            raise ValueError(
                f"sequence segments have different basis counts {n_basis}: every segment needs the same n_basis"
            )
        n_seg, n_dof = len(seq.segments), len(POSE_DOFS)
        B = self.weights.shape[0] if self.weights.ndim == 4 else 0
        wanted = f"(B, {n_seg}, {n_dof}, {n_basis[0]}) with 1 <= B <= {MAX_SAMPLES}"
        if self.weights.ndim != 4 or self.weights.shape[1:] != (n_seg, n_dof, n_basis[0]) or not 1 <= B <= MAX_SAMPLES:
            raise ValueError(
                f"weights must have shape {wanted} for this sequence, got {shape_text(self.weights.shape)}"
            )
        if self.goals.shape != (B, n_seg, n_dof):
            raise ValueError(
                f"goals must have shape ({B}, {n_seg}, {n_dof}) to match weights, got {shape_text(self.goals.shape)}"
            )
        for name in ("weights", "goals"):
            if getattr(self, name).dtype.name != PARAM_DTYPE:
                raise ValueError(f"{name} must be {PARAM_DTYPE}, got {getattr(self, name).dtype.name}")
        if self.target_end_pose is not None:
            if self.target_end_pose.shape != (n_dof,) or self.target_end_pose.dtype.kind != "f":
                raise ValueError(
                    f"target_end_pose must be a float array of shape ({n_dof},), "
                    f"got {shape_text(self.target_end_pose.shape)}"
                )
            finite(self.target_end_pose, "target_end_pose")
        if tuple(self.demo.dofs) != POSE_DOFS:
            raise ValueError(f"demo.dofs must be {', '.join(POSE_DOFS)}, got {', '.join(self.demo.dofs)}")
        rows = _plan_points(seq)
        if self.demo.positions.shape[0] != rows or not np.isclose(self.demo.dt_s, seq.dt_s, rtol=1e-9, atol=0):
            raise ValueError(
                f"demo must be on the sequence's plan grid: {rows} rows {seq.dt_s:g} s apart, "
                f"got {self.demo.positions.shape[0]} rows {self.demo.dt_s:g} s apart"
            )
        return self

    @property
    def n_samples(self) -> int:
        return int(self.weights.shape[0])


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
        result_arrays(self.pose_error, self.segment_costs, self.tool_pose, "SampleResultModel")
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
    started_at: float = Field(description="when the worker started, Unix time [s]")
    load_1m: float | None = Field(default=None, description="the host's 1-minute load average (None where unknown)")
