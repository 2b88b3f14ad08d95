#!/usr/bin/env python
"""The learner's CPU per rollout request and per reply, the path the dispatcher's thread runs once per
item (no zenoh: the figures are bench_farm's ramp and reply tail per request, measured alone).

The job: bench_farm's (examples/demo_partial.csv, switches off, 384 learned parameters), one robust
generation of 10 candidates x 64 worlds. For each item size B (the Dispatcher's items hold 2-8 samples):

- **request**: the RolloutRequest of B samples and its bytes. Baseline: the validated model with one
  row of parameters per sample (``ProblemModels.request``: pydantic checks every field, copies the
  arrays) then ``encode_message``; against it the generation's factory (``ProblemModels.requests``: the
  arrays checked once per generation, each request built from read-only slices without validating
  again, samples of one candidate sharing its row) then ``encode_message``. Both decode to the same
  samples, bit for bit (checked here; tests/test_problem_wire.py checks it too, and that without shared
  rows the bytes are the same).
- **reply**: decoding one RolloutReply of B results (``dispatch_replies.item_results``: the envelope's
  bounds, the nesting check, every SampleResultModel and its arrays validated) and turning its results
  into core values (``result_from_model``). Baseline: msgpack's ``unpackb`` of the same bytes alone, the
  floor of any decoder; the ratio is what the checks cost on top of it.

Each figure is the median of --repeats timings of --number calls, the garbage collector off.

Usage: python benchmarks/bench_request_path.py [--sizes 2,3,5,8] [--repeats 7] [--number 2000] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time

# ruff: noqa: E402 - the imports below follow pin(), which sets the BLAS thread variables before numpy loads
from blas_threads import pin

pin(sys.argv[1:], __name__ == "__main__")

import msgpack
import numpy as np
from bench_dispatch import make_job
from bench_util import gc_off
from robust_job import robust_generation

from placectl.learner.dispatch_replies import item_results
from placectl.learner.dispatch_state import Item
from placectl.learner.remote_eval import problem_models
from placectl.schemas.convert_sim import result_from_model
from placectl.schemas.rollout import RolloutReply, RolloutRequest, SampleResultModel
from placectl.schemas.wire import decode_request, encode_message

JOB_ID = "bench-request-path"
MAX_REPLY_BYTES = 1 << 26


def per_call_us(fn, repeats: int, number: int) -> float:
    """Median over ``repeats`` of the mean time of ``number`` calls [us]."""
    runs = []
    with gc_off():
        for _ in range(repeats):
            t0 = time.perf_counter()
            for _ in range(number):
                fn()
            runs.append((time.perf_counter() - t0) / number)
    return 1e6 * float(np.median(runs))


def reply_of(first: int, n: int, n_seg: int) -> bytes:
    """A RolloutReply of ``n`` executed, unplaced results with ``n_seg`` segment costs (a real reply's shape)."""
    rng = np.random.default_rng(first)
    results = [
        SampleResultModel(
            placed=False,
            executed=True,
            ik_fraction=1.0,
            reason="the part did not latch",
            pose_error=rng.normal(0, 1e-3, 6),
            peak_force_n=float(rng.uniform(0, 60)),
            cost=float(rng.uniform(0, 1)),
            segment_costs=rng.uniform(0, 0.2, n_seg),
        )
        for _ in range(n)
    ]
    reply = RolloutReply(
        job_id=JOB_ID, iteration=1, first_sample=first, worker_id="w-1", results=results, elapsed_s=0.1
    )
    return encode_message(reply)


def measure(sizes: list[int], repeats: int, number: int) -> dict:
    _, problem, _, candidates = make_job(1, 10, 0, 0.02, 0.005)
    models = problem_models(problem)
    weights, goals, worlds = robust_generation(*candidates[0], 64, 0, 1)
    params = models.core.learned_params(weights, goals)
    factory = models.requests(JOB_ID, 1, params, worlds)
    n_seg = len(problem.sequence.segments)
    rows = []
    for B in sizes:
        first = 10

        def validated(B=B, first=first) -> bytes:
            return encode_message(
                models.request(JOB_ID, 1, first, params[first : first + B], worlds[first : first + B])
            )

        def built(B=B, first=first) -> bytes:
            return encode_message(factory(first, B, False))

        slow, fast = (decode_request(f(), RolloutRequest, max_bytes=MAX_REPLY_BYTES) for f in (validated, built))
        if (
            slow.sample_params().tobytes() != fast.sample_params().tobytes()
            or slow.worlds.tobytes() != fast.worlds.tobytes()
        ):
            raise AssertionError(f"B={B}: the factory's request is not the validated one's samples")
        payload, item = reply_of(first, B, n_seg), Item(JOB_ID, 1, first, B)
        decoded = item_results(payload, item, MAX_REPLY_BYTES)
        rows.append(
            {
                "samples": B,
                "request_bytes_validated": len(validated()),
                "request_bytes": len(built()),
                "request_validated_us": per_call_us(validated, repeats, number),
                "request_factory_us": per_call_us(built, repeats, number),
                "reply_bytes": len(payload),
                "reply_unpack_us": per_call_us(lambda p=payload: msgpack.unpackb(p, raw=False), repeats, number),
                "reply_decode_us": per_call_us(
                    lambda p=payload, i=item: item_results(p, i, MAX_REPLY_BYTES), repeats, number
                ),
                "reply_convert_us": per_call_us(lambda d=decoded: [result_from_model(m) for m in d], repeats, number),
            }
        )
    return {
        "job": {"demo": "examples/demo_partial.csv", "n_learned": int(params.shape[1]), "segments": n_seg},
        "sizes": rows,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="2,3,5,8", help="samples per item, comma separated")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--number", type=int, default=2000, help="calls per timing")
    ap.add_argument("--blas-threads", type=int, default=1, help="BLAS threads (default 1; 0 = the library's)")
    ap.add_argument("--json", action="store_true", help="JSON on stdout, the table on stderr")
    args = ap.parse_args(argv)
    sizes = [int(v) for v in args.sizes.split(",") if v.strip()]
    report = measure(sizes, args.repeats, args.number)
    out = sys.stderr if args.json else sys.stdout
    job = report["job"]
    print(
        f"bench_request_path: {job['demo']}, {job['n_learned']} learned parameters, {job['segments']} segments",
        file=out,
    )
    print(
        f"{'B':>3} {'bytes: validated':>16} {'factory':>7} {'validated us':>12} {'factory us':>10} {'ratio':>6}   "
        f"{'reply bytes':>11} {'unpack us':>9} {'decode us':>9} {'ratio':>6} {'convert us':>10}",
        file=out,
    )
    for r in report["sizes"]:
        request_ratio = r["request_factory_us"] / r["request_validated_us"]
        reply_ratio = r["reply_decode_us"] / r["reply_unpack_us"]
        print(
            f"{r['samples']:3d} {r['request_bytes_validated']:16d} {r['request_bytes']:7d} "
            f"{r['request_validated_us']:12.1f} {r['request_factory_us']:10.1f} {request_ratio:6.2f}   "
            f"{r['reply_bytes']:11d} "
            f"{r['reply_unpack_us']:9.1f} {r['reply_decode_us']:9.1f} {reply_ratio:6.1f} {r['reply_convert_us']:10.1f}",
            file=out,
        )
    print(
        "request: build + encode per item, factory against validated (ratio < 1: cheaper); reply: decode and "
        "validate against msgpack's bare unpack (the floor), then the results turned into core values",
        file=out,
    )
    if args.json:
        print(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
