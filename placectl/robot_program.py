"""Robot programs from a joint trajectory: URScript (servoj stream or movel), joints CSV, JSON.

Pure functions returning text (numpy and the project's pure rotation module; no I/O). The same
trajectory gives byte-identical text: numbers are printed with a fixed number of decimals (joints and
poses ``DECIMALS``, times ``TIME_DECIMALS``) and nothing depends on the date or the machine.

Frames and units: joints [rad] in the URDF's order (the UR controller's joint angles: kinematics.py
checks the URDF against UR's DH parameters); poses are the TCP's the demonstration was recorded with
(``traj.tcp``; without one tool0, the flange, UR's all-zeros TCP) in UR's base frame, as
``p[x, y, z, rx, ry, rz]``: metres and a rotation vector [rad]; times [s].

URScript (what the controller accepts, laid out as UR's own exported scripts): ``def placectl_<job>():``,
an indented body, ``end``, and a call of the function on the last line. The body:

1. header comments (job, seed, best cost, placed, sampling, frames, units, largest joint speed);
2. the approach: ``movej`` to the first waypoint's joints at ``APPROACH_SPEED_RAD_S`` (0.25 rad/s, about
   14 deg/s) and ``APPROACH_ACCEL_RAD_S2`` (0.5 rad/s^2), from wherever the arm is;
3. ``servoj`` (default): one ``servoj(q, t=0.008, lookahead_time, gain)`` per 8 ms sample, then the last
   waypoint held for ``HOLD_S`` (the lookahead and a margin, so the arm arrives) and ``stopj``;
   ``movel``: ``set_tcp`` of that TCP (``p[0, 0, 0, 0, 0, 0]`` for the flange), then ``movel`` through
   waypoints kept every ``MOVEL_SPACING_M`` of travel or ``MOVEL_SPACING_RAD`` of rotation, with blend
   radii never larger than half the shorter neighbouring segment nor ``MOVEL_BLEND_MAX_M`` (0 at the first
   and the last), each move's speed the trajectory's mean tool speed over it within
   [``MOVEL_SPEED_MIN_M_S``, ``MOVEL_SPEED_MAX_M_S``]. movel follows the path only approximately (blends
   cut corners by up to the radius, the controller times the moves): the servoj stream is the replay of
   what the simulator executed;
4. a comment where the part is to be released (the simulation let go at the end and held still 0.6 s).

A program whose scene finds its fixture first (touch-offs, placectl/sim/locate.py) is exported with movel
only (servoj replays fixed joints, which the controller cannot shift): before the approach, for each
touch-off, ``movel`` to above its start and down to it, ``zero_ftsensor``, a guarded move (``speedl`` along
the probe's axis, 8 ms at a time, until the TCP force reaches the probe's force or it has gone its travel;
nothing met: a popup and ``halt``), ``stopl``, the offset (its travel less the nominal cell's), back up;
then every waypoint ``pose_add``-ed by the offsets along the fixture's axes in the base frame.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from placectl.dmp.rotations import matrix_to_rpy, quat_to_rotvec, rotvec_equivalent, rpy_to_quat

if TYPE_CHECKING:
    from placectl.robot_touch_off import TouchOff

DECIMALS = 8  # joints [rad], positions [m], rotation vectors [rad]
TIME_DECIMALS = 6  # [s]
RADIUS_DECIMALS = 6  # movel blend radii [m], rounded down so that the printed radius keeps the law
APPROACH_SPEED_RAD_S = 0.25
APPROACH_ACCEL_RAD_S2 = 0.5
SERVOJ_LOOKAHEAD_S = 0.1  # UR's default; 0.03-0.2 s
SERVOJ_GAIN = 300  # UR's default; 100-2000
HOLD_S = 0.2
STOP_ACCEL_RAD_S2 = 2.0
MOVEL_SPACING_M = 0.005
MOVEL_SPACING_RAD = 0.05
MOVEL_BLEND_MAX_M = 0.001
MOVEL_ACCEL_M_S2 = 0.5
MOVEL_SPEED_MIN_M_S = 0.005
MOVEL_SPEED_MAX_M_S = 0.25
SETTLE_S = 0.6  # the simulation's hold after the release (rollout.SimOptions.settle_s)
JSON_FORMAT = "placectl-joint-trajectory"
JSON_VERSION = 1


@dataclass(frozen=True)
class ProgramInfo:
    """What the header says about the job: its id, seed, best cost and whether it placed (None: unknown);
    and, for a job learned with a compliant final approach, how long it lasts (the servoj stream turns
    force mode on that long before its end)."""

    job_id: str
    seed: int | None = None
    best_cost: float | None = None
    placed: bool | None = None
    compliant_s: float | None = None  # the compliant final approach's duration [s] (sim/compliance.py); None: rigid
    touch_offs: tuple[TouchOff, ...] = ()  # the scene's touch-offs (robot_touch_off.py), in the program's TCP frame


def num(x: float, decimals: int = DECIMALS) -> str:
    """Fixed-point text of x, never '-0.000'."""
    text = f"{float(x):.{decimals}f}"
    return text[1:] if text.startswith("-") and not text.strip("-0.") else text


def pose_rotvec(T_base_tcp: np.ndarray) -> np.ndarray:
    """(T, 4, 4) poses -> (T, 6) x, y, z [m], rx, ry, rz [rad]: UR's pose with a rotation vector.

    The first row's rotation vector is the short one (|r| <= pi); each later row takes whichever of its
    two forms (r, or -r (2 pi - |r|) / |r|, the same rotation) is nearer the previous row's, so that a
    tool pointing down does not flip between rx = pi and -pi from one waypoint to the next."""
    T = np.asarray(T_base_tcp, dtype=float)
    r = quat_to_rotvec(rpy_to_quat(matrix_to_rpy(T[:, :3, :3])))
    other = rotvec_equivalent(r)
    for i in range(1, r.shape[0]):
        if np.linalg.norm(other[i] - r[i - 1]) < np.linalg.norm(r[i] - r[i - 1]):
            r[i] = other[i]
    return np.concatenate([T[:, :3, 3], r], axis=1)


def function_name(job_id: str) -> str:
    """``placectl_<job id>`` with every character URScript does not allow in a name as ``_``."""
    return "placectl_" + (re.sub(r"[^A-Za-z0-9_]", "_", job_id) or "job")


def _tcp_words(tcp) -> str:
    """What the poses are of: tool0 (None), or the TCP p[x, y, z [m], rx, ry, rz [rad]] in tool0's frame."""
    return "tool0 (the flange, all-zeros TCP)" if tcp is None else f"the TCP p[{_vector(tcp)}] (in the flange's frame)"


def _yes_no(value: bool | None) -> str:
    return "unknown" if value is None else ("yes" if value else "no")


def _vector(values, decimals: int = DECIMALS) -> str:
    return ", ".join(num(v, decimals) for v in values)


def _header(traj, info: ProgramInfo, motion: str) -> list[str]:
    names = ", ".join(traj.joint_names)
    cost = "unknown" if info.best_cost is None else f"{info.best_cost:.6g}"
    seed = "unknown" if info.seed is None else str(info.seed)
    fastest = int(np.argmax(traj.max_speed_rad_s / traj.speed_limit_rad_s))
    return [
        f"# placectl export of job {info.job_id}: seed {seed}, best cost {cost},"
        f" placed in simulation {_yes_no(info.placed)}",
        f"# motion: {motion}; {traj.n_samples} samples every {traj.dt_s:g} s ({traj.duration_s:.3f} s, "
        f"time scale {traj.time_scale:g} of the plan sampled every {traj.plan_dt_s:g} s)",
        "# units: joints rad, positions m, rotations as UR rotation vectors rad, times s",
        f"# frames: UR base frame; poses are {_tcp_words(traj.tcp)}; joints {names}",
        f"# fastest joint: {traj.joint_names[fastest]} at {traj.max_speed_rad_s[fastest]:.3f} rad/s "
        f"(limit {traj.speed_limit_rad_s[fastest]:.3f} rad/s); IK residual at most {traj.ik_pos_error_m:.1e} m",
        "# safety: run it first at reduced speed, clear of people; the approach "
        + ("movel" if info.touch_offs else "movej")
        + " starts wherever the arm is",
    ]


def _approach(traj) -> list[str]:
    return [
        f"# approach: joint move to the first waypoint at {APPROACH_SPEED_RAD_S:g} rad/s,"
        f" {APPROACH_ACCEL_RAD_S2:g} rad/s^2",
        f"movej([{_vector(traj.q_rad[0])}], a={APPROACH_ACCEL_RAD_S2:g}, v={APPROACH_SPEED_RAD_S:g})",
    ]


def _release() -> list[str]:
    return [
        f"# the simulation released the part here and held still {SETTLE_S:g} s: put your gripper's release here",
        f"sleep({SETTLE_S:g})",
    ]


FORCE_MODE_LIMITS = (0.1, 0.1, 0.01, 0.17, 0.17, 0.17)  # x, y: speed [m/s]; z [m], rx ry rz [rad]: deviation


def _force_mode_on(compliant_s: float) -> list[str]:
    limits = ", ".join(f"{v:g}" for v in FORCE_MODE_LIMITS)
    return [
        f"# compliant final approach ({compliant_s:g} s, as simulated): tool x and y give way (zero target",
        "# force), z and the rotations follow the program; limits: x, y speed m/s, the rest deviation m, rad.",
        "# Tune the limits and the damping (force_mode_set_damping) on your cell before running at speed.",
        "zero_ftsensor()",
        f"force_mode(tool_pose(), [1, 1, 0, 0, 0, 0], [0.0, 0.0, 0.0, 0.0, 0.0, 0.0], 2, [{limits}])",
    ]


def _program(name: str, body: list[str]) -> str:
    lines = [f"def {name}():", *("  " + line if line else "" for line in body), "end", f"{name}()"]
    return "\n".join(lines) + "\n"


def urscript_servoj(
    traj, info: ProgramInfo, *, lookahead_time_s: float = SERVOJ_LOOKAHEAD_S, gain: int = SERVOJ_GAIN
) -> str:
    """The trajectory as a URScript servoj stream at 1 / traj.dt_s (see the module docstring)."""
    refuse_fixed_joints(info, "a servoj stream")
    servo = f"t={traj.dt_s:g}, lookahead_time={lookahead_time_s:g}, gain={gain:g}"
    hold = int(np.ceil(HOLD_S / traj.dt_s - 1e-9))
    body = _header(traj, info, f"servoj stream, lookahead_time {lookahead_time_s:g} s, gain {gain:g}") + [""]
    body += _approach(traj) + ["", f"# replay: one servoj per {traj.dt_s * 1e3:g} ms sample"]
    stream = [f"servoj([{_vector(q)}], {servo})" for q in traj.q_rad]
    if info.compliant_s is not None:
        start = max(0, traj.n_samples - int(round(info.compliant_s * traj.time_scale / traj.dt_s)))
        stream[start:start] = _force_mode_on(info.compliant_s)
    body += stream
    body += [
        "",
        f"# hold the last waypoint {hold * traj.dt_s:g} s so the arm arrives (it lags by up to the lookahead time)",
        f"placectl_q_end = [{_vector(traj.q_rad[-1])}]",
        "placectl_i = 0",
        f"while placectl_i < {hold}:",
        f"  servoj(placectl_q_end, {servo})",
        "  placectl_i = placectl_i + 1",
        "end",
        f"stopj({STOP_ACCEL_RAD_S2:.1f})",
        *_release(),
        *(["end_force_mode()"] if info.compliant_s is not None else []),
    ]
    return _program(function_name(info.job_id), body)


def _angle_between(R_a: np.ndarray, R_b: np.ndarray) -> float:
    c = 0.5 * (np.trace(R_a.T @ R_b) - 1.0)
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


def movel_waypoints(
    T_base_tcp: np.ndarray, spacing_m: float = MOVEL_SPACING_M, spacing_rad: float = MOVEL_SPACING_RAD
) -> np.ndarray:
    """(T, 4, 4) poses -> indices (K,) of the kept waypoints: the first, every one that has moved at least
    spacing_m [m] or turned at least spacing_rad [rad] from the previous kept one, and the last."""
    T = np.asarray(T_base_tcp, dtype=float)
    keep = [0]
    for i in range(1, T.shape[0] - 1):
        last = T[keep[-1]]
        if (
            np.linalg.norm(T[i, :3, 3] - last[:3, 3]) >= spacing_m
            or _angle_between(last[:3, :3], T[i, :3, :3]) >= spacing_rad
        ):
            keep.append(i)
    if T.shape[0] > 1:
        keep.append(T.shape[0] - 1)
    return np.array(keep, dtype=int)


def blend_radii(points_m: np.ndarray, blend_max_m: float = MOVEL_BLEND_MAX_M) -> np.ndarray:
    """(K, 3) waypoints [m] -> (K,) blend radii [m]: min(blend_max_m, half the shorter of the two
    neighbouring segments); 0 at the first and the last waypoint."""
    p = np.asarray(points_m, dtype=float)
    r = np.zeros(p.shape[0])
    if p.shape[0] > 2:
        seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
        r[1:-1] = np.minimum(blend_max_m, 0.5 * np.minimum(seg[:-1], seg[1:]))
    return r


def urscript_movel(
    traj,
    info: ProgramInfo,
    *,
    spacing_m: float = MOVEL_SPACING_M,
    spacing_rad: float = MOVEL_SPACING_RAD,
    blend_max_m: float = MOVEL_BLEND_MAX_M,
) -> str:
    """The trajectory as URScript movel waypoints (see the module docstring)."""
    keep = movel_waypoints(traj.T_base_tcp, spacing_m, spacing_rad)
    pose = np.array([_rounded(row) for row in pose_rotvec(traj.T_base_tcp[keep])])  # as printed: the radii are theirs
    radii = np.floor(blend_radii(pose[:, :3], blend_max_m) * 10**RADIUS_DECIMALS) / 10**RADIUS_DECIMALS  # printed
    motion = (
        f"movel through {len(keep)} waypoints (one every {spacing_m:g} m or {spacing_rad:g} rad), blend radius "
        f"at most {blend_max_m:g} m and half the shorter neighbouring segment, a {MOVEL_ACCEL_M_S2:g} m/s^2"
    )
    if traj.tcp is None:
        tcp, words = "0, 0, 0, 0, 0, 0", "the flange's (tool0): the all-zeros TCP"
    else:
        tcp, words = _vector(traj.tcp), _tcp_words(traj.tcp)
    body = _header(traj, info, motion) + ["", f"# the poses are {words}", f"set_tcp(p[{tcp}])", ""]
    if info.touch_offs:
        from placectl.robot_touch_off import TOUCH_ACCEL_M_S2, TOUCH_MOVE_SPEED_M_S, shift_line, touch_off_lines

        body += [f"# approach: to above the first touch-off at {TOUCH_MOVE_SPEED_M_S:g} m/s (a movel from wherever"]
        body += ["# the arm is: start it above the cell)"]
        for touch in info.touch_offs:
            body += touch_off_lines(touch, pose[0, 3:]) + [""]
        body += [shift_line(info.touch_offs), "# the program, every pose shifted by what the touch-offs measured"]
        first = f"pose_add(p[{_vector(pose[0])}], placectl_shift)"
        body.append(f"movel({first}, a={TOUCH_ACCEL_M_S2:g}, v={TOUCH_MOVE_SPEED_M_S:g})")
    else:
        body += _approach(traj)
    body += ["", "# replay: v is the trajectory's mean tool speed over each move [m/s]"]
    t = traj.t_s[keep]
    for k in range(1, len(keep)):
        dist = float(np.linalg.norm(pose[k, :3] - pose[k - 1, :3]))
        v = min(max(dist / max(float(t[k] - t[k - 1]), 1e-9), MOVEL_SPEED_MIN_M_S), MOVEL_SPEED_MAX_M_S)
        target = f"p[{_vector(pose[k])}]"
        if info.touch_offs:
            target = f"pose_add({target}, placectl_shift)"
        body.append(f"movel({target}, a={MOVEL_ACCEL_M_S2:g}, v={num(v, 4)}, r={num(radii[k], RADIUS_DECIMALS)})")
    body += ["", *_release()]
    return _program(function_name(info.job_id), body)


def refuse_fixed_joints(info: ProgramInfo, what: str) -> None:
    """A program with touch-offs cannot be a fixed joint trajectory (OptionError naming ``what``)."""
    if info.touch_offs:
        from placectl.errors import OptionError

        raise OptionError(
            f"this program finds its fixture first (the scene's touch-offs): {what} replays fixed joints, which the "
            "controller cannot shift; export it with --format urscript --motion movel"
        )


def joints_csv(traj) -> str:
    """``time_s,<joint>_rad,...``, then one row per sample."""
    rows = [",".join(["time_s", *(f"{name}_rad" for name in traj.joint_names)])]
    rows += [f"{num(t, TIME_DECIMALS)},{','.join(num(v) for v in q)}" for t, q in zip(traj.t_s, traj.q_rad)]
    return "\n".join(rows) + "\n"


def _rounded(values, decimals: int = DECIMALS) -> list:
    return [round(float(v), decimals) + 0.0 for v in values]


def trajectory_json(traj, info: ProgramInfo) -> str:
    """The trajectory as a JSON document: metadata, then ``t_s``, ``q_rad`` (T, 6) and ``tcp_pose`` (T, 6),
    one row a line; numbers rounded as in the URScript and the CSV (so the CSV's rows parse to q_rad)."""
    meta = {
        "format": JSON_FORMAT,
        "version": JSON_VERSION,
        "job_id": info.job_id,
        "seed": info.seed,
        "best_cost": info.best_cost,
        "placed": info.placed,
        "dt_s": traj.dt_s,
        "n_samples": traj.n_samples,
        "duration_s": round(traj.duration_s, TIME_DECIMALS),
        "time_scale": traj.time_scale,
        "plan_dt_s": traj.plan_dt_s,
        "frame": "UR base frame",
        "tcp": "tool0 (the flange, UR's all-zeros TCP)" if traj.tcp is None else _tcp_words(traj.tcp),
        "joint_names": list(traj.joint_names),
        "units": {
            "t_s": "s",
            "q_rad": "rad",
            "tcp_pose": ["m", "m", "m", "rad", "rad", "rad"],
            "speed_limit_rad_s": "rad/s",
            "max_speed_rad_s": "rad/s",
        },
        "tcp_pose_fields": ["x", "y", "z", "rx", "ry", "rz"],
        "speed_limit_rad_s": _rounded(traj.speed_limit_rad_s, 6),
        "max_speed_rad_s": _rounded(traj.max_speed_rad_s, 6),
    }
    lines = ["{"] + [f"  {json.dumps(k)}: {json.dumps(v, allow_nan=False)}," for k, v in meta.items()]
    t = _rounded(traj.t_s, TIME_DECIMALS)
    lines.append('  "t_s": [')
    lines += [f"    {json.dumps(t[i : i + 16])[1:-1]}," for i in range(0, len(t), 16)]
    lines[-1] = lines[-1].rstrip(",")
    lines.append("  ],")
    for key, rows in (("q_rad", traj.q_rad), ("tcp_pose", pose_rotvec(traj.T_base_tcp))):
        lines.append(f'  "{key}": [')
        lines += [f"    {json.dumps(_rounded(row))}," for row in rows]
        lines[-1] = lines[-1].rstrip(",")
        lines.append("  ]," if key == "q_rad" else "  ]")
    return "\n".join(lines + ["}"]) + "\n"
