"""The local process pool (``placectl learn --workers N``: search/local_eval.py) gets the Problem as msgpack and
sends results back as plain values: its results are the in-process evaluator's, bit for bit, checked and
read-only. Real MuJoCo, two spawned processes."""

from __future__ import annotations

from importlib.resources import files

import msgpack
import numpy as np

from placectl.dmp.pipeline import encode_demo
from placectl.schemas.convert_sim import result_to_model
from placectl.search.job import JobSpec, problem_of
from placectl.search.local_eval import LocalEvaluator, PoolEvaluator
from placectl.search.params import ParamLayout
from placectl.search.problem import SWITCHES_OFF


def test_the_pool_returns_the_in_process_results_bit_for_bit() -> None:
    data = files("placectl").joinpath("examples/demo_partial.csv").read_bytes()
    spec = JobSpec(switches=SWITCHES_OFF)
    problem = problem_of(encode_demo(data, spec.encode), spec)
    layout = ParamLayout.of(problem.sequence)
    theta = layout.initial(problem.sequence) + np.random.default_rng(3).normal(0, 0.002, (2, layout.size))
    weights, goals = layout.unflatten(theta)
    local = LocalEvaluator(problem)(weights, goals)
    pool = PoolEvaluator(problem, 2)
    try:
        remote = pool(weights, goals)
    finally:
        pool.close()
    assert len(remote) == 2
    for a, b in zip(local, remote):
        wire = [msgpack.packb(result_to_model(r, include_trajectory=True).model_dump()) for r in (a, b)]
        assert wire[0] == wire[1]
        assert not b.tool_pose.flags.writeable and not b.segment_costs.flags.writeable
