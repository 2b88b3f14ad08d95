"""Rollouts of DMP parameter samples: plan, pre-check, simulate, evaluate, cost. The sim worker's core.

For each sample (weights (n_seg, 6, n_basis), goals (n_seg, 6)) of a DMP sequence:

1. plan the tool trajectory (the encoder's batched plan, all samples in one call);
2. pre-check its end point against Table 7-1's margins around the target end pose (thesis 7.3.3): a
   sample outside is not executed (``executed`` False) and no simulation is spent on it;
3. simulate it (rollout.py): IK, physics, release, settle;
4. evaluate placement (evaluate.py) and the cost of Eq. 7-10 (cost.py), with each segment's share.

Bad samples (NaN parameters, an unreachable goal, a path through a singularity) come back as failed
results with the reason, never as an exception.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from placectl.dmp.dmp import DmpSequence, sequence_digest
from placectl.dmp.orientation import PoseChart, chart_of
from placectl.dmp.plan import Planner
from placectl.sim.cost import CostWeights, cost_7_10, force_penalty
from placectl.sim.precheck import Margins, end_within_margins, explain_margin_failure, pose_diff
from placectl.sim.rollout import SimOptions, Simulator
from placectl.sim.sample_result import SampleResult
from placectl.sim.scene import SceneConfig
from placectl.sim.shaping import placement_shaping
from placectl.sim.worlds import check_worlds

MAX_PLAN_ABS = 1e6  # a planned pose beyond this [m, rad] diverged: a failed sample, its cost kept finite


@dataclass(frozen=True)
class EvaluatorOptions:
    """shaping: weight of shaping.placement_shaping added to a not-placed sample's last segment (0 = the
    thesis's binary final cost)."""

    sim: SimOptions = field(default_factory=SimOptions)
    cost: CostWeights = field(default_factory=CostWeights)
    margins: Margins = field(default_factory=Margins)
    shaping: float = 0.0


def evaluator_options(problem) -> EvaluatorOptions:
    """The options a problem is costed with, local or on a sim worker alike: anything with ``shaping``,
    ``jerk_weight``, ``force_limit_n`` and ``force_weight`` (search/problem.py Problem,
    rollout_problem.py RolloutProblem)."""
    cost = CostWeights(
        jerk_weight=problem.jerk_weight, force_limit_n=problem.force_limit_n, force_weight=problem.force_weight
    )
    return EvaluatorOptions(shaping=problem.shaping, cost=cost, margins=Margins(*problem.scene.scene.margins))


class SampleEvaluator:
    """Holds one simulator (one compiled scene) and a planner per sequence. ``simulator``: one already
    compiled for ``scene`` with ``options.sim`` (a sim worker shares one per scene between problems)."""

    def __init__(
        self,
        scene: SceneConfig | None = None,
        options: EvaluatorOptions | None = None,
        simulator: Simulator | None = None,
    ) -> None:
        self.options = options or EvaluatorOptions()
        if simulator is not None and (
            simulator.config != (scene or SceneConfig()) or simulator.options != self.options.sim
        ):
            raise ValueError("the shared simulator must be compiled for this scene with these simulation options")
        self.simulator = simulator or Simulator(scene, self.options.sim)
        self._planners: dict[bytes, Planner] = {}

    def _planner(self, seq: DmpSequence) -> Planner:
        """The planner of ``seq``, kept for the latest sequence by content (every request of a job
        carries the same sequence, decoded anew: ~2 ms saved per request)."""
        key = sequence_digest(seq)
        if key not in self._planners:
            self._planners = {key: Planner.for_sequence(seq)}  # keep only the latest sequence
        return self._planners[key]

    def evaluate(
        self,
        seq: DmpSequence,
        demo_pose: np.ndarray,
        weights: np.ndarray,
        goals: np.ndarray,
        target_end_pose: np.ndarray | None = None,
        worlds: np.ndarray | None = None,
    ) -> list[SampleResult]:
        """weights (B, n_seg, n_dof, n_basis), goals (B, n_seg, n_dof); demo_pose (T, 6) on the plan grid.
        target_end_pose (6,): where the end point must be for the pre-check (default: the demo's end);
        worlds (B, 6): the world each sample is simulated in (worlds.py; None: all nominal). The program
        does not know its world: the plan and the pre-check are the nominal ones."""
        planner = self._planner(seq)
        chart = chart_of(seq)
        W = np.asarray(weights, dtype=float)
        G = np.asarray(goals, dtype=float)
        target = np.asarray(demo_pose[-1] if target_end_pose is None else target_end_pose, dtype=float)
        finite = np.all(np.isfinite(W.reshape(W.shape[0], -1)), axis=1) & np.all(
            np.isfinite(G.reshape(G.shape[0], -1)), axis=1
        )
        pos = planner.plan(np.where(np.isfinite(W), W, 0.0), np.where(np.isfinite(G), G, 0.0), with_acc=False).pos
        # a plan beyond MAX_PLAN_ABS (huge but finite parameters) diverged too: its squares would overflow the cost
        plan_ok = finite & np.all(np.abs(pos.reshape(pos.shape[0], -1)) <= MAX_PLAN_ABS, axis=1)
        pos = np.where(plan_ok[:, None, None], pos, demo_pose[None])  # keep the cost finite for bad samples
        within = end_within_margins(pos[:, -1], target, self.options.margins) & plan_ok

        per_world = None if worlds is None else check_worlds(worlds, W.shape[0])
        placed = np.zeros(W.shape[0], dtype=bool)
        outcomes: list = [None] * W.shape[0]
        for b in np.flatnonzero(within):
            outcomes[b] = self.simulator.run(pos[b], seq.dt_s, None if per_world is None else per_world[b], chart)
            placed[b] = outcomes[b].placed
        costs = cost_7_10(
            pos, demo_pose, np.asarray(planner.plan(with_acc=False).bounds), placed, self.options.cost, dt_s=seq.dt_s
        )
        segment_costs = np.array(costs.per_segment)
        if self.options.shaping > 0:
            pose_error = np.array([np.full(6, np.nan) if o is None else o.evaluation.pose_error for o in outcomes])
            latch = np.array([0.0 if o is None else o.evaluation.latch_m for o in outcomes])
            shaped = placement_shaping(
                pose_error, latch, pose_diff(pos[:, -1], target[None]), self.options.margins.as_array()
            )
            segment_costs[:, -1] += np.where(placed, 0.0, self.options.shaping * shaped)
        if self.options.cost.force_weight > 0:
            peak = np.array([0.0 if o is None else o.evaluation.peak_force_n for o in outcomes])
            segment_costs[:, -1] += force_penalty(peak, self.options.cost)

        results = []
        for b in range(W.shape[0]):
            out = outcomes[b]
            if not plan_ok[b]:
                reason = (
                    "parameters are not finite numbers"
                    if not finite[b]
                    else f"the plan diverged (non-finite trajectory, or beyond +-{MAX_PLAN_ABS:g} m or rad)"
                )
            elif out is None:
                why = explain_margin_failure(pos[b, -1], target, self.options.margins, dofs=seq.dofs)
                reason = "not executed: " + (why or "")
            else:
                reason = "; ".join(
                    r for r in (out.ik_reason and f"IK stopped at {out.ik_reason}", out.evaluation.reason) if r
                )
            results.append(
                SampleResult(
                    placed=bool(placed[b]),
                    executed=out is not None,
                    ik_fraction=0.0 if out is None else out.ik_fraction,
                    reason=reason,
                    pose_error=np.full(6, np.nan) if out is None else out.evaluation.pose_error,
                    peak_force_n=0.0 if out is None else out.evaluation.peak_force_n,
                    cost=float(segment_costs[b].sum()),
                    segment_costs=segment_costs[b],
                    tool_pose=pos[b] if out is None else _executed_pose(out, pos[b], chart),
                )
            )
        return results


def _executed_pose(out, planned: np.ndarray, chart: PoseChart) -> np.ndarray:
    """(T, 6) executed tool pose (the TCP's with one) in the plan's coordinates (``chart``); after an IK stop
    the rest of the plan is padded with the last pose."""
    if chart.orientation == "rpy":
        from placectl.dmp.rotations import quat_to_rpy

        executed = np.column_stack([out.tool_pos_m, np.unwrap(quat_to_rpy(np.asarray(out.tool_quat)), axis=0)])
    else:
        executed = chart.from_quat(out.tool_pos_m, np.asarray(out.tool_quat))
    if executed.shape[0] < planned.shape[0]:
        executed = np.vstack([executed, np.repeat(executed[-1:], planned.shape[0] - executed.shape[0], axis=0)])
    return executed
