"""``place-learner``: claims jobs from the gateway and runs their policy search on the sim workers.

    place-learner [--connect tcp/...] [--learner-id ID] [--lease-s 30] [--request-timeout-s 30] ...

For each job, until SIGINT/SIGTERM:

1. claim it (``claim_job`` with ``lease_s``); a background thread renews the lease every third of it.
   Renew says the job was cancelled, or the lease was lost: the job stops after the current iteration
   and is not finished (the gateway accepts a finish only from the holder: a cancelled job stays
   cancelled, a lost one belongs to another learner);
2. a fresh job: encode the demonstration on the encoder service (``encode_remote``, the options built
   from the job's as ``placectl learn`` builds them from its flags: ``job.spec_from_options``), apply the
   switches (``problem.prepare``), make the optimiser and the generator from the seed (``job.new_run``).
   A job claimed again after a learner died: restore the checkpoint instead (the search state and the
   prepared problem; checkpoint.py) and go on from the iteration after it;
3. iterate: rollouts on the sim workers through the Dispatcher (dispatch.py, remote_eval.py); after
   every iteration, iteration 0 included, save a checkpoint and report progress (iteration, rollouts,
   best and current cost, placed, sigma norms, live workers, rollouts per second);
4. evaluate the best parameters once more and finish the job ``placed`` / ``not_placed`` with the
   result (JSON: the learned and the initial DMP sequence, the summary, the history, best theta).

Any exception in a job finishes it ``failed`` with a one-line error; the learner goes on with the next
job. A job whose cost the sim workers cannot compute as ``run_job`` does (placement shaping, the jerk
term: the rollout request has no fields for them, remote_eval.py) is simulated in this process
(``--unsupported local``, the default) or failed (``--unsupported fail``).

The result equals ``job.run_job`` of the same demonstration and options: the same encoder, the same
switches, the same seeded search, rollouts that are bit-identical wherever they run, results in sample
order; a resumed job continues exactly as if it had not stopped (loop.LearnRun).

Liveliness token ``place/alive/learner/<learner_id>`` (keys.learner_token_key). SIGINT/SIGTERM: stop
after the current iteration; the job stays claimed until its lease expires, then another learner resumes
it from the last checkpoint. A second signal abandons the iteration at once.

BLAS threads: OPENBLAS_NUM_THREADS and OMP_NUM_THREADS are set to 1 (unless set) before numpy is
imported, as in place-sim-worker.
"""

from __future__ import annotations

import os
import sys
from collections.abc import MutableMapping

BLAS_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")


def limit_blas_threads(environ: MutableMapping[str, str] = os.environ, loaded: bool | None = None) -> None:
    """Set each of BLAS_THREAD_VARS to 1 unless given; a no-op once numpy is loaded (too late to matter)."""
    if ("numpy" in sys.modules) if loaded is None else loaded:
        return
    for name in BLAS_THREAD_VARS:
        if not environ.get(name, "").strip():
            environ[name] = "1"


limit_blas_threads()

import math  # noqa: E402 - after the BLAS thread limit, which must precede numpy
import time  # noqa: E402
import traceback  # noqa: E402
from collections.abc import Sequence  # noqa: E402
from dataclasses import dataclass  # noqa: E402

import numpy as np  # noqa: E402
import zenoh  # noqa: E402

from placectl.clients import gateway as gw  # noqa: E402
from placectl.clients.encoder import encode_remote  # noqa: E402
from placectl.errors import PlaceError, RefusedError, UnavailableError  # noqa: E402
from placectl.learner.dispatch import AbortedError, Dispatcher  # noqa: E402
from placectl.learner.lease import CALL_TIMEOUT_S, Lease, StopSignals, log  # noqa: E402
from placectl.learner.remote_eval import RemoteEvaluator, UnsupportedByWorkersError, problem_models  # noqa: E402
from placectl.learner.settings import PROG, LearnerSettings, parse_settings  # noqa: E402
from placectl.schemas.convert_result import job_result  # noqa: E402
from placectl.schemas.jobs import MAX_EVENT_TEXT_CHARS, ClaimedJob  # noqa: E402
from placectl.schemas.keys import learner_token_key  # noqa: E402
from placectl.search.checkpoint import CheckpointError, dumps, loads  # noqa: E402
from placectl.search.job import encode_options_of, new_run, problem_of, progress_dict, spec_from_options, with_params  # noqa: E402
from placectl.search.local_eval import LocalEvaluator  # noqa: E402
from placectl.search.loop import LearnRun, Progress  # noqa: E402
from placectl.search.problem import Problem  # noqa: E402
from placectl.settings_util import run_main  # noqa: E402
from placectl.transport.config import connect_session  # noqa: E402

STORE_RETRY_S = 0.5  # while the gateway is away, checkpoints, progress and ends are retried this often
STORE_PATIENCE_S = 600.0  # and for this long

CHECKPOINT_FORMAT = 1
CLAIM_TIMEOUT_S = 30.0
ENCODER_RETRY_S = 0.5


def one_line(err: BaseException) -> str:
    """An exception as one line for a job's error: a PlaceError's own message, else its type and message."""
    text = str(err) if isinstance(err, PlaceError) else f"{type(err).__name__}: {err}"
    text = " ".join(text.split()) or type(err).__name__
    return text if len(text) <= MAX_EVENT_TEXT_CHARS else text[: MAX_EVENT_TEXT_CHARS - 3] + "..."


def _scalar(value: object) -> object:
    """A JSON-able event value: numpy scalars as Python ones, non-finite floats as None."""
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(value) else None
    return value


@dataclass
class JobState:
    problem: Problem
    run: LearnRun
    resumed_from: int | None


class Stopped(Exception):
    """The job stops without being finished (stop signal, cancelled, lease lost)."""


class LearnerService:
    """The learner's token, its dispatcher and the claim loop on one open session."""

    def __init__(self, session: zenoh.Session, settings: LearnerSettings, signals: StopSignals | None = None) -> None:
        self._session, self._settings = session, settings
        self._signals = signals or StopSignals()
        self._token = None
        self.dispatcher = Dispatcher(
            session,
            request_timeout_s=settings.request_timeout_s,
            max_in_flight_per_worker=settings.max_in_flight,
            max_failures=settings.max_failures,
            rest_s=settings.rest_s,
            max_samples_per_request=settings.samples_per_request,
            wait_for_workers_s=settings.wait_for_workers_s,
            name=settings.learner_id,
        )
        self.outcomes: dict[str, int] = {}  # placed / not_placed / failed / stopped -> jobs

    def start(self) -> None:
        self._token = self._session.liveliness().declare_token(learner_token_key(self._settings.learner_id))

    def stop(self) -> None:
        if self._token is not None:
            self._token.undeclare()
            self._token = None
        self.dispatcher.close()

    def serve(self) -> None:
        """Claim and run jobs until the stop signal."""
        s, stop = self._settings, self._signals.stop
        complained = ""
        while not stop.is_set():
            try:
                claimed = gw.claim_job(self._session, s.learner_id, s.lease_s, timeout_s=CLAIM_TIMEOUT_S)
            except PlaceError as err:
                if str(err) != complained:
                    log(f"cannot claim a job: {err}")
                    complained = str(err)
                stop.wait(s.poll_s)
                continue
            complained = ""
            if claimed is None:
                stop.wait(s.poll_s)
                continue
            try:
                self.run_claimed(claimed)
            except Exception:  # noqa: BLE001 - never take the learner down
                log(f"job {claimed.job_id}: unexpected error outside the job:")
                traceback.print_exc(file=sys.stderr)

    def run_claimed(self, claimed: ClaimedJob) -> str:
        """Run one claimed job to its end; what became of it: placed, not_placed, failed, or stopped."""
        s = self._settings
        job_id = claimed.job_id
        log(
            f"job {job_id} claimed (claim {claimed.claims}, checkpoint {claimed.checkpoint_iteration}, "
            f"{claimed.options.optimizer}, seed {claimed.options.seed})"
        )
        lease = Lease(self._session, job_id, s.learner_id, claimed.lease_s).start()
        outcome = "stopped"
        try:
            outcome = self._run(claimed, lease)
            return outcome
        except Stopped as why:
            log(f"job {job_id} left unfinished: {why}")
            return "stopped"
        except AbortedError as err:
            log(f"job {job_id} left unfinished: {err}")
            return "stopped"
        except Exception as err:  # noqa: BLE001 - any failure of the job fails the job, not the learner
            if lease.lost.is_set():
                log(f"job {job_id} left unfinished: {lease.message}")
                return "stopped"
            error = one_line(err)
            if not isinstance(err, PlaceError):
                log(f"job {job_id} failed with an unexpected error:")
                traceback.print_exc(file=sys.stderr)
            log(f"job {job_id} failed: {error}")
            self._finish(job_id, "failed", error=error)
            outcome = "failed"
            return outcome
        finally:
            lease.close()
            self.outcomes[outcome] = self.outcomes.get(outcome, 0) + 1

    def _run(self, claimed: ClaimedJob, lease: Lease) -> str:
        s = self._settings
        job_id, spec = claimed.job_id, spec_from_options(claimed.options)
        started_s = time.monotonic()
        state = self._restore(claimed) if claimed.checkpoint is not None else None
        if state is None:
            encoded = self._encode(claimed, encode_options_of(spec))
            problem = problem_of(encoded, spec)
            state = JobState(problem, new_run(problem, spec), None)
        run = state.run
        first_iteration = run.iteration + 1 if run.started else 0
        evaluate, where = self._evaluator(state.problem, job_id, first_iteration)
        done_here = 0
        acked: int | None = None  # the number of this claim's last stored event (None: none yet)

        def after(progress: Progress) -> None:
            nonlocal done_here, acked
            done_here += progress.rollouts - (run.history[-2].rollouts if len(run.history) > 1 else 0)
            elapsed = max(time.monotonic() - started_s, 1e-9)
            data = {
                **{k: _scalar(v) for k, v in progress_dict(progress).items() if k != "sigma_norms"},
                "sigma_weights": _scalar(progress.sigma_norms["weights"]),
                "sigma_goals": _scalar(progress.sigma_norms["goals"]),
                "live_workers": len(self.dispatcher.live_workers()),
                "rollouts_per_s": round(done_here / elapsed, 3),
                "evaluator": where,
                "learner_id": s.learner_id,
                "resumed_from": state.resumed_from,
            }
            mine = {"claims": claimed.claims, "iteration": progress.iteration}
            seq = self._call(
                lease,
                "checkpoint",
                lambda: gw.save_checkpoint(
                    self._session,
                    job_id,
                    s.learner_id,
                    progress.iteration,
                    dumps(
                        {"format": CHECKPOINT_FORMAT, "job_id": job_id, "run": run, "problem": state.problem},
                        s.key_bytes(),
                    ),
                    progress={k: data[k] for k in ("rollouts", "best_cost", "placed")},
                    timeout_s=60.0,
                ),
                after_seq=acked,
                **mine,
            )
            acked = acked if seq is None else seq
            seq = self._call(
                lease,
                "progress",
                lambda: gw.report_progress(self._session, job_id, s.learner_id, data, timeout_s=CALL_TIMEOUT_S),
                after_seq=acked,
                **mine,
            )
            acked = acked if seq is None else seq

        if not run.started:
            run.start(evaluate, on_progress=after)
        while not (why := run.stop_reason()):
            self._check_stop(lease)
            run.step(evaluate, on_progress=after)
        result = run.result(why)
        if lease.lost.is_set():
            raise Stopped(lease.message)
        learned_rollout = evaluate(*run.layout.unflatten(result.best_theta[None]))[0]
        learned = with_params(state.problem.sequence, run.layout, result.best_theta)
        document = job_result(
            job_id=job_id,
            initial=state.problem.sequence,
            learned=learned,
            result=result,
            placed=bool(learned_rollout.placed),
            reason=learned_rollout.reason[:MAX_EVENT_TEXT_CHARS],
            optimizer=spec.config.optimizer,
            seed=spec.seed,
            demo_pose=state.problem.demo_pose,
            claims=claimed.claims,
            resumed_from=state.resumed_from,
            evaluator=where,
            learner_id=s.learner_id,
        )
        summary = document.summary.model_dump(mode="json", exclude_unset=True)
        final = "placed" if document.summary.placed else "not_placed"
        self._finish(job_id, final, document.to_json().encode("utf-8"), summary)
        log(
            f"job {job_id} finished {final}: best cost {result.best_cost:.4g}, {result.rollouts} rollouts, "
            f"{result.iterations} iterations ({result.stopped_because})"
        )
        return final

    def _encode(self, claimed: ClaimedJob, options):
        """The encoder service's EncodeResult; while no encoder answers, ask again until encode_timeout_s."""
        deadline = time.monotonic() + self._settings.encode_timeout_s
        while True:
            left = deadline - time.monotonic()
            try:
                return encode_remote(self._session, claimed.demo, options, claimed.filename, timeout_s=max(left, 0.1))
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

    def _call(self, lease: Lease, what: str, call, *, claims: int, iteration: int, after_seq: int | None) -> int | None:
        """A checkpoint or progress report (``what``) of ``iteration``; a refusal means the job is no longer
        ours (cancelled or taken). The number of its stored event (None if not stored).

        While the gateway is away the call is retried and learning waits: an iteration whose
        checkpoint and progress are not stored is not followed by another, so nothing is lost. Before
        a retry, the events since ``after_seq`` (this claim's last stored one) say whether the failed
        attempt was stored after all."""

        def stored() -> int | None:
            return self._stored(lease.job_id, claims, after_seq, what, iteration)

        try:
            return self._until_stored(lease.job_id, what, call, lease, stored)
        except RefusedError as err:
            lease.give_up(str(err), cancelled="cancelled" in str(err))
        except PlaceError as err:  # not the gateway being away, or it stayed away too long
            log(f"job {lease.job_id}: {what} not stored: {err}")
        return None

    def _until_stored(self, job_id: str, what: str, call, lease: Lease | None = None, stored=None) -> int:
        """Call until the gateway answers; UnavailableError is retried every STORE_RETRY_S for at most
        STORE_PATIENCE_S, unless a stop signal comes or the lease is lost meanwhile. The number of the
        stored event.

        A failed call may have been stored all the same, its answer lost (the router or the gateway died
        between the gateway's commit and its answer): before each retry ``stored()`` (if given) says the
        number of the event the earlier attempt stored, or None, so that nothing is stored twice."""
        deadline = time.monotonic() + STORE_PATIENCE_S
        warned = False
        while True:
            try:
                if warned and stored is not None and (seq := stored()) is not None:
                    log(f"job {job_id}: {what} was stored, its answer lost; not sent again")
                    return seq
                seq = call().seq
                if warned:
                    log(f"job {job_id}: {what} stored after the gateway came back")
                return seq
            except UnavailableError as err:
                gone = self._signals.stop.is_set() or (lease is not None and lease.lost.is_set())
                if gone or time.monotonic() > deadline:
                    raise
                if not warned:
                    log(f"job {job_id}: {what} not stored yet ({err}); retrying until the gateway answers")
                    warned = True
                time.sleep(STORE_RETRY_S)

    def _stored(self, job_id: str, claims: int, after_seq: int | None, kind: str, iteration: int) -> int | None:
        """The number of this claim's ``kind`` event of ``iteration`` stored after event ``after_seq``
        (None: from the claim on), or None if there is none."""
        me = self._settings.learner_id
        seq, ours = (0, False) if after_seq is None else (after_seq + 1, True)
        while True:
            reply = gw.job_events(self._session, job_id, seq, timeout_s=CALL_TIMEOUT_S)
            for e in reply.events:
                if e.kind == "claimed":  # this claim's start, or another's (then nothing later is ours)
                    ours = e.data.get("learner_id") == me and e.data.get("claims") == claims
                elif ours and e.kind == kind and e.data.get("iteration") == iteration:
                    return e.seq
            if not reply.events or reply.next_seq <= seq:
                return None
            seq = reply.next_seq

    def _restore(self, claimed: ClaimedJob) -> JobState | None:
        try:
            state = loads(claimed.checkpoint or b"", self._settings.key_bytes())
            if not (
                isinstance(state, dict)
                and state.get("format") == CHECKPOINT_FORMAT
                and state.get("job_id") == claimed.job_id
                and isinstance(state.get("run"), LearnRun)
                and isinstance(state.get("problem"), Problem)
            ):
                raise CheckpointError("checkpoint is not a learner state of this job")
        except CheckpointError as err:
            log(
                f"job {claimed.job_id}: checkpoint of iteration {claimed.checkpoint_iteration} refused ({err}); starting again"
            )
            return None
        run = state["run"]
        log(f"job {claimed.job_id} resumed after iteration {run.iteration} ({run.rollouts} rollouts)")
        return JobState(state["problem"], run, run.iteration)

    def _evaluator(self, problem: Problem, job_id: str, first_iteration: int):
        try:
            models = problem_models(problem)
        except UnsupportedByWorkersError as err:
            if self._settings.unsupported == "fail":
                raise
            log(f"job {job_id}: simulated in this learner ({err})")
            return LocalEvaluator(problem), "local"
        return RemoteEvaluator(
            self.dispatcher, models, job_id, first_iteration=first_iteration, should_abort=self._should_abort
        ), "remote"

    def _should_abort(self) -> bool:
        """Abandon the iteration: a second stop signal, or a stop signal while no worker is alive."""
        return self._signals.abort.is_set() or (self._signals.stop.is_set() and not self.dispatcher.live_workers())

    def _finish(
        self, job_id: str, state: str, result: bytes = b"", summary: dict | None = None, error: str | None = None
    ) -> None:
        try:
            self._until_stored(
                job_id,
                f"its end ({state})",
                lambda: gw.finish_job(self._session, job_id, self._settings.learner_id, state, result, summary, error),
            )
        except PlaceError as err:
            log(f"job {job_id}: could not store its end ({state}): {err}")


def run(settings: LearnerSettings) -> int:
    """Connect, claim and run jobs until SIGINT/SIGTERM, shut down cleanly."""
    signals = StopSignals().install()
    connect_list = None if settings.connect is None else list(settings.connect)
    session = connect_session(
        connect_list,
        config_path=settings.config,
        connect_timeout_s=settings.connect_timeout_s,
        user=settings.zenoh_user,
        password_file=settings.zenoh_password_file,
    )
    try:
        service = LearnerService(session, settings, signals)
        try:
            service.start()
            log(
                f"{settings.learner_id} claiming jobs (lease {settings.lease_s:g} s, request timeout "
                f"{settings.request_timeout_s:g} s, {len(service.dispatcher.live_workers())} sim workers alive)"
            )
            service.serve()
        finally:
            service.stop()
    finally:
        session.close()
    done = ", ".join(f"{n} {what}" for what, n in sorted(service.outcomes.items())) or "no jobs"
    log(f"{settings.learner_id} stopped ({done})")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Console-script entry point."""
    return run_main(PROG, parse_settings, run, argv)


if __name__ == "__main__":
    sys.exit(main())
