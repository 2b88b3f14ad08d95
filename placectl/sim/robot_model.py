"""MuJoCo model of the UR5 arm from example-robot-data's URDF, expressed in UR's ``base`` frame.

What is built, and why (facts from docs/design.md, MuJoCo, each re-checked with mujoco 4.0.1):

- URDF: located through importlib.metadata (:mod:`.ur5_description`). ``MjSpec.from_file`` on it
  parses but compiling fails on the ``package://`` mesh URIs, so the text is loaded with
  ``MjSpec.from_string`` after rewriting them to absolute paths.
- ``discardvisual``: the visual meshes are ``.dae``, which MuJoCo cannot decode (measured: "no decoder
  found for mesh file '.../visual/base.dae'"); the ``.stl`` collision meshes are kept (the only geoms).
  The URDF parser drops visuals while parsing, so setting ``spec.compiler.discardvisual`` afterwards is
  too late (measured: no effect); it is passed in the URDF's ``<mujoco><compiler .../></mujoco>``
  extension instead (MuJoCo's URDF default is true as well).
- ``fusestatic = false``: otherwise the massless fixed-joint links (``tool0``, ``base``, ``ee_link``)
  are fused into their parents and ``tool0`` disappears (measured; URDF default is true). Applied at
  compile time, set in the extension and on the spec.
- Frame: the URDF's ``base`` link is ``base_link`` rotated by ``rpy = (0, 0, -pi)``. ``base_link`` is
  placed at the inverse of that transform, so the ``base`` body coincides with the world frame: MuJoCo's
  world frame *is* UR's base frame and every world pose of ``tool0`` is a ``T_base_tool0`` as the
  controller reports it (see :mod:`.ur5_description`).
- Tool: body ``tool0`` keeps a site ``tool0`` (for attaching a gripper, ``MjSpec.attach``) and two
  sensors on it, ``tool0_pos`` (framepos) and ``tool0_quat`` (framequat, w x y z), in the world frame.
  Sensors are evaluated in ``mj_forward`` at the start of ``mj_step``: after a step they describe the
  state *before* it (measured: ``sensordata`` row k of ``mujoco.rollout`` is the pose at t_k).
- Wrist inertias: overridden, see ``WRIST_DIAG_INERTIA_KGM2``; the URDF's full inertia has to be cleared
  first (MuJoCo: "fullinertia and diagonal inertia cannot both be specified").
- Joints: URDF limits (``range``) and effort limits are imported by MuJoCo's URDF parser (measured:
  ``<limit effort>`` becomes the joint's ``actuatorfrcrange``, +-150 N m and +-28 N m); the latter
  clamps the *sum* of all actuator forces on the joint. Armature 0.1 kg m^2 on every joint (docs/design.md,
  MuJoCo; as Menagerie's UR5e): the reflected rotor inertia, of the order of a harmonic drive's (rotor about
  1e-5 kg m^2 times a gear ratio of about 100, squared). Measured: removing it changes the tracking
  error little (0.18 -> 0.17 mm) and raises no warning; it is kept for physical plausibility of the
  light wrist (wrist_3 alone is 1.3e-4 kg m^2 about its axis). No passive joint damping: the velocity
  servo damps relative to the desired velocity, and passive damping would drag against the
  feed-forward (the URDF's damping is 0 as well).
- Actuators, per joint: a position servo (``<joint>_position``, gain kp, ctrl = q_des [rad], ctrlrange
  = the joint range) and a velocity servo (``<joint>_velocity``, gain kv, ctrl = dq_des [rad/s]: the
  velocity feed-forward). Together tau = kp (q_des - q) + kv (dq_des - dq). kp 2000/500 N m/rad and
  kv 400/100 N m s/rad (big joints / wrists), as measured in docs/design.md, MuJoCo; each actuator's forcerange is the
  joint's URDF effort limit too. Control vector layout: ``ctrl[0:6]`` positions, ``ctrl[6:12]``
  velocities (use :func:`servo_actuator_ids` once a scene adds actuators).
- Gravity compensation: ``gravcomp = 1`` on the six moving arm bodies with ``actuatorgravcomp`` on the
  joints, so the compensating torque is accounted as actuator torque and counts against the effort
  limits (a real UR's motors produce it). docs/design.md, MuJoCo: without it the tool sagged 7-8 mm; measured here
  13.7 mm on the tests' 3 s motion.
- ``implicitfast`` integrator (the velocity servo's -kv dq is integrated implicitly), timestep 2 ms.

Build the model once per process (``compile_ur5``: 22-25 ms the first time in a process, 3-8 ms after,
meshes being cached) and call ``mj_resetData`` (about 4 us) per rollout.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import mujoco
import numpy as np

from placectl.errors import OptionError
from placectl.sim.ur5_description import (
    BASE_FRAME,
    JOINT_NAMES,
    N_JOINTS,
    ROS_BASE_FRAME,
    TOOL_FRAME,
    urdf_text_with_absolute_meshes,
)

_ROBOT_TAG = re.compile(r"<robot\b[^>]*>")
_MUJOCO_EXTENSION = '<mujoco><compiler discardvisual="true" fusestatic="false"/></mujoco>'
ARM_BODIES: tuple[str, ...] = (
    "shoulder_link",
    "upper_arm_link",
    "forearm_link",
    "wrist_1_link",
    "wrist_2_link",
    "wrist_3_link",
)
POSITION_ACTUATORS: tuple[str, ...] = tuple(f"{j}_position" for j in JOINT_NAMES)
VELOCITY_ACTUATORS: tuple[str, ...] = tuple(f"{j}_velocity" for j in JOINT_NAMES)
TOOL_BODY = TOOL_FRAME
TOOL_SITE = TOOL_FRAME
TOOL_POS_SENSOR = "tool0_pos"
TOOL_QUAT_SENSOR = "tool0_quat"
# UR's usual home: arm up, tool pointing down (tool0 z axis = -z of base).
HOME_Q_RAD: tuple[float, ...] = (0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0)

# The URDF's wrist inertias are those of a solid cylinder of radius 0.6 m instead of 0.06 m (a known
# upstream bug of the old ur_description xacro): wrist_1/2 (1.219 kg) izz = m r^2 / 2 = 0.21942 and
# ixx = m (3 r^2 + h^2) / 12 = 0.11117 with r = 0.6, h = 0.12; wrist_3 (0.1879 kg) izz = 0.033822,
# 0.11-0.22 kg m^2 on a 1.2 kg link (docs/design.md, MuJoCo). With r = 0.06 the same formulas give exactly the values
# MuJoCo Menagerie uses for the UR5e (universal_robots_ur5e/ur5e.xml: 0.0025599, 0.0025599, 0.0021942);
# for wrist_3 Menagerie's UR5e values (9.90863e-05 transverse, 1.32134e-04 axial) are used. Masses and
# centres of mass stay the URDF's (UR5 and UR5e links weigh the same). Order (ixx, iyy, izz) in the
# URDF's link frame, whose z is the cylinder axis for all three, as in the URDF.
WRIST_DIAG_INERTIA_KGM2: dict[str, tuple[float, float, float]] = {
    "wrist_1_link": (0.0025599, 0.0025599, 0.0021942),
    "wrist_2_link": (0.0025599, 0.0025599, 0.0021942),
    "wrist_3_link": (9.90863e-05, 9.90863e-05, 1.32134e-04),
}


@dataclass(frozen=True)
class Ur5SimOptions:
    """Simulation settings of the arm. Tuples are per joint, in ``JOINT_NAMES`` order."""

    timestep_s: float = 0.002
    kp_nm_per_rad: tuple[float, ...] = (2000.0, 2000.0, 2000.0, 500.0, 500.0, 500.0)
    kv_nms_per_rad: tuple[float, ...] = (400.0, 400.0, 400.0, 100.0, 100.0, 100.0)
    armature_kgm2: float = 0.1
    joint_damping_nms_per_rad: float = 0.0
    gravity_compensation: bool = True

    def __post_init__(self) -> None:
        if not 0.0 < self.timestep_s <= 0.01:
            raise OptionError(f"timestep_s must be in (0, 0.01] s, got {self.timestep_s}")
        for name in ("kp_nm_per_rad", "kv_nms_per_rad"):
            gains = getattr(self, name)
            if len(gains) != N_JOINTS or min(gains) < 0.0:
                raise OptionError(f"{name} must be {N_JOINTS} non-negative gains, got {gains}")
        if self.armature_kgm2 < 0.0 or self.joint_damping_nms_per_rad < 0.0:
            raise OptionError("armature_kgm2 and joint_damping_nms_per_rad must be >= 0")


def ur5_spec(options: Ur5SimOptions | None = None) -> mujoco.MjSpec:
    """An editable ``MjSpec`` of the arm (world = UR base frame); a scene attaches gripper, part, jig."""
    opts = Ur5SimOptions() if options is None else options
    urdf = urdf_text_with_absolute_meshes()
    urdf = _ROBOT_TAG.sub(lambda tag: tag.group(0) + _MUJOCO_EXTENSION, urdf, count=1)
    spec = mujoco.MjSpec.from_string(urdf)
    spec.modelname = "ur5"
    spec.compiler.discardvisual = True
    spec.compiler.fusestatic = False
    spec.option.timestep = opts.timestep_s
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST

    _place_base_frame_at_world(spec)
    for name, diag in WRIST_DIAG_INERTIA_KGM2.items():
        body = spec.body(name)
        body.fullinertia = [np.nan, 0.0, 0.0, 0.0, 0.0, 0.0]  # clear the imported full inertia
        body.inertia = diag
    for name in ARM_BODIES:
        spec.body(name).gravcomp = 1.0 if opts.gravity_compensation else 0.0

    joints = [spec.joint(name) for name in JOINT_NAMES]
    for joint in joints:
        joint.armature = opts.armature_kgm2
        joint.damping = [opts.joint_damping_nms_per_rad, 0.0, 0.0]  # mujoco >= 3.7: 3-vector
        joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
        joint.actgravcomp = True
    for joint, kp in zip(joints, opts.kp_nm_per_rad, strict=True):
        act = _joint_actuator(spec, f"{joint.name}_position", joint)
        act.set_to_position(kp=kp)
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = joint.range
    for joint, kv in zip(joints, opts.kv_nms_per_rad, strict=True):
        _joint_actuator(spec, f"{joint.name}_velocity", joint).set_to_velocity(kv=kv)

    site = spec.body(TOOL_BODY).add_site()
    site.name = TOOL_SITE
    for sensor_type, name in (
        (mujoco.mjtSensor.mjSENS_FRAMEPOS, TOOL_POS_SENSOR),
        (mujoco.mjtSensor.mjSENS_FRAMEQUAT, TOOL_QUAT_SENSOR),
    ):
        sensor = spec.add_sensor()
        sensor.name = name
        sensor.type = sensor_type
        sensor.objtype = mujoco.mjtObj.mjOBJ_SITE
        sensor.objname = TOOL_SITE
    key = spec.add_key()
    key.name = "home"
    key.qpos = list(HOME_Q_RAD)
    key.ctrl = list(HOME_Q_RAD) + [0.0] * N_JOINTS
    return spec


def compile_ur5(options: Ur5SimOptions | None = None) -> mujoco.MjModel:
    """The compiled arm model (see :func:`ur5_spec`)."""
    return ur5_spec(options).compile()


def servo_actuator_ids(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """(6,), (6,) actuator indices of the position and the velocity servos, in joint order."""
    pos = np.array([model.actuator(name).id for name in POSITION_ACTUATORS], dtype=np.intp)
    vel = np.array([model.actuator(name).id for name in VELOCITY_ACTUATORS], dtype=np.intp)
    return pos, vel


def arm_qpos_ids(model: mujoco.MjModel) -> np.ndarray:
    """(6,) indices into ``qpos`` (and, the joints being hinges, ``qvel``) of the arm joints."""
    return np.array([model.joint(name).qposadr[0] for name in JOINT_NAMES], dtype=np.intp)


def _joint_actuator(spec: mujoco.MjSpec, name: str, joint: mujoco.MjsJoint) -> mujoco.MjsActuator:
    act = spec.add_actuator()
    act.name = name
    act.trntype = mujoco.mjtTrn.mjTRN_JOINT
    act.target = joint.name
    act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    act.forcerange = joint.actfrcrange  # the URDF's effort limit, imported by MuJoCo's URDF parser
    return act


def _place_base_frame_at_world(spec: mujoco.MjSpec) -> None:
    """Pose ``base_link`` at the inverse of ``base_link -> base`` so that ``base`` = world."""
    base = spec.body(BASE_FRAME)
    if base.parent.name != ROS_BASE_FRAME:
        raise OptionError(f"URDF layout changed: {BASE_FRAME!r} is not a child of {ROS_BASE_FRAME!r}")
    quat_inv = np.empty(4)
    mujoco.mju_negQuat(quat_inv, np.asarray(base.quat, dtype=np.float64))
    pos_inv = np.empty(3)
    mujoco.mju_rotVecQuat(pos_inv, -np.asarray(base.pos, dtype=np.float64), quat_inv)
    root = spec.body(ROS_BASE_FRAME)
    root.quat = quat_inv
    root.pos = pos_inv
