"""The part and the fixture of a scene description, added to a MuJoCo spec (placectl/scenes/description.py).

An MJCF part or fixture is parsed from its bytes (``MjSpec.from_string`` with the bundle's files as assets: no
path is opened) and its one top-level body attached under a prefix (``part:``, ``fixture:``), then renamed
``part`` and ``jig``; the names a scene file uses (capture joints and geoms) are the MJCF's own, looked up with
:func:`element_name`. A part or fixture made of meshes becomes one body of mesh geoms with the scene's contact
settings; a part's mass is that of its meshes at one uniform density (MuJoCo's inertia of each mesh itself,
``inertia="exact"``: a closed surface), or, with ``inertia`` given, those principal moments about the meshes'
centroid along the part frame's axes (scene_meshes.py measures the volumes).

Every geom of the part and of the fixture gets the collision bits of its role (below); everything else (solref,
solimp, friction, masses, joints, springs) is the MJCF's own. MuJoCo collides a mesh by its convex hull.
"""

from __future__ import annotations

import posixpath

import mujoco

from placectl.errors import SceneError
from placectl.scenes.description import SceneDescription
from placectl.sim.scene_meshes import CONVEX, EXACT, add_mesh_asset, part_solid, quat_wxyz

# contype / conaffinity bits: arm and gripper touch the fixture only; the part touches fixture and floor;
# the floor touches the part only (an infinite plane against every arm mesh costs ~5 us a step).
ARM_BITS = (1, 0)
JIG_BITS = (2, 1 | 4)
PART_BITS = (4, 2 | 8)
FLOOR_BITS = (8, 4)
PART_PREFIX = "part:"
FIXTURE_PREFIX = "fixture:"


def element_name(role_prefix: str, name: str) -> str:
    """The compiled model's name of an MJCF element ``name`` of the part (PART_PREFIX) or fixture."""
    return role_prefix + name


def _assets(desc: SceneDescription, owner: str) -> dict[str, bytes]:
    """The bundle's files as the MJCF at ``owner`` names them (relative to its directory)."""
    base = posixpath.dirname(owner)
    out = {}
    for name, data in desc.bundle.files:
        rel = posixpath.relpath(name, base) if base else name
        out[rel] = data
        out[name] = data
    return out


def _mjcf_body(desc: SceneDescription, file: str, what: str) -> tuple[mujoco.MjSpec, mujoco.MjsBody]:
    """The MJCF's spec (keep it alive while its body is attached) and its one top-level body."""
    text = desc.bundle.file(file).decode("utf-8", errors="replace")
    try:
        child = mujoco.MjSpec.from_string(text, assets=_assets(desc, file))
    except ValueError as err:  # MuJoCo raises ValueError with its parser's message
        raise SceneError([f"{desc.bundle.source}: {what} {file}: MuJoCo cannot parse it ({_one_line(err)})"]) from None
    bodies = [b for b in child.worldbody.bodies]
    if len(bodies) != 1 or child.worldbody.geoms:
        raise SceneError(
            [
                f"{desc.bundle.source}: {what} {file}: expected a worldbody holding exactly one body (and no geoms), "
                f"got {len(bodies)} bodies and {len(child.worldbody.geoms)} geoms"
            ]
        )
    return child, bodies[0]


def _one_line(err: BaseException) -> str:
    return " ".join(str(err).split())


def _mesh_geoms(spec: mujoco.MjSpec, body: mujoco.MjsBody, desc: SceneDescription, meshes, prefix: str, rgba):
    """One mesh geom per piece with the scene's contact settings (a part's meshes: inertia from the mesh itself)."""
    solref, solimp, friction = desc.contact
    inertia = EXACT if prefix == PART_PREFIX else CONVEX
    geoms = []
    for k, m in enumerate(meshes):
        name = f"{prefix}mesh{k}"
        add_mesh_asset(spec, desc, m, name, inertia)
        g = body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name)
        g.pos, g.quat = list(m.pos_m), quat_wxyz(m.rpy_rad)
        g.solref, g.solimp, g.friction, g.condim, g.rgba = list(solref), list(solimp), list(friction), 3, rgba
        geoms.append(g)
    return geoms


def part_density(desc: SceneDescription, volume_m3: float) -> float:
    """[kg/m^3] of a part made of meshes: its own, or its mass over its volume."""
    if desc.part_density_kg_m3 is not None:
        return float(desc.part_density_kg_m3)
    return float(desc.part_mass_kg) / volume_m3


def add_part(spec: mujoco.MjSpec, desc: SceneDescription, name: str) -> mujoco.MjsBody:
    """The part as a free body named ``name`` (its frame = the part frame P); place it by qpos / the weld."""
    if desc.part_mjcf is not None:
        frame = spec.worldbody.add_frame()
        child, top = _mjcf_body(desc, desc.part_mjcf, "part")
        body = frame.attach_body(top, PART_PREFIX, "")
        del child
        body.name = name
        body.pos, body.quat = [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]
    else:
        body = spec.worldbody.add_body(name=name)
        solid = part_solid(desc)
        for g in _mesh_geoms(spec, body, desc, desc.part_meshes, PART_PREFIX, [0.9, 0.8, 0.2, 1]):
            g.density = part_density(desc, solid.volume_m3)  # the mass at uniform density
        if desc.part_inertia is not None:  # principal moments about the centroid, axes along the part frame's
            body.explicitinertial = True
            body.mass = part_density(desc, solid.volume_m3) * solid.volume_m3
            body.ipos, body.iquat = list(solid.centre_m), [1.0, 0.0, 0.0, 0.0]
            body.inertia = list(desc.part_inertia)
    body.add_freejoint(name=name)
    _set_bits(body, PART_BITS)
    return body


def add_fixture(spec: mujoco.MjSpec, desc: SceneDescription, name: str, pos_m, quat_wxyz) -> mujoco.MjsBody:
    """The fixture (static, its children as its MJCF moves them) at (pos_m, quat_wxyz) in the UR5's base frame,
    and its stand: a post from the floor up to ``stand.top`` under the fixture frame."""
    if desc.fixture_mjcf is not None:
        frame = spec.worldbody.add_frame()
        child, top = _mjcf_body(desc, desc.fixture_mjcf, "fixture")
        body = frame.attach_body(top, FIXTURE_PREFIX, "")
        del child
        body.name = name
    else:
        body = spec.worldbody.add_body(name=name)
        _mesh_geoms(spec, body, desc, desc.fixture_meshes, FIXTURE_PREFIX, [0.55, 0.55, 0.6, 1])
    body.pos, body.quat = list(pos_m), list(quat_wxyz)
    _set_bits(body, JIG_BITS)
    if desc.stand is not None:
        radius_m, top_m = desc.stand
        post = spec.worldbody.add_body(name=f"{name}_post", pos=list(pos_m))
        g = post.add_geom(name=f"{name}_post", type=mujoco.mjtGeom.mjGEOM_CYLINDER)
        g.fromto = [0, 0, -float(pos_m[2]), 0, 0, top_m]
        g.size = [radius_m, 0, 0]
        g.contype, g.conaffinity = JIG_BITS
        solref, solimp, friction = desc.contact
        g.solref, g.solimp, g.friction, g.condim = list(solref), list(solimp), list(friction), 3
        g.rgba = [0.55, 0.55, 0.6, 1]
    return body


def _set_bits(body: mujoco.MjsBody, bits: tuple[int, int]) -> None:
    for g in body.find_all(mujoco.mjtObj.mjOBJ_GEOM):
        g.contype, g.conaffinity = bits
