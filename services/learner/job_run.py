"""Running one claimed job: its search state, the iterations with their reports, and its end.

A fresh job is encoded on the encoder service (retried while no encoder answers) and prepared as
``placectl learn`` would (``job.spec_from_options``, ``problem_of``, ``new_run``); a job claimed again
resumes from its checkpoint (job_state.py). Rollouts run on the sim workers (remote_eval.py) or, for a
problem a rollout request cannot carry, in this process. After every iteration its checkpoint and its
progress are stored (gateway_link.py); at the end the job is finished ``placed`` / ``not_placed`` as
its best sample did in the search (the loop keeps it: nothing is simulated again), with the result
document (result_doc.py). A sample the dispatcher gave up (its rollout killed or hung its sim workers:
failed_rollout.py) is costed as a failed rollout and named in its iteration's progress event
(``failed_samples``, ``failed_samples_tries``). An iteration without sim workers waits for them
(job_wait.py); when the job's wall-time limit passes meanwhile, the job ends with the state of its last
checkpoint (the iterations before the wait), or fails if there is none.

A robust job (search/robust.py) searches through the robust wrapper around that evaluator, numbered from
the same first iteration, and its best parameters are then replayed in the validation worlds
(search/validation.py) through it: the rollouts carry their worlds (``RemoteEvaluator(weights, goals,
worlds)``). A validation that would wait for sim workers past the job's wall-time limit is left out.
"""

from __future__ import annotations

import time

import zenoh

from placectl.clients.encoder import encode_remote
from placectl.errors import UnavailableError
from placectl.learner.dispatch import Dispatcher
from placectl.learner.failed_rollout import failed_fields
from placectl.learner.gateway_link import ClaimReports, GatewayLink
from placectl.learner.job_state import JobState, checkpoint_bytes, restore, run_of
from placectl.learner.job_wait import JobWatch, WallTimeWhileWaiting
from placectl.learner.lease import Lease, StopSignals, log
from placectl.learner.remote_eval import RemoteEvaluator, UnsupportedByWorkersError, problem_models
from placectl.learner.result_doc import progress_data
from placectl.learner.settings import LearnerSettings
from placectl.schemas.convert_result import job_result
from placectl.schemas.jobs import MAX_EVENT_TEXT_CHARS, ClaimedJob
from placectl.search.job import (
    encode_options_of,
    new_run,
    problem_of,
    robustness_of,
    spec_from_options,
    with_params,
)
from placectl.search.local_eval import LocalEvaluator
from placectl.search.loop import LearnRun, Progress
from placectl.search.problem import Problem
from placectl.search.robust import robust_evaluator

ENCODER_RETRY_S = 0.5


class Stopped(Exception):  # noqa: N818 - not an error: the job is left to its lease, unfinished
    """The job stops without being finished (stop signal, cancelled, lease lost)."""


class JobRunner:
    """Runs claimed jobs with the learner's session, settings, stop signals, dispatcher and gateway link."""

    def __init__(
        self,
        session: zenoh.Session,
        settings: LearnerSettings,
        signals: StopSignals,
        dispatcher: Dispatcher,
        gateway: GatewayLink,
    ) -> None:
        self._session, self._settings, self._signals = session, settings, signals
        self.dispatcher, self.gateway = dispatcher, gateway

    def run(self, claimed: ClaimedJob, lease: Lease) -> str:
        """Run the job to its end: ``placed`` or ``not_placed`` (finished). Raises Stopped when it must be
        left unfinished, AbortedError on a second stop signal, any other error when it failed."""
        s = self._settings
        job_id, spec = claimed.job_id, spec_from_options(claimed.options)
        started_s = time.monotonic()
        state = restore(claimed, s.key_bytes()) if claimed.checkpoint is not None else None
        if state is None:
            encoded = self._encode(claimed, encode_options_of(spec))
            problem = problem_of(encoded, spec)
            state = JobState(problem, new_run(problem, spec), None, encoded.fit)
        run = state.run
        reports = self.gateway.reports(lease, claimed.claims)
        watch = JobWatch(self.dispatcher, self._signals, lease, reports, spec.config.max_wall_s)
        inner, where = self._evaluator(state.problem, job_id, run, watch)
        first_iteration = run.iteration + 1 if run.started else 0
        evaluate = robust_evaluator(inner, spec.robust, spec.seed, first_iteration=first_iteration)
        done_here = 0
        last_checkpoint = claimed.checkpoint if state.resumed_from is not None else None

        def after(progress: Progress) -> None:
            nonlocal done_here, last_checkpoint
            done_here += progress.rollouts - (run.history[-2].rollouts if len(run.history) > 1 else 0)
            per_s = done_here / max(time.monotonic() - started_s, 1e-9)
            failed = inner.take_failed() if isinstance(inner, RemoteEvaluator) else []
            for f in failed:
                log(f"job {job_id}: iteration {progress.iteration}: sample {f.sample} given up: {'; '.join(f.tries)}")
            last_checkpoint = self._report(reports, state, progress, where, per_s, failed_fields(failed))

        try:
            if not run.started:
                watch.begin_iteration(0, run.wall_s)
                run.start(evaluate, on_progress=after)
            while not (why := run.stop_reason()):
                self._check_stop(lease)
                watch.begin_iteration(run.iteration + 1, run.wall_s)
                run.step(evaluate, on_progress=after)
        except WallTimeWhileWaiting as stop:
            if last_checkpoint is None:
                raise UnavailableError(
                    f"no sim worker came within the job's wall-time limit of {spec.config.max_wall_s:g} s "
                    "(nothing was simulated): start place-sim-worker processes and submit the job again"
                ) from None
            run, why = run_of(last_checkpoint, s.key_bytes(), job_id), str(stop)
            log(f"job {job_id}: {why}; ending with the {run.iteration + 1} iterations before the wait")
        result = run.result(why)
        try:
            robustness = robustness_of(inner, run.layout, result, spec)  # a robust job's validation (None: nominal)
        except WallTimeWhileWaiting as stop:
            log(f"job {job_id}: its validation left out: {stop}")
            robustness = None
        if lease.lost.is_set():
            raise Stopped(lease.message)
        placed, reason = result.best_placed, result.best_reason
        if placed is None:  # a run checkpointed before the loop kept its best sample's outcome: simulate it once
            rollout = evaluate(*run.layout.unflatten(result.best_theta[None]))[0]
            placed, reason = bool(rollout.placed), rollout.reason
        learned = with_params(state.problem.sequence, run.layout, result.best_theta)
        document = job_result(
            job_id=job_id,
            initial=state.problem.sequence,
            learned=learned,
            result=result,
            placed=bool(placed),
            reason=reason[:MAX_EVENT_TEXT_CHARS],
            optimizer=spec.config.optimizer,
            seed=spec.seed,
            demo_pose=state.problem.demo_pose,
            robustness=robustness,
            target_end_pose=state.problem.target_end_pose,
            jig_offset_m=spec.jig_offset_m,
            compliant_s=spec.switches.compliant_s,
            fit=state.fit,
            scene=spec.scene,
            claims=claimed.claims,
            resumed_from=state.resumed_from,
            evaluator=where,
            learner_id=s.learner_id,
        )
        summary = document.summary.model_dump(mode="json", exclude_unset=True)
        final = "placed" if document.summary.placed else "not_placed"
        self.gateway.finish(job_id, final, document.to_json().encode("utf-8"), summary)
        log(
            f"job {job_id} finished {final}: best cost {result.best_cost:.4g}, {result.rollouts} rollouts, "
            f"{result.iterations} iterations ({result.stopped_because})"
        )
        return final

    def _report(
        self, reports: ClaimReports, state: JobState, progress: Progress, where: str, per_s: float, more: dict
    ) -> bytes:
        """After an iteration: its checkpoint, then its progress event (with ``more``: the samples given up,
        failed_rollout.failed_fields) (each stored once); the checkpoint."""
        s = self._settings
        data = progress_data(
            progress,
            live_workers=len(self.dispatcher.live_workers()),
            rollouts_per_s=round(per_s, 3),
            evaluator=where,
            learner_id=s.learner_id,
            resumed_from=state.resumed_from,
            **more,
        )
        checkpoint = checkpoint_bytes(reports.lease.job_id, state, s.key_bytes())
        reports.checkpoint(progress.iteration, checkpoint, {k: data[k] for k in ("rollouts", "best_cost", "placed")})
        reports.progress(progress.iteration, data)
        return checkpoint

    def _encode(self, claimed: ClaimedJob, options):
        """The encoder service's EncodeResult; while no encoder answers, ask again until encode_timeout_s."""
        deadline = time.monotonic() + self._settings.encode_timeout_s
        while True:
            left = deadline - time.monotonic()
            try:
                more = [(m.data, m.filename) for m in claimed.more_demos]
                return encode_remote(
                    self._session, claimed.demo, options, claimed.filename, timeout_s=max(left, 0.1), more_demos=more
                )
            except UnavailableError:
                if left <= ENCODER_RETRY_S:
                    raise
                if self._signals.stop.wait(ENCODER_RETRY_S):
                    raise Stopped("stop signal while waiting for an encoder") from None

    def _check_stop(self, lease: Lease) -> None:
        if self._signals.stop.is_set():
            raise Stopped("stop signal (the job stays claimed until its lease expires; another learner resumes it)")
        if lease.lost.is_set():
            raise Stopped(lease.message)

    def _evaluator(self, problem: Problem, job_id: str, run: LearnRun, watch: JobWatch):
        """The job's evaluator: on the sim workers, sending only the parameters the optimiser learns (its
        ``active`` mask; all for the thesis's PGPE), or in this process."""
        try:
            models = problem_models(problem, getattr(run.optimizer, "active", None))
        except UnsupportedByWorkersError as err:
            if self._settings.unsupported == "fail":
                raise
            log(f"job {job_id}: simulated in this learner ({err})")
            return LocalEvaluator(problem), "local"
        evaluator = RemoteEvaluator(
            self.dispatcher,
            models,
            job_id,
            first_iteration=run.iteration + 1 if run.started else 0,
            should_abort=watch.should_abort,
            on_wait=watch.on_wait,
        )
        return evaluator, "remote"
