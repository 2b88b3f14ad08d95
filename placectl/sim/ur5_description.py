"""Where the UR5 description lives and the facts both simulators share (no MuJoCo, no Pinocchio).

example-robot-data 6.0.0 ships data only, no Python module (docs/design.md, MuJoCo): the URDF is found
through the distribution's file list, under the cmeel prefix. Its meshes are referenced as
``package://example-robot-data/...``, which resolves against ``cmeel.prefix/share``.

Frames of ``ur5_robot.urdf`` (checked in the file, not assumed):

- ``base_link``: the ROS frame. ``world -> base_link`` is the identity.
- ``base``: child of ``base_link`` through the fixed joint ``base_link-base_fixed_joint`` with
  ``rpy = (0, 0, -3.14159265359)``; the URDF comments it as "ROS base_link to UR 'Base' Coordinates
  transform". This is the frame UR's controller reports TCP poses in (RTDE ``actual_TCP_pose``).
- ``tool0``: child of ``wrist_3_link`` (fixed joint, ``xyz = (0, 0.0823, 0)``, ``rpy = (-pi/2, 0,
  0)``); the URDF comments it as "Frame coincident with all-zeros TCP on UR controller": the flange.

So tool poses in this package are ``T_base_tool0``: tool0 in UR's ``base`` frame. Cross-check (a test):
``T_base_tool0(q)`` equals the forward kinematics of UR's published UR5 DH parameters for every q
(to 1e-11, the URDF's pi is truncated), which confirms both the frame and the joint zero positions.
"""

from __future__ import annotations

import importlib.metadata
from pathlib import Path

from placectl.errors import NotFoundError

DISTRIBUTION = "example-robot-data"
SHARE_RELPATH = "cmeel.prefix/share"
URDF_RELPATH = "example-robot-data/robots/ur_description/urdf/ur5_robot.urdf"
PACKAGE_URI_PREFIX = "package://"

JOINT_NAMES: tuple[str, ...] = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
N_JOINTS = len(JOINT_NAMES)
BASE_FRAME = "base"  # UR's controller base frame (see module docstring)
ROS_BASE_FRAME = "base_link"
TOOL_FRAME = "tool0"  # UR's all-zeros TCP (the flange)
WRIST_2_INDEX = 4  # q[4] = 0 or pi: wrist_1 and wrist_3 axes parallel (wrist singularity)

# UR5 (CB3) joint speed limit used by the IK's speed check. UR's datasheet gives 180 deg/s for all
# joints; the URDF's <limit velocity> says 3.15 rad/s for the three big joints and 3.2 for the wrists.
# One value for all joints: the smaller, so no joint is allowed more than its URDF limit.
UR5_MAX_JOINT_SPEED_RAD_S = 3.15


def share_dir() -> Path:
    """``.../site-packages/cmeel.prefix/share``: the directory ``package://`` URIs resolve against."""
    try:
        dist = importlib.metadata.distribution(DISTRIBUTION)
    except importlib.metadata.PackageNotFoundError as exc:
        raise NotFoundError(f"{DISTRIBUTION} is not installed: pip install {DISTRIBUTION}==6.0.0") from exc
    return Path(str(dist.locate_file(SHARE_RELPATH)))


def ur5_urdf_path() -> Path:
    """Absolute path of ``ur5_robot.urdf`` in the installed example-robot-data."""
    path = share_dir() / URDF_RELPATH
    if not path.is_file():
        raise NotFoundError(f"UR5 URDF not found at {path} (is {DISTRIBUTION} 6.0.0 installed?)")
    return path


def urdf_text_with_absolute_meshes(urdf_path: Path | None = None) -> str:
    """The URDF's text with every ``package://`` mesh URI rewritten to an absolute path.

    MuJoCo cannot resolve ``package://`` (``MjSpec.from_file`` parses, then compiling fails with
    "Error opening file 'package:/example-robot-data/...'"): the URIs must be absolute.
    """
    path = ur5_urdf_path() if urdf_path is None else Path(urdf_path)
    share = share_dir()
    return path.read_text(encoding="utf-8").replace(PACKAGE_URI_PREFIX, f"{share.as_posix()}/")
