"""A scene file: the user's part, fixture, grasp, placed pose and capture condition (YAML or JSON).

The document a user writes (``--scene FILE``); :class:`SceneFile` validates it and is published as a JSON
Schema (schemas/json/files/scene_file.json). Lengths are in ``units.length`` (m or mm) and angles in
``units.angle`` (rad or deg) everywhere in the document; MJCF files keep MuJoCo's own units (metres, and
angles as their ``<compiler angle=...>`` says). Files are named relative to the scene file and read with it
(placectl/scenes/bundle.py). Resolved to SI units by placectl/scenes/description.py; checked as a whole
(compiling, stepping, reach, clearance) by placectl/sim/scene_check.py (``placectl scene check``).

Frames: the **fixture frame** F (the fixture body's frame, standing upright on its post: z up) is placed
in the UR5's base frame by ``fixture.pose``; the **part frame** P is the part body's frame; the **TCP**
is the gripper's tool centre point on the flange (tool0). ``grasp`` is P in the TCP's frame, ``placed``
is P in F when the part is placed.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

SCENE_FORMAT = 1
Real = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
Vec3 = tuple[Real, Real, Real]
Name = Annotated[str, Field(min_length=1, max_length=100, pattern=r"^[A-Za-z0-9_.\-]+$")]
FileName = Annotated[str, Field(min_length=1, max_length=255)]


class _Strict(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class Units(_Strict):
    length: Literal["m", "mm"] = Field(default="m", description="unit of every length in this document")
    angle: Literal["rad", "deg"] = Field(default="rad", description="unit of every angle in this document")


class Pose(_Strict):
    """A frame: position, then roll, pitch, yaw (R = Rz(yaw) Ry(pitch) Rx(roll), about fixed axes)."""

    pos: Vec3 = Field(default=(0.0, 0.0, 0.0), description="x, y, z [length unit]")
    rpy: Vec3 = Field(default=(0.0, 0.0, 0.0), description="roll, pitch, yaw [angle unit]")


class MeshPiece(_Strict):
    """One mesh of a part or fixture: an STL or OBJ file; MuJoCo collides with its convex hull."""

    file: FileName = Field(description="STL or OBJ file, relative to the scene file")
    scale: Positive = Field(default=1.0, description="the mesh file's coordinates times this are in the length unit")
    pose: Pose = Field(default_factory=Pose, description="the mesh in its body's frame")
    non_convex: Literal["refuse", "hull"] = Field(
        default="refuse",
        description="a mesh whose convex hull is over 5 % larger than it: refuse (split it into convex pieces) "
        "or collide with its hull, knowingly",
    )


class Part(_Strict):
    """The part: an MJCF body, or meshes with a mass or a density (a uniform solid), and optionally its inertia."""

    mjcf: FileName | None = Field(default=None, description="MuJoCo XML whose worldbody holds one body: the part")
    meshes: list[MeshPiece] | None = Field(default=None, min_length=1, max_length=64)
    mass: Positive | None = Field(default=None, description="[kg], with meshes (or a density)")
    density: Positive | None = Field(default=None, description="[kg/m^3], with meshes (or a mass): its mass follows")
    inertia: Vec3 | None = Field(
        default=None, description="principal moments about the centre of mass [kg m^2] (not in file units)"
    )

    @model_validator(mode="after")
    def _one_source(self) -> Part:
        if (self.mjcf is None) == (self.meshes is None):
            raise ValueError("the part is either 'mjcf' (an MJCF body) or 'meshes' (with 'mass'), exactly one")
        if self.meshes is not None and (self.mass is None) == (self.density is None):
            raise ValueError("a part made of meshes needs its 'mass' [kg] or its 'density' [kg/m^3], one of the two")
        if self.mjcf is not None and not (self.mass is None and self.density is None and self.inertia is None):
            raise ValueError("an MJCF part carries its own masses: 'mass', 'density', 'inertia' go with 'meshes'")
        return self


class Stand(_Strict):
    """A post from the floor up to the fixture (a cylinder under the fixture frame's origin)."""

    radius: Positive = Field(description="[length unit]")
    top: Real = Field(description="the post's top in the fixture frame's z [length unit] (below 0: under the fixture)")


class FixturePose(_Strict):
    """Where the fixture stands in the UR5's base frame: upright, turned about z."""

    pos: Vec3 = Field(description="x, y, z of the fixture frame's origin [length unit]")
    yaw: Real = Field(default=0.0, description="turn about z [angle unit]")


class Fixture(_Strict):
    """The fixture: an MJCF body (with the joints and springs its snap features need), or static meshes."""

    mjcf: FileName | None = Field(
        default=None, description="MuJoCo XML whose worldbody holds one body: the fixture (its children may move)"
    )
    meshes: list[MeshPiece] | None = Field(default=None, min_length=1, max_length=64)
    pose: FixturePose
    stand: Stand | None = Field(default=None, description="a post under the fixture, from the floor")

    @model_validator(mode="after")
    def _one_source(self) -> Fixture:
        if (self.mjcf is None) == (self.meshes is None):
            raise ValueError("the fixture is either 'mjcf' (an MJCF body) or 'meshes', exactly one")
        return self


class Cup(_Strict):
    """The gripper's shape: a cylinder from the flange to the TCP along the TCP's z axis."""

    type: Literal["cylinder"] = "cylinder"
    radius: Positive = Field(description="[length unit]")
    mass: Positive = Field(default=0.3, description="[kg]")


class Gripper(_Strict):
    tcp: tuple[Real, Real, Real, Real, Real, Real] = Field(
        description="the gripper's TCP on the flange: x, y, z [length unit], rotation vector rx, ry, rz "
        "[angle unit]; the TCP of a job's poses unless it gives --tcp"
    )
    shape: Cup


class Placed(_Strict):
    """The part's frame in the fixture frame when placed, and how far from it the end may be (Table 7-1)."""

    pose: Pose
    margins: tuple[Positive, Positive, Positive, Positive, Positive, Positive] = Field(
        description="x, y, z [length unit], roll, pitch, yaw [angle unit]: the pre-check's margins and the "
        "placed pose's tolerance"
    )


class JointCapture(_Strict):
    """A joint of the fixture (or the part) back at rest: rest - below <= q <= rest + above."""

    kind: Literal["joint"] = "joint"
    joint: Name = Field(description="an MJCF joint's name (slide: length unit; hinge: angle unit)")
    rest: Real = Field(default=0.0, description="its rest position")
    above: Real | None = Field(default=None, ge=0, description="how far past rest it may stay (none: any)")
    below: Real | None = Field(default=None, ge=0, description="how far short of rest it may stay (none: any)")
    reason: str = Field(default="", max_length=200, description="what a failure means, for the user")

    @model_validator(mode="after")
    def _bounded(self) -> JointCapture:
        if self.above is None and self.below is None:
            raise ValueError(f"capture joint {self.joint!r} needs 'above' or 'below' (or both)")
        return self


class PointsCapture(_Strict):
    """Points of the part (in P) inside a box of the fixture frame (each bound optional)."""

    kind: Literal["points"] = "points"
    points: list[Vec3] = Field(min_length=1, max_length=64, description="in the part frame [length unit]")
    min: tuple[Real | None, Real | None, Real | None] = Field(default=(None, None, None))
    max: tuple[Real | None, Real | None, Real | None] = Field(default=(None, None, None))
    reason: str = Field(default="", max_length=200)


class ContactCapture(_Strict):
    """Two named geoms in contact at the end."""

    kind: Literal["contact"] = "contact"
    geoms: tuple[Name, Name]
    reason: str = Field(default="", max_length=200)


Capture = Annotated[JointCapture | PointsCapture | ContactCapture, Field(discriminator="kind")]


class Contact(_Strict):
    """Contact settings of the geoms a scene file makes from meshes (MJCF geoms keep their own)."""

    solref: tuple[Real, Real] = (0.004, 1.0)
    solimp: tuple[Real, Real, Real, Real, Real] = (0.95, 0.99, 0.001, 0.5, 2.0)
    friction: tuple[Real, Real, Real] = (0.3, 0.005, 0.0001)


class Move(_Strict):
    """One sub-movement of the operator: to this pose of the pivot in ``duration`` seconds, then a pause."""

    duration: Positive = Field(description="[s]")
    pause: Annotated[float, Field(ge=0, allow_inf_nan=False)] = Field(default=0.0, description="[s] still after it")
    pos: Vec3 = Field(description="the pivot's position in the fixture frame [length unit]")
    rpy: Vec3 = Field(description="the part's roll, pitch, yaw in the fixture frame [angle unit]")


class Operator(_Strict):
    """How an operator moves the part (``placectl demo generate --scene``): minimum-jerk between keyframes.

    The part's pose at a keyframe is its pivot's position and its roll, pitch, yaw in F: roll and pitch
    turn the part about the pivot, yaw about the vertical through its frame origin."""

    pivot: Vec3 = Field(default=(0.0, 0.0, 0.0), description="the point of the part [length unit, P] it turns about")
    start: Move = Field(description="the first keyframe (its duration and pause are ignored)")
    moves: list[Move] = Field(min_length=1, max_length=50)
    press: Annotated[float, Field(ge=0, allow_inf_nan=False)] = Field(
        default=0.0, description="how far past the last keyframe the operator presses, along F's -z [length unit]"
    )


class Search(_Strict):
    """How the policy search explores this scene at first (its sigma_0 of the goals; appendix E's g_sigma is 10
    mm and 0.01 rad). A tight capture window wants a smaller step: a peg with 0.25 mm of play each side is not
    found by steps of 10 mm."""

    goal_step: tuple[Positive, Positive] = Field(
        description="the first exploration of every goal: positions [length unit], angles [angle unit]"
    )


class Probe(_Strict):
    """One touch-off (issue 12: an open-loop program cannot place when the fixture stands further off than its
    play): the held part, flat at ``start`` (its frame in F), moves along F's ``axis`` in ``direction`` at
    ``speed`` until the contact force on it reaches ``force`` or it has gone ``travel``; where it stopped,
    against where it stops in the nominal cell, is how far the fixture stands off along that axis, and the
    program's every pose after it is shifted by that much. Start beside a datum face of the fixture (a rail's
    outer side), so that the part meets nothing but that face."""

    axis: Literal["x", "y"] = Field(description="the fixture frame's axis it measures")
    start: Pose = Field(description="the part frame in F where the probe starts (it moves from above it)")
    direction: Literal[1, -1] = Field(description="along +axis (1) or -axis (-1)")
    travel: Positive = Field(description="how far it may go before giving up [length unit]")
    speed: Positive = Field(description="[length unit / s]")
    force: Positive = Field(default=5.0, description="the contact force on the part that stops it [N]")


class Locate(_Strict):
    """Touch-offs before the placement (``Probe``): each from ``lift`` above its start, down, along its axis,
    back up; then the program, shifted by what they measured."""

    probes: list[Probe] = Field(min_length=1, max_length=2)
    lift: Positive = Field(description="how far above each probe's start the part comes down from [length unit]")

    @model_validator(mode="after")
    def _one_per_axis(self) -> Locate:
        axes = [p.axis for p in self.probes]
        if len(set(axes)) != len(axes):
            raise ValueError(f"locate: one probe per axis; got axes {axes}")
        return self


class SceneFile(_Strict):
    """A scene (module docstring)."""

    scene: Literal[1] = Field(description="the scene file format's version")
    name: Name
    units: Units = Field(default_factory=Units)
    part: Part
    fixture: Fixture
    gripper: Gripper
    grasp: Pose = Field(description="the part frame in the TCP's frame")
    placed: Placed
    capture: list[Capture] = Field(default_factory=list, max_length=32, description="all hold when captured")
    force_bound: Positive = Field(default=100.0, description="peak contact force on the part [N] a placement allows")
    contact: Contact = Field(default_factory=Contact)
    operator: Operator | None = Field(default=None, description="keyframes for placectl demo generate")
    search: Search | None = Field(default=None, description="the policy search's first step (default: appendix E's)")
    locate: Locate | None = Field(default=None, description="touch-offs that find the fixture before the placement")
