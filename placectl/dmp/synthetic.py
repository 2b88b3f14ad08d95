"""Synthetic human-like placement demonstrations and the files users bring, for tests and examples.

``human_like_pose`` draws a placement made of minimum-jerk sub-movements (approach, yaw change, roll
change, a final turning movement) with hesitations between them and a still start and tail, as an
operator produces in freedrive (thesis 7.1.1). The tool points down (roll near pi) and the roll change
crosses pi, so base-frame roll wraps from +pi to -pi as in real recordings (docs/design.md, MuJoCo).
``write_demo`` writes it in the file formats and with the quirks real recordings have (docs/design.md, Users).
Pure numpy; all randomness comes from the ``rng`` passed in.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from placectl.dmp.pose import ANGLE_DOFS, POSE_DOFS, POSITION_DOFS
from placectl.dmp.rotations import (
    quat_hemisphere_continuous,
    quat_to_rotvec,
    rotvec_equivalent,
    rpy_to_quat,
)

FORMATS = ("ur", "rtde", "rpy", "quat")
QUIRKS = frozenset(
    {
        "crlf",
        "bom",
        "no_final_newline",
        "duplicates",
        "jitter",
        "gap",
        "flip",
        "no_header",
        "no_time",
        "mm_deg",
        "rtde_extra_columns",
    }
)
RTDE_CLOCK_OFFSET_S = 4213.128  # RTDE time stamps count from controller start
RTDE_EXTRA_GROUPS = (
    "target_q",
    "actual_q",
    "actual_qd",
    "actual_current",
    "actual_TCP_speed",
    "actual_TCP_force",
)


@dataclass(frozen=True)
class SubMovement:
    """A minimum-jerk change ``delta`` (6,) of x, y, z [m], roll, pitch, yaw [rad].

    It runs over [start_s, start_s + duration_s] [s].
    """

    start_s: float
    duration_s: float
    delta: np.ndarray


@dataclass(frozen=True)
class HumanLikeMotion:
    """A drawn demonstration: start pose (6,) [m, rad] plus sub-movements; evaluate at any times."""

    start_pose: np.ndarray
    moves: tuple[SubMovement, ...]
    duration_s: float

    def pose_at(self, t_s: np.ndarray) -> np.ndarray:
        """(P,) times [s] -> (P, 6) pose x, y, z [m], roll, pitch, yaw [rad] (unwrapped)."""
        t = np.asarray(t_s, dtype=np.float64)
        pose = np.broadcast_to(self.start_pose, (t.shape[0], 6)).copy()
        for move in self.moves:
            pose += min_jerk((t - move.start_s) / move.duration_s)[:, None] * move.delta
        return pose


def min_jerk(tau: np.ndarray) -> np.ndarray:
    """Minimum-jerk profile 10 tau^3 - 15 tau^4 + 6 tau^5 of normalised time, clipped to [0, 1]."""
    s = np.clip(tau, 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s**2)


def human_like_motion(rng: np.random.Generator, duration_s: float = 10.0) -> HumanLikeMotion:
    """Draw a placement-like movement of duration_s [s], ending near x=0.45, y=-0.15, z=0.25 m."""
    still_start, still_tail = (min(1.0, 0.1 * duration_s) * rng.uniform(0.9, 1.1) for _ in range(2))
    move_s = np.array([2.0, 1.2, 1.2, 1.8]) * rng.uniform(0.85, 1.15, 4)
    pause_s = 0.3 * rng.uniform(0.5, 1.5, 3)
    scale = (duration_s - still_start - still_tail) / (move_s.sum() + pause_s.sum())
    move_s, pause_s = move_s * scale, pause_s * scale
    yaw_sign = rng.choice([-1.0, 1.0])
    u = rng.uniform
    deltas = [
        _delta(xyz=(u(0.08, 0.12), u(0.06, 0.10), -u(0.08, 0.12))),  # approach above the jig
        _delta(rpy=(0.0, 0.0, yaw_sign * u(0.25, 0.4))),  # yaw change
        _delta(rpy=(u(0.15, 0.3), 0.0, 0.0)),  # roll change, crossing pi
        _delta(xyz=(u(0.005, 0.01), 0.0, -u(0.01, 0.02)), rpy=(0.0, -u(0.15, 0.25), 0.0)),  # turn in
    ]
    end_xyz = np.array([0.45, -0.15, 0.25]) + rng.uniform(-0.02, 0.02, 3)
    delta_sum = np.sum(deltas, axis=0)
    start_rpy = [np.pi - rng.uniform(0.05, 0.1), rng.uniform(-0.05, 0.05), rng.uniform(-0.5, 0.5)]
    start_pose = np.concatenate([end_xyz - delta_sum[:3], start_rpy])
    moves, t = [], still_start
    for i, (d, delta) in enumerate(zip(move_s, deltas)):
        moves.append(SubMovement(start_s=float(t), duration_s=float(d), delta=delta))
        t += d + (pause_s[i] if i < len(pause_s) else 0.0)
    return HumanLikeMotion(start_pose=start_pose, moves=tuple(moves), duration_s=float(duration_s))


def _delta(xyz: tuple[float, ...] = (0.0,) * 3, rpy: tuple[float, ...] = (0.0,) * 3) -> np.ndarray:
    """(6,) change of x, y, z [m] and roll, pitch, yaw [rad]."""
    return np.array([*xyz, *rpy], dtype=np.float64)


def human_like_pose(
    rng: np.random.Generator, duration_s: float = 10.0, rate_hz: float = 125.0
) -> tuple[np.ndarray, np.ndarray]:
    """(t_s (P,), pose (P, 6)): a drawn placement sampled at rate_hz from 0 to duration_s inclusive.

    pose: x, y, z [m], roll, pitch, yaw [rad] (R = Rz(yaw) Ry(pitch) Rx(roll)), roll unwrapped near pi.
    """
    t_s = np.arange(int(round(duration_s * rate_hz)) + 1) / rate_hz
    return t_s, human_like_motion(rng, duration_s).pose_at(t_s)


def write_demo(
    t_s: np.ndarray,
    pose_rpy: np.ndarray,
    *,
    fmt: str = "ur",
    rng: np.random.Generator | None = None,
    quirks: Iterable[str] = frozenset(),
) -> bytes:
    """Write (P,) times [s] and (P, 6) poses [m, rad] as a demonstration file of format ``fmt``.

    Formats: ur (timestamp,x,y,z,rx,ry,rz with UR rotation vectors |r| <= pi), rtde (ur_rtde style,
    comma-separated; with the quirk rtde_extra_columns UR-recorder style, space-separated among many
    other columns), rpy (timestamp,x,y,z,roll,pitch,yaw), quat (timestamp,x,y,z,qx,qy,qz,qw).
    Quirks: see QUIRKS; randomness of duplicates, jitter, gap and flip comes from ``rng``.
    """
    quirks = frozenset(quirks)
    if fmt not in FORMATS:
        raise ValueError(f"unknown format {fmt!r}; expected one of {', '.join(FORMATS)}")
    if quirks - QUIRKS:
        raise ValueError(f"unknown quirk(s) {sorted(quirks - QUIRKS)}; expected some of {sorted(QUIRKS)}")
    if "rtde_extra_columns" in quirks and fmt != "rtde":
        raise ValueError("the quirk rtde_extra_columns only applies to fmt='rtde'")
    rng = np.random.default_rng(0) if rng is None else rng
    t = np.asarray(t_s, dtype=np.float64)
    pose = np.asarray(pose_rpy, dtype=np.float64)
    if "jitter" in quirks:
        t, pose = _jitter(t, pose, rng)
    if "gap" in quirks:
        t, pose = _gap(t, pose, rng)
    names, orient = _orientation_columns(fmt, pose[:, ANGLE_DOFS], quirks, rng)
    pos = pose[:, POSITION_DOFS] * (1000.0 if "mm_deg" in quirks else 1.0)
    body = np.concatenate([pos, orient], axis=1)
    names = list(POSE_DOFS[POSITION_DOFS]) + names
    if fmt == "rtde":
        names = [f"actual_TCP_pose_{i}" for i in range(6)]
        t = t + RTDE_CLOCK_OFFSET_S
    if "rtde_extra_columns" in quirks:
        names, body = _with_rtde_columns(names, body, rng)
    if "no_time" not in quirks:
        names = ["timestamp"] + names
        body = np.concatenate([t[:, None], body], axis=1)
    if "duplicates" in quirks:
        body = np.repeat(body, np.where(rng.random(body.shape[0]) < 0.03, 2, 1), axis=0)
    delimiter = " " if "rtde_extra_columns" in quirks else ","
    time_first = "no_time" not in quirks
    rows = [_format_row(row, time_first, delimiter) for row in body]
    lines = ([] if "no_header" in quirks else [delimiter.join(names)]) + rows
    newline = "\r\n" if "crlf" in quirks else "\n"
    text = newline.join(lines) + ("" if "no_final_newline" in quirks else newline)
    return ("\ufeff" if "bom" in quirks else "").encode() + text.encode("utf-8")


def _format_row(row: np.ndarray, time_first: bool, delimiter: str) -> str:
    head = [f"{row[0]:.6f}"] if time_first else []
    return delimiter.join(head + [f"{v:.12g}" for v in row[1 if time_first else 0 :]])


def _orientation_columns(
    fmt: str, rpy: np.ndarray, quirks: frozenset[str], rng: np.random.Generator
) -> tuple[list[str], np.ndarray]:
    """(P, 3) unwrapped rpy -> orientation column names and (P, k) values for the format and quirks."""
    deg = 180.0 / np.pi if "mm_deg" in quirks else 1.0
    if fmt == "rpy":
        # "flip" for rpy: angles wrapped to (-pi, pi] as an RPY logger writes them (roll jumps at +-pi).
        values = np.angle(np.exp(1j * rpy)) if "flip" in quirks else rpy
        return list(POSE_DOFS[ANGLE_DOFS]), values * deg
    flipped = _random_runs(rpy.shape[0], rng) if "flip" in quirks else np.zeros(rpy.shape[0], dtype=bool)
    quat, _ = quat_hemisphere_continuous(rpy_to_quat(rpy))
    if fmt == "quat":
        quat = np.where(flipped[:, None], -quat, quat)
        return ["qx", "qy", "qz", "qw"], quat[:, [1, 2, 3, 0]]
    rotvec = quat_to_rotvec(quat)
    rotvec = np.where(flipped[:, None], rotvec_equivalent(rotvec), rotvec)
    return ["rx", "ry", "rz"], rotvec * deg


def _random_runs(n: int, rng: np.random.Generator, n_runs: int = 4, max_len: int = 40) -> np.ndarray:
    """(n,) bool: a few random runs of rows (what a controller flipping near |r| = pi looks like)."""
    mask = np.zeros(n, dtype=bool)
    for _ in range(n_runs):
        start = int(rng.integers(0, max(1, n - 1)))
        mask[start : start + int(rng.integers(1, max_len))] = True
    return mask


def _jitter(t: np.ndarray, pose: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Sample times moved by up to +-30 % of a step (ends kept), pose interpolated to them."""
    dt = float(np.median(np.diff(t)))
    t_new = t + rng.uniform(-0.3, 0.3, t.shape[0]) * dt
    t_new[0], t_new[-1] = t[0], t[-1]
    return t_new, np.stack([np.interp(t_new, t, pose[:, j]) for j in range(6)], axis=1)


def _gap(t: np.ndarray, pose: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Drop about 0.1 s of rows somewhere in the middle 40 % of the recording."""
    n = t.shape[0]
    length = max(2, int(round(0.1 / float(np.median(np.diff(t))))))
    start = int(rng.integers(int(0.3 * n), max(int(0.3 * n) + 1, int(0.7 * n) - length)))
    keep = np.ones(n, dtype=bool)
    keep[start : start + length] = False
    return t[keep], pose[keep]


def _with_rtde_columns(names: list[str], body: np.ndarray, rng: np.random.Generator) -> tuple[list[str], np.ndarray]:
    """Surround the pose columns with other RTDE outputs (joint values, speeds, forces, modes)."""
    n = body.shape[0]
    extra_names = [f"{g}_{i}" for g in RTDE_EXTRA_GROUPS for i in range(6)]
    extra = rng.normal(0.0, 0.5, (n, len(extra_names)))
    half = len(RTDE_EXTRA_GROUPS) // 2 * 6
    modes = np.tile([7.0, 1.0], (n, 1))  # robot_mode RUNNING, safety_mode NORMAL
    all_names = extra_names[:half] + names + extra_names[half:] + ["robot_mode", "safety_mode"]
    return all_names, np.concatenate([extra[:, :half], body, extra[:, half:], modes], axis=1)
