"""E2: the clean demonstration (thesis 8.2.2): the initial DMPs place; then the jerk-term variant.

For ``--seeds`` recorded clean demonstrations: does the encoder's fit place (the thesis: yes, to its
surprise)? Then learning with the jerk term of 8.2.2 added to the cost (weight ``--jerk-weight``),
not stopping at the placement, for ``--budget`` rollouts: the thesis's PGPE (which could not lower
the cost below cycle 0) and CMA-ES on the whole vector. Reported: the initial and the best cost, the
jerk of the initial and the learned trajectory, and whether the learned one still places.
Writes out/experiments/e2.md and e2.json.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import multiprocessing as mp

import numpy as np


def one(args):
    seed, optimizer, budget, jerk_weight = args
    from dataclasses import replace

    from placectl.dmp.plan import Planner
    from placectl.dmp.synthetic import write_demo
    from placectl.search.job import JobSpec, run_job
    from placectl.search.loop import LearnConfig
    from placectl.search.problem import SWITCHES_OFF
    from placectl.sim.cost import jerk_per_segment
    from placectl.sim.demo_gen import generate

    demo = generate("clean", np.random.default_rng(seed))
    data = write_demo(demo.t_s, demo.pose, fmt="ur", rng=np.random.default_rng(seed), quirks={"flip"})
    spec = JobSpec(
        switches=replace(SWITCHES_OFF, jerk_weight=jerk_weight),
        seed=seed,
        subspace="all",
        config=LearnConfig(optimizer=optimizer, max_iterations=10**6, max_rollouts=budget, stop_on_placed=False),
    )
    job = run_job(data, spec)

    def jerk(seq):
        plan = Planner.for_sequence(seq).plan(with_acc=False)
        return float(jerk_per_segment(plan.pos, plan.bounds, seq.dt_s).sum())

    return {
        "seed": seed,
        "optimizer": optimizer,
        "initial_placed": job.result.history[0].placed,
        "initial_cost": job.result.history[0].best_cost,
        "best_cost": job.result.best_cost,
        "jerk_initial": jerk(job.initial),
        "jerk_learned": jerk(job.learned),
        "learned_placed": bool(job.learned_rollout.placed),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--budget", type=int, default=200)
    ap.add_argument("--jerk-weight", type=float, default=0.01)
    ap.add_argument("--out", type=Path, default=Path("out/experiments"))
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    tasks = [(s, o, args.budget, args.jerk_weight) for o in ("thesis", "cma") for s in range(args.seeds)]
    with mp.get_context("spawn").Pool(os.cpu_count() or 1) as pool:
        runs = pool.map(one, tasks)
    (args.out / "e2.json").write_text(json.dumps(runs, indent=1))
    lines = [
        f"### E2: clean demonstration, jerk weight {args.jerk_weight:g}, {args.budget} rollouts, {args.seeds} seeds",
        "",
        "| optimizer | initial DMPs placed | median initial cost | median best cost | median jerk initial -> learned "
        "| learned still placed |",
        "|---|---|---|---|---|---|",
    ]
    for o in ("thesis", "cma"):
        rs = [r for r in runs if r["optimizer"] == o]
        lines.append(
            f"| {o} | {sum(r['initial_placed'] for r in rs)}/{len(rs)} | "
            f"{np.median([r['initial_cost'] for r in rs]):.4g} | "
            f"{np.median([r['best_cost'] for r in rs]):.4g} | {np.median([r['jerk_initial'] for r in rs]):.4g} -> "
            f"{np.median([r['jerk_learned'] for r in rs]):.4g} | {sum(r['learned_placed'] for r in rs)}/{len(rs)} |"
        )
    md = "\n".join(lines) + "\n"
    (args.out / "e2.md").write_text(md)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
