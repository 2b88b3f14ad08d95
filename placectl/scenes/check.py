"""What checking a scene finds (:class:`SceneReport`) and the checks that need no simulator (pure numpy).

The MuJoCo side (compiling, meshes, names, clearance, stepping) is placectl/sim/scene_check.py; it calls
these. Every problem is one line: the scene file, the field, the value, what was expected.

- files: every file the document names that is missing or takes the bundle over ``PLACE_MAX_SCENE_BYTES``,
  all of them (placectl/scenes/bundle.py stops at the first);
- meshes: a closed surface with a volume (MuJoCo computes mass and inertia from it); MuJoCo collides a mesh by
  its convex hull, so a mesh whose hull is over :data:`HULL_EXCESS` larger than the mesh is refused unless its
  entry says ``non_convex: hull``;
- reach: the TCP poses that hold the part at its placed pose (and at the operator's start) through the grasp,
  each solved by the UR5's closed-form IK (placectl/ur5/reach.py): no branch is a problem.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from placectl.errors import SceneError
from placectl.scenes.description import Mesh
from placectl.ur5.reach import REACH_M, first_unreachable

HULL_EXCESS = 0.05  # a mesh's hull may be this much larger than the mesh (rounding, slight concavity)
MIN_VOLUME_M3 = 1e-12  # (0.1 mm)^3: below it a mesh has no volume to speak of
PENETRATION_M = 1e-4  # the part may sink this far into the fixture at its placed pose (contact softness)


@dataclass(frozen=True)
class SceneReport:
    """What checking a scene found. problems: one line each (empty: the scene is fine). Figures (None where the
    check did not get that far): part_mass_kg [kg]; fixture_joints ((name, type), ...) and fixture_dof (their
    degrees of freedom); clearance_mm: the smallest distance between a part geom and a fixture geom with the part
    at its placed pose [mm] (negative: penetration; None: none within the search distance) and clearance_geoms
    the two geoms; fixture_pos_m (3,) [m], fixture_yaw_rad [rad] in the UR5's base frame; force_bound_n [N];
    notes: what a user should know that is not a problem."""

    source: str
    problems: tuple[str, ...]
    part_mass_kg: float | None = None
    fixture_joints: tuple[tuple[str, str], ...] | None = None
    fixture_dof: int | None = None
    clearance_mm: float | None = None
    clearance_geoms: tuple[str, str] | None = None
    fixture_pos_m: tuple[float, float, float] | None = None
    fixture_yaw_rad: float | None = None
    force_bound_n: float | None = None
    notes: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        return not self.problems

    def raise_if_refused(self) -> None:
        """SceneError with every problem (one line each; the CLI's exit 3, the gateway's bad_input)."""
        if self.problems:
            raise SceneError(self.problems)

    def figures(self) -> dict:
        """The figures as JSON values (lengths in mm, angles in deg, as a user reads them)."""
        return {
            "part_mass_kg": self.part_mass_kg,
            "fixture_dof": self.fixture_dof,
            "fixture_joints": None if self.fixture_joints is None else [list(j) for j in self.fixture_joints],
            "clearance_mm": self.clearance_mm,
            "clearance_geoms": None if self.clearance_geoms is None else list(self.clearance_geoms),
            "fixture_pos_mm": None if self.fixture_pos_m is None else [round(v * 1e3, 6) for v in self.fixture_pos_m],
            "fixture_yaw_deg": None if self.fixture_yaw_rad is None else float(np.degrees(self.fixture_yaw_rad)),
            "force_bound_n": self.force_bound_n,
            "notes": list(self.notes),
        }

    def lines(self) -> list[str]:
        """The figures as text, one line each."""
        out = []
        if self.part_mass_kg is not None:
            out.append(f"part mass: {self.part_mass_kg:.4g} kg")
        if self.fixture_joints is not None:
            joints = ", ".join(f"{name} ({kind})" for name, kind in self.fixture_joints) or "none: static"
            out.append(f"fixture degrees of freedom: {self.fixture_dof} ({joints})")
        if self.clearance_geoms is not None:
            a, b = self.clearance_geoms
            out.append(f"clearance at the placed pose: {self.clearance_mm:+.3f} mm (part {a} to fixture {b})")
        elif self.part_mass_kg is not None:
            out.append("clearance at the placed pose: no fixture geom within 50 mm of the part")
        if self.fixture_pos_m is not None:
            x, y, z = (v * 1e3 for v in self.fixture_pos_m)
            yaw = np.degrees(self.fixture_yaw_rad or 0.0)
            out.append(f"fixture pose: x {x:.1f} y {y:.1f} z {z:.1f} mm, yaw {yaw:.1f} deg (UR5 base frame)")
        if self.force_bound_n is not None:
            out.append(f"force bound: {self.force_bound_n:g} N")
        out += [f"note: {n}" for n in self.notes]
        return out


def file_problems(scene_path: Path, names: list[str], max_bytes: int, used_bytes: int) -> list[str]:
    """One line per file of ``names`` (relative to the scene file) that is missing, not a file, or takes the
    bundle (``used_bytes`` so far) over ``max_bytes``."""
    problems = []
    total = used_bytes
    for name in dict.fromkeys(names):
        path = scene_path.parent / name
        what = f"{scene_path}: file {name!r}"
        if Path(name).is_absolute():
            problems.append(f"{what}: expected a path relative to the scene file")
        elif not path.exists():
            problems.append(f"{what}: no such file ({path})")
        elif not path.is_file():
            problems.append(f"{what}: not a regular file ({path})")
        else:
            size = path.stat().st_size
            if total + size > max_bytes:
                problems.append(
                    f"{what}: {size} bytes would take the scene over its limit (PLACE_MAX_SCENE_BYTES, "
                    f"{max_bytes - total} bytes left)"
                )
            else:
                total += size
    return problems


def open_edges(vert: np.ndarray, face: np.ndarray) -> int:
    """How many edges of a triangle mesh (vert (n, 3), face (m, 3) vertex indices) do not belong to exactly two
    triangles (vertices at the same place, to 1e-9 of the unit, are one): 0 for a closed surface."""
    _, same = np.unique(np.round(np.asarray(vert, dtype=float), 9), axis=0, return_inverse=True)
    f = same.reshape(-1)[np.asarray(face, dtype=np.int64)]
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return int(np.count_nonzero(counts != 2))


def solid_problem(
    source: str, field: str, mesh: Mesh, volume_m3: float, hull_m3: float, n_open_edges: int
) -> str | None:
    """Why MuJoCo cannot give a mesh a mass (None: it can): open edges (:func:`open_edges`), or no volume [m^3]."""
    where = f"{source}: field {field}: {mesh.file}"
    if n_open_edges:
        return (
            f"{where}: not a closed surface ({n_open_edges} edges not shared by exactly two triangles): expected a "
            "watertight mesh (MuJoCo computes its volume, mass and inertia from it)"
        )
    if volume_m3 < MIN_VOLUME_M3 or hull_m3 < MIN_VOLUME_M3:
        return (
            f"{where}: volume {volume_m3:.3g} m^3 (hull {hull_m3:.3g} m^3): expected a closed surface around a "
            "solid (faces facing out)"
        )
    return None


def convexity(source: str, field: str, mesh: Mesh, volume_m3: float, hull_m3: float) -> tuple[str | None, str | None]:
    """(problem, note) of a solid mesh whose convex hull is over HULL_EXCESS larger than it ([m^3] both)."""
    excess = hull_m3 / volume_m3 - 1.0
    if excess <= HULL_EXCESS:
        return None, None
    said = f"its convex hull is {excess:.0%} larger than the mesh (MuJoCo collides a mesh by its hull)"
    if mesh.non_convex == "hull":
        return None, f"{mesh.file}: {said}; collided by its hull, as its entry says (non_convex: hull)"
    return (
        f"{source}: field {field}: {mesh.file}: not convex: {said}, over {HULL_EXCESS:.0%}: split it into convex "
        "pieces listed as several 'meshes' (a convex decomposition tool such as CoACD or V-HACD makes them), or "
        "accept the hull with non_convex: hull",
        None,
    )


def reach_problems(source: str, poses: list[tuple[str, np.ndarray]], tcp) -> list[str]:
    """One line per (label, T_base_tcp (4, 4) [m]) the UR5 has no IK branch for; ``tcp`` (6,) the gripper's."""
    problems = []
    for label, T in poses:
        miss = first_unreachable(np.asarray(T, dtype=float)[None], tcp)
        if miss is None:
            continue
        x, y, z = (v * 1e3 for v in T[:3, 3])
        why = (
            f"{miss.beyond_m * 1e3:.0f} mm beyond the arm's {REACH_M * 1e3:.0f} mm"
            if miss.beyond_m > 0
            else f"within the arm's {REACH_M * 1e3:.0f} mm, but no IK branch takes that orientation there"
        )
        problems.append(
            f"{source}: {label}: the TCP at x {x:.1f} y {y:.1f} z {z:.1f} mm (UR5 base frame) is out of the UR5's "
            f"reach (flange {miss.flange_from_shoulder_m * 1e3:.0f} mm from the shoulder, {why}); expected a pose "
            "the arm reaches: move fixture.pose nearer the robot or change the grasp"
        )
    return problems
