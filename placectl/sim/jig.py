"""The part and the jig of the placement: a snap fit that really depends on the movement.

Like the thesis's cover part (6.1, 8.2.1): "first the bottom of the cover has to be placed over the top
of the jig and then a downward turning movement has to be made to 'click' the top of the part into
place". Jig frame J: z up, origin on the jig's top face under the placed part's centre, y along the
part (front, -y: a pocket under a lip; back, +y: a spring latch), x across it.

- Part: a plate L x W x T with a rounded front edge (a capsule along x) that acts as a hinge.
- Pocket: a front wall and, above the part's front edge, a roof (the lip) overhanging the part by
  ``lip_overhang_m`` with ``roof_clearance_m`` of play. Coming straight down, the part's front lands on
  the roof; the front edge has to be brought in low and slid forward under it first.
- Side rails left and right, ``rail_clearance_m`` of play each side.
- Latch: a block on a slide joint along y, pushed towards the part by a preloaded spring (stiffness
  ``latch_stiffness_n_per_m``, preload ``latch_preload_n`` against its rest stop), with a wedge tooth
  whose slope faces up and forwards. The part's back edge, coming down while the part turns about its
  hinge, presses the slope, pushes the latch back and passes under the tooth; the latch snaps back over
  it: the click.

Contact settings from docs/design.md, MuJoCo: constraints are mass-normalised, so a 50 g part needs
solref (2 timesteps, 1) and solimp (0.95, 0.99, 0.001) on both geoms of a contact to penetrate only a
fraction of a millimetre; friction 0.3 on both sides (MuJoCo takes the larger coefficient; mu = 1 made
the snap ramp jam).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

# contype / conaffinity bits: arm and gripper touch the jig only; the part touches jig and floor;
# the floor touches the part only (an infinite plane against every arm mesh costs ~5 us a step).
ARM_BITS = (1, 0)
JIG_BITS = (2, 1 | 4)
PART_BITS = (4, 2 | 8)
FLOOR_BITS = (8, 4)

CONTACT_SOLREF = (0.004, 1.0)  # 2 timesteps of 2 ms, critically damped
CONTACT_SOLIMP = (0.95, 0.99, 0.001, 0.5, 2.0)
FRICTION = (0.3, 0.005, 0.0001)


@dataclass(frozen=True)
class JigGeometry:
    """Sizes [m], masses [kg] and the latch spring of the cover part and its jig."""

    part_length_m: float = 0.080
    part_width_m: float = 0.040
    part_thickness_m: float = 0.006
    part_mass_kg: float = 0.050
    lip_overhang_m: float = 0.004
    roof_clearance_m: float = 0.0008
    front_clearance_m: float = 0.0005
    rail_clearance_m: float = 0.001
    tooth_overhang_m: float = 0.0025
    tooth_height_m: float = 0.004
    latch_clearance_m: float = 0.0005
    latch_travel_m: float = 0.008
    latch_stiffness_n_per_m: float = 1000.0
    latch_preload_n: float = 3.0
    latch_damping_ns_per_m: float = 3.0
    latch_mass_kg: float = 0.025

    @property
    def hinge_radius_m(self) -> float:
        return 0.5 * self.part_thickness_m

    @property
    def tooth_underside_m(self) -> float:
        """Height of the tooth's underside above the jig's top face [m]."""
        return self.part_thickness_m + self.roof_clearance_m


def _geom(body, name: str, gtype, *, bits: tuple[int, int], rgba, **attrs) -> mujoco.MjsGeom:
    g = body.add_geom(name=name, type=gtype, **attrs)
    g.contype, g.conaffinity = bits
    g.solref, g.solimp, g.friction = CONTACT_SOLREF, CONTACT_SOLIMP, FRICTION
    g.condim = 3
    g.rgba = rgba
    return g


def _box(body, name, half, pos, bits, rgba, **attrs):
    return _geom(body, name, mujoco.mjtGeom.mjGEOM_BOX, bits=bits, rgba=rgba, size=list(half), pos=list(pos), **attrs)


def _rod(body, name, gtype, radius_m, end_a_m, end_b_m, bits, rgba, **attrs) -> mujoco.MjsGeom:
    """A capsule or cylinder (``gtype``) of radius ``radius_m`` along end_a_m -> end_b_m (3,) [m], body frame."""
    return _geom(body, name, gtype, bits=bits, rgba=rgba, fromto=[*end_a_m, *end_b_m], size=[radius_m, 0, 0], **attrs)


def add_part(spec: mujoco.MjSpec, geo: JigGeometry, name: str = "part") -> mujoco.MjsBody:
    """The part as a free body (frame at its centre); place it with qpos / the gripper weld."""
    L, W, T, r = geo.part_length_m, geo.part_width_m, geo.part_thickness_m, geo.hinge_radius_m
    body = spec.worldbody.add_body(name=name)
    body.add_freejoint(name=name)
    plate_mass = geo.part_mass_kg * 0.9
    _box(
        body,
        f"{name}_plate",
        (W / 2, (L - r) / 2, T / 2),
        (0, r / 2, 0),
        PART_BITS,
        (0.9, 0.8, 0.2, 1),
        mass=plate_mass,
    )
    hinge_y_m = -L / 2 + r
    _rod(
        body,
        f"{name}_hinge",
        mujoco.mjtGeom.mjGEOM_CAPSULE,
        r,
        (-W / 2, hinge_y_m, 0),
        (W / 2, hinge_y_m, 0),
        PART_BITS,
        (0.9, 0.65, 0.1, 1),
        mass=geo.part_mass_kg - plate_mass,
    )
    return body


def add_jig(spec: mujoco.MjSpec, geo: JigGeometry, pos_m, quat_wxyz, name: str = "jig") -> mujoco.MjsBody:
    """The jig (static) with its spring latch at pose (pos_m, quat_wxyz) in the world (UR base) frame."""
    L, W = geo.part_length_m, geo.part_width_m
    jig = spec.worldbody.add_body(name=name, pos=list(pos_m), quat=list(quat_wxyz))
    grey, blue = (0.55, 0.55, 0.6, 1), (0.35, 0.4, 0.75, 1)
    _box(jig, f"{name}_base", (0.032, 0.07, 0.006), (0, 0, -0.006), JIG_BITS, grey)
    roof_z = geo.tooth_underside_m
    wall_y = -L / 2 - geo.front_clearance_m
    _box(
        jig,
        f"{name}_wall",
        (0.026, 0.002, (roof_z + 0.003) / 2),
        (0, wall_y - 0.002, (roof_z + 0.003) / 2),
        JIG_BITS,
        blue,
    )
    roof_len = geo.lip_overhang_m + geo.front_clearance_m + 0.004
    _box(
        jig,
        f"{name}_roof",
        (0.026, roof_len / 2, 0.0015),
        (0, wall_y - 0.004 + roof_len / 2, roof_z + 0.0015),
        JIG_BITS,
        blue,
    )
    rail_x = W / 2 + geo.rail_clearance_m + 0.002
    for side, sx in (("left", -1.0), ("right", 1.0)):
        _box(jig, f"{name}_rail_{side}", (0.002, 0.028, 0.002), (sx * rail_x, 0.0, 0.002), JIG_BITS, (0.4, 0.6, 0.4, 1))

    latch = jig.add_body(name=f"{name}_latch", pos=[0, L / 2 + geo.latch_clearance_m, 0])
    joint = latch.add_joint(name=f"{name}_latch", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 1, 0])
    joint.range = [0.0, geo.latch_travel_m]
    joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    joint.stiffness = [geo.latch_stiffness_n_per_m, 0.0, 0.0]
    joint.springref = -geo.latch_preload_n / geo.latch_stiffness_n_per_m  # preload against the stop at 0
    joint.damping = [geo.latch_damping_ns_per_m, 0.0, 0.0]
    joint.armature = 0.005
    joint.solref_limit = list(CONTACT_SOLREF)
    red = (0.85, 0.3, 0.3, 1)
    _box(
        latch,
        f"{name}_latch_block",
        (0.008, 0.004, roof_z / 2),
        (0, 0.004, roof_z / 2),
        JIG_BITS,
        red,
        mass=geo.latch_mass_kg * 0.8,
    )
    mesh = spec.add_mesh(name=f"{name}_tooth")
    mesh.uservert = _wedge_vertices(geo)
    _geom(
        latch,
        f"{name}_latch_tooth",
        mujoco.mjtGeom.mjGEOM_MESH,
        bits=JIG_BITS,
        rgba=(0.95, 0.45, 0.45, 1),
        meshname=f"{name}_tooth",
        pos=[0, 0, roof_z],
        mass=geo.latch_mass_kg * 0.2,
    )
    post = spec.worldbody.add_body(name=f"{name}_post", pos=list(pos_m))
    _rod(
        post,
        f"{name}_post",
        mujoco.mjtGeom.mjGEOM_CYLINDER,
        0.015,
        (0, 0, -float(pos_m[2])),
        (0, 0, -0.012),
        JIG_BITS,
        grey,
    )
    return jig


def _wedge_vertices(geo: JigGeometry) -> list[float]:
    """A prism along x; in (y, z) the triangle tip (-overhang, 0), back (clearance, 0), top (clearance, h)."""
    y0, y1, h, hx = -geo.tooth_overhang_m, geo.latch_clearance_m, geo.tooth_height_m, 0.008
    verts = []
    for x in (-hx, hx):
        verts += [x, y0, 0.0, x, y1, 0.0, x, y1, h]
    return verts


def placed_part_pose_in_jig(geo: JigGeometry) -> tuple[np.ndarray, np.ndarray]:
    """Position (3,) [m] and quaternion (w, x, y, z) of the part's centre when placed, in J."""
    return np.array([0.0, 0.0, 0.5 * geo.part_thickness_m]), np.array([1.0, 0.0, 0.0, 0.0])


def hinge_to_part_centre(geo: JigGeometry, hinge_y_m: float, hinge_z_m: float, tilt_rad: float) -> np.ndarray:
    """Part centre (y, z) in J when its hinge axis is at (hinge_y, hinge_z) and it is tilted by
    tilt_rad about x (positive lifts the back). Returns (2,) [m]."""
    d = 0.5 * geo.part_length_m - geo.hinge_radius_m
    return np.array([hinge_y_m + d * math.cos(tilt_rad), hinge_z_m + d * math.sin(tilt_rad)])
