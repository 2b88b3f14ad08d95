"""Touch-offs (placectl/sim/locate.py, the bundled cover_located scene): the laws of a probe, what it reads in
worlds whose jig is off, that a located program places where the same program unlocated misses, that the
nominal world is bit for bit the unlocated one, the scene check of a probe that meets nothing, and the
URScript a located result exports (movel only; servoj and joint files refused in one line)."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest
from test_export import body_commands, export, exported, one_error_line

from placectl.cli.app import main
from placectl.dmp.pipeline import encode_demo
from placectl.scenes.description import bundled_path, bundled_scene, load_scene
from placectl.search.job import THESIS_SPEC, problem_of
from placectl.sim.locate import first_reach, line_start_index, probe_part_poses
from placectl.sim.rollout import Simulator
from placectl.sim.scene import SceneConfig
from placectl.sim.scene_check import check_scene

EXAMPLES = Path(__file__).resolve().parents[1] / "placectl" / "examples"


@pytest.fixture(scope="module")
def located() -> Simulator:
    return Simulator(SceneConfig(scene=bundled_scene("cover_located")))


@pytest.fixture(scope="module")
def plan():
    """The clean demonstration's fit, planned (tool poses (T, 6), dt_s)."""
    from placectl.dmp.plan import Planner

    seq = problem_of(encode_demo((EXAMPLES / "demo_clean.csv").read_bytes(), THESIS_SPEC.encode), THESIS_SPEC).sequence
    return Planner.for_sequence(seq).plan(with_acc=False).pos[0], seq.dt_s


def read_in(sim: Simulator, world) -> tuple:
    world = np.asarray(world, dtype=float)
    sim.worlds.apply(world)
    try:
        return sim.locator.offsets_m(world)
    finally:
        sim.worlds.restore()


def test_a_probe_comes_down_holds_and_moves_along_its_axis_at_its_speed(located: Simulator) -> None:
    for probe in located.locator.probes:
        T = probe_part_poses(probe)
        start = line_start_index(probe)
        np.testing.assert_allclose(T[0, :3, 3] - probe.T_fixture_start[:3, 3], [0, 0, probe.lift_m], atol=1e-12)
        np.testing.assert_allclose(T[start, :3, 3], probe.T_fixture_start[:3, 3], atol=1e-12)
        step = np.diff(T[start:, :3, 3], axis=0)
        np.testing.assert_allclose(step[:, probe.axis], probe.direction * probe.speed_m_s * 0.008, rtol=1e-12)
        assert np.abs(np.delete(step, probe.axis, axis=1)).max() < 1e-15
        assert abs(T[-1, probe.axis, 3] - T[start, probe.axis, 3]) == pytest.approx(probe.travel_m, rel=1e-9)
    assert first_reach(np.array([0.0, 4.9, 5.0, 7.0, 1.0]), 5.0) == 2 and first_reach(np.zeros(3), 5.0) is None


def test_the_probes_read_where_the_jig_stands_in_x_and_y(located: Simulator) -> None:
    assert read_in(located, [0, 0, 0, 0, 1, 1]) == (0.0, 0.0)  # the calibration itself
    rng = np.random.default_rng(4)
    errors = []
    for _ in range(8):
        world = [*rng.uniform(-0.003, 0.003, 2), rng.uniform(-0.001, 0.001), rng.uniform(-0.0175, 0.0175), 1, 1]
        errors.append(np.subtract(read_in(located, world), world[:2]))
    assert np.abs(errors).max() < 0.0005, np.round(np.array(errors) * 1e3, 3)  # mm: within half a millimetre


def test_a_located_program_places_where_the_same_program_unlocated_misses(located: Simulator, plan) -> None:
    pose, dt_s = plan
    off = np.array([0.002, -0.0015, 0.0, 0.0, 1.0, 1.0])  # the jig 2 mm off in x: past the rails' play
    unlocated = Simulator(SceneConfig(scene=bundled_scene("cover")))
    assert unlocated.run(pose, dt_s).placed and located.run(pose, dt_s).placed
    assert not unlocated.run(pose, dt_s, off).placed
    outcome = located.run(pose, dt_s, off)
    assert outcome.placed, outcome.evaluation.reason
    assert np.allclose(outcome.located_m, off[:2], atol=5e-4), outcome.located_m


def test_the_nominal_world_is_bit_for_bit_the_unlocated_one(located: Simulator, plan) -> None:
    pose, dt_s = plan
    a = located.run(pose, dt_s)
    b = Simulator(SceneConfig(scene=bundled_scene("cover"))).run(pose, dt_s)
    assert a.located_m == (0.0, 0.0) and b.located_m is None
    for name in ("q_rad", "tool_pos_m", "tool_quat"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    for field in dataclasses.fields(a.evaluation):
        x, y = getattr(a.evaluation, field.name), getattr(b.evaluation, field.name)
        assert np.array_equal(x, y) if isinstance(x, np.ndarray) else x == y, field.name


def test_a_probe_that_meets_nothing_is_a_one_line_scene_problem(tmp_path: Path) -> None:
    source = bundled_path("cover_located")
    for name in ("part.xml", "fixture.xml"):
        (tmp_path / name).write_bytes((source.parent / name).read_bytes())
    text = source.read_text().replace("      travel: 0.016\n", "      travel: 0.002\n", 1)
    (tmp_path / "scene.yaml").write_text(text)
    report = check_scene(load_scene(tmp_path / "scene.yaml"))
    assert len(report.problems) == 1, report.problems
    assert re.search(r"scene\.yaml: field locate: the x probe meets nothing within its travel", report.problems[0])
    assert "\n" not in report.problems[0] and "expected a probe that starts clear" in report.problems[0]


def test_a_located_result_exports_touch_offs_then_shifted_movel_waypoints_only(capsys, tmp_path: Path) -> None:
    out = tmp_path / "learned"
    scene = bundled_path("cover_located")
    code = main(["learn", str(EXAMPLES / "demo_clean.csv"), "--scene", str(scene), "--budget", "1", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    capsys.readouterr()
    script = exported(capsys, tmp_path, out / "result.json", "--format", "urscript", "--motion", "movel")
    statements = body_commands(script)  # the def/end layout and the while/if blocks balance
    assert [s.strip() for s in statements].count("zero_ftsensor()") == 2
    for axis in ("x", "y"):
        assert re.search(rf"^  placectl_off_{axis} = 1 \* \(placectl_travel - 0\.0071\d+\)$", script, re.M), axis
    assert "placectl_shift = p[placectl_off_x * 1.00000000 + placectl_off_y * 0.00000000," in script
    moves = [s for s in statements if s.strip().startswith("movel(")]
    shifted = [s for s in moves if "placectl_shift" in s]
    assert len(moves) == 8 + len(shifted) and len(shifted) > 10  # 4 moves per touch-off, then the program
    assert "movej(" not in script and script.index("placectl_shift = ") < script.index(shifted[0])
    for args in (("--format", "urscript"), ("--format", "joints-csv"), ("--format", "json")):
        code, _, err = export(capsys, "--result", str(out / "result.json"), *args, "-o", str(tmp_path / "x"))
        assert code == 3 and "finds its fixture first" in one_error_line(err), (args, err)
        assert not (tmp_path / "x").exists()


def test_cover_located_is_the_cover_with_touch_offs() -> None:
    """Its part and fixture files are the cover's, byte for byte, and its document the cover's plus `locate`."""
    cover, located = bundled_path("cover").parent, bundled_path("cover_located").parent
    for name in ("part.xml", "fixture.xml"):
        assert (located / name).read_bytes() == (cover / name).read_bytes(), name
    a, b = bundled_scene("cover"), bundled_scene("cover_located")
    assert not a.locate and [p.axis for p in b.locate] == [0, 1]
    for field in ("fixture_pos_m", "fixture_yaw_rad", "gripper_tcp", "margins", "force_bound_n", "operator"):
        assert getattr(a, field) == getattr(b, field), field
