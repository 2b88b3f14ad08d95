"""A learner's job state survives its checkpoint: the search, the problem and the encoder's fit check."""

from __future__ import annotations

from importlib.resources import files

import numpy as np

from placectl.dmp.pipeline import encode_demo
from placectl.learner.job_state import JobState, checkpoint_bytes, restore
from placectl.schemas.jobs import ClaimedJob
from placectl.schemas.options import JobOptions
from placectl.search.job import encode_options_of, new_run, problem_of, spec_from_options


def test_the_fit_check_is_kept_in_the_checkpoint_and_restored_with_the_run():
    spec = spec_from_options(JobOptions(seed=3))
    data = (files("placectl.examples") / "demo_clean.csv").read_bytes()
    encoded = encode_demo(data, encode_options_of(spec))
    problem = problem_of(encoded, spec)
    state = JobState(problem, new_run(problem, spec), None, encoded.fit)
    blob = checkpoint_bytes("job-0123456789ab", state, None)
    claimed = ClaimedJob(
        job_id="job-0123456789ab",
        demo=data,
        filename="demo_clean.csv",
        options=JobOptions(seed=3),
        checkpoint=blob,
        checkpoint_iteration=0,
        lease_s=30.0,
        claims=2,
    )
    back = restore(claimed, None)
    assert back is not None and back.fit == encoded.fit and back.fit.met
    assert back.run.iteration == state.run.iteration and back.problem.target_end_pose.tolist() == (
        problem.target_end_pose.tolist()
    )
    old = checkpoint_bytes("job-0123456789ab", JobState(problem, state.run, None), None)  # no fit: None back
    assert restore(claimed.model_copy(update={"checkpoint": old}), None).fit is None


def test_a_refused_checkpoint_makes_the_job_start_again_and_says_why(capsys) -> None:
    """Tampered, another job's, signed with another key, or of another search configuration: restore() logs one
    line with the reason and returns None (the learner then starts the job from the beginning, same seed)."""
    from placectl.search.checkpoint import dumps, loads

    spec = spec_from_options(JobOptions(seed=3, optimizer="cma"))
    data = (files("placectl.examples") / "demo_clean.csv").read_bytes()
    encoded = encode_demo(data, encode_options_of(spec))
    problem = problem_of(encoded, spec)
    state = JobState(problem, new_run(problem, spec), None, encoded.fit)
    blob = checkpoint_bytes("job-0123456789ab", state, b"k")
    claimed = ClaimedJob(
        job_id="job-0123456789ab",
        demo=data,
        filename="demo_clean.csv",
        options=JobOptions(seed=3, optimizer="cma"),
        checkpoint=blob,
        checkpoint_iteration=0,
        lease_s=30.0,
        claims=2,
    )
    assert restore(claimed, b"k") is not None
    capsys.readouterr()
    flipped = bytearray(blob)
    flipped[-100] ^= 4
    doc = loads(blob)
    doc["run"]["config"]["popsize"] = 11
    other_config = dumps(doc, b"k")
    doc = loads(blob)
    doc["problem"]["rollout"]["target_end_pose"]["dtype"] = "object"
    object_array = dumps(doc, b"k")
    doc = loads(blob)
    weights = doc["problem"]["rollout"]["sequence"]["segments"][0]["weights"]
    as_f32 = np.frombuffer(weights["data"], "<f8").astype("<f4")
    weights.update(dtype="float32", data=as_f32.tobytes())  # the wire model takes float32: not canonical here
    float32_weights = dumps(doc, b"k")
    cases = {
        bytes(flipped): "signature does not match",
        checkpoint_bytes("job-ffffffffffff", state, b"k"): "not of job-0123456789ab",
        checkpoint_bytes("job-0123456789ab", state, b"other"): "signature does not match",
        checkpoint_bytes("job-0123456789ab", state, None): "not signed",
        other_config: "search configuration",
        object_array: "target_end_pose",
        float32_weights: "not the canonical form",
    }
    for checkpoint, reason in cases.items():
        assert restore(claimed.model_copy(update={"checkpoint": checkpoint}), b"k") is None
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and "refused" in lines[0] and reason in lines[0], lines
        assert "starting again from the beginning" in lines[0]


def test_a_job_on_another_scene_with_a_moved_jig_restores_its_problem_exactly() -> None:
    """The Problem crosses the checkpoint as its wire form (scene file bundle, jig pose, compliance, TCP)."""
    from placectl.learner.job_state import read_checkpoint
    from placectl.scenes.description import bundled_scene
    from placectl.schemas.convert_problem import problem_to_model
    from placectl.schemas.convert_scene import scene_bundle_model
    from placectl.schemas.problem import canonical_bytes
    from placectl.search.problem_state import SHARED
    from placectl.sim.rollout_problem import RolloutProblem

    options = JobOptions(scene=scene_bundle_model(bundled_scene("peg")), jig_offset_m=(0.01, -0.005, 0.0))
    spec = spec_from_options(options)
    data = (files("placectl.examples") / "demo_clean.csv").read_bytes()
    problem = problem_of(encode_demo(data, encode_options_of(spec)), spec)
    state = JobState(problem, new_run(problem, spec), None)
    back = read_checkpoint(checkpoint_bytes("job-0123456789ab", state, None), None, "job-0123456789ab").problem

    def wire(p):
        return canonical_bytes(problem_to_model(RolloutProblem(**{n: getattr(p, n) for n in SHARED})))

    assert back.scene == problem.scene and wire(back) == wire(problem)
    assert back.scene.scene.bundle.digest == bundled_scene("peg").bundle.digest
