"""A finished search as the result document (schemas/result.py): the one assembly used by ``placectl learn``
and the learner service."""

from __future__ import annotations

import math

import numpy as np

from placectl.dmp.dmp import DmpSequence
from placectl.schemas.convert_dmp import sequence_to_model
from placectl.schemas.convert_scene import scene_bundle_model
from placectl.schemas.result import RESULT_FORMAT, EnvelopeRow, HistoryRow, JobResult, ResultSummary, Robustness
from placectl.search.loop import LearnResult, Progress

SERVICE_FIELDS = {"claims", "resumed_from", "evaluator", "learner_id"}


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def history_row(p: Progress) -> HistoryRow:
    """One iteration's progress as a row of the document's history."""
    return HistoryRow(
        iteration=p.iteration,
        rollouts=p.rollouts,
        best_cost=float(p.best_cost),
        current_cost=float(p.current_cost),
        placed=bool(p.placed),
        first_placed_rollout=p.first_placed_rollout,
        executed=int(p.executed),
        sigma_norms={k: float(v) for k, v in p.sigma_norms.items()},
    )


def robustness_model(r) -> Robustness | None:
    """search/validation.py's Robustness as the document's (None stays None)."""
    if r is None:
        return None
    return Robustness(
        train_placed_share=r.train_placed_share,
        validation_placed_share=r.validation_placed_share,
        validation_worlds=r.validation_worlds,
        envelope=[EnvelopeRow(scale=scale, placed_share=share) for scale, share in r.envelope],
        peak_force_n_p95=r.peak_force_n_p95,
    )


def job_result(
    *,
    initial: DmpSequence,
    learned: DmpSequence,
    result: LearnResult,
    placed: bool,
    reason: str,
    optimizer: str,
    seed: int,
    demo_pose: np.ndarray | None = None,
    job_id: str | None = None,
    robustness=None,
    target_end_pose: np.ndarray | None = None,
    jig_offset_m: tuple[float, float, float] | None = None,
    compliant_s: float | None = None,
    fit=None,
    scene=None,
    **service: int | str | None,
) -> JobResult:
    """The result document of a search that started from ``initial`` and learned ``learned`` (its best
    parameters, which ``placed`` the part or did not, ``reason`` saying why not). ``demo_pose`` (T, n_dof):
    the cost's reference [m, rad]; ``robustness``: a robust job's search/validation.py Robustness;
    ``target_end_pose`` (n_dof,) and ``jig_offset_m`` (3,): what a replay needs (placectl simulate
    --result); ``compliant_s``: the compliant final approach it was learned with; ``fit``: the encoder's
    FitReport of the demonstration; ``scene``: the SceneDescription (None or the bundled cover: not written).
    ``service``: the learner
    service's own summary fields (claims, resumed_from, evaluator, learner_id)."""
    if unknown := set(service) - SERVICE_FIELDS:
        raise TypeError(f"not a summary field of the learner service: {', '.join(sorted(unknown))}")
    summary = ResultSummary(
        placed=bool(placed),
        best_cost=_finite(result.best_cost),
        iterations=result.iterations,
        rollouts=result.rollouts,
        first_placed_rollout=result.first_placed_rollout,
        stopped_because=result.stopped_because,
        optimizer=optimizer,
        seed=seed,
        reason=reason,
        **service,
    )
    return JobResult(
        format=RESULT_FORMAT,
        job_id=job_id,
        summary=summary,
        learned=sequence_to_model(learned),
        initial=sequence_to_model(initial),
        best_theta=[float(v) for v in result.best_theta],
        history=[history_row(p) for p in result.history],
        demo_pose=None if demo_pose is None else np.asarray(demo_pose, dtype=float),
        target_end_pose=None if target_end_pose is None else np.asarray(target_end_pose, dtype=float),
        jig_offset_m=None if jig_offset_m is None else tuple(float(v) for v in jig_offset_m),
        compliant_s=compliant_s,
        robustness=robustness_model(robustness),
        **({} if fit is None else {"fit": fit}),
        **({} if scene is None or (bundle := scene_bundle_model(scene)) is None else {"scene": bundle}),
    )
