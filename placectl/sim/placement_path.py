"""The placement movement an operator makes, as keyframes of the part in the fixture frame (the scene file's
``operator``).

A keyframe is the part's pivot (a point of the part, for the cover its hinge: the rounded front edge) at a
position in the fixture frame F, and the part's roll, pitch, yaw in F (R = Rz(yaw) Ry(pitch) Rx(roll)): roll
and pitch turn the part about the pivot, yaw about the vertical through the part frame's origin. Between
keyframes each of the six values follows a minimum-jerk profile. The cover's movement, as the thesis's operator
did it (8.2.1, Fig. 8-7: a yaw change, a roll change, then the turning click):

1. approach with the part tilted and turned: the yaw change;
2. bring the hinge down behind the lip, still tilted: the first roll change;
3. slide the hinge forward under the lip (the hook);
4. turn the part down about the hinge until the back clicks under the latch: the big roll change.

``straight_keyframes`` goes from the same start directly to the last keyframe in one move; the tests use it to
show that the placement depends on the movement. Poses of tool0 in UR's base frame follow from
T_base_tool0 = T_base_jig T_jig_part T_part_tool0 (scene.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from placectl.dmp.rotations import matrix_to_rpy
from placectl.scenes.description import Keyframe, Operator, SceneDescription, default_scene
from placectl.sim.scene import JigPose, T_tool0_part
from placectl.ur5.tcp import T_tool0_tcp, Tcp

__all__ = ["Keyframe", "Timing", "operator_keyframes", "straight_keyframes", "sample_keyframes"]


@dataclass(frozen=True)
class Timing:
    """Durations [s] of the operator's moves and the pauses after them (one per move)."""

    durations_s: tuple[float, ...]
    pauses_s: tuple[float, ...]


def operator_of(scene: SceneDescription) -> Operator:
    from placectl.errors import SceneError

    if scene.operator is None:
        raise SceneError(
            [f"{scene.bundle.source}: field operator: missing; demo generation needs the operator's keyframes"]
        )
    return scene.operator


def nominal_timing(operator: Operator) -> Timing:
    return Timing(tuple(m[0] for m in operator.moves), tuple(m[1] for m in operator.moves))


def operator_keyframes(
    scene: SceneDescription, timing: Timing | None = None, *, start_s: float = 0.0
) -> list[Keyframe]:
    """Keyframes of the scene's operator movement, starting at start_s: the start, then each move's end and, after
    a pause, the same pose again."""
    op = operator_of(scene)
    timing = timing or nominal_timing(op)
    t = start_s
    keys = [Keyframe(t, op.start)]
    for (_, _, values), duration, pause in zip(op.moves, timing.durations_s, timing.pauses_s):
        t += duration
        keys.append(Keyframe(t, values))
        if pause > 0:
            t += pause
            keys.append(Keyframe(t, values))
    return keys


def straight_keyframes(scene: SceneDescription, duration_s: float = 6.0) -> list[Keyframe]:
    """From the operator's start straight to the last keyframe, in one minimum-jerk move."""
    op = operator_of(scene)
    return [Keyframe(0.0, op.start), Keyframe(duration_s, op.moves[-1][2])]


def min_jerk(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10.0 - 15.0 * u + 6.0 * u**2)


def sample_keyframes(keys: list[Keyframe], t_s: np.ndarray) -> np.ndarray:
    """(T,) times -> (T, 6) pivot x, y, z [m], roll, pitch, yaw [rad]; minimum-jerk between keyframes, held outside."""
    first = np.asarray(keys[0].values, dtype=float)
    out = np.repeat(first[None], t_s.size, axis=0)
    for a, b in zip(keys, keys[1:]):
        u = min_jerk((t_s - a.t_s) / max(b.t_s - a.t_s, 1e-9))
        out += u[:, None] * (np.asarray(b.values) - np.asarray(a.values))[None]
    return out


def part_poses_in_jig(scene: SceneDescription, values: np.ndarray) -> np.ndarray:
    """(T, 6) keyframe values -> (T, 4, 4) T_jig_part: R = Rz(yaw) Ry(pitch) Rx(roll), the part's origin at
    pivot - Ry Rx p_pivot (roll and pitch about the pivot, yaw about the origin's vertical)."""
    p = np.asarray(operator_of(scene).pivot_m, dtype=float)
    T = np.zeros((values.shape[0], 4, 4))
    for i, (x, y, z, roll, pitch, yaw) in enumerate(values):
        cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
        cw, sw = math.cos(yaw), math.sin(yaw)
        Rz = np.array([[cw, -sw, 0.0], [sw, cw, 0.0], [0.0, 0.0, 1.0]])
        Ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
        Rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
        tilt = Ry @ Rx
        T[i, :3, :3] = Rz @ tilt
        T[i, :3, 3] = np.array([x, y, z]) - tilt @ p
        T[i, 3, 3] = 1.0
    return T


def tool_poses(
    jig: JigPose, T_jig_part: np.ndarray, tcp: Tcp | None = None, scene: SceneDescription | None = None
) -> np.ndarray:
    """(T, 4, 4) part poses in J -> (T, 6) tool0 x, y, z [m], roll, pitch, yaw [rad] in UR's base frame,
    angles unwrapped along the trajectory; with a TCP (scene.py), the TCP's poses instead."""
    T_part_tool = np.linalg.inv(T_tool0_part(scene, tcp))
    if tcp is not None:
        T_part_tool = T_part_tool @ T_tool0_tcp(tcp)
    T_base_tool = jig.T_base_jig()[None] @ T_jig_part @ T_part_tool[None]
    rpy = np.unwrap(matrix_to_rpy(T_base_tool[:, :3, :3]), axis=0)
    return np.column_stack([T_base_tool[:, :3, 3], rpy])


def placed_tool_pose(scene: SceneDescription | None, jig: JigPose, tcp: Tcp | None = None) -> np.ndarray:
    """(6,) tool0 pose (the TCP's, with one) when the part is at the scene's placed pose: the target of the
    Table 7-1 pre-check."""
    scene = scene or default_scene()
    return tool_poses(jig, np.asarray(scene.T_fixture_placed)[None], tcp, scene)[0]
