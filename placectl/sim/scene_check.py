"""Checking a scene before anything runs (issue 14, point 2): every problem found, one line each, and the figures.

:func:`check_path` reads a scene file (every missing or oversized file, placectl/scenes/check.py) and
:func:`check_scene` checks its description, in this order (a step that cannot go on without the one before
stops there):

1. meshes: each one compiled alone by MuJoCo (STL, OBJ: readable, a volume); a non-convex mesh refused unless
   its entry says ``non_convex: hull`` (placectl/scenes/check.py);
2. the whole scene compiles (scene.py: the UR5, the gripper, the part, the fixture);
3. capture conditions name joints (slide or hinge) and geoms of the part or fixture (the names there are listed);
4. the arm holding the part at its placed pose (closed-form IK): the arm and gripper sunk into the fixture
   deeper than PENETRATION_M refused (``field grasp``), their clearance a note;
5. the part at its placed pose, released, the arm at home: the clearance to the fixture (``mj_geomDistance``
   between every part geom and every fixture geom, the stand's post included), penetration deeper than
   PENETRATION_M refused; then :data:`STEP_S` of stepping, any MuJoCo warning refused;
6. reach: the TCP holding the part at its placed pose and at the operator's start, through the grasp.

About 0.2 s for the bundled cover scene once MuJoCo is imported.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from placectl.errors import SceneError
from placectl.scenes.bundle import DEFAULT_MAX_SCENE_BYTES, read_bundle, scene_format
from placectl.scenes.check import (
    PENETRATION_M,
    SceneReport,
    convexity,
    file_problems,
    reach_problems,
    solid_problem,
)
from placectl.scenes.description import ContactCondition, JointCondition, SceneDescription, describe
from placectl.scenes.document import document_files, parse_document
from placectl.sim.evaluate import element_id
from placectl.sim.placement_path import part_poses_in_jig
from placectl.sim.scene import JIG, PART, SceneConfig, compile_scene
from placectl.sim.scene_build import ARM_BITS, FIXTURE_PREFIX, PART_PREFIX
from placectl.sim.scene_meshes import measure, one_line
from placectl.sim.scene_state import holding_q, part_state, placed_part_pose

STEP_S = 1.0
DISTMAX_M = 0.05  # clearance is searched within this distance
JOINT_TYPES = {0: "free", 1: "ball", 2: "slide", 3: "hinge"}
JOINT_DOFS = {0: 6, 1: 3, 2: 1, 3: 1}
W = mujoco.mjtWarning
DOF_WARNINGS = {int(W.mjWARN_INERTIA), int(W.mjWARN_BADQPOS), int(W.mjWARN_BADQVEL), int(W.mjWARN_BADQACC)}


def check_path(path: str | Path, max_bytes: int = DEFAULT_MAX_SCENE_BYTES) -> SceneReport:
    """Read the scene file at ``path`` and its files, then :func:`check_scene`."""
    path = Path(path)
    try:
        bundle = read_bundle(path, max_bytes)
    except SceneError as err:
        return SceneReport(str(path), tuple(_every_file_problem(path, max_bytes) or err.problems))
    return check_scene(describe(bundle))


def _every_file_problem(path: Path, max_bytes: int) -> list[str]:
    """Every missing or oversized file the document names (read_bundle reports the first); [] if the document
    itself cannot be read or parsed (read_bundle's error says why)."""
    try:
        if path.stat().st_size > max_bytes:
            return []
        document = path.read_bytes()
        doc = parse_document(str(path), scene_format(str(path)), document)
    except (OSError, SceneError):
        return []
    return file_problems(path, document_files(doc), max_bytes, len(document))


def check_scene(desc: SceneDescription) -> SceneReport:
    """Every problem of a described scene and its figures (module docstring)."""
    src = desc.bundle.source
    fixed = {"fixture_pos_m": desc.fixture_pos_m, "fixture_yaw_rad": desc.fixture_yaw_rad}
    fixed["force_bound_n"] = desc.force_bound_n
    problems, notes, usable = _mesh_checks(desc)
    if not usable:  # the scene cannot be built from them
        return SceneReport(src, tuple(problems), notes=tuple(notes), **fixed)
    config = SceneConfig(scene=desc)
    try:
        model = compile_scene(config)
    except SceneError as err:
        return SceneReport(src, (*problems, *err.problems), notes=tuple(notes), **fixed)
    except ValueError as err:  # MuJoCo's compiler
        line = f"{src}: the scene's model does not compile ({one_line(err)})"
        return SceneReport(src, (*problems, line), notes=tuple(notes), **fixed)
    problems += _capture_problems(model, desc)
    joints = _fixture_joints(model)
    groups = _geom_groups(model)
    problems += _held_problems(model, config, groups, notes)
    data = part_state(model, config, placed_part_pose(config), hold=False)
    clearance_m, pair = _clearance(model, data, groups[0], groups[1])
    if clearance_m is not None and clearance_m < -PENETRATION_M:
        problems.append(
            f"{src}: field placed.pose: the part collides with the fixture there (part {pair[0]} "
            f"{-clearance_m * 1e3:.2f} mm into fixture {pair[1]}); expected at most {PENETRATION_M * 1e3:g} mm"
        )
    problems += _step_problems(model, data, src, notes)
    problems += reach_problems(src, _reach_poses(config), config.gripper_tcp)
    if desc.locate and not problems:
        problems += _locate_problems(config, src)
    return SceneReport(
        src,
        tuple(problems),
        part_mass_kg=float(model.body_subtreemass[model.body(PART).id]),
        fixture_joints=tuple((name, kind) for name, kind, _ in joints),
        fixture_dof=sum(n for _, _, n in joints),
        clearance_mm=None if clearance_m is None else clearance_m * 1e3,
        clearance_geoms=pair,
        notes=tuple(notes),
        **fixed,
    )


def _mesh_checks(desc: SceneDescription) -> tuple[list[str], list[str], bool]:
    """Problems and notes of every mesh the scene file names, and whether MuJoCo can build them all."""
    problems, notes, usable = [], [], True
    for owner, meshes in (("part", desc.part_meshes), ("fixture", desc.fixture_meshes)):
        for k, mesh in enumerate(meshes):
            field = f"{owner}.meshes[{k}].file"
            try:
                measured = measure(desc, (mesh,), field)
            except SceneError as err:
                problems, usable = problems + list(err.problems), False
                continue
            volume_m3, hull_m3 = measured.volume_m3, measured.hull_m3
            unsolid = solid_problem(desc.bundle.source, field, mesh, volume_m3, hull_m3, measured.open_edges)
            problem, note = (
                (unsolid, None) if unsolid else convexity(desc.bundle.source, field, mesh, volume_m3, hull_m3)
            )
            usable = usable and unsolid is None
            problems += [problem] if problem else []
            notes += [note] if note else []
    return problems, notes, usable


def _user_name(model: mujoco.MjModel, objtype: mujoco.mjtObj, i: int) -> str:
    name = mujoco.mj_id2name(model, objtype, i) or f"#{i}"
    for prefix in (PART_PREFIX, FIXTURE_PREFIX):
        if name.startswith(prefix):
            return name[len(prefix) :]
    return name


def _named(model: mujoco.MjModel, objtype: mujoco.mjtObj, count: int) -> list[str]:
    """The part's and fixture's element names of a type, as the scene file writes them."""
    out = []
    for i in range(count):
        name = mujoco.mj_id2name(model, objtype, i) or ""
        if name.startswith((PART_PREFIX, FIXTURE_PREFIX)):
            out.append(_user_name(model, objtype, i))
    return out


def _capture_problems(model: mujoco.MjModel, desc: SceneDescription) -> list[str]:
    src, problems = desc.bundle.source, []
    joints = ", ".join(_named(model, mujoco.mjtObj.mjOBJ_JOINT, model.njnt)) or "none"
    geoms = ", ".join(_named(model, mujoco.mjtObj.mjOBJ_GEOM, model.ngeom)) or "none"
    for k, c in enumerate(desc.capture):
        if isinstance(c, JointCondition):
            jid = element_id(model, mujoco.mjtObj.mjOBJ_JOINT, c.joint)
            where = f"{src}: field capture[{k}].joint: value {c.joint!r}"
            if jid < 0:
                problems.append(f"{where}: no such joint in the part or the fixture; expected one of: {joints}")
            elif JOINT_TYPES[int(model.jnt_type[jid])] not in ("slide", "hinge"):
                kind = JOINT_TYPES[int(model.jnt_type[jid])]
                problems.append(f"{where}: a {kind} joint; expected a slide or hinge joint (one number at rest)")
        elif isinstance(c, ContactCondition):
            for i, g in enumerate(c.geoms):
                if element_id(model, mujoco.mjtObj.mjOBJ_GEOM, g) < 0:
                    problems.append(
                        f"{src}: field capture[{k}].geoms[{i}]: value {g!r}: no such geom in the part or the "
                        f"fixture; expected one of: {geoms}"
                    )
    return problems


def _fixture_joints(model: mujoco.MjModel) -> list[tuple[str, str, int]]:
    """(name, type, dofs) of every joint of the fixture's bodies."""
    jig = model.body(JIG).id
    out = []
    for j in range(model.njnt):
        if model.body_rootid[model.jnt_bodyid[j]] == jig:
            t = int(model.jnt_type[j])
            out.append((_user_name(model, mujoco.mjtObj.mjOBJ_JOINT, j), JOINT_TYPES[t], JOINT_DOFS[t]))
    return out


def _geom_groups(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Geom ids of the part; of the fixture (its stand's post too); of the arm and gripper (ARM_BITS)."""
    roots = model.body_rootid[model.geom_bodyid]
    has_post = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"{JIG}_post") >= 0
    post = model.body(f"{JIG}_post").id if has_post else -2
    part = roots == model.body(PART).id
    fixture = (roots == model.body(JIG).id) | (roots == post)
    arm = (model.geom_contype == ARM_BITS[0]) & ~part & ~fixture
    return np.flatnonzero(part), np.flatnonzero(fixture), np.flatnonzero(arm)


def _geom_label(model: mujoco.MjModel, g: int) -> str:
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g)
    return _user_name(model, mujoco.mjtObj.mjOBJ_GEOM, g) if name else model.body(model.geom_bodyid[g]).name


def _clearance(model: mujoco.MjModel, data: mujoco.MjData, ours, theirs) -> tuple[float | None, tuple[str, str] | None]:
    """The smallest signed distance [m] between a geom of ``ours`` and one of ``theirs`` (ids) and their names;
    (None, None) when none is within DISTMAX_M."""
    best, pair = DISTMAX_M, None
    for a in ours:
        for b in theirs:
            dist = mujoco.mj_geomDistance(model, data, int(a), int(b), DISTMAX_M, None)
            if dist < best:
                best, pair = dist, (int(a), int(b))
    if pair is None:
        return None, None
    return float(best), (_geom_label(model, pair[0]), _geom_label(model, pair[1]))


def _held_problems(model: mujoco.MjModel, config: SceneConfig, groups, notes: list[str]) -> list[str]:
    """The arm and gripper holding the part at its placed pose (when the UR5 reaches it) must not be sunk into
    the fixture; their clearance is a note."""
    src = config.scene.bundle.source
    if holding_q(config, placed_part_pose(config)) is None:
        return []  # not reached: reach_problems says so
    data = part_state(model, config, placed_part_pose(config), hold=True)
    _, fixture, arm = groups
    gap_m, pair = _clearance(model, data, arm, fixture)
    if gap_m is None:
        return []
    notes.append(
        f"the gripper holding the part placed: {gap_m * 1e3:+.2f} mm from the fixture ({pair[0]} to {pair[1]})"
    )
    if gap_m >= -PENETRATION_M:
        return []
    return [
        f"{src}: field grasp: holding the part at its placed pose, the arm's {pair[0]} is {-gap_m * 1e3:.2f} mm into "
        f"fixture {pair[1]}; expected at most {PENETRATION_M * 1e3:g} mm (a grasp, or a gripper shape, that clears "
        "the fixture)"
    ]


def _step_problems(model: mujoco.MjModel, data: mujoco.MjData, src: str, notes: list[str]) -> list[str]:
    """Step STEP_S with the part released at its placed pose: every MuJoCo warning is a problem (stepping stops
    at the first; MuJoCo's own printing and MUJOCO_LOG.TXT are held back meanwhile)."""
    body = model.body(PART).id
    start = data.xpos[body].copy()
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda _message: None)
    try:
        for _ in range(round(STEP_S / model.opt.timestep)):
            mujoco.mj_step(model, data)
            if any(w.number for w in data.warning):
                break
    finally:
        mujoco.set_mju_user_warning(previous)
    problems = [
        f"{src}: the scene warns when stepped {STEP_S:g} s with the part released at its placed pose, at "
        f"{data.time:.3f} s: {_warning_text(model, i, w.lastinfo)}; expected no warning"
        for i, w in enumerate(data.warning)
        if w.number > 0
    ]
    if not problems:
        moved_mm = float(np.linalg.norm(data.xpos[body] - start)) * 1e3
        notes.append(f"the part released at its placed pose moved {moved_mm:.2f} mm in {STEP_S:g} s")
    return problems


def _warning_text(model: mujoco.MjModel, kind: int, info: int) -> str:
    """MuJoCo's warning text, and the joint when its info is a degree of freedom."""
    text = " ".join(mujoco.mju_warningText(kind, info).split()).rstrip(".")
    if kind in DOF_WARNINGS and 0 <= info < model.nv:
        text += f" (joint {_user_name(model, mujoco.mjtObj.mjOBJ_JOINT, int(model.dof_jntid[info]))})"
    return text


def _locate_problems(config: SceneConfig, src: str) -> list[str]:
    """The touch-offs run in the nominal cell (placectl/sim/locate.py): each must be reachable and meet the
    fixture within its travel."""
    from placectl.sim.rollout import Simulator

    try:
        Simulator(config)
    except ValueError as err:
        expected = "expected a probe that starts clear of the fixture and meets a face of it"
        return [f"{src}: field {one_line(err)}; {expected}"]
    return []


def _reach_poses(config: SceneConfig) -> list[tuple[str, np.ndarray]]:
    """(label, T_base_tcp (4, 4) [m]) of the TCP holding the part at its placed pose and the operator's start."""
    scene = config.scene
    T_part_tcp = np.linalg.inv(np.asarray(scene.T_tcp_part))
    poses = [("field placed.pose (with the grasp)", placed_part_pose(config) @ T_part_tcp)]
    if scene.operator is not None:
        T_jig_part = part_poses_in_jig(scene, np.asarray(scene.operator.start, dtype=float)[None])[0]
        poses.append(("field operator.start (with the grasp)", config.jig_pose.T_base_jig() @ T_jig_part @ T_part_tcp))
    return poses
