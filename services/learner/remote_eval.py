"""The learning loop's ``evaluate(weights, goals, worlds=None)`` on sim workers over Zenoh (through a Dispatcher).

:func:`problem_models` turns a prepared :class:`~placectl.search.problem.Problem` into the job's rollout
problem (schemas/problem.py: the sequence after the switches, the cost's reference trajectory, the
scene, the pre-check's target, the cost options and which parameters the search learns), once, with
its digest; :class:`RemoteEvaluator` sends each call's samples as their learned parameters and their
worlds, and returns ``SampleResult`` objects, as the local evaluators do, in sample order.

The cost options (``Problem.shaping``, ``jerk_weight``, ``force_limit_n``, ``force_weight``) travel in
the problem, so workers cost samples exactly as the local evaluators do. :func:`problem_models` refuses
only what the problem cannot carry (UnsupportedByWorkersError): a scene that differs from the default in
more than the jig's pose and compliance (another geometry or robot).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from placectl.errors import OptionError, ShapeError
from placectl.learner.dispatch import Dispatcher, RequestFactory, WaitHook
from placectl.learner.dispatch_events import FailedSample
from placectl.learner.failed_rollout import failed_result
from placectl.schemas.convert_problem import COST_FIELDS, problem_to_model
from placectl.schemas.convert_sim import result_from_model
from placectl.schemas.problem import RolloutProblemModel, problem_digest
from placectl.schemas.rollout import RolloutRequest, check_samples
from placectl.search.params import ParamLayout
from placectl.search.problem import Problem
from placectl.sim.rollout_problem import RolloutProblem
from placectl.sim.sample_result import SampleResult

SHARED_FIELDS = ("sequence", "demo_pose", "target_end_pose", "scene", *COST_FIELDS)
"""What a search Problem and a RolloutProblem have alike, under the same names."""


class UnsupportedByWorkersError(OptionError):
    """The problem needs something the rollout problem cannot tell a sim worker."""


@dataclass(frozen=True)
class ProblemModels:
    """One job's rollout problem: its core value (which entries are learned), its wire model and digest."""

    core: RolloutProblem
    model: RolloutProblemModel
    digest: str

    @classmethod
    def of(cls, core: RolloutProblem) -> ProblemModels:
        try:
            model = problem_to_model(core)
        except ValueError as err:
            raise UnsupportedByWorkersError(f"the job's {err}") from None
        return cls(core, model, problem_digest(model))

    @cached_property
    def everything(self) -> ProblemModels:
        """The same problem with every parameter learned (for samples that change entries this one does not)."""
        return (
            self
            if self.core.learns_everything
            else ProblemModels.of(replace(self.core, learned_weights=None, learned_goals=None))
        )

    def request(
        self,
        job_id: str,
        iteration: int,
        first_sample: int,
        params: np.ndarray,
        worlds: np.ndarray | None = None,
        with_problem: bool = False,
    ) -> RolloutRequest:
        """The request of samples ``params`` (B, n_learned) in ``worlds`` (B, 6) or None (nominal), validated."""
        return RolloutRequest(
            job_id=job_id,
            iteration=iteration,
            first_sample=first_sample,
            problem_digest=self.digest,
            problem=self.model if with_problem else None,
            params=np.ascontiguousarray(params, dtype=np.float64),
            worlds=None if worlds is None else np.ascontiguousarray(worlds, dtype=np.float64),
        )

    def requests(
        self, job_id: str, iteration: int, params: np.ndarray, worlds: np.ndarray | None = None
    ) -> RequestFactory:
        """The request factory of one generation: samples ``params`` (N, n_learned) in ``worlds`` (N, 6) or
        None. The arrays are checked here once (schemas/rollout.check_samples, ValueError); each request is
        then made of read-only slices of them without being validated again. Consecutive samples with the
        same parameters, bit for bit (a robust generation: each candidate in K worlds), share one row
        (``sample_rows``); a request without such samples is the request, byte for byte, that
        :meth:`request` gives (tested). benchmarks/bench_request_path.py measures both paths."""
        params = _read_only(params)
        worlds = None if worlds is None else _read_only(worlds)
        check_samples(params, worlds, self.model.n_learned, max_samples=None)
        bits = params.view(np.uint64)  # bit for bit: -0.0 is not 0.0, a NaN is kept with its payload
        starts_run = np.ones(params.shape[0], dtype=bool)
        starts_run[1:] = np.any(bits[1:] != bits[:-1], axis=1)
        run_of = (np.cumsum(starts_run) - 1).astype(np.int32)  # sample -> its run of equal rows
        distinct = _frozen(params[starts_run])  # run -> its row

        def factory(first: int, n: int, with_problem: bool) -> RolloutRequest:
            r0, r1 = int(run_of[first]), int(run_of[first + n - 1])
            if r1 - r0 + 1 == n:
                rows, sample_rows = params[first : first + n], None
            else:
                rows, sample_rows = distinct[r0 : r1 + 1], _frozen(run_of[first : first + n] - r0)
            return RolloutRequest.of_checked(
                job_id=job_id,
                iteration=iteration,
                first_sample=first,
                problem_digest=self.digest,
                problem=self.model if with_problem else None,
                params=rows,
                sample_rows=sample_rows,
                worlds=None if worlds is None else worlds[first : first + n],
            )

        return factory


def _frozen(arr: np.ndarray) -> np.ndarray:
    arr.setflags(write=False)
    return arr


def _read_only(arr: np.ndarray) -> np.ndarray:
    """A C-contiguous float64 array that cannot be written through (a copy unless ``arr`` is one already)."""
    out = np.ascontiguousarray(arr, dtype=np.float64)
    if out.flags.writeable:
        out = out.copy() if out is arr else out
        out.setflags(write=False)
    return out


def problem_models(problem: Problem, learned: np.ndarray | None = None) -> ProblemModels:
    """The rollout problem of a prepared problem whose search learns the entries ``learned`` (a (size,) bool
    mask of the flat parameter vector, search/params.py order; None: all); UnsupportedByWorkersError if
    workers cannot cost it alike."""
    lw = lg = None
    if learned is not None:
        weights, goals = ParamLayout.of(problem.sequence).unflatten(np.asarray(learned, dtype=bool)[None])
        lw, lg = weights[0], goals[0]
    core = RolloutProblem(
        **{name: getattr(problem, name) for name in SHARED_FIELDS}, learned_weights=lw, learned_goals=lg
    )
    return ProblemModels.of(core)


class RemoteEvaluator:
    """``evaluate(weights (B, n_seg, n_dof, n_basis), goals (B, n_seg, n_dof), worlds (B, 6) | None) ->
    [SampleResult]`` on sim workers.

    Each call is one generation on the wire, numbered ``first_iteration``, +1, ... (a run resumed after
    iteration k starts at k + 1, so the numbers match the learner's iterations). A sample that changes an
    entry the problem does not learn is sent under the problem that learns everything (another digest).
    A sample the dispatcher gave up (its rollout killed or hung its workers) gets failed_rollout's result;
    ``failed`` keeps them (FailedSample, each with its iteration) until :meth:`take_failed`.
    """

    def __init__(
        self,
        dispatcher: Dispatcher,
        models: ProblemModels,
        job_id: str,
        *,
        first_iteration: int = 0,
        should_abort: Callable[[], bool] | None = None,
        on_wait: WaitHook | None = None,
    ) -> None:
        self.dispatcher, self.models, self.job_id = dispatcher, models, job_id
        self.iteration = first_iteration
        self.should_abort, self.on_wait = should_abort, on_wait
        self.rollouts = 0
        self.failed: list[tuple[int, FailedSample]] = []

    def take_failed(self) -> list[FailedSample]:
        """The samples given up since the last call (in order)."""
        failed, self.failed = self.failed, []
        return [f for _, f in failed]

    def __call__(self, weights: np.ndarray, goals: np.ndarray, worlds: np.ndarray | None = None) -> list[SampleResult]:
        models = self.models
        params = models.core.learned_params(weights, goals)
        if params is None:
            models = models.everything
            params = models.core.learned_params(weights, goals)
        params.setflags(write=False)  # learned_params made it for this call: frozen, the requests slice it uncopied
        iteration = self.iteration
        try:
            factory = models.requests(self.job_id, iteration, params, worlds)
        except ValueError as err:
            raise ShapeError(f"the generation's samples: {err}") from None
        results = self.dispatcher.evaluate(
            self.job_id,
            iteration,
            factory,
            params.shape[0],
            problem_digest=models.digest,
            should_abort=self.should_abort,
            on_wait=self.on_wait,
        )
        self.iteration += 1
        self.rollouts += len(results)
        out = []
        for m in results:
            if isinstance(m, FailedSample):
                self.failed.append((iteration, m))
                out.append(failed_result(models.core, len(m.tries)))
            else:
                out.append(result_from_model(m))
        return out

    def close(self) -> None:
        """The dispatcher belongs to the caller: nothing to do (same interface as local_eval's evaluators)."""
