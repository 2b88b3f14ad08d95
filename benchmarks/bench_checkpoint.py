"""A learner checkpoint's size and its write / read time (services/learner/job_state.py, placectl/search/checkpoint.py).

The example job of bench_router.py (its demonstration, the gateway's default JobOptions: CMA-ES on the goals;
and the thesis's PGPE on all parameters), run with an instant fake evaluation through its default budget
(300 rollouts), as bench_router.py's section 4 does; then its checkpoint (LearnRun and Problem, msgpack of
typed fields, a SHA-256; signed with an HMAC when --key is given) written and read back --repeats times:
bytes, median ms of ``checkpoint_bytes`` and of ``read_checkpoint``.

    .venv/bin/python benchmarks/bench_checkpoint.py [--repeats 50] [--key]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=50, help="writes and reads timed (default 50)")
    ap.add_argument("--key", action="store_true", help="sign with an HMAC key (PLACE_LEARNER_CHECKPOINT_KEY)")
    args = ap.parse_args(argv)

    import numpy as np
    from bench_router import DEMO_NAME, job_of, samples_of
    from bench_util import median_s

    from placectl.learner.job_state import JobState, checkpoint_bytes, read_checkpoint
    from placectl.schemas.options import JobOptions
    from placectl.search.job import new_run
    from placectl.search.local_eval import LocalEvaluator

    spec, problem, _models, _ = job_of(DEMO_NAME, JobOptions())
    layout, _theta0, (W, G) = samples_of(problem, 1)
    base = dataclasses.replace(LocalEvaluator(problem)(W, G)[0], placed=False)
    key = b"bench-key" if args.key else None
    n_seg = len(problem.sequence.segments)
    cases = [
        ("cma, goals (JobOptions())", spec),
        (
            "thesis PGPE, all",
            dataclasses.replace(spec, subspace="all", config=dataclasses.replace(spec.config, optimizer="thesis")),
        ),
    ]
    for name, sp in cases:
        sp = dataclasses.replace(sp, config=dataclasses.replace(sp.config, stop_on_placed=False))
        run = new_run(problem, sp)
        W0, G0 = run.layout.unflatten(run.theta0[None])

        def evaluate(W, G, W0=W0, G0=G0):
            c = 1.0 + ((W - W0) ** 2).sum(axis=(1, 2, 3)) + 100.0 * ((G - G0) ** 2).sum(axis=(1, 2))
            return [
                dataclasses.replace(base, cost=float(ci), segment_costs=np.full(n_seg, float(ci) / n_seg)) for ci in c
            ]

        run.run(evaluate)
        state = JobState(problem, run, None)
        data = checkpoint_bytes("job-bench", state, key)
        write_ms = 1e3 * median_s(lambda state=state: checkpoint_bytes("job-bench", state, key), args.repeats)
        read_ms = 1e3 * median_s(lambda data=data: read_checkpoint(data, key, "job-bench"), args.repeats)
        back = read_checkpoint(data, key, "job-bench").run
        assert np.array_equal(back.optimizer.mean, run.optimizer.mean) and back.history == run.history
        print(
            f"{name:28s} {run.iteration} iterations, {run.rollouts} rollouts: checkpoint {len(data)} bytes"
            f"{' (signed)' if key else ''}; write {write_ms:.2f} ms, read {read_ms:.2f} ms (median of {args.repeats})"
        )
    return 0


if __name__ == "__main__":
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    sys.exit(main())
