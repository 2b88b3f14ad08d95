"""Scenes checked before anything runs (issue 14, points 2 and 3): the bundled scenes pass with their figures; each
refusal is caused for real by a small broken scene written in tmp_path; mesh parts (STL, OBJ) build as MuJoCo
bodies of the given mass; ``placectl scene check`` (in-process) and ``scene render`` (in a process of its own,
for MUJOCO_GL) as a user runs them."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from placectl.cli.app import main
from placectl.errors import ExitCode
from placectl.scenes.description import DATA_DIR, bundled_path, load_scene
from placectl.sim.scene import PART, SceneConfig, compile_scene
from placectl.sim.scene_check import check_path
from placectl.sim.scene_state import part_state, placed_part_pose

SCENES = Path(__file__).resolve().parent / "data" / "scenes"
BUNDLED_DIRS = sorted(p.parent.name for p in DATA_DIR.glob("*/scene.yaml"))


def scene_copy(tmp_path: Path, source: Path, *edits: tuple[str, str], name: str = "scene.yaml") -> Path:
    """The scene file ``source`` and the files beside it copied to tmp_path, its text edited (old, new)."""
    for f in source.parent.iterdir():
        if f.is_file():
            shutil.copy(f, tmp_path / f.name)
    text = source.read_text()
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new)
    out = tmp_path / name
    out.write_text(text)
    return out


def cover(tmp_path: Path, *edits: tuple[str, str]) -> Path:
    return scene_copy(tmp_path, bundled_path("cover"), *edits)


def one_problem(path: Path, *words: str) -> str:
    report = check_path(path)
    assert len(report.problems) == 1, report.problems
    line = report.problems[0]
    assert line.startswith(str(path)) and "\n" not in line
    for w in words:
        assert w in line, line
    return line


@pytest.mark.parametrize("name", BUNDLED_DIRS)
def test_every_bundled_scene_passes_the_check(name):
    report = check_path(bundled_path(name))
    assert report.ok, report.problems
    assert report.part_mass_kg > 0 and report.clearance_mm > -0.1


def test_the_bundled_cover_passes_with_its_figures():
    report = check_path(bundled_path("cover"))
    assert report.ok and report.problems == ()
    assert report.part_mass_kg == pytest.approx(0.05)
    assert report.fixture_dof == 1 and report.fixture_joints == (("latch", "slide"),)
    assert report.clearance_mm == pytest.approx(0.0, abs=0.01) and report.clearance_geoms == ("plate", "base")
    assert report.fixture_pos_m == (0.45, -0.15, 0.15) and report.force_bound_n == 100.0
    assert any("gripper holding the part placed: +6.50 mm from the fixture" in n for n in report.notes)
    figures = report.figures()
    assert figures["fixture_pos_mm"] == [450.0, -150.0, 150.0] and figures["fixture_joints"] == [["latch", "slide"]]


def test_every_missing_file_is_named(tmp_path):
    path = cover(tmp_path, ("mjcf: part.xml", "mjcf: no_part.xml"), ("mjcf: fixture.xml", "mjcf: no_fixture.xml"))
    problems = check_path(path).problems
    assert len(problems) == 2
    assert "'no_part.xml': no such file" in problems[0] and "'no_fixture.xml': no such file" in problems[1]


def test_a_scene_over_the_size_limit_is_refused(tmp_path):
    path = cover(tmp_path)
    size = path.stat().st_size
    line = check_path(path, max_bytes=size + 500).problems[0]  # the document fits, its MJCF files do not
    assert "PLACE_MAX_SCENE_BYTES" in line and "part.xml" in line


def test_a_bad_unit_is_refused_naming_the_field(tmp_path):
    path = cover(tmp_path, ("{length: m, angle: rad}", "{length: cm, angle: rad}"))
    one_problem(path, "field units.length", "'cm'", "'m' or 'mm'")


def test_an_unknown_capture_joint_is_refused_listing_the_joints_there(tmp_path):
    path = cover(tmp_path, ("joint: latch", "joint: latches"))
    one_problem(path, "field capture[0].joint", "'latches'", "no such joint", "expected one of: latch")


def test_a_capture_joint_of_the_wrong_type_is_refused(tmp_path):
    path = cover(tmp_path)
    xml = tmp_path / "fixture.xml"
    slide = (
        'type="slide" axis="0 1 0" range="0 0.008" limited="true" stiffness="1000"\n               springref="-0.003"'
    )
    assert slide in xml.read_text()
    xml.write_text(xml.read_text().replace(slide, 'type="ball"'))
    one_problem(path, "field capture[0].joint", "'latch'", "a ball joint", "expected a slide or hinge")


def test_an_unknown_contact_geom_is_refused_listing_the_geoms_there(tmp_path):
    path = cover(tmp_path, ("capture:\n", "capture:\n  - {kind: contact, geoms: [plate, lid]}\n"))
    line = one_problem(path, "field capture[0].geoms[1]", "'lid'", "no such geom")
    assert "plate" in line and "latch_tooth" in line


def test_an_mjcf_that_does_not_compile_is_refused(tmp_path):
    path = cover(tmp_path)
    xml = tmp_path / "fixture.xml"
    xml.write_text(xml.read_text().replace('mesh="tooth"', 'mesh="no_such_mesh"'))
    one_problem(path, "does not compile", "no_such_mesh")


def test_a_model_that_warns_when_stepped_is_refused(tmp_path):
    path = cover(tmp_path)
    xml = tmp_path / "fixture.xml"
    xml.write_text(
        xml.read_text().replace('stiffness="1000"', 'stiffness="1e12"').replace('mass="0.02', 'mass="0.00000002')
    )
    one_problem(path, "warns when stepped 1 s", "unstable", "(joint latch)")


def test_a_placed_pose_in_which_the_part_collides_is_refused(tmp_path):
    path = cover(tmp_path, ("pose: {pos: [0, 0, 0.003]", "pose: {pos: [0, 0, 0.0015]"))
    line = one_problem(path, "field placed.pose", "collides", "part plate", "fixture base")
    assert "1.50 mm into" in line


def test_a_placed_pose_out_of_reach_is_refused_naming_pose_and_distance(tmp_path):
    path = cover(tmp_path, ("pos: [0.45, -0.15, 0.15]", "pos: [1.25, -0.15, 0.15]"))
    problems = check_path(path).problems
    assert len(problems) == 2, problems
    assert "field placed.pose" in problems[0] and "field operator.start" in problems[1]
    assert all("out of the UR5's reach" in p and "from the shoulder" in p and "beyond" in p for p in problems)


def test_a_gripper_that_hits_the_fixture_holding_the_part_placed_is_refused(tmp_path):
    path = cover(tmp_path, ("radius: 0.012, mass: 0.3", "radius: 0.04, mass: 0.3"))  # a cup wider than the pocket
    one_problem(path, "field grasp", "holding the part at its placed pose", "gripper_cup", "mm into fixture")


def test_mesh_parts_from_stl_and_obj_build_with_their_mass(tmp_path):
    report = check_path(SCENES / "box_on_plate.yaml")
    assert report.ok, report.problems
    assert report.part_mass_kg == pytest.approx(0.03) and report.fixture_dof == 0
    assert report.clearance_mm == pytest.approx(0.0, abs=0.01) and report.clearance_geoms == ("mesh0", "mesh0")
    m = compile_scene(SceneConfig(scene=load_scene(SCENES / "box_on_plate.yaml")))
    part = m.body(PART).id
    # a uniform 30 g box of 40 x 20 x 10 mm: principal moments m (b^2 + c^2) / 12
    expected = 0.03 / 12 * np.array([0.02**2 + 0.01**2, 0.04**2 + 0.01**2, 0.04**2 + 0.02**2])
    assert m.body_mass[part] == pytest.approx(0.03) and np.sort(m.body_inertia[part]) == pytest.approx(
        np.sort(expected)
    )
    given = scene_copy(
        tmp_path, SCENES / "box_on_plate.yaml", ("mass: 0.03", "mass: 0.03\n  inertia: [1e-5, 2e-5, 3e-5]")
    )
    m = compile_scene(SceneConfig(scene=load_scene(given)))
    assert m.body_inertia[m.body(PART).id] == pytest.approx([1e-5, 2e-5, 3e-5])
    assert check_path(given).ok


def test_a_non_convex_mesh_is_refused_then_accepted_as_its_hull(tmp_path):
    one_problem(SCENES / "l_on_plate.yaml", "field part.meshes[0].file", "not convex", "64%", "non_convex: hull")
    hull = scene_copy(
        tmp_path, SCENES / "l_on_plate.yaml", ("{file: l_bracket.obj}", "{file: l_bracket.obj, non_convex: hull}")
    )
    report = check_path(hull)
    assert report.ok, report.problems
    assert any("64% larger" in n and "non_convex: hull" in n for n in report.notes)


def test_meshes_mujoco_cannot_use_are_refused(tmp_path):
    (tmp_path / "ascii.stl").write_text("solid box\nendsolid box\n")
    plate = (SCENES / "plate.obj").read_text()
    (tmp_path / "open.obj").write_text(plate.replace("f 1 2 4\n", ""))  # a triangle short of closed
    (tmp_path / "flat.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1 3 4\n")
    path = scene_copy(
        tmp_path,
        SCENES / "box_on_plate.yaml",
        ("{file: box_part.stl}", "{file: ascii.stl}, {file: open.obj}"),
        ("{file: plate.obj}", "{file: flat.obj}"),
    )
    problems = check_path(path).problems
    assert len(problems) == 3, problems
    assert "part.meshes[0].file: ascii.stl: MuJoCo cannot use this mesh" in problems[0]
    assert "binary STL" in problems[0]
    assert "part.meshes[1].file: open.obj: not a closed surface (3 edges" in problems[1]
    assert "fixture.meshes[0].file: flat.obj: MuJoCo cannot use this mesh" in problems[2]


def test_scene_check_cli_prints_figures_and_ok_or_one_line_per_problem(tmp_path, capsys, monkeypatch):
    assert main(["scene", "check", str(bundled_path("cover"))]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[-1] == "ok" and "part mass: 0.05 kg" in out and any("latch (slide)" in line for line in out)

    path = cover(tmp_path, ("joint: latch", "joint: latches"), ("pos: [0.45, -0.15, 0.15]", "pos: [1.25, -0.15, 0.15]"))
    assert main(["scene", "check", str(path)]) == ExitCode.BAD_INPUT == 3
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 3 and all(line.startswith(f"placectl: error: {path}: field ") for line in err)

    assert main(["scene", "check", str(path), "--json"]) == 3
    out = json.loads(capsys.readouterr().out)
    assert out["ok"] is False and len(out["problems"]) == 3 and out["figures"]["fixture_dof"] == 1

    monkeypatch.setenv("PLACE_MAX_SCENE_BYTES", "3000")
    assert main(["scene", "check", str(bundled_path("cover"))]) == 3
    assert "PLACE_MAX_SCENE_BYTES" in capsys.readouterr().err


def test_scene_render_writes_pngs_placed_and_at_a_demonstration_start(tmp_path):
    # a process of its own: MUJOCO_GL must be set before mujoco is imported (placectl/cli/app.py sets it)
    demo = Path(__file__).resolve().parents[1] / "placectl" / "examples" / "demo_clean.csv"
    scene, placed, start = bundled_path("cover"), tmp_path / "placed.png", tmp_path / "start.png"
    script = (
        "import sys; from placectl.cli.app import main; "
        f"sys.exit(main(['scene', 'render', {str(scene)!r}, '-o', {str(placed)!r}]) "
        f"or main(['scene', 'render', {str(scene)!r}, '-o', {str(start)!r}, '--demo', {str(demo)!r}, '--json']))"
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert f"wrote {placed}" in proc.stderr and f"wrote {start}" in proc.stderr
    drawn = json.loads(proc.stdout)
    assert drawn["pose"] == "demo start" and drawn["held"] is True and drawn["part_pos_mm"][2] > 150 + 30
    for png in (placed, start):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert placed.read_bytes() != start.read_bytes()


def test_part_state_holds_the_part_with_the_gripper():
    config = SceneConfig()
    model = compile_scene(config)
    T = placed_part_pose(config)
    data = part_state(model, config, T, hold=True)
    tool = model.body("tool0").id
    T_tool0 = np.eye(4)
    T_tool0[:3, :3], T_tool0[:3, 3] = data.xmat[tool].reshape(3, 3), data.xpos[tool]
    assert T_tool0 @ config.T_tool0_part() == pytest.approx(T, abs=1e-9)
    assert data.xpos[model.body(PART).id] == pytest.approx(T[:3, 3])


def test_a_mesh_part_given_its_density_has_the_mass_of_its_volume(tmp_path):
    """2700 kg/m^3 (aluminium) over the 40 x 20 x 10 mm box: 21.6 g; a mass and a density together are refused."""
    dense = scene_copy(tmp_path, SCENES / "box_on_plate.yaml", ("mass: 0.03", "density: 2700"))
    report = check_path(dense)
    assert report.ok, report.problems
    assert report.part_mass_kg == pytest.approx(2700 * 0.04 * 0.02 * 0.01)
    both = scene_copy(
        tmp_path, SCENES / "box_on_plate.yaml", ("mass: 0.03", "mass: 0.03\n  density: 2700"), name="b.yaml"
    )
    assert "its 'mass' [kg] or its 'density' [kg/m^3], one of the two" in one_problem(both)
