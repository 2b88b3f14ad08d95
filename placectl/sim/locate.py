"""Touch-offs: find where the fixture really stands before the placement, and shift the program by it.

An open-loop program places only while the fixture stands within its play of where the job says
(docs/experiments.md: the cover's side rails catch a part within about +-1.2 mm in x). Integrators find
the fixture first: the robot moves the held part slowly against a datum face of the fixture until it feels
contact (UR: a guarded move in force mode), reads where it stopped, and shifts the rest of the program by
the difference to where it stops in the nominal cell. A scene file declares its probes (``locate``:
schemas/scene_file.py Probe, one per axis of the fixture frame F, x and/or y).

Simulated as its own execution from rest before the program (one probe after the other, each from
``lift_m`` above its start: down in 0.5 s or at 20 mm/s, a 0.2 s hold, then along the axis at the probe's
speed for its whole travel): the reading is tool0's position along the axis, in F, at the first physics step
whose contact force on the part reaches the probe's force. The transfer moves between the probes and the
program's start are free-space moves and not simulated. The nominal cell's reading is the calibration; in
the nominal world every offset is 0 exactly, so a located program runs there bit for bit as unlocated.
A probe that meets nothing within its travel measures nothing (None): the program is not shifted along it.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

from placectl.scenes.description import LocateProbe
from placectl.sim.ik_types import Q_SEED_RAD
from placectl.sim.robot_model import TOOL_POS_SENSOR
from placectl.sim.scene import touch_sensor_adrs
from placectl.sim.tracking import servo_controls

PLAN_DT_S = 0.008  # the probe's waypoints, at the UR controller's 125 Hz
DOWN_SPEED_M_S = 0.02
MIN_DOWN_S = 0.5
HOLD_S = 0.2
CACHE_WORLDS = 256


def probe_part_poses(probe: LocateProbe, dt_s: float = PLAN_DT_S) -> np.ndarray:
    """(N, 4, 4) the part's frame in F along one probe: from lift_m above the start down (minimum jerk),
    held, then along the axis at constant speed for the whole travel [m]."""
    down_s = max(MIN_DOWN_S, probe.lift_m / DOWN_SPEED_M_S)
    n_down, n_hold = round(down_s / dt_s), round(HOLD_S / dt_s)
    n_line = max(1, round(probe.travel_m / probe.speed_m_s / dt_s))
    s = np.linspace(0.0, 1.0, n_down + 1)
    jerk = 10 * s**3 - 15 * s**4 + 6 * s**5
    offsets = np.zeros((n_down + 1 + n_hold + n_line, 3))
    offsets[: n_down + 1, 2] = probe.lift_m * (1.0 - jerk)
    step = probe.direction * probe.speed_m_s * dt_s
    offsets[n_down + 1 + n_hold :, probe.axis] = step * np.arange(1, n_line + 1)
    T = np.repeat(np.asarray(probe.T_fixture_start)[None], len(offsets), axis=0)
    T[:, :3, 3] += offsets
    return T


def line_start_index(probe: LocateProbe, dt_s: float = PLAN_DT_S) -> int:
    """Index in :func:`probe_part_poses` of the probe's start (where the line along the axis begins)."""
    return round(max(MIN_DOWN_S, probe.lift_m / DOWN_SPEED_M_S) / dt_s) + round(HOLD_S / dt_s)


def first_reach(force_n: np.ndarray, threshold_n: float) -> int | None:
    """Index of the first sample at or above ``threshold_n`` (None: never)."""
    hits = np.flatnonzero(np.asarray(force_n) >= threshold_n)
    return int(hits[0]) if hits.size else None


class Locator:
    """The probes of one simulator's scene: ``offsets_m(model)`` reads them in the model as it is now (a world
    applied or not); cached per world. ``simulator``: a placectl.sim.rollout.Simulator (its model, IK, and
    its ``controls`` and ``play``, the physics the program runs in)."""

    def __init__(self, simulator) -> None:
        self.sim = simulator
        self.probes = simulator.config.scene.locate
        self._cache: OrderedDict[bytes, tuple[float | None, ...]] = OrderedDict()
        self._paths = [self._joint_path(p) for p in self.probes]
        self.nominal = tuple(self._read(i) for i in range(len(self.probes)))
        for probe, reading in zip(self.probes, self.nominal):
            if reading is None:
                axis = "xy"[probe.axis]
                raise ValueError(f"locate: the {axis} probe meets nothing within its travel in the nominal cell")

    def tool0_path(self, probe: LocateProbe) -> np.ndarray:
        """(N, 4, 4) T_base_tool0 along the probe (the job's jig pose, nominal)."""
        config = self.sim.config
        T_part_tool0 = np.linalg.inv(config.T_tool0_part())
        return config.jig_pose.T_base_jig()[None] @ probe_part_poses(probe) @ T_part_tool0[None]

    def nominal_travel_m(self, index: int) -> float:
        """How far the probe goes from its start to the contact in the nominal cell [m] (a robot program
        compares its own travel with this)."""
        probe = self.probes[index]
        T_start = self.tool0_path(probe)[line_start_index(probe)]
        return probe.direction * (self.nominal[index] - float(self._in_fixture(T_start[:3, 3])[probe.axis]))

    def _joint_path(self, probe: LocateProbe) -> np.ndarray:
        sim = self.sim
        T_base_tool0 = self.tool0_path(probe)
        ik = sim.kinematics.solve_trajectory(T_base_tool0, Q_SEED_RAD, PLAN_DT_S, sim.options.ik)
        if ik.first_failure is not None:
            raise ValueError(f"locate: the {'xy'[probe.axis]} probe is out of the UR5's reach ({ik.reason})")
        return np.asarray(ik.q_rad)

    def _read(self, index: int) -> float | None:
        """One probe in the model as it is: tool0's coordinate along the axis in F [m] at first contact."""
        probe, sim = self.probes[index], self.sim
        q_cmd, dq_cmd, _ = servo_controls(self._paths[index], PLAN_DT_S, sim.model.opt.timestep)
        n = q_cmd.shape[0]  # held all along; a compliant tool stays locked: the probe is position-controlled
        _, sensordata = sim.play(sim.controls(q_cmd, dq_cmd, n, held_steps=n, locked_steps=n), q_cmd[0], dq_cmd[0])
        at = first_reach(sensordata[:, touch_sensor_adrs(sim.model)].sum(axis=1), probe.force_n)
        if at is None:
            return None
        adr = sim.model.sensor(TOOL_POS_SENSOR).adr[0]
        return float(self._in_fixture(sensordata[at, adr : adr + 3])[probe.axis])

    def _in_fixture(self, p_base_m: np.ndarray) -> np.ndarray:
        """(3,) a point given in the base frame, in the fixture frame F (the job's jig pose) [m]."""
        T_base_F = self.sim.config.jig_pose.T_base_jig()
        return T_base_F[:3, :3].T @ (np.asarray(p_base_m) - T_base_F[:3, 3])

    def offsets_m(self, world: np.ndarray | None) -> tuple[float | None, ...]:
        """How far the fixture stands off along each probe's axis [m] in the model as it is now (``world``
        only names the cache entry: the caller applied it); None for a probe that met nothing."""
        if world is None:
            return tuple(0.0 for _ in self.probes)
        key = np.asarray(world, dtype=np.float64).tobytes()
        if key in self._cache:
            self._cache.move_to_end(key)
            return self._cache[key]
        readings = [self._read(i) for i in range(len(self.probes))]
        got = tuple(None if r is None else r - n for r, n in zip(readings, self.nominal))
        self._cache[key] = got
        if len(self._cache) > CACHE_WORLDS:
            self._cache.popitem(last=False)
        return got

    def shift_base_m(self, offsets: tuple[float | None, ...]) -> np.ndarray:
        """(3,) the base-frame shift of the program for these offsets along F's axes."""
        shift_F = np.zeros(3)
        for probe, offset in zip(self.probes, offsets):
            if offset is not None:
                shift_F[probe.axis] = offset
        return self.sim.config.jig_pose.T_base_jig()[:3, :3] @ shift_F
