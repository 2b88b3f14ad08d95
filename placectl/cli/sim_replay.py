"""What ``placectl simulate`` runs: a demonstration's encoded DMPs or a learned result's, in the nominal world
or in random worlds drawn from declared tolerances.

A learned result (``learn --out`` or ``result --out``, read by result_files.read_result_file) brings its
learned sequence, the cost's reference trajectory, the pre-check's target and where its jig stood; an
older document without them is replayed against its own plan and the demonstration's jig. The random
worlds are ``placectl.sim.worlds.validation_worlds(u, N, seed, 0)``: with a job's seed, tolerances and
``--worlds M`` they are the worlds its validation replayed.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from placectl.dmp.dmp import DmpSequence
from placectl.dmp.plan import Planner
from placectl.scenes.description import SceneDescription, default_scene
from placectl.sim.compliance import compliance_of
from placectl.sim.samples import SampleEvaluator
from placectl.sim.scene import JigPose, SceneConfig
from placectl.sim.worlds import WORLD_FIELDS, Uncertainty, describe_world, validation_worlds


@dataclass(frozen=True)
class Replay:
    """A DMP sequence to run: demo_pose (T, 6) the cost's reference [m, rad], target_end_pose (6,) the
    pre-check's target (None: the reference's end), jig_offset_m (3,) where the jig stands [m]."""

    sequence: DmpSequence
    demo_pose: np.ndarray
    target_end_pose: np.ndarray | None
    jig_offset_m: tuple[float, float, float]
    source: str
    compliant_s: float | None = None  # the compliant final approach the result was learned with
    scene_file: SceneDescription | None = None  # the scene (None: the cover and jig)

    def scene(self) -> SceneConfig:
        """The nominal scene of the replay: the jig where the job had it, the job's compliance, the sequence's TCP."""
        scene = self.scene_file or default_scene()
        jig = JigPose(scene.fixture_pos_m, scene.fixture_yaw_rad).moved(np.asarray(self.jig_offset_m))
        return SceneConfig(jig_pose=jig, scene=scene, compliance=compliance_of(self.compliant_s), tcp=self.sequence.tcp)


def replay_of_result(path: Path, jig_offset_m: tuple[float, float, float] | None) -> Replay:
    """The learned sequence of the result at ``path``; ``jig_offset_m`` None: the job's own jig offset."""
    from placectl.cli.result_files import read_result_file

    return replay_of_doc(read_result_file(path), str(path), jig_offset_m)


def replay_of_doc(doc, source: str, jig_offset_m: tuple[float, float, float] | None = None) -> Replay:
    """The learned sequence of a result document (schemas/result.py JobResult) named ``source`` (a path, a job);
    ``jig_offset_m`` None: the job's own jig offset."""
    from placectl.cli.result_files import learned_sequence_of

    seq = learned_sequence_of(doc, source)
    plan = Planner.for_sequence(seq).plan(with_acc=False).pos[0]
    demo_pose = doc.demo_pose if doc.demo_pose is not None and doc.demo_pose.shape == plan.shape else plan
    target = doc.target_end_pose if doc.target_end_pose is not None and doc.target_end_pose.shape == (6,) else None
    if jig_offset_m is None:
        jig_offset_m = tuple(doc.jig_offset_m) if doc.jig_offset_m is not None else (0.0, 0.0, 0.0)
    target = None if target is None else np.asarray(target)
    from placectl.schemas.convert_scene import description_of

    scene = None if doc.scene is None else description_of(doc.scene)
    return Replay(seq, np.asarray(demo_pose), target, jig_offset_m, source, doc.compliant_s, scene)


def run_in_worlds(evaluator: SampleEvaluator, replay: Replay, worlds: np.ndarray | None) -> list:
    """The replay's SampleResults, one per world of ``worlds`` (N, 6), or one nominal when None."""
    seq = replay.sequence
    n = 1 if worlds is None else worlds.shape[0]
    weights = np.repeat(seq.weights()[None], n, axis=0)
    goals = np.repeat(seq.goals()[None], n, axis=0)
    return evaluator.evaluate(seq, replay.demo_pose, weights, goals, replay.target_end_pose, worlds)


def world_row(i: int, world: np.ndarray, r) -> dict:
    """One world's row: its number, its perturbation (in words and by field), placed, why not, peak force, cost."""
    return {
        "world": i,
        "perturbation": describe_world(world),
        **{name: float(v) for name, v in zip(WORLD_FIELDS, world)},
        "placed": r.placed,
        "reason": r.reason,
        "peak_force_n": r.peak_force_n,
        "cost": r.cost,
    }


def world_rows(uncertainty: Uncertainty, n: int, seed: int, evaluator: SampleEvaluator, replay: Replay) -> dict:
    """The replay in ``n`` random worlds: placed share and one row per world (its perturbation, placed,
    why not, peak force, cost)."""
    worlds = validation_worlds(uncertainty, n, seed, 0)
    results = run_in_worlds(evaluator, replay, worlds)
    rows = [world_row(i, w, r) for i, (w, r) in enumerate(zip(worlds, results))]
    return {
        "source": replay.source,
        "placed_share": sum(r.placed for r in results) / n,
        "worlds": n,
        "seed": seed,
        "jig_offset_m": list(replay.jig_offset_m),
        "rows": rows,
    }


def print_world_rows(out: dict) -> None:
    placed = sum(row["placed"] for row in out["rows"])
    print(f"placed in {placed} of {out['worlds']} worlds (placed share {out['placed_share']:.2f}), seed {out['seed']}")
    for row in out["rows"]:
        outcome = "placed" if row["placed"] else f"not placed: {row['reason']}"
        print(f"{row['world']:4d}  {row['perturbation']}  peak {row['peak_force_n']:5.1f} N  {outcome}")
