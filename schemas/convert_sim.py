"""Conversions between the sim worker's core dataclasses and the wire models (schemas/scene.py, rollout.py).

Kept out of ``schemas`` so that the schemas never import MuJoCo. Values are copied bit for bit: a
result that crossed the wire compares equal to the one the evaluator returned.
"""

from __future__ import annotations

import numpy as np

from placectl.schemas.rollout import MAX_REASON_CHARS, SampleResultModel
from placectl.schemas.scene import SceneModel
from placectl.sim.samples import SampleResult
from placectl.sim.scene import JigPose, SceneConfig


def scene_config_from_model(scene: SceneModel) -> SceneConfig:
    """The SceneConfig of a wire scene: the jig at ``jig_pose.pos_m + jig_offset_m``, default geometry and robot."""
    pose = JigPose(tuple(float(v) for v in scene.jig_pose.pos_m), float(scene.jig_pose.yaw_rad))
    return SceneConfig(jig_pose=pose.moved(scene.jig_offset_m))


def result_to_model(result: SampleResult, include_trajectory: bool = False) -> SampleResultModel:
    """A SampleResult as it goes on the wire; ``tool_pose`` only when asked for (it is (T, 6) per sample)."""
    return SampleResultModel(
        placed=bool(result.placed),
        executed=bool(result.executed),
        ik_fraction=float(result.ik_fraction),
        reason=_clip(str(result.reason)),
        pose_error=np.asarray(result.pose_error, dtype=np.float64),
        peak_force_n=float(result.peak_force_n),
        cost=float(result.cost),
        segment_costs=np.asarray(result.segment_costs, dtype=np.float64),
        tool_pose=np.asarray(result.tool_pose, dtype=np.float64) if include_trajectory else None,
    )


def _clip(text: str) -> str:
    return text if len(text) <= MAX_REASON_CHARS else text[: MAX_REASON_CHARS - 3] + "..."


def result_from_model(model: SampleResultModel) -> SampleResult:
    """Back to the core dataclass (tool_pose is an empty (0, 6) array when it was not sent)."""
    return SampleResult(
        placed=model.placed,
        executed=model.executed,
        ik_fraction=model.ik_fraction,
        reason=model.reason,
        pose_error=np.array(model.pose_error),
        peak_force_n=model.peak_force_n,
        cost=model.cost,
        segment_costs=np.array(model.segment_costs),
        tool_pose=np.zeros((0, 6)) if model.tool_pose is None else np.array(model.tool_pose),
    )
