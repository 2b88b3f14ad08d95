"""The placement scene: the UR5 holding the part with its gripper, and the fixture on its stand.

What the scene is comes from a scene file (placectl/scenes/: the part, the fixture, the gripper, the grasp, the
placed pose, the capture condition); the default is the thesis's cover and jig (placectl/scenes/data/cover/).
World frame = UR's base frame (robot_model.py). The gripper is a cylinder on tool0 from the flange to the TCP
along the TCP's z (the scene's own TCP, or the one the demonstration was recorded with: ``SceneConfig.tcp``);
the part hangs from the TCP at the scene's grasp, welded to it (thesis 6.2.2: the part is in the gripper at the
start) until the rollout releases it. The fixture stands at ``jig_pose`` (the scene's fixture pose unless a job
moved it), upright and turned about z.

Sensors (all read after the rollout, docs/design.md, MuJoCo): tool0 pose (robot_model), a touch sensor on a
box site around the part (sum of contact normal forces on the part [N]: the part's bounding box grown by
``TOUCH_MARGIN_M``; one more on each moving child body of the part, summed), the part's pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from placectl.errors import ShapeError
from placectl.frozen import frozen_array
from placectl.scenes.description import SceneDescription, default_scene
from placectl.sim.compliance import Compliance, add_compliance
from placectl.sim.robot_model import TOOL_BODY, Ur5SimOptions, ur5_spec
from placectl.sim.scene_build import ARM_BITS, FLOOR_BITS, add_fixture, add_part
from placectl.ur5.tcp import T_tool0_tcp, Tcp

MIN_CUP_M = 0.005  # a TCP nearer the flange still gets a cup this long
TOUCH_MARGIN_M = 0.003
PART = "part"
JIG = "jig"
WELD = "grip"
TOUCH_SENSOR = "part_touch"
PART_POS_SENSOR = "part_pos"
PART_QUAT_SENSOR = "part_quat"


@dataclass(frozen=True)
class JigPose:
    """Where the fixture (the jig) stands in UR's base frame: pos_m (3,) of its frame's origin, yaw_rad about z.

    Built, it checks that pos_m is 3 real numbers and holds them as a tuple of floats (hashable,
    comparable: a SceneConfig is a cache key).
    """

    pos_m: tuple[float, float, float] = (0.45, -0.15, 0.15)  # the bundled cover scene's (scenes/data/cover)
    yaw_rad: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "pos_m", tuple(float(v) for v in frozen_array(self.pos_m, "JigPose.pos_m", (3,))))
        object.__setattr__(self, "yaw_rad", float(self.yaw_rad))

    def moved(self, offset_m) -> JigPose:
        """The jig shifted by offset_m (3,) [m], same yaw."""
        offset = frozen_array(offset_m, "JigPose.moved offset_m", (3,))
        x, y, z = (a + float(b) for a, b in zip(self.pos_m, offset))
        return JigPose((x, y, z), self.yaw_rad)

    def T_base_jig(self) -> np.ndarray:
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        T = np.eye(4)
        T[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
        T[:3, 3] = self.pos_m
        return T

    def quat_wxyz(self) -> np.ndarray:
        return np.array([math.cos(self.yaw_rad / 2), 0.0, 0.0, math.sin(self.yaw_rad / 2)])


def T_tool0_part(scene: SceneDescription | None = None, tcp: Tcp | None = None) -> np.ndarray:
    """(4, 4) the part's frame in tool0's: T_tool0_tcp of the TCP (``tcp``, else the scene's gripper's) times the
    scene's grasp T_tcp_part."""
    scene = scene or default_scene()
    return T_tool0_tcp(scene.gripper_tcp if tcp is None else tcp) @ scene.T_tcp_part


def _cup_fromto(config: SceneConfig) -> list[float]:
    """The cup's axis in tool0's frame [m]: ending at the TCP along its z, from the flange's distance back."""
    T = T_tool0_tcp(config.gripper_tcp)
    tip = T[:3, 3]
    start = tip - max(float(np.linalg.norm(tip)), MIN_CUP_M) * T[:3, 2]
    return [*start.tolist(), *tip.tolist()]


@dataclass(frozen=True)
class SceneConfig:
    """Everything that defines a scene; one compiled model per config (build it once per process)."""

    jig_pose: JigPose | None = None  # None: where the scene file stands it
    scene: SceneDescription = field(default_factory=default_scene)
    robot: Ur5SimOptions = field(default_factory=Ur5SimOptions)
    compliance: Compliance | None = None  # a compliant final approach (compliance.py); None: a rigid tool
    tcp: Tcp | None = None  # the TCP the tool poses are of (placectl.ur5.tcp); None: the flange, default gripper

    def __post_init__(self) -> None:
        if not isinstance(self.scene, SceneDescription):
            raise ShapeError(f"SceneConfig.scene must be a SceneDescription, got {type(self.scene).__name__}")
        if self.jig_pose is None:
            object.__setattr__(self, "jig_pose", JigPose(self.scene.fixture_pos_m, self.scene.fixture_yaw_rad))
        for name, kind in (("jig_pose", JigPose), ("robot", Ur5SimOptions)):
            if not isinstance(getattr(self, name), kind):
                raise ShapeError(
                    f"SceneConfig.{name} must be a {kind.__name__}, got {type(getattr(self, name)).__name__}"
                )
        if self.compliance is not None and not isinstance(self.compliance, Compliance):
            raise ShapeError(f"SceneConfig.compliance must be a Compliance, got {type(self.compliance).__name__}")
        if self.tcp is not None:
            object.__setattr__(self, "tcp", tuple(float(v) for v in frozen_array(self.tcp, "SceneConfig.tcp", (6,))))

    @property
    def gripper_tcp(self) -> tuple[float, ...]:
        """The TCP the gripper ends at: the job's (``tcp``) or the scene's own."""
        return self.scene.gripper_tcp if self.tcp is None else self.tcp

    def T_tool0_part(self) -> np.ndarray:
        return T_tool0_part(self.scene, self.tcp)


def scene_spec(config: SceneConfig) -> mujoco.MjSpec:
    """The editable spec of the whole scene."""
    spec = ur5_spec(config.robot)
    spec.modelname = "ur5_placement"
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    tool = spec.body(TOOL_BODY)
    if config.compliance is not None:
        tool = add_compliance(spec, tool, config.compliance)
    cup = tool.add_geom(name="gripper_cup", type=mujoco.mjtGeom.mjGEOM_CYLINDER)
    cup.fromto = _cup_fromto(config)
    cup.size = [config.scene.cup_radius_m, 0, 0]
    cup.mass = config.scene.cup_mass_kg
    cup.contype, cup.conaffinity = ARM_BITS
    cup.rgba = [0.2, 0.2, 0.25, 1]

    part = add_part(spec, config.scene, PART)
    touch_sites = _add_touch_sites(spec, part, config.scene)
    add_fixture(spec, config.scene, JIG, config.jig_pose.pos_m, config.jig_pose.quat_wxyz())

    floor = spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2, 2, 0.1])
    floor.contype, floor.conaffinity = FLOOR_BITS
    floor.rgba = [0.85, 0.85, 0.8, 1]

    weld = spec.add_equality(name=WELD, type=mujoco.mjtEq.mjEQ_WELD, objtype=mujoco.mjtObj.mjOBJ_BODY)
    weld.name1, weld.name2 = tool.name, PART
    T = config.T_tool0_part()
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, T[:3, :3].ravel())
    # data: anchor (3), relpose of body2 in body1: pos (3), quat (4), torquescale (1), unused (1)
    weld.data = [0, 0, 0, *T[:3, 3], *quat, 1.0, 0.0]
    weld.solref = [0.004, 1.0]

    for stype, name, objtype, obj in (
        *((mujoco.mjtSensor.mjSENS_TOUCH, sensor, mujoco.mjtObj.mjOBJ_SITE, site) for sensor, site in touch_sites),
        (mujoco.mjtSensor.mjSENS_FRAMEPOS, PART_POS_SENSOR, mujoco.mjtObj.mjOBJ_BODY, PART),
        (mujoco.mjtSensor.mjSENS_FRAMEQUAT, PART_QUAT_SENSOR, mujoco.mjtObj.mjOBJ_BODY, PART),
    ):
        sensor = spec.add_sensor(name=name, type=stype, objtype=objtype)
        sensor.objname = obj
    spec.worldbody.add_light(name="top", pos=[0.4, -0.4, 1.5], dir=[0, 0.2, -1])
    return spec


def _add_touch_sites(spec: mujoco.MjSpec, part: mujoco.MjsBody, scene: SceneDescription) -> list[tuple[str, str]]:
    """The touch sensors' boxes, as (sensor, site) names: the part's bounding box (from a model of the part alone)
    grown by TOUCH_MARGIN_M; and, as a touch sensor counts only its site's body, for each moving child body of an
    MJCF part (a clip's spring arm) a cube about its origin that its geoms cannot leave (half the bounding box's
    diagonal each way and the margin). The rollout sums them (:func:`touch_sensor_adrs`)."""
    lo, hi = part_bounds(scene)
    site = part.add_site(name="part_volume", type=mujoco.mjtGeom.mjGEOM_BOX)
    site.pos = ((lo + hi) / 2).tolist()
    site.size = ((hi - lo) / 2 + TOUCH_MARGIN_M).tolist()
    site.rgba = [0, 0, 0, 0]
    sites = [(TOUCH_SENSOR, "part_volume")]
    reach_m = float(np.linalg.norm(hi - lo)) + TOUCH_MARGIN_M
    for k, child in enumerate(part.find_all(mujoco.mjtObj.mjOBJ_BODY)):
        if child.name == part.name:
            continue
        site = child.add_site(name=f"part_volume_{k}", type=mujoco.mjtGeom.mjGEOM_BOX)
        site.size = [reach_m] * 3
        site.rgba = [0, 0, 0, 0]
        sites.append((f"{TOUCH_SENSOR}_{k}", f"part_volume_{k}"))
    return sites


def touch_sensor_adrs(m: mujoco.MjModel) -> list[int]:
    """The sensordata addresses of the part's touch sensors (one per body of the part): their sum is the contact
    normal force on the part [N]."""
    return [
        int(m.sensor_adr[i])
        for i in range(m.nsensor)
        if m.sensor_type[i] == mujoco.mjtSensor.mjSENS_TOUCH and m.sensor(i).name.startswith(TOUCH_SENSOR)
    ]


def part_bounds(scene: SceneDescription) -> tuple[np.ndarray, np.ndarray]:
    """(3,), (3,) the corners of the part's geoms' bounding box in the part frame [m]."""
    spec = mujoco.MjSpec()
    add_part(spec, scene, PART)
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    corners = []
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
    for g in range(m.ngeom):
        centre, half = m.geom_aabb[g, :3], m.geom_aabb[g, 3:]
        local = centre[None] + signs * half[None]
        R = d.geom_xmat[g].reshape(3, 3)
        corners.append(local @ R.T + d.geom_xpos[g][None])
    pts = np.vstack(corners)
    return pts.min(axis=0), pts.max(axis=0)


def compile_scene(config: SceneConfig | None = None) -> mujoco.MjModel:
    return scene_spec(config or SceneConfig()).compile()
