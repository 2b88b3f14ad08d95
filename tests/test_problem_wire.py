"""The rollout problem on the wire and in a worker: its digest, the request size per sample, the worker's
cache of problems by digest, and the learned-parameter round trip (no Zenoh; a few real rollouts).

The size test measures the encoded RolloutRequest of one sample of the bundled demonstration's job
(placectl/examples/demo_noisy.csv, prepared as the learner prepares a job of these options) for each
subspace the modern optimisers learn and for the thesis's optimiser (which learns everything); each
must be at most 4 kB. ``pytest -s`` prints the table (docs/capacity.md quotes it).
"""

from __future__ import annotations

from dataclasses import replace
from importlib.resources import files

import msgpack
import numpy as np
import pytest

from placectl.errors import BadMessageError, NeedsProblemError, ShapeError, WireCode
from placectl.learner.remote_eval import problem_models
from placectl.schemas.convert_problem import problem_from_model
from placectl.schemas.jobs import JobOptions
from placectl.schemas.problem import canonical_bytes, problem_digest
from placectl.schemas.rollout import RolloutReply, RolloutRequest
from placectl.schemas.wire import decode_message, decode_request, encode_message
from placectl.sim.problem_cache import DigestMismatchError, ProblemCache, content_digest
from placectl.sim.worlds import NOMINAL_WORLD

DEMO = "examples/demo_noisy.csv"
MAX_REQUEST_PER_SAMPLE = 4096
JOBS = {  # label -> the options of the job (the gateway's defaults but for these; None: the thesis's problem)
    "cma, subspace all": JobOptions(optimizer="cma", subspace="all"),
    "cma, subspace goals (default)": JobOptions(),
    "cma, subspace last": JobOptions(optimizer="cma", subspace="last"),
    "thesis (learns everything)": JobOptions(optimizer="thesis"),
    "thesis, switches off (4 seg.)": None,
}


def job(options: JobOptions | None):
    """(problem, models) of the bundled demonstration as the learner prepares a job of ``options`` (None:
    THESIS_SPEC, the thesis's problem: no smoothing, so more segments)."""
    from placectl.dmp.pipeline import encode_demo
    from placectl.search.job import THESIS_SPEC, encode_options_of, new_run, problem_of, spec_from_options

    spec = THESIS_SPEC if options is None else spec_from_options(options)
    data = files("placectl").joinpath(DEMO).read_bytes()
    problem = problem_of(encode_demo(data, encode_options_of(spec), source=DEMO), spec)
    return problem, problem_models(problem, getattr(new_run(problem, spec).optimizer, "active", None))


@pytest.fixture(scope="module")
def jobs() -> dict:
    return {label: job(options) for label, options in JOBS.items()}


def one_sample(problem) -> tuple[np.ndarray, np.ndarray]:
    return problem.sequence.weights()[None], problem.sequence.goals()[None]


def test_one_sample_of_the_bundled_demos_job_is_at_most_4_kB_for_every_subspace(jobs) -> None:
    rows = []
    for label, (problem, models) in jobs.items():
        params = models.core.learned_params(*one_sample(problem))
        world = np.array([[0.001, -0.0005, 0.0002, 0.01, 1.1, 0.9]])
        sizes = [len(encode_message(models.request("job-0123456789ab", 12, 0, params, w))) for w in (None, world)]
        first = len(encode_message(models.request("job-0123456789ab", 12, 0, params, world, with_problem=True)))
        rows.append((label, params.shape[1], *sizes, first))
        assert sizes[1] <= MAX_REQUEST_PER_SAMPLE, (label, sizes)
    n_seg = len(jobs["thesis (learns everything)"][0].sequence.segments)
    print(f"\none sample of {DEMO}'s job ({n_seg} segments unless said), RolloutRequest bytes:")
    print(f"{'job':32} {'params':>6} {'nominal':>8} {'1 world':>8} {'with the problem':>17}")
    for label, n, nominal, with_world, first in rows:
        print(f"{label:32} {n:6d} {nominal:8d} {with_world:8d} {first:17d}")
    by = {label: n for label, n, *_ in rows}
    layout_size = jobs["thesis (learns everything)"][1].core.n_learned
    assert by["thesis (learns everything)"] == by["cma, subspace all"] == layout_size
    assert by["cma, subspace goals (default)"] == 6 * n_seg < by["cma, subspace last"] < layout_size


def test_a_decoded_problem_has_its_digest_and_another_problem_another(jobs) -> None:
    problem, models = jobs["cma, subspace goals (default)"]
    request = models.request("job-1", 0, 0, models.core.learned_params(*one_sample(problem)), with_problem=True)
    back = decode_request(encode_message(request), RolloutRequest, max_bytes=1 << 26)
    assert canonical_bytes(back.problem) == canonical_bytes(models.model)
    assert (
        problem_digest(back.problem)
        == back.problem_digest
        == models.digest
        == content_digest(canonical_bytes(back.problem))
    )
    assert canonical_bytes(back.problem) == msgpack.packb(
        msgpack.unpackb(encode_message(request))["body"]["problem"], use_bin_type=True
    )  # the body exactly as the envelope carries it
    digest = {label: m.digest for label, (_, m) in jobs.items()}
    assert digest["cma, subspace all"] == digest["thesis (learns everything)"]  # the same content, the same name
    assert len(set(digest.values())) == 4  # the learned entries (and the switches) are part of the problem
    for changed in (replace(problem, shaping=problem.shaping + 1.0), replace(problem, force_weight=1.0)):
        assert problem_models(changed).digest != problem_models(problem).digest  # the cost options are in it


def test_learned_parameters_round_trip_bit_for_bit_and_other_entries_must_be_the_base(jobs) -> None:
    problem, models = jobs["cma, subspace last"]
    core = models.core
    rng = np.random.default_rng(2)
    W, G = (np.repeat(a, 3, axis=0) for a in one_sample(problem))
    W[:, -1] += rng.normal(0, 1e-3, W[:, -1].shape)  # the last segment is learned
    G[:, -1] += rng.normal(0, 1e-3, G[:, -1].shape)
    G[1, -1, 2] = np.nan  # a bad sample stays a sample (a failed result)
    params = core.learned_params(W, G)
    assert params.shape == (3, core.n_learned)
    W2, G2 = core.expand(params)
    assert W2.tobytes() == W.tobytes() and G2.tobytes() == G.tobytes()
    signed = W.copy()
    signed[0, 0][signed[0, 0] == 0.0] = -0.0
    flipped = W.copy()
    flipped[0, 0, 0, 0] = -flipped[0, 0, 0, 0]
    assert core.learned_params(flipped, G) is None  # an entry this problem does not learn
    if np.any(W[0, 0] == 0.0):
        assert core.learned_params(signed, G) is None  # bit for bit: -0.0 is not 0.0
    with pytest.raises(ShapeError, match=rf"params must be float64 of shape \(B, {core.n_learned}\)"):
        core.expand(params[:, :-1])


def test_a_generations_requests_are_the_validated_requests_byte_for_byte_and_bad_samples_are_refused_once(
    jobs,
) -> None:
    """Without repeated samples; test_a_robust_generations_requests_share_rows... has them."""
    problem, models = jobs["cma, subspace last"]
    rng = np.random.default_rng(4)
    W, G = (np.repeat(a, 7, axis=0) for a in one_sample(problem))
    W[:, -1] += rng.normal(0, 1e-3, W[:, -1].shape)
    params = models.core.learned_params(W, G)
    worlds = np.tile(NOMINAL_WORLD, (7, 1))
    worlds[:, 0] = rng.uniform(-1e-3, 1e-3, 7)
    for w in (None, worlds):
        factory = models.requests("job-1", 5, params, w)
        for first, n, with_problem in [(0, 3, True), (3, 4, False), (6, 1, False)]:
            fast = factory(first, n, with_problem)
            slow = models.request(
                "job-1", 5, first, params[first : first + n], None if w is None else w[first : first + n], with_problem
            )
            assert encode_message(fast) == encode_message(slow)
            back = decode_request(encode_message(fast), RolloutRequest, max_bytes=1 << 26)
            assert back.params.tobytes() == params[first : first + n].tobytes() and back.n_samples == n
            assert not fast.params.flags.writeable
    assert params.flags.writeable and worlds.flags.writeable  # the caller's arrays are not frozen
    bad = worlds.copy()
    bad[2, 4] = 0.0
    with pytest.raises(ValueError, match="friction_scale and mass_scale > 0"):
        models.requests("job-1", 5, params, bad)
    with pytest.raises(ValueError, match=r"worlds must be float64 of shape \(7, 6\)"):
        models.requests("job-1", 5, params, worlds[:6])
    with pytest.raises(ValueError, match=rf"params must have {models.core.n_learned} entries per sample"):
        models.requests("job-1", 5, params[:, 1:], worlds)
    with pytest.raises(ValueError, match=r"with B >= 1, got float64 \(0, "):
        models.requests("job-1", 5, params[:0], None)


def test_a_robust_generations_requests_share_each_candidates_row_bit_for_bit(jobs) -> None:
    problem, models = jobs["cma, subspace last"]
    rng = np.random.default_rng(5)
    W, G = (np.repeat(a, 3, axis=0) for a in one_sample(problem))
    W[:, -1] += rng.normal(0, 1e-3, W[:, -1].shape)
    W[2, -1, 0, 1] = np.nan  # a NaN row is shared too (bit for bit equal)
    candidates = models.core.learned_params(W, G)  # 3 distinct candidates
    params = np.repeat(candidates, [4, 4, 2], axis=0)  # in 4, 4 and 2 worlds (candidate-major)
    worlds = np.tile(NOMINAL_WORLD, (10, 1))
    worlds[:, 1] = np.arange(10) * 1e-4
    factory = models.requests("job-1", 2, params, worlds)
    sizes = {(0, 4): 1, (2, 4): 2, (3, 5): 2, (6, 4): 2, (8, 2): 1, (0, 10): 3}
    for (first, n), distinct in sizes.items():
        req = factory(first, n, False)
        back = decode_request(encode_message(req), RolloutRequest, max_bytes=1 << 26)
        assert back.n_samples == n and back.params.shape[0] == distinct
        assert back.sample_params().tobytes() == params[first : first + n].tobytes()  # bit for bit, NaN too
        assert back.worlds.tobytes() == worlds[first : first + n].tobytes()
    one_each = factory(3, 2, False)  # the last of candidate 0 and the first of candidate 1: two rows, none shared
    assert one_each.sample_rows is None
    assert (
        len(encode_message(factory(0, 4, False)))
        < len(encode_message(models.request("job-1", 2, 0, params[:4], worlds[:4]))) / 2
    )


def test_the_cache_keeps_the_latest_problems_by_count_and_bytes_and_refuses_a_wrong_digest() -> None:
    made: list[str] = []

    def put(cache: ProblemCache, content: bytes) -> str:
        digest = content_digest(content)
        cache.put(digest, content, lambda: made.append(digest) or digest)
        return digest

    cache: ProblemCache[str] = ProblemCache(max_problems=2, max_bytes=100)
    a, b = put(cache, b"a" * 10), put(cache, b"b" * 10)
    assert cache.get(a) == a  # a is now the most recently used
    c = put(cache, b"c" * 10)
    assert (a in cache, b in cache, c in cache) == (True, False, True) and cache.stats.evicted == 1
    put(cache, b"a" * 10)  # already held: not made again
    assert made.count(a) == 1
    big = put(cache, b"d" * 95)  # over the bytes with any other: it stays alone
    assert len(cache) == 1 and big in cache and cache.bytes == 95
    huge = put(cache, b"e" * 500)  # alone over the bound: kept (the request that brought it is served)
    assert len(cache) == 1 and huge in cache
    with pytest.raises(DigestMismatchError, match=f"problem sent under digest {a} has content of digest"):
        cache.put(a, b"not a", lambda: "x")
    assert a not in cache and cache.stats.refused == 1
    assert issubclass(DigestMismatchError, BadMessageError) and cache.get("f" * 64) is None


def test_a_worker_core_evaluates_in_worlds_as_the_local_evaluator_and_asks_for_a_missing_problem(jobs) -> None:
    from placectl.schemas.convert_sim import result_to_model
    from placectl.search.local_eval import LocalEvaluator
    from placectl.sim_worker.service import WorkerCore, handle_request
    from placectl.sim_worker.settings import SimWorkerSettings

    problem, models = jobs["cma, subspace goals (default)"]
    W, G = (np.repeat(a, 2, axis=0) for a in one_sample(problem))
    G = G + np.array([0.0, 0.0005])[:, None, None]
    worlds = np.stack([NOMINAL_WORLD, [0.0005, 0.0, 0.0, 0.005, 1.2, 0.8]])
    params = models.core.learned_params(W, G)
    core = WorkerCore("w-core", max_problems=1)
    settings = SimWorkerSettings(worker_id="w-core")

    def ask(with_problem: bool, digest: str | None = None) -> tuple[bool, bytes]:
        req = models.request("job-1", 3, 0, params, worlds, with_problem)
        if digest is not None:
            req = req.model_copy(update={"problem_digest": digest})
        return handle_request(encode_message(req), settings, core.evaluate)

    ok, reply = ask(with_problem=False)
    assert not ok and f"does not hold problem {models.digest[:16]}" in reply.decode(errors="replace")
    assert msgpack.unpackb(reply)["code"] == WireCode.NEEDS_PROBLEM.value
    assert NeedsProblemError("x").wire_code is WireCode.NEEDS_PROBLEM
    ok, reply = ask(with_problem=True, digest="0" * 64)
    assert not ok and msgpack.unpackb(reply)["code"] == WireCode.BAD_MESSAGE.value and len(core.problems) == 0
    local = [msgpack.packb(result_to_model(r).model_dump()) for r in LocalEvaluator(problem)(W, G, worlds)]
    for with_problem in (True, False):  # the second time the digest alone is enough
        ok, reply = ask(with_problem)
        assert ok
        results = decode_message(reply, RolloutReply, max_bytes=1 << 26).results
        assert [msgpack.packb(r.model_dump()) for r in results] == local
    assert len(core.problems) == 1 and core.problems.stats.hits >= 1
    assert problem_from_model(models.model).n_learned == params.shape[1]
    # one candidate in both worlds, as a robust generation sends it: one shared row, the same results
    shared = models.requests("job-1", 3, np.repeat(params[1:], 2, axis=0), worlds)(0, 2, False)
    assert shared.params.shape[0] == 1 and shared.sample_rows.tolist() == [0, 0]
    ok, reply = handle_request(encode_message(shared), settings, core.evaluate)
    W1, G1 = (np.repeat(a[1:], 2, axis=0) for a in (W, G))
    local = [msgpack.packb(result_to_model(r).model_dump()) for r in LocalEvaluator(problem)(W1, G1, worlds)]
    assert (
        ok
        and [msgpack.packb(r.model_dump()) for r in decode_message(reply, RolloutReply, max_bytes=1 << 26).results]
        == local
    )
