"""The one place that maps a rollout problem's core value (placectl.sim.rollout_problem.RolloutProblem) to its
wire model (schemas/problem.py) and back.

Arrays cross without a copy where they can and values bit for bit (as the DMP and sim converters do),
so a problem that crossed the wire plans, simulates and costs as the one that was sent. The wire
carries the scene's jig pose, compliance, TCP and scene file (its bundle; none for the bundled cover), not the
robot's simulation options: ``problem_to_model`` refuses a scene with other robot options.
"""

from __future__ import annotations

import numpy as np

from placectl.schemas.convert_dmp import pose_trajectory_to_model, sequence_from_model, sequence_to_model
from placectl.schemas.convert_sim import scene_config_from_model, scene_to_model
from placectl.schemas.problem import RolloutProblemModel
from placectl.sim.rollout_problem import RolloutProblem

COST_FIELDS = ("shaping", "jerk_weight", "force_limit_n", "force_weight")


def problem_to_model(problem: RolloutProblem) -> RolloutProblemModel:
    """The wire form; ValueError for a scene whose robot options are not the default ones."""
    scene = scene_to_model(problem.scene)
    if scene_config_from_model(scene) != problem.scene:
        raise ValueError(
            "scene differs from what the wire carries of one (jig pose, compliance, TCP, scene file): "
            "the robot's simulation options must be the defaults"
        )
    seq = sequence_to_model(problem.sequence)
    return RolloutProblemModel(
        sequence=seq,
        demo=pose_trajectory_to_model(problem.demo_pose, seq.dt_s, dofs=problem.sequence.dofs),
        scene=scene,
        target_end_pose=np.asarray(problem.target_end_pose, dtype=np.float64),
        **{name: getattr(problem, name) for name in COST_FIELDS},
        learned_weights=problem.learned_weights,
        learned_goals=problem.learned_goals,
    )


def problem_from_model(model: RolloutProblemModel) -> RolloutProblem:
    """The core value of a decoded problem (what a sim worker keeps by digest)."""
    return RolloutProblem(
        sequence=sequence_from_model(model.sequence),
        demo_pose=model.demo.positions,
        target_end_pose=model.target_end_pose,
        scene=scene_config_from_model(model.scene),
        **{name: getattr(model, name) for name in COST_FIELDS},
        learned_weights=model.learned_weights,
        learned_goals=model.learned_goals,
    )
