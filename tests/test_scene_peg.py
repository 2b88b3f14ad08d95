"""The bundled peg-in-hole scene (placectl/scenes/data/peg/): it compiles and steps cleanly, a generated clean
demonstration places when encoded, the same movement 1 mm off the hole does not, and a peg resting on the
hole's chamfer is not captured."""

from __future__ import annotations

import shutil

import mujoco
import numpy as np
import pytest
import yaml

from placectl.dmp.pipeline import encode_demo
from placectl.dmp.plan import Planner
from placectl.dmp.synthetic import write_demo
from placectl.errors import PlaceError
from placectl.scenes.description import bundled_path, bundled_scene, load_scene
from placectl.schemas.convert_dmp import sequence_from_model
from placectl.schemas.encode import EncodeOptions
from placectl.sim.demo_gen import generate
from placectl.sim.evaluate import evaluate_final_state
from placectl.sim.rollout import Simulator
from placectl.sim.scene import PART, WELD, SceneConfig

PEG_HALF_M = 0.020  # the peg's frame is at its centre, 40 mm long
HOLE_M = (0.00625, 0.020, 0.0005)  # the hole's radius, depth, chamfer (benchmarks/experiments/peg_block.py)


@pytest.fixture(scope="module")
def simulator() -> Simulator:
    return Simulator(SceneConfig(scene=bundled_scene("peg")))


def _peg_at(sim: Simulator, pos_in_fixture_m) -> mujoco.MjData:
    """A state with the gripper open and the peg upright at pos_in_fixture_m (3,) [m, F], its frame at its centre."""
    m = sim.model
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    d.eq_active[m.equality(WELD).id] = 0
    adr = m.joint(PART).qposadr[0]
    d.qpos[adr : adr + 3] = sim.config.jig_pose.T_base_jig()[:3, :3] @ pos_in_fixture_m + sim.config.jig_pose.pos_m
    d.qpos[adr + 3 : adr + 7] = sim.config.jig_pose.quat_wxyz()
    mujoco.mj_forward(m, d)
    return d


def test_the_peg_rests_in_the_hole_for_a_second_without_warnings(simulator):
    m = simulator.model
    d = _peg_at(simulator, np.array([0.0, 0.0, PEG_HALF_M]))
    for _ in range(int(round(1.0 / m.opt.timestep))):
        mujoco.mj_step(m, d)
    assert [w.number for w in d.warning] == [0] * len(d.warning)
    evaluation = evaluate_final_state(m, d, simulator.config, 0.0, simulator.config.scene.force_bound_n)
    assert evaluation.placed, evaluation.reason
    assert np.abs(evaluation.pose_error[:3]).max() < 0.0003  # settled on the hole's bottom, within its clearance


def test_a_generated_clean_demonstration_places_when_encoded(simulator):
    g = generate("clean", np.random.default_rng(3), scene=simulator.config, simulator=simulator)  # refuses a miss
    encoded = encode_demo(write_demo(g.t_s, g.pose, fmt="ur"), EncodeOptions())
    seq = sequence_from_model(encoded.sequence)
    outcome = simulator.run(Planner.for_sequence(seq).plan(with_acc=False).pos[0], seq.dt_s)
    assert outcome.placed, outcome.evaluation.reason
    assert outcome.warnings == 0
    assert outcome.evaluation.peak_force_n < 0.5 * simulator.config.scene.force_bound_n


def test_the_operator_movement_1_mm_off_the_hole_does_not_place(simulator, tmp_path):
    source = bundled_path("peg")
    for f in source.parent.glob("*.xml"):
        shutil.copy(f, tmp_path / f.name)
    doc = yaml.safe_load(source.read_text())
    keys = [doc["operator"]["start"], *doc["operator"]["moves"]]
    for key in keys:
        key["pos"][0] += 1.0  # mm: every keyframe, so the peg comes down 1 mm beside the hole's axis
    (tmp_path / "scene.yaml").write_text(yaml.safe_dump(doc))
    shifted = SceneConfig(scene=load_scene(tmp_path / "scene.yaml"))
    with pytest.raises(PlaceError, match="did not place the part.*peak contact force"):
        generate("clean", np.random.default_rng(3), scene=shifted, simulator=simulator)


def test_a_peg_resting_on_the_chamfer_is_not_captured(simulator):
    m = simulator.model
    radius_m, depth_m, chamfer_m = HOLE_M
    dx_m = 0.0006  # the peg's edge at 6.6 mm from the axis: on the 45 deg chamfer (6.25 .. 6.75 mm)
    on_slope_m = depth_m - chamfer_m + (0.006 + dx_m - radius_m) - 0.00002  # 0.02 mm into the slope
    d = _peg_at(simulator, np.array([dx_m, 0.0, on_slope_m + PEG_HALF_M]))
    touching = {m.geom(int(g)).name for pair in zip(d.contact.geom1, d.contact.geom2) for g in pair}
    assert any("block_chamfer" in name for name in touching)
    evaluation = evaluate_final_state(m, d, simulator.config, 0.0, simulator.config.scene.force_bound_n)
    assert not evaluation.captured
    assert "not down in the hole" in evaluation.reason
