"""Wall time of single rollouts, per scene: what PLACE_LEARNER_ROLLOUT_TIMEOUT_S's default is derived from.

    python benchmarks/rollout_wall.py [--samples 12] [--busy 1]

For each case (the bundled examples in the default cover-and-jig scene; a generated clean demonstration
in the bundled peg and clip scenes) it times ``--samples`` perturbed samples of the encoded fit, one
rollout per call (the sim worker's path: plan, pre-check, simulate, cost), and prints the median and
the largest wall time per simulated rollout. ``--busy N`` runs N busy-loop processes meanwhile (a
loaded machine: every core simulating). Samples the pre-check refuses are not simulated and not counted.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import time
from dataclasses import replace
from importlib.resources import files

import numpy as np

from placectl.dmp.pipeline import encode_demo
from placectl.dmp.synthetic import write_demo
from placectl.scenes.description import bundled_scene
from placectl.search.job import THESIS_SPEC, encode_options_of, problem_of
from placectl.search.local_eval import LocalEvaluator
from placectl.search.params import ParamLayout
from placectl.sim.demo_gen import generate
from placectl.sim.rollout import Simulator
from placectl.sim.scene import SceneConfig


def spin(stop_at_s: float) -> None:
    while time.time() < stop_at_s:
        pass


def cases():
    for name in ("demo_partial.csv", "demo_noisy.csv", "demo_clean.csv"):
        yield f"cover, {name}", files("placectl").joinpath(f"examples/{name}").read_bytes(), None
    for scene_name in ("peg", "clip"):
        config = SceneConfig(scene=bundled_scene(scene_name))
        g = generate("clean", np.random.default_rng(3), scene=config, simulator=Simulator(config))
        yield f"{scene_name}, generated clean", write_demo(g.t_s, g.pose, fmt="ur"), scene_name


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=12)
    parser.add_argument("--busy", type=int, default=0, help="busy-loop processes meanwhile")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    print(f"{'case':32s} {'simulated':>9s} {'median s':>9s} {'max s':>7s}   ({args.busy} busy processes)")
    for label, data, scene_name in cases():
        spec = THESIS_SPEC if scene_name is None else replace(THESIS_SPEC, scene=bundled_scene(scene_name))
        problem = problem_of(encode_demo(data, encode_options_of(spec)), spec)
        evaluate = LocalEvaluator(problem)
        layout = ParamLayout.of(problem.sequence)
        theta0 = layout.initial(problem.sequence)
        busy = [mp.Process(target=spin, args=(time.time() + 600,)) for _ in range(args.busy)]
        for p in busy:
            p.start()
        walls = []
        try:
            for _ in range(args.samples):
                theta = theta0 + rng.standard_normal(layout.size) * layout.sigma(0.02, 0.005)
                w, g = layout.unflatten(theta[None])
                t0 = time.perf_counter()
                (result,) = evaluate(w, g)
                if result.executed:
                    walls.append(time.perf_counter() - t0)
        finally:
            for p in busy:
                p.terminate()
                p.join()
        med = f"{np.median(walls):9.3f}" if walls else "        -"
        top = f"{max(walls):7.3f}" if walls else "      -"
        print(f"{label:32s} {len(walls):9d} {med} {top}")


if __name__ == "__main__":
    main()
