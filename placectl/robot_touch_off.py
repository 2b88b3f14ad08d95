"""The touch-offs of a robot program (placectl/sim/locate.py's probes, as the UR controller runs them): URScript text.

Pure, as robot_program.py (whose number format and pose conversion it uses): for each touch-off ``movel`` to
above its start and down to it, ``zero_ftsensor``, a guarded move (``speedl`` along the fixture's axis 8 ms at a
time until the TCP force reaches the probe's force or it has gone its travel; nothing met: a popup and
``halt``), ``stopl``, the offset (its travel less the nominal cell's), back up; then ``placectl_shift``, the
offsets along the fixture's axes as a base-frame translation, which robot_program.urscript_movel adds to every
waypoint (``pose_add``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from placectl.dmp.rotations import rotvec_equivalent
from placectl.robot_program import STOP_ACCEL_RAD_S2, _vector, num, pose_rotvec


@dataclass(frozen=True, eq=False)
class TouchOff:
    """One touch-off as the robot runs it: ``axis`` the fixture frame's (x or y), ``axis_base`` (3,) that axis
    in the base frame, ``direction`` +-1 along it; T_above, T_start (4, 4) the TCP poses [m] above its start
    and at it; speed_m_s, travel_m, force_n as in the scene; nominal_travel_m from the start to the contact
    in the nominal cell [m]."""

    axis: str
    axis_base: tuple[float, float, float]
    direction: int
    T_above: np.ndarray
    T_start: np.ndarray
    speed_m_s: float
    travel_m: float
    force_n: float
    nominal_travel_m: float


TOUCH_ACCEL_M_S2 = 0.5
TOUCH_MOVE_SPEED_M_S = 0.05


def touch_off_lines(t: TouchOff, rotvec_near: np.ndarray) -> list[str]:
    """The URScript of one touch-off: the offset along its axis ends in ``placectl_off_<axis>`` [m]."""
    above, start = pose_rotvec(np.stack([t.T_above, t.T_start]))
    if np.linalg.norm(rotvec_equivalent(above[None, 3:])[0] - rotvec_near) < np.linalg.norm(above[3:] - rotvec_near):
        above[3:], start[3:] = rotvec_equivalent(above[None, 3:])[0], rotvec_equivalent(start[None, 3:])[0]
    v = np.asarray(t.axis_base) * t.direction * t.speed_m_s
    speed = f"[{_vector(v)}, 0, 0, 0]"
    move = f"a={TOUCH_ACCEL_M_S2:g}, v={TOUCH_MOVE_SPEED_M_S:g}"
    off = f"placectl_off_{t.axis}"
    return [
        f"# touch-off {t.axis}: find where the fixture stands along its {t.axis} (the scene's locate): the part",
        f"# moves at {t.speed_m_s * 1e3:g} mm/s until it feels {t.force_n:g} N, at most {t.travel_m * 1e3:g} mm;"
        f" in the nominal cell it stops after {t.nominal_travel_m * 1e3:.3f} mm",
        f"movel(p[{_vector(above)}], {move})",
        f"movel(p[{_vector(start)}], {move})",
        "sleep(0.2)",
        "zero_ftsensor()",
        "placectl_travel = 0",
        "placectl_force = 0",
        f"while placectl_force < {t.force_n:g} and placectl_travel < {num(t.travel_m)}:",
        f"  speedl({speed}, {TOUCH_ACCEL_M_S2:g}, 0.008)",
        f"  placectl_travel = point_dist(get_actual_tcp_pose(), p[{_vector(start)}])",
        "  placectl_f = get_tcp_force()",
        "  placectl_force = norm([placectl_f[0], placectl_f[1], placectl_f[2]])",
        "end",
        f"stopl({STOP_ACCEL_RAD_S2:.1f})",
        f"if placectl_force < {t.force_n:g}:",
        f'  popup("touch-off {t.axis} met nothing within {t.travel_m * 1e3:g} mm: is the fixture there?", '
        '"placectl", False, True, blocking=True)',
        "  halt",
        "end",
        f"{off} = {t.direction} * (placectl_travel - {num(t.nominal_travel_m)})",
        f"movel(p[{_vector(start)}], {move})",
        f"movel(p[{_vector(above)}], {move})",
    ]


def shift_line(touch_offs: tuple[TouchOff, ...]) -> str:
    """``placectl_shift``: the offsets along the fixture's axes as a base-frame translation."""
    terms = []
    for i in range(3):
        parts = [f"placectl_off_{t.axis} * {num(t.axis_base[i])}" for t in touch_offs]
        terms.append(" + ".join(parts))
    return f"placectl_shift = p[{', '.join(terms)}, 0, 0, 0]"
