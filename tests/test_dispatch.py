"""The learner's dispatcher over real Zenoh: a router and place-sim-worker processes.

The dispatched results must be the local SampleEvaluator's, bit for bit and in sample order, whatever
happens to the workers: one SIGKILLed mid-batch (its items go to the other), one SIGSTOPped (timeout,
re-dispatch; its late answers after SIGCONT are dropped, never counted twice). Samples are rollouts of
the partial demonstration with the switches off (about 0.1 s each).
"""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Iterator
from importlib.resources import files
from pathlib import Path

import msgpack
import numpy as np
import pytest
import zenoh
from stand_ins import sample_result
from zenoh_helpers import running, start_service, stop_process, wait_for_line, wait_until

from placectl.clients.workers import live_workers, worker_info
from placectl.errors import UnavailableError
from placectl.learner.dispatch import Dispatcher
from placectl.learner.dispatch_state import item_counts, preference
from placectl.learner.remote_eval import ProblemModels, RemoteEvaluator, problem_models
from placectl.transport.config import connect_session

WORKER_READY = "place-sim-worker serving"
N_SAMPLES = 8
PAIRS = {"max_samples_per_request": 2}  # the fault scenarios below need several items: 4 of 2 samples
DEMO = files("placectl").joinpath("examples/demo_partial.csv").read_bytes()


def worker_args(endpoint: str, config_path: Path, worker_id: str) -> list[str]:
    return [
        "-m",
        "placectl.sim_worker.service",
        "--connect",
        endpoint,
        "--config",
        str(config_path),
        "--worker-id",
        worker_id,
    ]


@pytest.fixture(scope="module")
def problem():
    from placectl.dmp.pipeline import encode_demo
    from placectl.search.job import THESIS_SPEC, problem_of

    spec = THESIS_SPEC  # the switches off: what a sim worker costs exactly as the local evaluator does
    return problem_of(encode_demo(DEMO, spec.encode), spec)


@pytest.fixture(scope="module")
def samples(problem) -> tuple[np.ndarray, np.ndarray]:
    """N_SAMPLES perturbations of the fit: weights (N, n_seg, 6, n_basis), goals (N, n_seg, 6)."""
    from placectl.search.params import ParamLayout

    layout = ParamLayout.of(problem.sequence)
    theta = layout.initial(problem.sequence) + np.random.default_rng(0).standard_normal(
        (N_SAMPLES, layout.size)
    ) * layout.sigma(0.02, 0.005)
    return layout.unflatten(theta)


@pytest.fixture(scope="module")
def local(problem, samples) -> list:
    from placectl.search.local_eval import LocalEvaluator

    t0 = time.perf_counter()
    results = LocalEvaluator(problem)(*samples)
    print(f"local evaluation: {(time.perf_counter() - t0) / N_SAMPLES * 1e3:.1f} ms per rollout")
    return results


def packed(results: list) -> list[bytes]:
    from placectl.schemas.convert_sim import result_to_model

    return [msgpack.packb(result_to_model(r).model_dump()) for r in results]


@pytest.fixture(scope="module")
def stack(router_module: str, zenoh_config_file: Path) -> Iterator[str]:
    """A router and the worker w-a that every test keeps (the others start their own second worker)."""
    with running(worker_args(router_module, zenoh_config_file, "w-a"), WORKER_READY):
        yield router_module


@pytest.fixture(scope="module")
def router_module(zenoh_config_file: Path) -> Iterator[str]:
    from zenoh_helpers import running_router

    with running_router(zenoh_config_file) as endpoint:
        yield endpoint


@pytest.fixture
def session(stack: str, zenoh_config_file: Path) -> Iterator[zenoh.Session]:
    s = connect_session([stack], config_path=zenoh_config_file)
    try:
        wait_until(lambda: "w-a" in live_workers(s, timeout_s=1.0), "w-a's token is visible")
        yield s
    finally:
        s.close()


@pytest.fixture
def second_worker(stack: str, zenoh_config_file: Path, session: zenoh.Session, request) -> Iterator[object]:
    worker_id = request.param
    proc = start_service(worker_args(stack, zenoh_config_file, worker_id))
    try:
        wait_for_line(proc, WORKER_READY)
        wait_until(lambda: worker_id in live_workers(session, timeout_s=1.0), f"{worker_id}'s token is visible")
        proc.worker_id = worker_id  # type: ignore[attr-defined]
        yield proc
    finally:
        with_cont(proc)
        stop_process(proc)


def with_cont(proc) -> None:
    if proc.poll() is None:
        os.kill(proc.pid, signal.SIGCONT)


def evaluate_in_thread(evaluator: RemoteEvaluator, samples) -> tuple[threading.Thread, dict]:
    out: dict = {}

    def run() -> None:
        try:
            out["results"] = evaluator(*samples)
        except BaseException as err:  # noqa: BLE001 - reported by the test
            out["error"] = err

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread, out


def user_scene(tmp_dir: Path):
    """The cover's scene files with the jig 4 mm further in x and turned 0.02 rad: a scene no worker holds."""
    import shutil

    from placectl.scenes.description import load_scene

    cover = Path(__file__).resolve().parents[1] / "placectl" / "scenes" / "data" / "cover"
    shutil.copytree(cover, tmp_dir / "scene")
    path = tmp_dir / "scene" / "scene.yaml"
    path.write_text(
        path.read_text().replace("pos: [0.45, -0.15, 0.15], yaw: 0.0", "pos: [0.454, -0.15, 0.15], yaw: 0.02")
    )
    return load_scene(path)


@pytest.mark.zenoh
@pytest.mark.parametrize("second_worker", ["w-s"], indirect=True)
def test_a_problem_in_a_users_scene_is_served_by_running_workers_as_locally(
    session, second_worker, problem, samples, tmp_path: Path
) -> None:
    """The scene travels in the problem (by its digest): both workers, running since before the scene existed,
    compile it and give the local evaluator's results, bit for bit."""
    from dataclasses import replace

    from placectl.search.local_eval import LocalEvaluator
    from placectl.sim.scene import JigPose

    scene = user_scene(tmp_path)
    mine = replace(problem, scene=replace(problem.scene, scene=scene, jig_pose=JigPose(scene.fixture_pos_m, 0.02)))
    local = LocalEvaluator(mine)(*samples)
    assert packed(local) != packed(LocalEvaluator(problem)(*samples))  # the scene matters to these samples
    with Dispatcher(session, request_timeout_s=30) as dispatcher:
        wait_until(lambda: set(dispatcher.live_workers()) >= {"w-a", "w-s"}, "the dispatcher follows both workers")
        remote = RemoteEvaluator(dispatcher, problem_models(mine), "job-scene", first_iteration=0)(*samples)
        assert packed(remote) == packed(local)
        assert {"w-a", "w-s"} <= set(dispatcher.stats.by_worker)


@pytest.mark.zenoh
@pytest.mark.parametrize("second_worker", ["w-b"], indirect=True)
def test_dispatched_results_equal_the_local_ones_in_order(session, second_worker, problem, samples, local) -> None:
    with Dispatcher(session, request_timeout_s=30) as dispatcher:
        wait_until(lambda: dispatcher.live_workers() == ["w-a", "w-b"], "the dispatcher follows both workers")
        evaluator = RemoteEvaluator(dispatcher, problem_models(problem), "job-d1", first_iteration=3)
        t0 = time.perf_counter()
        remote = evaluator(*samples)
        elapsed = time.perf_counter() - t0
        assert packed(remote) == packed(local)
        assert evaluator.iteration == 4 and evaluator.rollouts == N_SAMPLES
        one = evaluator(samples[0][:1], samples[1][:1])  # one sample: one request
        assert packed(one) == packed(local[:1])
        stats = dispatcher.stats
        assert stats.accepted == 2 + 1 and stats.samples == N_SAMPLES + 1  # item_counts(8, 2, 8) = [4, 4], then [1]
        assert set(stats.by_worker) == {"w-a", "w-b"}  # both worked
        assert stats.redispatched == stats.duplicates == stats.stale == stats.timeouts == 0
        assert dispatcher.settle(5.0)  # every query closed
        print(
            f"dispatched over 2 workers, 4 samples per request: {elapsed / N_SAMPLES * 1e3:.1f} ms per rollout (wall)"
        )


@pytest.mark.zenoh
@pytest.mark.parametrize("second_worker", ["w-kill"], indirect=True)
def test_a_worker_killed_mid_batch_has_its_items_redone_elsewhere(
    session, second_worker, problem, samples, local
) -> None:
    with Dispatcher(session, request_timeout_s=30, **PAIRS) as dispatcher:
        wait_until(lambda: len(dispatcher.live_workers()) == 2, "the dispatcher follows both workers")
        evaluator = RemoteEvaluator(dispatcher, problem_models(problem), "job-d2")
        thread, out = evaluate_in_thread(evaluator, samples)
        wait_until(lambda: worker_info(session, "w-kill").busy, "w-kill is simulating", every_s=0.002)
        os.kill(second_worker.pid, signal.SIGKILL)
        thread.join(60)
        assert not thread.is_alive() and "error" not in out, out.get("error")
        assert packed(out["results"]) == packed(local)
        stats = dispatcher.stats
        assert stats.redispatched >= 1 and stats.accepted == N_SAMPLES // 2 and stats.duplicates == 0
        assert stats.timeouts == 0  # seen through its token / the closed query, not a timeout
        wait_until(lambda: dispatcher.live_workers() == ["w-a"], "w-kill's token went away", timeout_s=5)
        assert packed(evaluator(*samples)) == packed(local)  # and the next batch runs on w-a alone


@pytest.mark.zenoh
@pytest.mark.parametrize("second_worker", ["w-stop"], indirect=True)
def test_a_hung_worker_times_out_and_its_late_answers_are_dropped(
    session, second_worker, problem, samples, local
) -> None:
    with Dispatcher(session, request_timeout_s=1.5, late_window_s=20, **PAIRS) as dispatcher:
        wait_until(lambda: len(dispatcher.live_workers()) == 2, "the dispatcher follows both workers")
        evaluator = RemoteEvaluator(dispatcher, problem_models(problem), "job-d3")
        thread, out = evaluate_in_thread(evaluator, samples)
        wait_until(lambda: worker_info(session, "w-stop").busy, "w-stop is simulating", every_s=0.002)
        os.kill(second_worker.pid, signal.SIGSTOP)
        t_stop = time.monotonic()
        thread.join(60)
        assert not thread.is_alive() and "error" not in out, out.get("error")
        assert time.monotonic() - t_stop < 8.0, "finished before the worker's zenoh lease could expire"
        assert packed(out["results"]) == packed(local)
        stats = dispatcher.stats
        assert stats.timeouts >= 1 and stats.redispatched >= 1 and stats.duplicates == 0
        assert dispatcher.live_workers() == ["w-a", "w-stop"]  # only the timeout saw it
        os.kill(second_worker.pid, signal.SIGCONT)
        assert dispatcher.settle(20.0), "w-stop's queries closed after SIGCONT"
        late = dispatcher.stats
        assert late.duplicates >= 1, "w-stop answered late and the answer was dropped"
        assert late.accepted == stats.accepted and late.samples == N_SAMPLES  # nothing counted twice
        again = evaluator(*samples)  # w-stop is usable again
        assert packed(again) == packed(local)
        assert dispatcher.stats.by_worker.get("w-stop", 0) >= 1


@pytest.mark.zenoh
def test_no_worker_alive_is_unavailable_after_the_wait(router: str, zenoh_config_file: Path, problem, samples) -> None:
    s = connect_session([router], config_path=zenoh_config_file)
    try:
        with Dispatcher(s, request_timeout_s=5, wait_for_workers_s=0.5, **PAIRS) as dispatcher:
            evaluator = RemoteEvaluator(dispatcher, problem_models(problem), "job-d4")
            t0 = time.monotonic()
            with pytest.raises(
                UnavailableError,
                match=r"no sim worker could take iteration 0's 4 waiting requests for 0.5 s \(none alive\)",
            ):
                evaluator(*samples)
            assert 0.5 <= time.monotonic() - t0 < 3.0
    finally:
        s.close()


def test_the_cost_options_travel_in_the_problem_and_only_the_learned_parameters_in_each_request(problem) -> None:
    from dataclasses import replace

    from placectl.search.optimizers import active_mask
    from placectl.search.params import ParamLayout

    layout = ParamLayout.of(problem.sequence)
    costed = replace(problem, shaping=1.0, jerk_weight=0.01, force_limit_n=50.0, force_weight=2.0)
    models = problem_models(costed, active_mask(layout, "goals"))
    assert isinstance(models, ProblemModels) and len(models.digest) == 64
    m = models.model
    assert (m.shaping, m.jerk_weight, m.force_limit_n, m.force_weight) == (1.0, 0.01, 50.0, 2.0)
    weights, goals = problem.sequence.weights()[None], problem.sequence.goals()[None]
    params = models.core.learned_params(weights, goals)
    assert params.shape == (1, layout.n_segments * 6) and np.array_equal(params[0], goals[0].ravel())
    request = models.request("j1", 0, 0, params, with_problem=True)
    assert request.problem == m and request.problem_digest == models.digest
    assert problem_models(costed, active_mask(layout, "goals")).digest == models.digest  # same content, same name
    assert problem_models(problem).digest != models.digest
    moved = weights.copy()
    moved[0, 0, 0, 0] += 1e-9  # an entry the goals-only problem does not learn: sent under the full problem
    assert models.core.learned_params(moved, goals) is None
    assert models.everything.core.learns_everything and models.everything.digest != models.digest


@pytest.mark.zenoh
def test_a_worker_answering_errors_is_rested_and_an_item_failing_everywhere_raises(
    router: str, zenoh_config_file: Path, problem, samples
) -> None:
    """In-process stand-in workers (no MuJoCo): w-bad raises on every request, w-odd answers another batch."""
    from placectl.sim_worker.service import SimWorkerService
    from placectl.sim_worker.settings import SimWorkerSettings

    def broken(req):
        raise ZeroDivisionError("boom")

    def odd(req):
        return [sample_result(1.0, executed=False, ik_fraction=0.0, reason="x")] * (req.n_samples + 1)

    worker_session = connect_session([router], config_path=zenoh_config_file)
    s = connect_session([router], config_path=zenoh_config_file)
    services = [
        SimWorkerService(worker_session, SimWorkerSettings(worker_id=w), evaluate=f)
        for w, f in (("w-bad", broken), ("w-odd", odd))
    ]
    try:
        for service in services:
            service.start()
        with Dispatcher(
            s, request_timeout_s=5, max_failures=2, rest_s=0.3, max_attempts=6, wait_for_workers_s=5
        ) as dispatcher:
            wait_until(lambda: dispatcher.live_workers() == ["w-bad", "w-odd"], "both stand-ins are followed")
            evaluator = RemoteEvaluator(dispatcher, problem_models(problem), "job-d5")
            last = (
                r"samples \d+-\d+ failed on 6 attempts; "
                r"the last: worker w-(bad: internal: .*boom|odd: answered another batch)"
            )
            with pytest.raises(UnavailableError, match=last):
                evaluator(*samples)
            stats = dispatcher.stats
            assert stats.error_replies >= 2 and stats.bad_replies >= 2 and stats.rests >= 2 and stats.accepted == 0
    finally:
        for service in services:
            service.stop()
        s.close()
        worker_session.close()


@pytest.mark.zenoh
def test_a_failing_worker_beside_a_good_one_is_rested_and_the_batch_completes(
    session, stack, zenoh_config_file, problem, samples, local
) -> None:
    from placectl.sim_worker.service import SimWorkerService
    from placectl.sim_worker.settings import SimWorkerSettings

    def broken(req):
        raise ZeroDivisionError("boom")

    worker_session = connect_session([stack], config_path=zenoh_config_file)
    bad = SimWorkerService(worker_session, SimWorkerSettings(worker_id="w-bad"), evaluate=broken)
    try:
        bad.start()
        with Dispatcher(session, request_timeout_s=30, max_failures=2, rest_s=60, **PAIRS) as dispatcher:
            wait_until(lambda: dispatcher.live_workers() == ["w-a", "w-bad"], "both workers are followed")
            assert packed(RemoteEvaluator(dispatcher, problem_models(problem), "job-d6")(*samples)) == packed(local)
            stats = dispatcher.stats
            assert (
                stats.by_worker == {"w-a": N_SAMPLES // 2} and stats.rests == 1 and 2 <= stats.error_replies <= 3
            )  # 2 in flight, maybe 1 resent
    finally:
        bad.stop()
        worker_session.close()


def _busiest(counts: list[int], workers: int) -> int:
    """Samples of the busiest of equally fast workers when the items go, in order, to whoever is free."""
    loads = [0] * workers
    for count in counts:
        loads[loads.index(min(loads))] += count
    return max(loads)


def test_items_are_sized_so_the_live_workers_share_a_generation_evenly() -> None:
    assert item_counts(10, 2, 8) == [5, 5] and item_counts(12, 2, 2) == [2] * 6
    assert item_counts(2, 1, 8) == [2] and item_counts(2, 2, 8) == [1, 1]  # the thesis's pair: together on one worker
    assert item_counts(640, 256, 8) == [3] * 128 + [2] * 128  # every worker gets work; the larger items first
    assert item_counts(640, 16, 8) == [8] * 80  # 5 rounds of one item per worker
    for n in range(1, 61):
        for workers in range(1, 10):
            for most in range(1, 7):
                counts = item_counts(n, workers, most)
                assert sum(counts) == n and min(counts) >= 1 and max(counts) <= most
                assert counts == sorted(counts, reverse=True) and max(counts) - min(counts) <= 1
                assert _busiest(counts, workers) == -(-n // workers)  # as soon as n samples can be done
                rounds = -(-n // (workers * most))  # the fewest rounds of one item per worker that hold n
                assert len(counts) == min(n, rounds * workers)


def test_each_learner_ranks_equally_loaded_workers_in_its_own_order() -> None:
    workers = [f"w-{i}" for i in range(8)]
    firsts = {min(workers, key=lambda w: preference(f"learner-{k}", w)) for k in range(8)}
    assert len(firsts) >= 4  # 8 learners do not all start on the same worker (ranking by id would give 1)
    assert all(preference("a", w) == preference("a", w) for w in workers)  # a fixed order per learner
