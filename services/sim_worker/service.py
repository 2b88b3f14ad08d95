"""``place-sim-worker``: simulates rollout batches on its own key ``place/worker/<worker_id>/rollout``.

A thin shell: decode a RolloutRequest, evaluate its samples with the core
(``samples.SampleEvaluator``, one per scene, cached), encode the RolloutReply (or the error) as the
reply. Zenoh does not load-balance queries (docs/design.md, Zenoh), so each worker serves its own key and
declares the liveliness token ``place/alive/worker/<worker_id>``; the learner dispatches to live workers.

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

import zenoh

from placectl.schemas.convert_dmp import sequence_from_model
from placectl.schemas.convert_sim import result_to_model, scene_config_from_model
from placectl.schemas.keys import token_key, worker_info_key, worker_rollout_key
from placectl.schemas.rollout import RolloutReply, RolloutRequest, SampleResultModel, WorkerInfo
from placectl.schemas.wire import MessageTooLargeError, decode_request, encode_error, encode_message
from placectl.settings_util import run_main
from placectl.sim.cost import CostWeights
from placectl.sim.samples import EvaluatorOptions, SampleEvaluator
from placectl.sim.scene import SceneConfig
from placectl.sim_worker.settings import PROG, SimWorkerSettings, parse_settings
from placectl.transport.runner import QueuedService, serve
from placectl.transport.server import QueuedServer, busy_error, error_reply, send_reply, unavailable_error

MAX_CACHED_SCENES = 4

EvaluateFn = Callable[[RolloutRequest], list[SampleResultModel]]


class EvaluatorCache:
    """One SampleEvaluator (one compiled MuJoCo model, ~25 ms to build) per scene; the latest few are kept.
    Used from the one worker thread only."""

    def __init__(self, max_scenes: int = MAX_CACHED_SCENES) -> None:
        self._max_scenes = max_scenes
        self._evaluators: OrderedDict[tuple[SceneConfig, EvaluatorOptions], SampleEvaluator] = OrderedDict()

    def evaluator(self, scene: SceneConfig, options: EvaluatorOptions | None = None) -> SampleEvaluator:
        key = (scene, options or EvaluatorOptions())
        if key in self._evaluators:
            self._evaluators.move_to_end(key)
        else:
            self._evaluators[key] = SampleEvaluator(*key)
            while len(self._evaluators) > self._max_scenes:
                self._evaluators.popitem(last=False)
        return self._evaluators[key]

    def evaluate(self, req: RolloutRequest) -> list[SampleResultModel]:
        """The core call: plan, pre-check, simulate and cost every sample of the request."""
        options = EvaluatorOptions(shaping=req.shaping, cost=CostWeights(jerk_weight=req.jerk_weight))
        evaluator = self.evaluator(scene_config_from_model(req.scene), options)
        results = evaluator.evaluate(
            sequence_from_model(req.sequence), req.demo.positions, req.weights, req.goals, req.target_end_pose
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
        self._cache = EvaluatorCache()
        self._evaluate = evaluate or self._cache.evaluate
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
            self._cache.evaluator(SceneConfig())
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
            started_at=self._started_at,
            load_1m=load_1m,
        )

    def serving_line(self) -> str:
        s = self._settings
        return (
            f"serving {self._rollout_key} and {self._info_key} "
            f"(max request {s.max_request_bytes} bytes, {s.max_queued} queued)"
        )


def main(argv: Sequence[str] | None = None) -> int:
    """Console-script entry point: settings from flags and PLACE_* variables, then serve until SIGINT/SIGTERM."""
    return run_main(PROG, parse_settings, lambda settings: serve(PROG, settings, SimWorkerService), argv)


if __name__ == "__main__":
    sys.exit(main())
