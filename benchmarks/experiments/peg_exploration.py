"""The peg's capture window against the search's exploration: `placectl learn`'s job with CMA-ES's sigma0 scaled.

The peg in its hole (placectl/scenes/data/peg/) places only within about +-0.75 mm of the hole's axis. The
search explores the goals with appendix E's g_sigma, 10 mm (and 0.01 rad), which is 13 times that. A noisy
demonstration that misses by a little is then out of the search's reach. This runs the job as
``placectl learn --scene .../peg/scene.yaml --iterations N`` does (the user defaults, CMA-ES), with CMA-ES's
initial step ``sigma0`` (in units of that scale; the CLI's is 1) set per run. Prints placed, best cost,
rollouts and the first placing rollout per (demonstration, sigma0).

    python benchmarks/experiments/peg_exploration.py --seeds 0 1 --sigma0 1 0.25 0.1 --iterations 30
"""

from __future__ import annotations

import argparse
import functools
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402


def one_run(variant: str, seed: int, sigma0: float, iterations: int, subspace: str = "goals") -> dict:
    from placectl.dmp.synthetic import write_demo
    from placectl.scenes.description import bundled_scene
    from placectl.schemas.convert_scene import scene_bundle_model
    from placectl.schemas.options import JobOptions
    from placectl.search import job
    from placectl.search.optimizers import make_optimizer
    from placectl.sim.demo_gen import generate
    from placectl.sim.scene import SceneConfig

    scene = bundled_scene("peg")
    demo = generate(variant, np.random.default_rng(seed), SceneConfig(scene=scene))
    options = JobOptions(
        iterations=iterations,
        seed=0,
        scene=scene_bundle_model(scene),
        jig_offset_m=demo.jig_offset_m,
        subspace=subspace,
    )
    job.make_optimizer = functools.partial(make_optimizer, sigma0=sigma0)  # the job's optimiser, sigma0 scaled
    try:
        result = job.run_job(write_demo(demo.t_s, demo.pose, fmt="ur"), job.spec_from_options(options)).result
    finally:
        job.make_optimizer = make_optimizer
    return {
        "variant": variant,
        "seed": seed,
        "sigma0": sigma0,
        "placed": result.placed,
        "best_cost": result.best_cost,
        "rollouts": result.rollouts,
        "first_placed_rollout": result.first_placed_rollout,
        "reason": result.best_reason,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variant", default="noisy")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--sigma0", type=float, nargs="+", default=[1.0, 0.25, 0.1])
    parser.add_argument("--iterations", type=int, default=30)
    parser.add_argument("--subspace", default="goals", choices=["all", "goals", "last"])
    args = parser.parse_args()
    for seed in args.seeds:
        for sigma0 in args.sigma0:
            r = one_run(args.variant, seed, sigma0, args.iterations, args.subspace)
            print(
                f"{r['variant']} seed {seed} sigma0 {sigma0:g} {args.subspace}: placed {r['placed']}, "
                f"best cost {r['best_cost']:.3f}, "
                f"{r['rollouts']} rollouts, first placed at {r['first_placed_rollout']} {r['reason']}",
                flush=True,
            )


if __name__ == "__main__":
    main()
