#!/usr/bin/env python
"""Cost of the core types' shape checks on the hot paths (no Zenoh, no MuJoCo run; one process).

- the sim worker builds one SampleResult per rollout (tool_pose (T, 6), T = 1250 here: a 10 s plan at
  125 Hz; copied once, as every array handed over writeable is) and its wire model (no copy: the core's
  arrays are read-only float64, which the wire's NDArray and the model's check take as they are);
- the learner decodes each result (msgpack -> SampleResultModel) and turns it back into a SampleResult
  (no copy: decoded arrays are read-only views of immutable bytes);
- the sim worker decodes each request's DmpSequenceModel (4 segments, 6 DoF, 15 bases) and builds the
  DmpSequence its planner cache is keyed on.

Per call: best of --repeat rounds of --number calls, in microseconds.

    .venv/bin/python benchmarks/bench_core_types.py
"""

from __future__ import annotations

import argparse
import timeit
from collections.abc import Callable

import msgpack
import numpy as np

from placectl.dmp.dmp import DmpConstants, DmpSegment, DmpSequence, basis_centers_widths
from placectl.dmp.pose import POSE_DOFS, POSE_FRAME, POSE_UNITS
from placectl.schemas.convert_dmp import sequence_from_model, sequence_to_model
from placectl.schemas.convert_sim import result_from_model, result_to_model
from placectl.schemas.dmp import DmpSequenceModel
from placectl.schemas.rollout import SampleResultModel
from placectl.sim.sample_result import SampleResult

T_POINTS, N_SEG = 1250, 4


def cases() -> list[tuple[str, Callable[[], object]]]:
    rng = np.random.default_rng(0)
    tool_pose, costs, pose_error = rng.normal(size=(T_POINTS, 6)), rng.normal(size=N_SEG), rng.normal(size=6)

    def build() -> SampleResult:
        return SampleResult(False, True, 0.5, "IK stopped", pose_error, 1.0, 2.0, costs, tool_pose)

    result = build()
    result_wire = msgpack.unpackb(msgpack.packb(result_to_model(result, True).model_dump(), use_bin_type=True))
    result_model = SampleResultModel.model_validate(result_wire)
    c = DmpConstants()
    centers, widths = basis_centers_widths(c)
    segments = tuple(
        DmpSegment(
            k,
            k + 1.0,
            1.0,
            rng.normal(size=6),
            rng.normal(size=6),
            rng.normal(size=(6, c.n_basis)),
            centers,
            widths,
            c.K,
            c.D,
            c.alpha,
        )
        for k in range(N_SEG)
    )
    seq = DmpSequence(segments, segments[0].x0, np.zeros(6), 0.008, POSE_DOFS, POSE_UNITS, POSE_FRAME, "traj", "a" * 64)
    seq_wire = msgpack.unpackb(msgpack.packb(sequence_to_model(seq).model_dump(), use_bin_type=True))
    seq_model = DmpSequenceModel.model_validate(seq_wire)
    return [
        (f"SampleResult(...) from writeable arrays, T = {T_POINTS}", build),
        ("result_to_model(result, include_trajectory=True)", lambda: result_to_model(result, True)),
        ("SampleResultModel.model_validate(unpacked msgpack)", lambda: SampleResultModel.model_validate(result_wire)),
        ("result_from_model(decoded model)", lambda: result_from_model(result_model)),
        (
            f"DmpSequenceModel.model_validate(unpacked, {N_SEG} segments)",
            lambda: DmpSequenceModel.model_validate(seq_wire),
        ),
        (f"sequence_from_model(decoded model, {N_SEG} segments)", lambda: sequence_from_model(seq_model)),
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--number", type=int, default=2000)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    for name, fn in cases():
        best = min(timeit.repeat(fn, number=args.number, repeat=args.repeat)) / args.number
        print(f"{name:60s} {best * 1e6:8.1f} us")


if __name__ == "__main__":
    main()
