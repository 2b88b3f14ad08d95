"""The resumable learning loop: a LearnRun checkpointed after iteration k and restored elsewhere goes on
exactly as if it had not stopped (same history, same result), for every optimiser; also after every
iteration in a row, in another process, and on the placement problem itself (no Zenoh)."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path

import numpy as np
import pytest

from placectl.search.checkpoint import VERSION, CheckpointError
from placectl.search.loop import LearnConfig, LearnResult, LearnRun, learn
from placectl.search.optimizers import make_optimizer
from placectl.search.params import ParamLayout

LAYOUT = ParamLayout(n_segments=2, n_dof=2, n_basis=3)
TARGET = np.random.default_rng(42).normal(0.0, 0.05, LAYOUT.size)
ITERATIONS = 12


@dataclass(frozen=True)
class Result:  # what the loop reads of a SampleResult
    cost: float
    segment_costs: np.ndarray
    placed: bool
    executed: bool


def bowl_evaluate(weights: np.ndarray, goals: np.ndarray) -> list[Result]:
    """A quadratic bowl around TARGET; 'placed' once within 1e-3 (so first_placed moves too)."""
    theta = np.stack([LAYOUT.flatten(weights[i], goals[i]) for i in range(weights.shape[0])])
    err2 = (theta - TARGET) ** 2
    seg = np.stack(
        [err2[:, k * LAYOUT.block : (k + 1) * LAYOUT.block].sum(axis=1) for k in range(LAYOUT.n_segments)], axis=1
    )
    return [Result(float(seg[i].sum()), seg[i], bool(seg[i].sum() < 1e-3), True) for i in range(theta.shape[0])]


def new_run(name: str, seed: int = 3) -> LearnRun:
    config = LearnConfig(optimizer=name, max_iterations=ITERATIONS, stop_on_placed=False, popsize=6)
    theta0 = np.zeros(LAYOUT.size)
    return LearnRun(
        LAYOUT, theta0, make_optimizer(name, LAYOUT, theta0, seed=seed, popsize=6), config, np.random.default_rng(seed)
    )


def assert_same(a: LearnResult, b: LearnResult) -> None:
    assert a.history == b.history  # every Progress: costs, counters, sigma norms
    assert (a.best_cost, a.placed, a.iterations, a.rollouts, a.first_placed_rollout, a.stopped_because) == (
        b.best_cost,
        b.placed,
        b.iterations,
        b.rollouts,
        b.first_placed_rollout,
        b.stopped_because,
    )
    assert np.array_equal(a.best_theta, b.best_theta)


@pytest.mark.parametrize("name", ["thesis", "cma", "thesis-basic", "pgpe"])
@pytest.mark.parametrize("k", [0, 1, 5, ITERATIONS])
def test_a_run_restored_from_iteration_k_continues_exactly(name: str, k: int) -> None:
    uninterrupted = new_run(name).run(bowl_evaluate)
    assert uninterrupted.iterations == ITERATIONS and len(uninterrupted.history) == ITERATIONS + 1
    first = new_run(name)
    first.start(bowl_evaluate)
    for _ in range(k):
        first.step(bowl_evaluate)
    data = first.to_bytes()
    del first
    np.random.seed(99)  # other work in between (cma seeds numpy's global generator when it is made)
    new_run(name, seed=5).run(bowl_evaluate)
    restored = LearnRun.from_bytes(data)
    assert restored.iteration == k and restored.started
    assert_same(restored.run(bowl_evaluate), uninterrupted)
    assert_same(
        learn(
            LAYOUT,
            np.zeros(LAYOUT.size),
            new_run(name).optimizer,
            bowl_evaluate,
            new_run(name).config,
            np.random.default_rng(3),
        ),
        uninterrupted,
    )  # learn() is the same loop


@pytest.mark.parametrize("name", ["thesis", "cma", "thesis-basic", "pgpe"])
def test_checkpointing_after_every_iteration_changes_nothing(name: str) -> None:
    uninterrupted = new_run(name).run(bowl_evaluate)
    run = new_run(name)
    run.start(bowl_evaluate)
    while not run.stop_reason():
        run = LearnRun.from_bytes(run.to_bytes(b"key"), b"key")
        run.step(bowl_evaluate)
    assert_same(run.result(run.stop_reason()), uninterrupted)


RESTORE_IN_A_CHILD = """
import json, sys
sys.path.insert(0, sys.argv[1])
from test_resumable_loop import bowl_evaluate
from placectl.search.loop import LearnRun
from placectl.search.job import progress_dict
r = LearnRun.from_bytes(sys.stdin.buffer.read()).run(bowl_evaluate)
print(json.dumps({"history": [progress_dict(p) for p in r.history], "best_theta": r.best_theta.tolist()}))
"""


@pytest.mark.parametrize("name", ["thesis", "cma", "thesis-basic", "pgpe"])
def test_another_process_resumes_the_bytes(name: str) -> None:
    from placectl.search.job import progress_dict

    uninterrupted = new_run(name).run(bowl_evaluate)
    run = new_run(name)
    run.start(bowl_evaluate)
    for _ in range(4):
        run.step(bowl_evaluate)
    out = subprocess.run(
        [sys.executable, "-c", RESTORE_IN_A_CHILD, str(Path(__file__).parent)],
        input=run.to_bytes(),
        capture_output=True,
        timeout=120,
        check=True,
    )
    child = json.loads(out.stdout)
    assert child["history"] == json.loads(json.dumps([progress_dict(p) for p in uninterrupted.history]))
    assert child["best_theta"] == uninterrupted.best_theta.tolist()


@pytest.mark.parametrize(
    ("name", "budget", "k"), [("thesis", 9, 2), ("cma", 13, 1), ("thesis-basic", 7, 1), ("pgpe", 13, 2)]
)
def test_the_placement_search_resumes_exactly(name: str, budget: int, k: int) -> None:
    """The real problem: the partial demonstration (switches off), local rollouts, as run_job runs it."""
    from placectl.dmp.pipeline import encode_demo
    from placectl.search.job import JobSpec, problem_of, run_job
    from placectl.search.job import new_run as job_run
    from placectl.search.local_eval import LocalEvaluator
    from placectl.search.problem import SWITCHES_OFF

    data = files("placectl").joinpath("examples/demo_partial.csv").read_bytes()
    spec = JobSpec(
        switches=SWITCHES_OFF,
        config=LearnConfig(optimizer=name, max_rollouts=budget, stop_on_placed=False, popsize=4),
        subspace="all",
        seed=7,
    )
    whole = run_job(data, spec).result
    problem = problem_of(encode_demo(data, spec.encode), spec)
    evaluate = LocalEvaluator(problem)
    run = job_run(problem, spec)
    run.start(evaluate)
    for _ in range(k):
        run.step(evaluate)
    resumed = LearnRun.from_bytes(run.to_bytes()).run(LocalEvaluator(problem))
    assert_same(resumed, whole)
    assert resumed.rollouts == budget


def test_a_run_cannot_start_twice_or_step_before_starting() -> None:
    run = new_run("thesis")
    with pytest.raises(RuntimeError, match="start"):
        run.step(bowl_evaluate)
    run.start(bowl_evaluate)
    with pytest.raises(RuntimeError, match="already started"):
        run.start(bowl_evaluate)
    with pytest.raises(CheckpointError):
        LearnRun.from_bytes(run.to_bytes()[:-5])
    with pytest.raises(CheckpointError, match="format version 2, this learner reads version 3"):
        LearnRun.from_bytes(b"PLCKPT" + bytes([2, 0]) + b"\x80\x04cbuiltins\neval\n(S'1'\ntR.")  # an old pickle
    assert VERSION == 3


@pytest.mark.parametrize(("subspace", "popsize"), [("all", 10), ("goals", 4), ("last", 6)])
def test_cma_states_of_every_shape_pass_the_checkpoint_reader(subspace: str, popsize: int) -> None:
    """Which cma classes a state holds depends on its dimension and popsize (e.g. TPA step-size control)."""
    layout = ParamLayout(n_segments=4, n_dof=6, n_basis=15)
    theta0 = np.zeros(layout.size)
    config = LearnConfig(optimizer="cma", popsize=popsize)
    run = LearnRun(
        layout,
        theta0,
        make_optimizer("cma", layout, theta0, popsize=popsize, subspace=subspace),
        config,
        np.random.default_rng(0),
    )
    rng = np.random.default_rng(1)

    def evaluate(W, G):
        return [Result(float(c), np.full(4, c / 4), False, True) for c in rng.random(W.shape[0])]

    run.start(evaluate)
    for _ in range(3):
        run.step(evaluate)
        restored = LearnRun.from_bytes(run.to_bytes())
        assert np.array_equal(restored.optimizer.mean, run.optimizer.mean) and restored.history == run.history
