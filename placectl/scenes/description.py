"""A scene resolved to SI units: what the simulator builds, the evaluation checks and the operator moves.

Made from a :class:`~placectl.scenes.bundle.SceneBundle` by :func:`describe` (lengths times 0.001 for mm, angles
times pi/180 for deg; the files' bytes kept by name). Compared and hashed by the bundle's digest, so a
SceneConfig holding it is a cache key (a sim worker compiles one model per scene). Pure: no MuJoCo.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from placectl.scenes.bundle import SceneBundle, read_bundle
from placectl.scenes.document import parse_document
from placectl.scenes.frames import pose_matrix
from placectl.schemas.scene_file import ContactCapture, JointCapture, MeshPiece, SceneFile

DATA_DIR = Path(__file__).resolve().parent / "data"
BUNDLED = ("cover", "peg", "clip", "cover_located")
DEFAULT_SCENE = "cover"


@dataclass(frozen=True)
class Mesh:
    """A mesh file (its bytes under ``file``), its scale to metres and its pose in its body [m, rad]."""

    file: str
    scale: float
    pos_m: tuple[float, float, float]
    rpy_rad: tuple[float, float, float]
    non_convex: str


@dataclass(frozen=True)
class JointCondition:
    """A joint back at rest: rest - below <= q <= rest + above, in the joint's unit. ``length_scale`` and
    ``angle_scale`` turn the file's values into metres (a slide joint) or radians (a hinge)."""

    joint: str
    rest: float
    above: float | None
    below: float | None
    reason: str
    length_scale: float
    angle_scale: float


@dataclass(frozen=True)
class PointsCondition:
    """points_m (n, 3) of the part [m, P] inside the box min_m .. max_m of F (None: unbounded)."""

    points_m: tuple[tuple[float, float, float], ...]
    min_m: tuple[float | None, float | None, float | None]
    max_m: tuple[float | None, float | None, float | None]
    reason: str


@dataclass(frozen=True)
class ContactCondition:
    geoms: tuple[str, str]
    reason: str


@dataclass(frozen=True)
class Keyframe:
    """The operator's part at t_s: values (6,) pivot x, y, z [m] in F, roll, pitch, yaw [rad]."""

    t_s: float
    values: tuple[float, ...]


@dataclass(frozen=True)
class Operator:
    """pivot_m (3,) [m, P]; start (6,) and moves ((duration_s, pause_s, values (6,)), ...); press_m [m]."""

    pivot_m: tuple[float, float, float]
    start: tuple[float, ...]
    moves: tuple[tuple[float, float, tuple[float, ...]], ...]
    press_m: float


@dataclass(frozen=True, eq=False)
class LocateProbe:
    """A touch-off (schemas/scene_file.py Probe) in SI units: axis 0 (x) or 1 (y) of F; T_fixture_start (4, 4):
    the part's frame in F at the start [m]; direction +-1; travel_m, speed_m_s, force_n; lift_m above the start."""

    axis: int
    T_fixture_start: np.ndarray
    direction: int
    travel_m: float
    speed_m_s: float
    force_n: float
    lift_m: float


@dataclass(frozen=True, eq=False)
class SceneDescription:
    """One scene in SI units (module docstring). Transforms are (4, 4) [m]; tcp (6,) x, y, z [m], rotation
    vector [rad]; margins (6,) x, y, z [m], roll, pitch, yaw [rad]. part_mjcf, fixture_mjcf: the MJCF file's
    name in the bundle (None: made of meshes)."""

    bundle: SceneBundle
    name: str
    part_mjcf: str | None
    part_meshes: tuple[Mesh, ...]
    part_mass_kg: float | None
    part_density_kg_m3: float | None
    part_inertia: tuple[float, float, float] | None
    fixture_mjcf: str | None
    fixture_meshes: tuple[Mesh, ...]
    fixture_pos_m: tuple[float, float, float]
    fixture_yaw_rad: float
    stand: tuple[float, float] | None  # radius [m], top [m in F's z]
    gripper_tcp: tuple[float, ...]
    cup_radius_m: float
    cup_mass_kg: float
    T_tcp_part: np.ndarray
    T_fixture_placed: np.ndarray
    margins: tuple[float, ...]
    capture: tuple[JointCondition | PointsCondition | ContactCondition, ...]
    force_bound_n: float
    contact: tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]  # solref, solimp, friction
    operator: Operator | None
    goal_step: tuple[float, float] | None = None  # the search's first goal step: positions [m], angles [rad]
    locate: tuple[LocateProbe, ...] = ()  # touch-offs before the placement (sim/locate.py)

    @property
    def digest(self) -> str:
        return self.bundle.digest

    def __eq__(self, other: object) -> bool:
        return isinstance(other, SceneDescription) and self.digest == other.digest

    def __hash__(self) -> int:
        return hash(self.digest)

    def __repr__(self) -> str:
        return f"SceneDescription({self.name!r}, digest={self.digest[:12]})"


def describe(bundle: SceneBundle) -> SceneDescription:
    """The SI description of a bundle (SceneError for a document that does not validate)."""
    doc = parse_document(bundle.source, bundle.format, bundle.document)
    return describe_document(bundle, doc)


def describe_document(bundle: SceneBundle, doc: SceneFile) -> SceneDescription:
    ls = 0.001 if doc.units.length == "mm" else 1.0
    ang = math.pi / 180.0 if doc.units.angle == "deg" else 1.0

    def length(v):
        return tuple(float(x) * ls for x in v)

    def angle(v):
        return tuple(float(x) * ang for x in v)

    def mesh(m: MeshPiece) -> Mesh:
        return Mesh(m.file, m.scale * ls, length(m.pose.pos), angle(m.pose.rpy), m.non_convex)

    def opt(v):
        return tuple(None if x is None else float(x) * ls for x in v)

    capture = []
    for c in doc.capture:
        if isinstance(c, JointCapture):
            capture.append(JointCondition(c.joint, c.rest, c.above, c.below, c.reason, ls, ang))
        elif isinstance(c, ContactCapture):
            capture.append(ContactCondition(tuple(c.geoms), c.reason))
        else:
            pts = tuple(length(p) for p in c.points)
            capture.append(PointsCondition(pts, opt(c.min), opt(c.max), c.reason))
    operator = None
    if doc.operator is not None:
        o = doc.operator
        operator = Operator(
            length(o.pivot),
            length(o.start.pos) + angle(o.start.rpy),
            tuple((m.duration, m.pause, length(m.pos) + angle(m.rpy)) for m in o.moves),
            o.press * ls,
        )
    tcp = doc.gripper.tcp
    stand = doc.fixture.stand
    return SceneDescription(
        bundle=bundle,
        name=doc.name,
        part_mjcf=doc.part.mjcf,
        part_meshes=tuple(mesh(m) for m in doc.part.meshes or ()),
        part_mass_kg=doc.part.mass,
        part_density_kg_m3=doc.part.density,
        part_inertia=doc.part.inertia,
        fixture_mjcf=doc.fixture.mjcf,
        fixture_meshes=tuple(mesh(m) for m in doc.fixture.meshes or ()),
        fixture_pos_m=length(doc.fixture.pose.pos),
        fixture_yaw_rad=float(doc.fixture.pose.yaw) * ang,
        stand=None if stand is None else (stand.radius * ls, stand.top * ls),
        gripper_tcp=length(tcp[:3]) + angle(tcp[3:]),
        cup_radius_m=doc.gripper.shape.radius * ls,
        cup_mass_kg=doc.gripper.shape.mass,
        T_tcp_part=_frozen(pose_matrix(length(doc.grasp.pos), angle(doc.grasp.rpy))),
        T_fixture_placed=_frozen(pose_matrix(length(doc.placed.pose.pos), angle(doc.placed.pose.rpy))),
        margins=length(doc.placed.margins[:3]) + angle(doc.placed.margins[3:]),
        capture=tuple(capture),
        force_bound_n=float(doc.force_bound),
        contact=(tuple(doc.contact.solref), tuple(doc.contact.solimp), tuple(doc.contact.friction)),
        operator=operator,
        goal_step=None if doc.search is None else (doc.search.goal_step[0] * ls, doc.search.goal_step[1] * ang),
        locate=()
        if doc.locate is None
        else tuple(
            LocateProbe(
                axis="xy".index(p.axis),
                T_fixture_start=_frozen(pose_matrix(length(p.start.pos), angle(p.start.rpy))),
                direction=int(p.direction),
                travel_m=p.travel * ls,
                speed_m_s=p.speed * ls,
                force_n=float(p.force),
                lift_m=doc.locate.lift * ls,
            )
            for p in doc.locate.probes
        ),
    )


def _frozen(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def load_scene(path: str | Path, max_bytes: int | None = None) -> SceneDescription:
    """Read and describe the scene file at ``path``."""
    return describe(read_bundle(path) if max_bytes is None else read_bundle(path, max_bytes))


def bundled_path(name: str) -> Path:
    return DATA_DIR / name / "scene.yaml"


@functools.lru_cache(maxsize=len(BUNDLED))
def bundled_scene(name: str = DEFAULT_SCENE) -> SceneDescription:
    """A scene shipped with placectl (placectl/scenes/data/<name>/scene.yaml), read once per process."""
    return load_scene(bundled_path(name))


def default_scene() -> SceneDescription:
    """The thesis's cover and jig: the scene of every job that names none."""
    return bundled_scene(DEFAULT_SCENE)
