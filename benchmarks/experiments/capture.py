"""The jig's capture range: where an open-loop program can place at all.

The learned programs of robust.py's nominal configuration (noisy, partial and shifted demonstrations,
seeds 0..n-1: each places in the nominal cell) are replayed in worlds where the jig is off in ONE
direction only, swept over a grid: x, y, z [mm] and yaw [deg], the rest nominal; rigid and with the
compliant final approach. The placed share per offset says how far each error can go before the part
misses (the side rails leave ``rail_clearance_m`` of play each side in x; the latch captures within about
1-2 mm in y). A uniform tolerance wider than the capture range puts a ceiling on the placed share of any
program that does not know where the jig is.

    python benchmarks/experiments/capture.py --seeds 5
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import multiprocessing as mp

import numpy as np

GRID = {
    "x [mm]": (0, [-3, -2.5, -2, -1.5, -1, -0.5, 0, 0.5, 1, 1.5, 2, 2.5, 3], 1e-3),
    "y [mm]": (1, [-3, -2, -1, 0, 1, 2, 3], 1e-3),
    "z [mm]": (2, [-1, -0.5, 0, 0.5, 1], 1e-3),
    "yaw [deg]": (3, [-2, -1, 0, 1, 2], math.radians(1)),
}


def one_program(args: tuple) -> dict:
    variant, seed, compliant_s = args
    from placectl.dmp.synthetic import write_demo
    from placectl.schemas.options import JobOptions
    from placectl.search.job import run_job, spec_from_options
    from placectl.sim.compliance import Compliance
    from placectl.sim.demo_gen import generate
    from placectl.sim.samples import EvaluatorOptions, SampleEvaluator
    from placectl.sim.worlds import NOMINAL_WORLD

    demo = generate(variant, np.random.default_rng(seed))
    data = write_demo(demo.t_s, demo.pose, fmt="ur", rng=np.random.default_rng(seed), quirks={"flip"})
    job = run_job(data, spec_from_options(JobOptions(seed=seed, jig_offset_m=tuple(demo.jig_offset_m))))
    p, seq = job.problem, job.learned
    worlds, keys = [], []
    for axis, (i, values, unit) in GRID.items():
        for v in values:
            w = NOMINAL_WORLD.copy()
            w[i] = v * unit
            worlds.append(w)
            keys.append((axis, v))
    out = {}
    for label, compliance in (("rigid", None), ("compliant", Compliance(duration_s=compliant_s))):
        ev = SampleEvaluator(dataclasses.replace(p.scene, compliance=compliance), EvaluatorOptions())
        n = len(worlds)
        res = ev.evaluate(
            seq,
            p.demo_pose,
            np.repeat(seq.weights()[None], n, 0),
            np.repeat(seq.goals()[None], n, 0),
            p.target_end_pose,
            np.array(worlds),
        )
        out[label] = {f"{a}={v:g}": bool(r.placed) for (a, v), r in zip(keys, res)}
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", nargs="+", default=["noisy", "partial", "shifted"])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--compliant-s", type=float, default=3.5)
    parser.add_argument("--processes", type=int, default=2)
    args = parser.parse_args(argv)
    jobs = [(v, s, args.compliant_s) for v in args.variants for s in range(args.seeds)]
    with mp.get_context("spawn").Pool(args.processes) as pool:
        programs = pool.map(one_program, jobs)
    print(f"placed share of {len(programs)} programs with the jig off in one direction only")
    for axis, (_, values, _) in GRID.items():
        print(f"\n| {axis} | " + " | ".join(f"{v:g}" for v in values) + " |")
        print("|---|" + "---|" * len(values))
        for label in ("rigid", "compliant"):
            shares = [np.mean([p[label][f"{axis}={v:g}"] for p in programs]) for v in values]
            print(f"| {label} | " + " | ".join(f"{s:.0%}" for s in shares) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
