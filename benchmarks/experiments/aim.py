"""Can aiming alone widen the jig's capture? The compliant fits aimed off sideways, or tilted, in fresh worlds.

capture.py shows the fits place only with the jig within about +-1.2 mm in x. A program that does not know
where the jig is might still place more often if it aimed its final approach to one side (the part meeting
a rail's side rather than its square top) or tilted the part so one edge goes in first. Here the encoder's
fit of each of robust.py's demonstrations (noisy, partial, shifted, seeds 0..n-1; the compliant final
approach) is replayed with the last two DMP goals moved, in the same ``--worlds`` fresh worlds at the
tolerance:

- ``--mode offset``: both goals moved by dx, dy in {-1.5, 0, 1.5} mm (the jig's x and y);
- ``--mode tilt``: both goals moved by dx in {-1, 0, 1} mm and the approach goal (the second to last)
  tilted by {-3, 0, 3} deg about y (one x edge of the part lower).

Prints the placed share of each move, averaged over the fits, and the mean of each fit's best move (what
a search that found the best move for every fit would reach).

    python benchmarks/experiments/aim.py --mode offset --seeds 5 --worlds 20 --processes 2
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import sys

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

MOVES = {
    "offset": [(dx, dy, 0.0) for dx in (-1.5, 0.0, 1.5) for dy in (-1.5, 0.0, 1.5)],
    "tilt": [(dx, 0.0, dp) for dx in (-1.0, 0.0, 1.0) for dp in (-3.0, 0.0, 3.0)],
}
VALIDATION_SEED = 12345


def one_fit(args: tuple) -> dict:
    variant, seed, tolerance, mode, m, compliant_s = args
    sys.path.insert(0, os.path.dirname(__file__))
    from robust import _tolerance

    from placectl.dmp.plan import Planner
    from placectl.dmp.synthetic import write_demo
    from placectl.schemas.options import JobOptions
    from placectl.search.job import run_job, spec_from_options
    from placectl.sim.demo_gen import generate
    from placectl.sim.rollout import Simulator
    from placectl.sim.worlds import validation_worlds

    demo = generate(variant, np.random.default_rng(seed))
    data = write_demo(demo.t_s, demo.pose, fmt="ur", rng=np.random.default_rng(seed), quirks={"flip"})
    options = JobOptions(
        seed=seed,
        jig_offset_m=tuple(float(v) for v in demo.jig_offset_m),
        jig_tolerance=_tolerance(tolerance),
        budget=1,
        validation_worlds=0,
        compliant_s=compliant_s,
    )
    spec = spec_from_options(options)
    problem = run_job(data, spec).problem
    seq, simulator = problem.sequence, Simulator(problem.scene)
    worlds = validation_worlds(spec.robust.uncertainty, m, VALIDATION_SEED, 0)
    weights, planner = seq.weights(), Planner.for_sequence(seq)
    shares = {}
    for dx, dy, dp in MOVES[mode]:
        goals = seq.goals().copy()
        goals[-2:, 0] += dx / 1000
        goals[-2:, 1] += dy / 1000
        goals[-2, 4] += np.radians(dp)
        pose = planner.plan(weights[None], goals[None], with_acc=False).pos[0]
        shares[(dx, dy, dp)] = sum(simulator.run(pose, seq.dt_s, w).placed for w in worlds) / m
    return {"variant": variant, "seed": seed, "shares": shares}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mode", choices=sorted(MOVES), default="offset")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--worlds", type=int, default=20)
    parser.add_argument("--tolerance", default="2,0.5,1")
    parser.add_argument("--compliant-s", type=float, default=3.5)
    parser.add_argument("--processes", type=int, default=2)
    args = parser.parse_args(argv)
    jobs = [
        (v, s, args.tolerance, args.mode, args.worlds, args.compliant_s)
        for v in ("noisy", "partial", "shifted")
        for s in range(args.seeds)
    ]
    with mp.get_context("spawn").Pool(args.processes) as pool:
        rows = pool.map(one_fit, jobs)
    print(f"{args.mode}: {len(rows)} compliant fits, {args.worlds} fresh worlds at {args.tolerance} each")
    print("| dx [mm] | dy [mm] | tilt [deg] | placed (mean over the fits) |\n|---|---|---|---|")
    for move in MOVES[args.mode]:
        share = np.mean([r["shares"][move] for r in rows])
        print(f"| {move[0]:+g} | {move[1]:+g} | {move[2]:+g} | {100 * share:.0f}% |")
    best = np.mean([max(r["shares"].values()) for r in rows])
    unmoved = np.mean([r["shares"][(0.0, 0.0, 0.0)] for r in rows])
    print(f"each fit's best move: {100 * best:.0f}% on average (unmoved: {100 * unmoved:.0f}%)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
