"""Where the jig stands in a rollout's scene, as it crosses the wire (no MuJoCo here).

The sim worker turns a :class:`SceneModel` into its ``SceneConfig`` in
``schemas/convert_sim.py:scene_config_from_model``; the defaults below are those of
``placectl/sim/scene.py:JigPose`` (tests/test_rollout_schema.py checks that they agree).
The jig the rollout simulates stands at ``jig_pose.pos_m + jig_offset_m``, turned by ``jig_pose.yaw_rad``:
the offset is how a job says "the jig moved after the demonstration" (thesis 8.2.5, ``--jig-offset``).
"""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

from placectl.schemas.read_options import TcpOption
from placectl.schemas.scene_bundle import SceneBundleModel

DEFAULT_JIG_POS_M = (0.45, -0.15, 0.15)
DEFAULT_JIG_YAW_RAD = 0.0
MAX_JIG_OFFSET_M = 0.2

FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
OffsetM = Annotated[float, Field(allow_inf_nan=False, ge=-MAX_JIG_OFFSET_M, le=MAX_JIG_OFFSET_M)]


class JigPoseModel(BaseModel):
    """The jig's top face centre in UR's base frame [m] and its turn about z [rad]."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    pos_m: tuple[FiniteFloat, FiniteFloat, FiniteFloat] = Field(
        default=DEFAULT_JIG_POS_M, description="x, y, z of the jig's top face centre in UR's base frame [m]"
    )
    yaw_rad: FiniteFloat = Field(default=DEFAULT_JIG_YAW_RAD, description="the jig's turn about z [rad]")


class ComplianceModel(BaseModel):
    """A compliant final approach (placectl/sim/compliance.py; its bounds are checked there, when the
    worker builds the scene): the gripper free in tool x and y for the plan's last ``duration_s``."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    stiffness_n_per_m: FiniteFloat = Field(default=1000.0, gt=0, description="lateral spring [N/m]")
    damping_ratio: FiniteFloat = Field(default=1.0, gt=0, description="of the critical damping")
    travel_m: FiniteFloat = Field(default=0.004, gt=0, description="travel each way [m]")
    duration_s: FiniteFloat = Field(default=3.5, gt=0, description="the compliant phase at the plan's end [s]")


class SceneModel(BaseModel):
    """The scene of a rollout: the jig's pose, moved by ``jig_offset_m`` (each component at most 0.2 m)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    jig_pose: JigPoseModel = Field(default_factory=JigPoseModel, description="where the jig stands before the offset")
    jig_offset_m: tuple[OffsetM, OffsetM, OffsetM] = Field(
        default=(0.0, 0.0, 0.0), description=f"x, y, z shift of the jig [m], each within +-{MAX_JIG_OFFSET_M} m"
    )
    compliance: ComplianceModel | None = Field(default=None, description="a compliant final approach; none: rigid")
    tcp: TcpOption = None
    bundle: SceneBundleModel | None = Field(
        default=None, description="the scene file and its files (schemas/scene_bundle.py); none: the bundled cover"
    )
