"""The problem of a job's rollouts as it crosses the wire, named by the sha256 of its canonical encoding.

Everything the rollouts of one job share (the wire form of ``placectl.sim.rollout_problem.RolloutProblem``;
``schemas/convert_problem.py`` maps one to the other): the DMP sequence (with the base parameters),
the demonstration on the sequence's plan grid, the scene, the pre-check's target, the cost options, and
which parameters the samples change. A rollout request (schemas/rollout.py) names it by
:func:`problem_digest` and carries it only when the worker may not hold it.

**Canonical encoding** (:func:`canonical_bytes`): ``msgpack.packb(problem.model_dump(mode="python"),
use_bin_type=True)``, i.e. the message body exactly as the wire envelope packs it (fields in declaration
order, arrays as ``{dtype, shape, data}`` with little-endian bytes). A decoded problem encodes to the same
bytes (tests/test_problem_wire.py), so a worker checks a problem it receives against the digest it came
under by encoding it again. The digest is 64 lower-case hex digits.

**Parameters.** ``learned_weights`` (n_seg, 6, n_basis) and ``learned_goals`` (n_seg, 6) are bool masks;
a sample's ``params`` in a request are its learned entries: the learned weights in C order (segment, DoF,
basis), then the learned goals in C order (segment, DoF); every other entry is the sequence's own.

Not a message of its own: it travels inside a RolloutRequest (whose JSON Schema holds it).
"""

from __future__ import annotations

import msgpack
import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from placectl.dmp.orientation import dofs_of
from placectl.frozen import shape_text
from placectl.schemas.arrays import NDArray, bounded
from placectl.schemas.dmp import MAX_POSE_ABS, DmpSequenceModel, TrajectoryModel
from placectl.schemas.scene import SceneModel
from placectl.sim.problem_cache import content_digest

DIGEST_PATTERN = r"^[0-9a-f]{64}$"
MAX_COST_WEIGHT = 1e6
MAX_FORCE_N = 1e5


def plan_points(sequence: DmpSequenceModel) -> int:
    """Points of the plan grid: the steps of every segment (as DmpSequence.steps counts them), plus one."""
    return sum(int(round((s.end_s - s.start_s) / sequence.dt_s)) for s in sequence.segments) + 1


class RolloutProblemModel(BaseModel):
    """What every rollout of one job shares; sent to a sim worker once, then named by its digest."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    sequence: DmpSequenceModel = Field(description="the encoded demonstration (6 DoF pose DMPs) and base parameters")
    demo: TrajectoryModel = Field(
        description="the demonstration on the sequence's plan grid (T, 6): the cost's reference"
    )
    scene: SceneModel = Field(default_factory=SceneModel, description="where the jig stands")
    target_end_pose: NDArray = Field(description="(6,) end pose of the Table 7-1 pre-check [m, rad]")
    shaping: float = Field(
        default=0.0, ge=0.0, le=MAX_COST_WEIGHT, description="weight of the dense placement cost (0 = binary)"
    )
    jerk_weight: float = Field(default=0.0, ge=0.0, le=MAX_COST_WEIGHT, description="weight of the jerk term (8.2.2)")
    force_limit_n: float = Field(
        default=60.0, ge=0.0, le=MAX_FORCE_N, description="peak contact force above which the force term costs [N]"
    )
    force_weight: float = Field(
        default=0.0, ge=0.0, le=MAX_COST_WEIGHT, description="weight of the force term (0 = off)"
    )
    learned_weights: NDArray = Field(description="(n_seg, 6, n_basis) bool: the weights a sample's params set")
    learned_goals: NDArray = Field(description="(n_seg, 6) bool: the goals a sample's params set")

    @model_validator(mode="after")
    def _consistent(self) -> RolloutProblemModel:
        seq = self.sequence
        dofs = dofs_of(seq.orientation)
        if tuple(seq.dofs) != dofs:
            raise ValueError(
                f"sequence.dofs must be {', '.join(dofs)} (a tool pose DMP sequence), got {', '.join(seq.dofs)}"
            )
        n_basis = sorted({s.weights.shape[1] for s in seq.segments})
        if len(n_basis) != 1:
            raise ValueError(
                f"sequence segments have different basis counts {n_basis}: every segment needs the same n_basis"
            )
        n_seg, n_dof = len(seq.segments), len(dofs)
        for name, shape in (("learned_weights", (n_seg, n_dof, n_basis[0])), ("learned_goals", (n_seg, n_dof))):
            mask = getattr(self, name)
            if mask.dtype.name != "bool" or mask.shape != shape:
                raise ValueError(
                    f"{name} must be a bool array of shape {shape_text(shape)} for this sequence, "
                    f"got {mask.dtype.name} {shape_text(mask.shape)}"
                )
        if self.target_end_pose.shape != (n_dof,) or self.target_end_pose.dtype.name != "float64":
            raise ValueError(
                f"target_end_pose must be float64 of shape ({n_dof},), got {shape_text(self.target_end_pose.shape)}"
            )
        bounded(self.target_end_pose, "target_end_pose", MAX_POSE_ABS)
        if tuple(self.demo.dofs) != dofs:
            raise ValueError(f"demo.dofs must be {', '.join(dofs)}, got {', '.join(self.demo.dofs)}")
        rows = plan_points(seq)
        if self.demo.positions.shape[0] != rows or not np.isclose(self.demo.dt_s, seq.dt_s, rtol=1e-9, atol=0):
            raise ValueError(
                f"demo must be on the sequence's plan grid: {rows} rows {seq.dt_s:g} s apart, "
                f"got {self.demo.positions.shape[0]} rows {self.demo.dt_s:g} s apart"
            )
        return self

    @property
    def n_learned(self) -> int:
        """Entries of a sample's params: the learned weights and goals."""
        return int(self.learned_weights.sum() + self.learned_goals.sum())


def canonical_bytes(problem: RolloutProblemModel) -> bytes:
    """The problem's canonical encoding (the module docstring): what its digest is the sha256 of."""
    return msgpack.packb(problem.model_dump(mode="python"), use_bin_type=True)


def problem_digest(problem: RolloutProblemModel) -> str:
    """The problem's name on the wire: the sha256 of :func:`canonical_bytes`, 64 lower-case hex digits."""
    return content_digest(canonical_bytes(problem))
