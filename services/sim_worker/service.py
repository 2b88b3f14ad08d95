"""``place-sim-worker``: simulates rollout batches on its own key ``place/worker/<worker_id>/rollout``.

A thin shell: decode a RolloutRequest, find its problem (schemas/problem.py) by digest, evaluate its
samples with the core (``samples.SampleEvaluator``), encode the RolloutReply (or the error) as the
reply. Zenoh does not load-balance queries (docs/design.md, Zenoh), so each worker serves its own key and
declares the liveliness token ``place/alive/worker/<worker_id>``; the learner dispatches to live workers.

Problems by digest (:class:`WorkerCore`): a request that carries its problem has it checked against its
digest (a mismatch is refused, ``bad_message``) and kept (placectl/sim/problem_cache.py: least recently
used out, at most ``max_problems`` and ``max_problem_bytes``); a request that names a problem the worker
does not hold is answered ``needs_problem`` (the learner sends it again with the problem). One compiled
scene per distinct scene (the latest MAX_CACHED_SCENES), shared by the problems set in it.

One worker thread (one MuJoCo model per process, two cores per machine): the zenoh callback only hands
the query to a queue (a blocking callback stalls the whole session); at most ``max_queued`` (2) wait
behind the one in progress, a further request is answered at once with ``refused`` so the learner
re-dispatches it. Every failure becomes an error reply; NaN parameters are a failed *result*. A second
queryable ``place/worker/<worker_id>/info`` answers at once with a WorkerInfo (host, pid, load).

SIGINT/SIGTERM: undeclare the token and the queryables, answer waiting requests ``unavailable``, let the
one in progress finish (at most SimWorkerService.grace_s, 5 s), close the session, exit 0.

BLAS threads: the package's ``__init__`` pins them to one before numpy is imported (placectl.transport.blas).
"""

from __future__ import annotations

import os
import socket
import sys
import time
import traceback
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import zenoh

from placectl.errors import NeedsProblemError
from placectl.schemas.convert_problem import problem_from_model
from placectl.schemas.convert_sim import result_to_model
from placectl.schemas.keys import token_key, worker_info_key, worker_rollout_key
from placectl.schemas.problem import canonical_bytes
from placectl.schemas.rollout import RolloutReply, RolloutRequest, SampleResultModel, WorkerInfo
from placectl.schemas.wire import MessageTooLargeError, decode_request, encode_error, encode_message
from placectl.settings_util import run_main
from placectl.sim.problem_cache import DEFAULT_MAX_BYTES, DEFAULT_MAX_PROBLEMS, ProblemCache
from placectl.sim.rollout import Simulator
from placectl.sim.rollout_problem import RolloutProblem
from placectl.sim.samples import SampleEvaluator
from placectl.sim.scene import SceneConfig
from placectl.sim_worker.fault_test import parse_faults, with_faults
from placectl.sim_worker.settings import PROG, SimWorkerSettings, parse_settings
from placectl.transport.runner import QueuedService, serve
from placectl.transport.server import QueuedServer, busy_error, error_reply, send_reply, unavailable_error

MAX_CACHED_SCENES = 4

EvaluateFn = Callable[[RolloutRequest], list[SampleResultModel]]


@dataclass
class _Held:
    """A problem the worker holds, with its evaluator (its planner) once it has been used."""

    problem: RolloutProblem
    evaluator: SampleEvaluator | None = None


class WorkerCore:
    """The worker's problems by digest and its compiled scenes (one per distinct scene, the latest few).
    Used from the one worker thread only."""

    def __init__(
        self,
        worker_id: str = "",
        max_problems: int = DEFAULT_MAX_PROBLEMS,
        max_problem_bytes: int = DEFAULT_MAX_BYTES,
        max_scenes: int = MAX_CACHED_SCENES,
    ) -> None:
        self.worker_id, self._max_scenes = worker_id, max_scenes
        self.problems: ProblemCache[_Held] = ProblemCache(max_problems, max_problem_bytes)
        self._simulators: OrderedDict[SceneConfig, Simulator] = OrderedDict()

    def simulator(self, scene: SceneConfig) -> Simulator:
        """The compiled model of ``scene`` (~25 ms to build; the latest ``max_scenes`` are kept)."""
        if scene in self._simulators:
            self._simulators.move_to_end(scene)
        else:
            self._simulators[scene] = Simulator(scene)
            while len(self._simulators) > self._max_scenes:
                self._simulators.popitem(last=False)
        return self._simulators[scene]

    def held(self, req: RolloutRequest) -> _Held:
        """The request's problem: the one it carries (checked against its digest, then kept) or the one held
        under its digest; NeedsProblemError when neither."""
        if req.problem is not None:
            problem = req.problem
            return self.problems.put(
                req.problem_digest, canonical_bytes(problem), lambda: _Held(problem_from_model(problem))
            )
        held = self.problems.get(req.problem_digest)
        if held is None:
            raise NeedsProblemError(
                f"worker {self.worker_id} does not hold problem {req.problem_digest[:16]}...: "
                "send the request again with the problem attached"
            )
        return held

    def evaluate(self, req: RolloutRequest) -> list[SampleResultModel]:
        """The core call: plan, pre-check, simulate (each sample in its world) and cost every sample."""
        held = self.held(req)
        problem = held.problem
        simulator = self.simulator(problem.scene)
        if held.evaluator is None or held.evaluator.simulator is not simulator:
            held.evaluator = SampleEvaluator(problem.scene, problem.options(), simulator=simulator)
        weights, goals = problem.expand(req.sample_params())
        results = held.evaluator.evaluate(
            problem.sequence, problem.demo_pose, weights, goals, problem.target_end_pose, req.worlds
        )
        return [result_to_model(r, req.include_trajectories) for r in results]


def handle_request(payload: bytes, settings: SimWorkerSettings, evaluate: EvaluateFn) -> tuple[bool, bytes]:
    """One request -> (ok, reply bytes). Never raises."""
    started_s = time.perf_counter()
    try:
        if len(payload) > settings.max_request_bytes:
            raise MessageTooLargeError(
                f"request of {len(payload)} bytes is larger than this worker accepts: up to "
                f"{settings.max_request_bytes} bytes (PLACE_MAX_REQUEST_BYTES on the worker); "
                "send fewer samples per request"
            )
        req = decode_request(payload, RolloutRequest, max_bytes=settings.max_request_bytes)
        results = evaluate(req)
        reply = RolloutReply(
            job_id=req.job_id,
            iteration=req.iteration,
            first_sample=req.first_sample,
            worker_id=settings.worker_id,
            results=results,
            elapsed_s=time.perf_counter() - started_s,
        )
        return True, encode_message(reply)
    except Exception as err:  # noqa: BLE001 - every failure is answered, never raised into zenoh
        return False, error_reply(err, f"{PROG}: unexpected error while simulating:")


class SimWorkerService(QueuedService):
    """The rollout queryable (a QueuedServer of one thread), the info queryable and the liveliness token
    on one open session."""

    grace_s = 5.0  # a rollout takes well under this; stop() waits for the one in progress [s]

    def __init__(self, session: zenoh.Session, settings: SimWorkerSettings, evaluate: EvaluateFn | None = None) -> None:
        self._session, self._settings = session, settings
        self.core = WorkerCore(settings.worker_id, settings.max_problems, settings.max_problem_bytes)
        self._evaluate = with_faults(evaluate or self.core.evaluate, parse_faults(settings.fault_test))
        self._warm_up = evaluate is None
        wid = settings.worker_id
        self._server = QueuedServer(
            "sim-worker",
            threads=1,
            capacity=1 + settings.max_queued,  # in progress + waiting
            busy=busy_error(
                f"worker {wid} is busy (1 request in progress, {settings.max_queued} waiting); "
                "send the request to another worker or retry later"
            ),
            closing=unavailable_error(f"worker {wid} is shutting down; send the request to another worker"),
            stopped=unavailable_error(
                f"worker {wid} shut down before simulating the request; send it to another worker"
            ),
        )
        self._started_at = time.time()
        self._host = socket.gethostname()
        self._rollout_key = worker_rollout_key(wid)
        self._info_key = worker_info_key(wid)
        self._entities: list = []

    def start(self) -> None:
        """Compile the default scene (so the first request does not pay for it), then serve and announce."""
        if self._warm_up:
            self.core.simulator(SceneConfig())
        self._server.start()
        self._entities.append(self._server.declare(self._session, self._rollout_key, self._handle))
        self._entities.append(self._session.declare_queryable(self._info_key, self._on_info))
        # The token last: once it is visible, both queryables are known to the router.
        self._entities.append(self._session.liveliness().declare_token(token_key("worker", self._settings.worker_id)))

    def _handle(self, payload: bytes) -> tuple[bool, bytes]:
        return handle_request(payload, self._settings, self._evaluate)

    def _on_info(self, query: zenoh.Query) -> None:
        """Runs on a zenoh thread; answers at once (a few counters under a short lock)."""
        try:
            ok, payload = True, encode_message(self.info())
        except Exception as err:  # noqa: BLE001 - answered as an error reply, never raised into zenoh
            traceback.print_exc(file=sys.stderr)
            ok, payload = False, encode_error(err)
        send_reply(query, self._info_key, ok, payload)

    def info(self) -> WorkerInfo:
        """This worker's self-report now."""
        try:
            load_1m: float | None = os.getloadavg()[0]
        except OSError:
            load_1m = None
        stats = self._server.stats()
        return WorkerInfo(
            worker_id=self._settings.worker_id,
            host=self._host[:255],
            pid=os.getpid(),
            busy=stats.in_progress > 0,
            served=stats.served,
            failed=stats.failed,
            refused=stats.refused,
            queued=stats.waiting,
            max_queued=self._settings.max_queued,
            problems=len(self.core.problems),
            started_at=self._started_at,
            load_1m=load_1m,
        )

    def serving_line(self) -> str:
        s = self._settings
        faults = f"; TEST FAULTS ON: {s.fault_test}" if s.fault_test else ""
        return (
            f"serving {self._rollout_key} and {self._info_key} "
            f"(max request {s.max_request_bytes} bytes, {s.max_queued} queued{faults})"
        )


def main(argv: Sequence[str] | None = None) -> int:
    """Console-script entry point: settings from flags and PLACE_* variables, then serve until SIGINT/SIGTERM."""
    return run_main(PROG, parse_settings, lambda settings: serve(PROG, settings, SimWorkerService), argv)


if __name__ == "__main__":
    sys.exit(main())
