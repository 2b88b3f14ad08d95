"""Can aiming alone widen the jig's capture? The compliant fits aimed off sideways, or tilted, in fresh worlds.

capture.py shows the fits place only with the jig within about +-1.2 mm in x. A program that does not know
where the jig is might still place more often if it aimed its final approach to one side (the part meeting
a rail's side rather than its square top) or tilted the part so one edge goes in first. Here the encoder's
fit of each of robust.py's demonstrations (noisy, partial, shifted, seeds 0..n-1; the compliant final
approach) is replayed with the last two DMP goals moved, in the same ``--worlds`` fresh worlds at the
tolerance:

- ``--mode offset``: both goals moved by dx, dy in {-1.5, 0, 1.5} mm (the jig's x and y);
- ``--mode tilt``: both goals moved by dx in {-1, 0, 1} mm and the approach goal (the second to last)
  tilted by {-3, 0, 3} deg about y (one x edge of the part lower);
- ``--mode located``: no move, but the whole plan shifted by where each world's jig really is, in x only
  or in x and y, exactly or with a measuring error uniform within +-0.2 or +-0.5 mm: an oracle for what a
  program that locates the jig before it places (a touch-off) could reach, not something a program does.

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
    # located: (axes located, measuring error half-width [mm], unused)
    "located": [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (1.0, 0.2, 0.0), (1.0, 0.5, 0.0), (2.0, 0.0, 0.0), (2.0, 0.2, 0.0)],
}
HEADERS = {
    "offset": "| dx [mm] | dy [mm] | tilt [deg] |",
    "tilt": "| dx [mm] | dy [mm] | tilt [deg] |",
    "located": "| axes located (1: x, 2: x and y) | error within [mm] | - |",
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
    fit_pose = planner.plan(weights[None], seq.goals()[None], with_acc=False).pos[0]
    shares = {}
    for move in MOVES[mode]:
        if mode == "located":
            shares[move] = located_share(simulator, fit_pose, seq.dt_s, worlds, *move[:2], seed)
            continue
        dx, dy, dp = move
        goals = seq.goals().copy()
        goals[-2:, 0] += dx / 1000
        goals[-2:, 1] += dy / 1000
        goals[-2, 4] += np.radians(dp)
        pose = planner.plan(weights[None], goals[None], with_acc=False).pos[0]
        shares[move] = sum(simulator.run(pose, seq.dt_s, w).placed for w in worlds) / m
    return {"variant": variant, "seed": seed, "shares": shares}


def located_share(
    simulator, pose: np.ndarray, dt_s: float, worlds: np.ndarray, axes: float, error_mm: float, seed: int
) -> float:
    """The fit's plan ``pose`` (T, 6) shifted, world by world, by the jig's true base-frame offset in x (axes 1)
    or x and y (axes 2), plus a measuring error uniform within +-error_mm (its own generator per fit)."""
    rng = np.random.default_rng(seed)
    n_axes = int(axes)
    placed = 0
    for world in worlds:
        shifted = pose.copy()
        if n_axes:
            shifted[:, :n_axes] += world[:n_axes] + rng.uniform(-1, 1, n_axes) * error_mm / 1000
        placed += simulator.run(shifted, dt_s, world).placed
    return placed / len(worlds)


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
    print(f"{HEADERS[args.mode]} placed (mean over the fits) |\n|---|---|---|---|")
    for move in MOVES[args.mode]:
        share = np.mean([r["shares"][move] for r in rows])
        print(f"| {move[0]:+g} | {move[1]:+g} | {move[2]:+g} | {100 * share:.0f}% |")
    best = np.mean([max(r["shares"].values()) for r in rows])
    unmoved = np.mean([r["shares"][(0.0, 0.0, 0.0)] for r in rows])  # located: nothing located
    print(f"each fit's best move: {100 * best:.0f}% on average (unmoved: {100 * unmoved:.0f}%)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
