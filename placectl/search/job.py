"""A whole local learning job: encode, apply the switches, search, and what to give back to the user.

The steps are also used one by one by the learner service (service.py), which encodes on the encoder
service, evaluates on sim workers and checkpoints the search after every iteration:
:func:`spec_from_options` (a job's options as a JobSpec: the one way ``placectl learn``, ``placectl
submit`` and the learner turn options into the search's types), :func:`encode_options_of`,
:func:`problem_of` and :func:`new_run`. ``run_job`` is these steps with the encoding and the rollouts done
locally, so the same options and seed give the same result in both; :func:`result_of` is its result
document (schemas/result.py), as the learner service assembles it. A robust job (robust.py) searches
through :func:`robust.robust_evaluator` and is then validated (validation.py) with the same evaluator.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from placectl.dmp.dmp import DmpSequence
from placectl.dmp.pipeline import encode_demos
from placectl.scenes.description import SceneDescription, default_scene
from placectl.schemas.convert_dmp import sequence_from_model
from placectl.schemas.convert_result import job_result
from placectl.schemas.convert_scene import description_of
from placectl.schemas.encode import EncodeOptions, EncodeResult, FitReport
from placectl.schemas.options import DEFAULTS, JobOptions
from placectl.schemas.result import JobResult
from placectl.search.local_eval import make_evaluator
from placectl.search.loop import LearnConfig, LearnResult, LearnRun, Progress
from placectl.search.optimizers import make_optimizer
from placectl.search.params import ParamLayout
from placectl.search.problem import SWITCHES_OFF, Problem, Switches, prepare
from placectl.search.robust import Risk, RobustSpec, robust_evaluator, uncertainty_of
from placectl.search.validation import Robustness, validate


@dataclass(frozen=True)
class JobSpec:
    """A job as the search runs it; the defaults are ``spec_from_options(JobOptions())``'s. ``workers``:
    local processes for the rollouts (no effect on the result)."""

    encode: EncodeOptions = EncodeOptions()
    switches: Switches = Switches()
    config: LearnConfig = LearnConfig()
    subspace: str = DEFAULTS.subspace
    jig_offset_m: tuple[float, float, float] = DEFAULTS.jig_offset_m
    seed: int = DEFAULTS.seed
    workers: int = 1
    robust: RobustSpec = RobustSpec()
    scene: SceneDescription = field(default_factory=default_scene)


THESIS_SPEC = JobSpec(switches=SWITCHES_OFF, config=LearnConfig(optimizer="thesis", max_rollouts=None), subspace="all")
"""The thesis's problem and optimiser: every switch off, all parameters learned, no rollout budget."""


@dataclass(frozen=True)
class JobOutcome:
    problem: Problem
    initial: DmpSequence
    learned: DmpSequence
    result: LearnResult
    learned_rollout: object  # SampleResult of the learned parameters (kept by the search, not re-simulated)
    robustness: Robustness | None = None  # a robust job's validation (None: a nominal job)
    fit: FitReport | None = None  # the encoder's fit check (schemas/encode.py)


def with_params(seq: DmpSequence, layout: ParamLayout, theta: np.ndarray) -> DmpSequence:
    W, G = layout.unflatten(theta[None])
    segments = []
    for k, s in enumerate(seq.segments):
        x0 = s.x0 if k == 0 else G[0, k - 1].copy()
        segments.append(replace(s, weights=W[0, k].copy(), goal=G[0, k].copy(), x0=x0))
    return replace(seq, segments=tuple(segments))


ENCODE_FIELDS = ("split_s", "orientation", "align", "combine", "rms_target", "denoise")  # JobOptions' encoder fields


def spec_from_options(options: JobOptions, *, workers: int = 1) -> JobSpec:
    """A job's options as the JobSpec the search runs (``placectl learn`` and the learner service alike)."""
    robust = RobustSpec(
        uncertainty=uncertainty_of(options.tolerances()),
        worlds=options.worlds,
        risk=Risk.parse(options.risk),
        placed_share=options.placed_share,
        validation_worlds=options.validation_worlds,
    )
    return JobSpec(
        encode=EncodeOptions(read=options.read_options(), **{name: getattr(options, name) for name in ENCODE_FIELDS}),
        switches=Switches(
            smooth_s=options.smooth_s or None,
            jig_frame=options.jig_frame,
            known_target=options.known_target,
            shaping=options.shaping,
            force_limit_n=options.force_limit_n,
            force_weight=options.force_weight,
            compliant_s=options.compliant_s,
        ),
        config=LearnConfig(
            optimizer=options.optimizer,
            max_iterations=options.iterations,
            max_rollouts=options.budget,
            stop_on_placed=not options.keep_going,
            target_cost=options.target_cost,
            max_wall_s=options.max_wall_s,
            worlds_per_sample=options.worlds,
            recheck_best=not robust.nominal,
        ),
        subspace=options.subspace,
        jig_offset_m=tuple(float(v) for v in options.jig_offset_m),
        seed=options.seed,
        workers=workers,
        robust=robust,
        scene=description_of(options.scene),
    )


def encode_options_of(spec: JobSpec) -> EncodeOptions:
    """The encoder's options: the smoothing switch is an encoder option."""
    if spec.switches.smooth_s is None:
        return spec.encode
    return spec.encode.model_copy(update={"smooth_s": spec.switches.smooth_s})


def problem_of(encoded: EncodeResult, spec: JobSpec) -> Problem:
    """The learning problem of an encoded demonstration: the switches and the jig offset applied."""
    seq0 = sequence_from_model(encoded.sequence)
    spread = None
    if encoded.spread is not None:  # several demonstrations: their spread is the search's initial sigma
        spread = ParamLayout.of(seq0).flatten(encoded.spread.weights_std, encoded.spread.goal_std)
    return prepare(
        seq0, np.asarray(encoded.demo.positions), spec.switches, spec.jig_offset_m, spread=spread, scene=spec.scene
    )


def new_run(problem: Problem, spec: JobSpec) -> LearnRun:
    """A fresh search from the problem's fit: the optimiser and the generator seeded by ``spec.seed``."""
    layout = ParamLayout.of(problem.sequence)
    theta0 = layout.initial(problem.sequence)
    optimizer = make_optimizer(
        spec.config.optimizer,
        layout,
        theta0,
        seed=spec.seed,
        popsize=spec.config.popsize,
        subspace=spec.subspace,
        spread=problem.spread,
    )
    return LearnRun(layout, theta0, optimizer, spec.config, np.random.default_rng(spec.seed))


def run_job(
    data: bytes,
    spec: JobSpec,
    *,
    source: str = "<demo>",
    more: Sequence[tuple[bytes, str]] = (),
    on_progress=None,
    should_stop=None,
) -> JobOutcome:
    """``more``: further demonstrations (file bytes, name) of the same task, encoded with the first as one
    (pipeline.encode_demos)."""
    encoded = encode_demos([(data, source), *more], encode_options_of(spec))
    problem = problem_of(encoded, spec)
    run = new_run(problem, spec)
    evaluate = make_evaluator(problem, spec.workers)
    try:
        search = robust_evaluator(evaluate, spec.robust, spec.seed)  # evaluate itself for a nominal job
        result = run.run(search, on_progress=on_progress, should_stop=should_stop)
        robustness = robustness_of(evaluate, run.layout, result, spec)
    finally:
        evaluate.close()
    learned = with_params(problem.sequence, run.layout, result.best_theta)
    # the learned rollout was simulated in the search
    return JobOutcome(problem, problem.sequence, learned, result, result.best_result, robustness, encoded.fit)


def robustness_of(inner, layout: ParamLayout, result: LearnResult, spec: JobSpec) -> Robustness | None:
    """A robust job's validation of its best parameters with the (unwrapped) evaluator ``inner``; None for
    a nominal job."""
    if spec.robust.nominal:
        return None
    weights, goals = layout.unflatten(result.best_theta[None])
    return validate(inner, weights, goals, spec.robust, spec.seed, result.best_share)


def result_of(outcome: JobOutcome, spec: JobSpec, job_id: str | None = None) -> JobResult:
    """The result document of a local run (``placectl learn --out``)."""
    return job_result(
        initial=outcome.initial,
        learned=outcome.learned,
        result=outcome.result,
        placed=bool(outcome.learned_rollout.placed),
        reason=outcome.learned_rollout.reason,
        optimizer=spec.config.optimizer,
        seed=spec.seed,
        demo_pose=outcome.problem.demo_pose,
        job_id=job_id,
        robustness=outcome.robustness,
        target_end_pose=outcome.problem.target_end_pose,
        jig_offset_m=spec.jig_offset_m,
        compliant_s=spec.switches.compliant_s,
        fit=outcome.fit,
        scene=spec.scene,
    )


def progress_dict(p: Progress) -> dict:
    return {
        "iteration": p.iteration,
        "rollouts": p.rollouts,
        "best_cost": p.best_cost,
        "current_cost": p.current_cost,
        "placed": p.placed,
        "first_placed_rollout": p.first_placed_rollout,
        "executed": p.executed,
        "sigma_norms": p.sigma_norms,
    }
