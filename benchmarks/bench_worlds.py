"""What one world costs: applying a world to the compiled model (and restoring it) against compiling the
scene of that cell, and against one rollout.

Three timings, side by side in one run (medians over ``--repeats``):

1. ``WorldModel.apply`` + ``restore`` of a world that moves the jig, scales friction and the part's mass
   (two ``mj_setConst`` calls: the mass changes the constraints' scaling);
2. the same without the mass change (no ``mj_setConst``);
3. the baseline: ``compile_scene(SceneConfig(jig_pose=moved))``, what building the world by compiling
   would cost; and one nominal rollout of the hook-then-turn trajectory, and one in a world.

Prints each as µs and as a ratio to the compile and to the rollout. ``--json`` prints the figures.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_util import median_s  # noqa: E402 - benchmarks/ on the path first

from placectl.sim.placement_path import operator_keyframes, part_poses_in_jig, sample_keyframes, tool_poses  # noqa: E402
from placectl.sim.rollout import Simulator  # noqa: E402
from placectl.sim.scene import SceneConfig, compile_scene  # noqa: E402
from placectl.sim.world_model import moved_jig  # noqa: E402

DT_S = 0.008
WORLD = np.array([0.0015, -0.001, 0.0003, math.radians(0.8), 1.2, 0.85])
WORLD_NO_MASS = np.array([0.0015, -0.001, 0.0003, math.radians(0.8), 1.2, 1.0])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=50)
    parser.add_argument("--rollouts", type=int, default=5)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    sim = Simulator()
    geo = sim.config.scene
    keys = operator_keyframes(geo)
    traj = tool_poses(
        sim.config.jig_pose,
        part_poses_in_jig(geo, sample_keyframes(keys, np.arange(0.0, keys[-1].t_s + 1.0 + 1e-9, DT_S))),
    )
    moved = SceneConfig(jig_pose=moved_jig(sim.config.jig_pose, WORLD))

    def apply_restore(world=WORLD) -> None:
        sim.worlds.apply(world)
        sim.worlds.restore()

    figures = {
        "apply_restore_us": median_s(apply_restore, args.repeats) * 1e6,
        "apply_restore_no_mass_us": median_s(lambda: apply_restore(WORLD_NO_MASS), args.repeats) * 1e6,
        "compile_us": median_s(lambda: compile_scene(moved), max(5, args.repeats // 5)) * 1e6,
        "rollout_nominal_us": median_s(lambda: sim.run(traj, DT_S), args.rollouts) * 1e6,
        "rollout_in_world_us": median_s(lambda: sim.run(traj, DT_S, WORLD), args.rollouts) * 1e6,
    }
    figures["apply_over_compile"] = figures["apply_restore_us"] / figures["compile_us"]
    figures["apply_over_rollout"] = figures["apply_restore_us"] / figures["rollout_nominal_us"]
    figures["world_rollout_over_nominal"] = figures["rollout_in_world_us"] / figures["rollout_nominal_us"]
    if args.json:
        print(json.dumps(figures, indent=2))
        return 0
    print(f"{'what':<44}{'median':>12}{'/ compile':>12}{'/ rollout':>12}")
    for key, label in (
        ("apply_restore_us", "apply + restore a world (jig, friction, mass)"),
        ("apply_restore_no_mass_us", "apply + restore, mass unchanged"),
        ("compile_us", "baseline: compile the scene of that cell"),
        ("rollout_nominal_us", "one rollout, nominal"),
        ("rollout_in_world_us", "one rollout in the world"),
    ):
        us = figures[key]
        print(f"{label:<44}{us:>10.0f}us{us / figures['compile_us']:>12.3f}{us / figures['rollout_nominal_us']:>12.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
