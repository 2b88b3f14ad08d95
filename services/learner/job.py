"""A whole local learning job: encode, apply the switches, search, and what to give back to the user."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from placectl.encoder.convert import sequence_from_model
from placectl.encoder.dmp import DmpSequence
from placectl.encoder.pipeline import encode_demo
from placectl.learner.local_eval import make_evaluator
from placectl.learner.loop import LearnConfig, LearnResult, Progress, learn
from placectl.learner.optimizers import make_optimizer
from placectl.learner.params import ParamLayout
from placectl.learner.problem import Problem, Switches, prepare
from placectl.schemas.encode import EncodeOptions


@dataclass(frozen=True)
class JobSpec:
    encode: EncodeOptions = EncodeOptions()
    switches: Switches = Switches()
    config: LearnConfig = LearnConfig()
    subspace: str = "all"
    jig_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    seed: int = 0
    workers: int = 1


@dataclass(frozen=True)
class JobOutcome:
    problem: Problem
    initial: DmpSequence
    learned: DmpSequence
    result: LearnResult
    learned_rollout: object  # SampleResult of the learned parameters


def with_params(seq: DmpSequence, layout: ParamLayout, theta: np.ndarray) -> DmpSequence:
    W, G = layout.unflatten(theta[None])
    segments = []
    for k, s in enumerate(seq.segments):
        x0 = s.x0 if k == 0 else G[0, k - 1].copy()
        segments.append(replace(s, weights=W[0, k].copy(), goal=G[0, k].copy(), x0=x0))
    return replace(seq, segments=tuple(segments))


def run_job(data: bytes, spec: JobSpec, *, source: str = "<demo>", on_progress=None, should_stop=None) -> JobOutcome:
    encode = spec.encode if spec.switches.smooth_s is None else spec.encode.model_copy(update={"smooth_s": spec.switches.smooth_s})
    encoded = encode_demo(data, encode, source=source)
    seq0 = sequence_from_model(encoded.sequence)
    problem = prepare(seq0, np.asarray(encoded.demo.positions), spec.switches, spec.jig_offset_m)
    layout = ParamLayout.of(problem.sequence)
    theta0 = layout.initial(problem.sequence)
    optimizer = make_optimizer(spec.config.optimizer, layout, theta0, seed=spec.seed, popsize=spec.config.popsize, subspace=spec.subspace)
    evaluate = make_evaluator(problem, spec.workers)
    try:
        result = learn(layout, theta0, optimizer, evaluate, spec.config, np.random.default_rng(spec.seed),
                       on_progress=on_progress, should_stop=should_stop)
        learned_rollout = evaluate(*layout.unflatten(result.best_theta[None]))[0]
    finally:
        evaluate.close()
    learned = with_params(problem.sequence, layout, result.best_theta)
    return JobOutcome(problem, problem.sequence, learned, result, learned_rollout)


def progress_dict(p: Progress) -> dict:
    return {
        "iteration": p.iteration, "rollouts": p.rollouts, "best_cost": p.best_cost, "current_cost": p.current_cost,
        "placed": p.placed, "first_placed_rollout": p.first_placed_rollout, "executed": p.executed,
        "sigma_norms": p.sigma_norms,
    }
