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
   best and current cost, placed, sigma norms, live workers, rollouts per second), each stored once
   through gateway outages and lost answers (gateway_link.py);
4. finish the job ``placed`` / ``not_placed`` as its best sample did in the search (kept by the loop, not
   simulated again) with the result (result_doc.py: the learned and the initial DMP sequence, the
   summary, the history, best theta).

Any exception in a job finishes it ``failed`` with a one-line error; the learner goes on with the next
job. A job whose problem a rollout request cannot carry (remote_eval.py) is simulated in this process
(``--unsupported local``, the default) or failed (``--unsupported fail``). One job's run: job_run.py.

The result equals ``job.run_job`` of the same demonstration and options: the same encoder, the same
switches, the same seeded search, rollouts that are bit-identical wherever they run, results in sample
order; a resumed job continues exactly as if it had not stopped (loop.LearnRun).

Liveliness token ``place/alive/learner/<learner_id>`` (keys.token_key). SIGINT/SIGTERM: stop
after the current iteration; the job stays claimed until its lease expires, then another learner resumes
it from the last checkpoint. A second signal abandons the iteration at once.

BLAS threads: pinned to one by the package's ``__init__`` (placectl.transport.blas) before numpy is
imported, as in every service.
"""

from __future__ import annotations

import sys
import traceback
from collections.abc import Sequence

import zenoh

from placectl.errors import PlaceError
from placectl.learner.dispatch import AbortedError, Dispatcher
from placectl.learner.gateway_link import GatewayLink
from placectl.learner.job_run import JobRunner, Stopped
from placectl.learner.lease import Lease, StopSignals, log
from placectl.learner.result_doc import one_line
from placectl.learner.settings import PROG, LearnerSettings, parse_settings
from placectl.schemas.jobs import ClaimedJob
from placectl.schemas.keys import token_key
from placectl.settings_util import run_main
from placectl.transport.runner import session_of


class LearnerService:
    """The learner's token, its dispatcher and the claim loop on one open session."""

    def __init__(self, session: zenoh.Session, settings: LearnerSettings, signals: StopSignals | None = None) -> None:
        self._session, self._settings = session, settings
        self._signals = signals or StopSignals()
        self._token = None
        self.gateway = GatewayLink(session, settings.learner_id, stop=self._signals.stop)
        self.dispatcher = Dispatcher(
            session,
            request_timeout_s=settings.request_timeout_s,
            rollout_timeout_s=settings.rollout_timeout_s,
            max_in_flight_per_worker=settings.max_in_flight,
            max_failures=settings.max_failures,
            rest_s=settings.rest_s,
            max_samples_per_request=settings.samples_per_request,
            wait_for_workers_s=settings.wait_for_workers_s,
            name=settings.learner_id,
        )
        self.jobs = JobRunner(session, settings, self._signals, self.dispatcher, self.gateway)
        self.outcomes: dict[str, int] = {}  # placed / not_placed / failed / stopped -> jobs

    def start(self) -> None:
        self._token = self._session.liveliness().declare_token(token_key("learner", self._settings.learner_id))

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
                claimed = self.gateway.claim(s.lease_s)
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
            outcome = self.jobs.run(claimed, lease)
            return outcome
        except (Stopped, AbortedError) as why:
            log(f"job {job_id} left unfinished: {why}")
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
            self.gateway.finish(job_id, "failed", error=error)
            outcome = "failed"
            return outcome
        finally:
            lease.close()
            self.outcomes[outcome] = self.outcomes.get(outcome, 0) + 1


def run(settings: LearnerSettings) -> int:
    """Connect, claim and run jobs until SIGINT/SIGTERM, shut down cleanly."""
    signals = StopSignals().install()
    session = session_of(settings)
    try:
        service = LearnerService(session, settings, signals)
        try:
            service.start()
            log(
                f"{settings.learner_id} claiming jobs (lease {settings.lease_s:g} s, request timeout "
                f"{settings.request_timeout_s:g} s, rollout timeout {settings.rollout_timeout_s:g} s, "
                f"{len(service.dispatcher.live_workers())} sim workers alive)"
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
