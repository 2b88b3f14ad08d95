"""A robust generation (every candidate in K worlds) on real place-sim-worker processes over a real router.

One module, one router, workers started one by one: the same generation (3 candidates x 3 worlds,
candidate-major) must give the local evaluator's results bit for bit with 1, 2 and 3 workers, with one
SIGKILLed mid-generation, and after that worker restarted (its problem cache lost: it is sent the
problem again, nothing fails). A worker whose cache holds one problem, fed two problems in turn, answers
``needs_problem`` and is sent the problem again without a failed sample. Samples are rollouts of the
partial demonstration with the switches off, the thesis's optimiser learning every parameter (about
0.1 s each).
"""

from __future__ import annotations

import os
import signal
import subprocess
import threading
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import zenoh
from test_dispatch import DEMO, WORKER_READY, packed, worker_args
from zenoh_helpers import running_router, start_service, stop_process, wait_for_line, wait_until

from placectl.clients.workers import live_workers, worker_info
from placectl.learner.dispatch import Dispatcher
from placectl.learner.remote_eval import RemoteEvaluator, problem_models
from placectl.transport.config import connect_session

pytestmark = pytest.mark.zenoh

CANDIDATES, K = 3, 3


@pytest.fixture(scope="module")
def problem():
    """The partial demonstration, the switches off (THESIS_SPEC)."""
    from placectl.dmp.pipeline import encode_demo
    from placectl.search.job import THESIS_SPEC, problem_of

    return problem_of(encode_demo(DEMO, THESIS_SPEC.encode), THESIS_SPEC)


@pytest.fixture(scope="module")
def generation(problem) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """CANDIDATES perturbations of the fit, each in the same K worlds (candidate-major): weights, goals, worlds."""
    from placectl.search.params import ParamLayout
    from placectl.sim.worlds import Uncertainty, training_worlds

    layout = ParamLayout.of(problem.sequence)
    rng = np.random.default_rng(5)
    theta = layout.initial(problem.sequence) + rng.standard_normal((CANDIDATES, layout.size)) * layout.sigma(
        0.02, 0.002
    )
    worlds = training_worlds(
        Uncertainty(jig_xy_m=0.001, jig_yaw_rad=0.01, friction=0.2, mass=0.2), K, seed=3, iteration=1
    )
    weights, goals = layout.unflatten(np.repeat(theta, K, axis=0))
    return weights, goals, np.tile(worlds, (CANDIDATES, 1))


@pytest.fixture(scope="module")
def local(problem, generation) -> list[bytes]:
    from placectl.search.local_eval import LocalEvaluator

    return packed(LocalEvaluator(problem)(*generation))


class Fleet:
    """Workers of one router, started and killed by id."""

    def __init__(self, endpoint: str, config_path: Path, session: zenoh.Session) -> None:
        self.endpoint, self.config_path, self.session = endpoint, config_path, session
        self.procs: dict[str, subprocess.Popen] = {}

    def start(self, worker_id: str, env: dict[str, str] | None = None) -> None:
        proc = start_service(worker_args(self.endpoint, self.config_path, worker_id), env=env)
        self.procs[worker_id] = proc
        wait_for_line(proc, WORKER_READY)
        wait_until(lambda: worker_id in live_workers(self.session, timeout_s=1.0), f"{worker_id}'s token is visible")

    def kill(self, worker_id: str) -> None:
        os.kill(self.procs[worker_id].pid, signal.SIGKILL)
        self.procs.pop(worker_id).wait(10)

    def stop_all(self) -> None:
        for proc in self.procs.values():
            stop_process(proc)


@pytest.fixture(scope="module")
def fleet(zenoh_config_file: Path) -> Iterator[Fleet]:
    with running_router(zenoh_config_file) as endpoint:
        session = connect_session([endpoint], config_path=zenoh_config_file)
        fleet = Fleet(endpoint, zenoh_config_file, session)
        try:
            yield fleet
        finally:
            fleet.stop_all()
            session.close()


def test_a_generation_in_k_worlds_is_bitwise_the_same_on_1_2_3_workers_a_killed_and_a_restarted_one(
    fleet: Fleet, problem, generation, local
) -> None:
    with Dispatcher(fleet.session, request_timeout_s=30) as dispatcher:
        evaluator = RemoteEvaluator(dispatcher, problem_models(problem), "job-w1")
        for n in (1, 2, 3):
            fleet.start(f"w-{n}")
            wait_until(lambda n=n: len(dispatcher.live_workers()) == n, f"the dispatcher follows {n} workers")
            before = dispatcher.stats
            assert packed(evaluator(*generation)) == local, f"{n} workers"
            stats = dispatcher.stats
            assert set(stats.by_worker) == {f"w-{i}" for i in range(1, n + 1)}  # every live worker took some
            assert stats.problems_sent - before.problems_sent == 1  # the new worker's first request carried it
        assert dispatcher.stats.redispatched == dispatcher.stats.error_replies == 0

        out: dict = {}
        thread = threading.Thread(target=lambda: out.update(results=evaluator(*generation)), daemon=True)
        thread.start()
        wait_until(lambda: worker_info(fleet.session, "w-2").busy, "w-2 is simulating", every_s=0.002)
        fleet.kill("w-2")
        thread.join(60)
        assert not thread.is_alive() and packed(out["results"]) == local
        killed = dispatcher.stats
        assert killed.redispatched >= 1 and killed.duplicates == 0 and killed.timeouts == 0

        fleet.start("w-2")  # the same id, a new process: its cache is empty
        wait_until(lambda: len(dispatcher.live_workers()) == 3, "the dispatcher follows the restarted worker")
        assert packed(evaluator(*generation)) == local
        back = dispatcher.stats
        assert back.by_worker["w-2"] > killed.by_worker.get("w-2", 0)  # it worked again
        assert back.problems_sent + back.needs_problem > killed.problems_sent + killed.needs_problem  # re-sent
        assert back.error_replies == killed.error_replies and back.rests == 0  # nothing failed
        assert back.redispatched == killed.redispatched and back.samples == 5 * CANDIDATES * K


def test_a_worker_that_evicted_the_problem_is_sent_it_again_without_a_failure(
    fleet: Fleet, problem, generation, local
) -> None:
    from placectl.sim.scene import SceneConfig

    fleet.stop_all()
    fleet.procs.clear()
    fleet.start("w-small", env={"PLACE_MAX_PROBLEMS": "1"})
    moved = replace(problem, scene=SceneConfig(jig_pose=problem.scene.jig_pose.moved((0.0, 0.002, 0.0))))
    n = 2  # the first candidate in two worlds: the moved problem only has to differ
    sub = tuple(a[:n] for a in generation)
    # the stopped workers' tokens are gone at the router first (what a new dispatcher's get and history see)
    tokens = lambda: live_workers(fleet.session, timeout_s=1.0)  # noqa: E731
    wait_until(lambda: tokens() == ["w-small"], "w-small's token alone", detail=tokens)
    # A session of its own: the module's session saw w-2 SIGKILLed and restarted under the same id, and a new
    # liveliness subscriber on it was once handed w-2's token again although the router no longer had it
    # (CI: the dispatcher saw ['w-2', 'w-small'] for 30 s while a get on the same session said ['w-small']).
    session = connect_session([fleet.endpoint], config_path=fleet.config_path)
    with session, Dispatcher(session, request_timeout_s=30, max_samples_per_request=1) as dispatcher:
        wait_until(
            lambda: dispatcher.live_workers() == ["w-small"],
            "the dispatcher follows w-small alone",
            detail=lambda: (dispatcher.live_workers(), tokens()),
        )
        nominal = RemoteEvaluator(dispatcher, problem_models(problem), "job-w2")
        other = RemoteEvaluator(dispatcher, problem_models(moved), "job-w3")
        assert packed(nominal(*sub)) == local[:n]
        first_other = packed(other(*sub))  # w-small keeps only this one now
        assert packed(nominal(*sub)) == local[:n]  # needs_problem, re-sent with it
        assert packed(other(*sub)) == first_other
        stats = dispatcher.stats
        assert stats.needs_problem >= 2 and stats.samples == 4 * n
        assert stats.error_replies == stats.rests == stats.redispatched == stats.duplicates == 0
        assert worker_info(fleet.session, "w-small").problems == 1
