"""The one place that maps the sim family's core values (placectl.sim: SceneConfig, JigPose,
SampleResult) to their wire models (schemas/scene.py, schemas/rollout.py) and back.

Kept out of the schemas so that they never import MuJoCo (scene.py does). Values are copied bit for bit
and arrays cross without a copy where they can: a result that crossed the wire compares equal to the
one the evaluator returned.
"""

from __future__ import annotations

from dataclasses import fields

import numpy as np

from placectl.schemas.convert_scene import description_of, scene_bundle_model
from placectl.schemas.rollout import MAX_REASON_CHARS, SampleResultModel
from placectl.schemas.scene import ComplianceModel, JigPoseModel, SceneModel
from placectl.sim.compliance import Compliance
from placectl.sim.sample_result import SampleResult
from placectl.sim.scene import JigPose, SceneConfig

_COPIED_RESULT_FIELDS = tuple(f.name for f in fields(SampleResult) if f.name not in ("reason", "tool_pose"))
"""The fields of a SampleResult that its wire model carries as they are, under the same names (not the
reason, which the wire clips, nor the tool pose, which it carries only when asked for)."""


def jig_pose_to_model(pose: JigPose) -> JigPoseModel:
    return JigPoseModel(pos_m=pose.pos_m, yaw_rad=pose.yaw_rad)


def jig_pose_from_model(model: JigPoseModel) -> JigPose:
    return JigPose(model.pos_m, model.yaw_rad)


def scene_config_from_model(scene: SceneModel) -> SceneConfig:
    """The SceneConfig of a wire scene: the jig at ``jig_pose.pos_m + jig_offset_m``, its compliance, TCP and
    scene file (none: the bundled cover), the default robot options."""
    compliance = None if scene.compliance is None else Compliance(**scene.compliance.model_dump())
    jig = jig_pose_from_model(scene.jig_pose).moved(scene.jig_offset_m)
    return SceneConfig(jig_pose=jig, scene=description_of(scene.bundle), compliance=compliance, tcp=scene.tcp)


def scene_to_model(config: SceneConfig) -> SceneModel:
    """The wire scene of a SceneConfig: its jig pose (offset 0), compliance, TCP and scene file. The wire does not
    carry the robot's options, so the scene a worker simulates is the same only when ``scene_config_from_model(
    scene_to_model(config)) == config`` (the default robot): callers that may have others check that."""
    c = config.compliance
    compliance = None if c is None else ComplianceModel(**{f.name: getattr(c, f.name) for f in fields(c)})
    return SceneModel(
        jig_pose=jig_pose_to_model(config.jig_pose),
        compliance=compliance,
        tcp=config.tcp,
        bundle=scene_bundle_model(config.scene),
    )


def result_to_model(result: SampleResult, include_trajectory: bool = False) -> SampleResultModel:
    """A SampleResult as it goes on the wire; ``tool_pose`` only when asked for (it is (T, 6) per sample)."""
    return SampleResultModel(
        **{name: getattr(result, name) for name in _COPIED_RESULT_FIELDS},
        reason=_clip(result.reason),
        tool_pose=result.tool_pose if include_trajectory else None,
    )


def _clip(text: str) -> str:
    return text if len(text) <= MAX_REASON_CHARS else text[: MAX_REASON_CHARS - 3] + "..."


def result_from_model(model: SampleResultModel) -> SampleResult:
    """Back to the core value (tool_pose is an empty (0, 6) array when it was not sent)."""
    values = dict(model.__dict__)  # the model's fields, as SampleResult names them (of_fields checks the names)
    if values["tool_pose"] is None:
        values["tool_pose"] = _NO_TOOL_POSE
    return SampleResult.of_fields(values)


_NO_TOOL_POSE = np.zeros((0, 6))
_NO_TOOL_POSE.setflags(write=False)  # read-only: every result without a trajectory shares it, uncopied
