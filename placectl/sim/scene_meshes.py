"""The meshes of a scene file, measured by MuJoCo: each one's volume and its convex hull's, and the part's solid.

MuJoCo collides a mesh by its convex hull; its mass and inertia it computes from the mesh itself with
``inertia="exact"`` (a closed, outward-facing surface) or from the hull with ``inertia="convex"``. A mesh is
measured by compiling it alone, at density 1 kg/m^3, both ways: the body's mass is then the volume [m^3].
The bytes come from the scene's bundle (no path is opened). A mesh MuJoCo cannot read or compile raises a
SceneError naming the scene file, the field and MuJoCo's message.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import mujoco
import numpy as np

from placectl.errors import SceneError
from placectl.scenes.check import open_edges
from placectl.scenes.description import Mesh, SceneDescription
from placectl.scenes.frames import rpy_matrix

EXACT = mujoco.mjtMeshInertia.mjMESH_INERTIA_EXACT
CONVEX = mujoco.mjtMeshInertia.mjMESH_INERTIA_CONVEX


@dataclass(frozen=True)
class Solid:
    """Meshes as one body at uniform density: volume_m3, the meshes' own volume (MuJoCo's exact inertia), and
    hull_m3, their convex hulls' [m^3]; centre_m (3,) the centroid in the body's frame [m]; open_edges: edges
    of the meshes not shared by exactly two triangles (0: closed surfaces)."""

    volume_m3: float
    hull_m3: float
    centre_m: tuple[float, float, float]
    open_edges: int


def quat_wxyz(rpy_rad) -> list[float]:
    """(3,) roll, pitch, yaw [rad] -> [w, x, y, z]."""
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, rpy_matrix(rpy_rad).ravel())
    return q.tolist()


def add_mesh_asset(spec: mujoco.MjSpec, desc: SceneDescription, mesh: Mesh, name: str, inertia) -> None:
    """A mesh asset ``name`` of the bundle's file, scaled to metres, its inertia computed as ``inertia`` says."""
    spec.assets[mesh.file] = desc.bundle.file(mesh.file)
    asset = spec.add_mesh(name=name, file=mesh.file)
    asset.scale = [mesh.scale] * 3
    asset.inertia = inertia


def _compile_unit_density(desc: SceneDescription, meshes: tuple[Mesh, ...], inertia) -> mujoco.MjModel:
    spec = mujoco.MjSpec()
    body = spec.worldbody.add_body(name="solid")
    body.add_freejoint()
    for k, m in enumerate(meshes):
        add_mesh_asset(spec, desc, m, f"m{k}", inertia)
        g = body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"m{k}", density=1.0)
        g.pos, g.quat = list(m.pos_m), quat_wxyz(m.rpy_rad)
    return spec.compile()


DISCARDED = "The visual elements of the spec were discarded before this error, and remain so."
BINARY_STL = "; MuJoCo reads binary STL only: save it as binary STL or as OBJ"


def one_line(err: BaseException) -> str:
    """MuJoCo's error message on one line, without its note about discarded visual elements."""
    return " ".join(str(err).replace(DISCARDED, "").split())


@functools.lru_cache(maxsize=64)
def measure(desc: SceneDescription, meshes: tuple[Mesh, ...], field: str) -> Solid:
    """The meshes' volume, their hulls' and their centroid; SceneError if MuJoCo cannot read or compile them
    (``field``: where the scene file names them, e.g. part.meshes[0].file)."""
    models = []
    for inertia in (EXACT, CONVEX):
        try:
            models.append(_compile_unit_density(desc, meshes, inertia))
        except ValueError as err:  # MuJoCo's decoder and compiler errors
            files = ", ".join(m.file for m in meshes)
            raise SceneError(
                [
                    f"{desc.bundle.source}: field {field}: {files}: MuJoCo cannot use this mesh ({one_line(err)})"
                    + (BINARY_STL if "stl_decoder" in str(err) else "")
                ]
            ) from None
    exact, convex = models
    centre = tuple(float(v) for v in exact.body_ipos[1])
    return Solid(float(exact.body_mass[1]), float(convex.body_mass[1]), centre, _open_edges(exact))


def _open_edges(model: mujoco.MjModel) -> int:
    total = 0
    for k in range(model.nmesh):
        v0, nv = model.mesh_vertadr[k], model.mesh_vertnum[k]
        f0, nf = model.mesh_faceadr[k], model.mesh_facenum[k]
        total += open_edges(model.mesh_vert[v0 : v0 + nv], model.mesh_face[f0 : f0 + nf])
    return total


def part_solid(desc: SceneDescription) -> Solid:
    """The part's meshes as one uniform solid."""
    return measure(desc, desc.part_meshes, "part.meshes")
