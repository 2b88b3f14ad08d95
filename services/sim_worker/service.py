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
one in progress finish (at most SHUTDOWN_GRACE_S), close the session, exit 0.

BLAS threads: OPENBLAS_NUM_THREADS and OMP_NUM_THREADS are set to 1 (unless set) by the first statement
below, before numpy is imported; a console script imports this module before it calls ``main``, so
this cannot wait for ``main`` (3-6x slowdowns were measured with BLAS threads on 2-core machines).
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

import queue  # noqa: E402 - after the BLAS thread limit, which must precede numpy
import socket  # noqa: E402
import threading  # noqa: E402
import time  # noqa: E402
import traceback  # noqa: E402
from collections import OrderedDict  # noqa: E402
from collections.abc import Callable, Sequence  # noqa: E402

import zenoh  # noqa: E402

from placectl.errors import PlaceError, RefusedError, UnavailableError  # noqa: E402
from placectl.schemas.convert_dmp import sequence_from_model  # noqa: E402
from placectl.schemas.convert_sim import result_to_model, scene_config_from_model  # noqa: E402
from placectl.schemas.keys import worker_info_key, worker_rollout_key, worker_token_key  # noqa: E402
from placectl.schemas.rollout import RolloutReply, RolloutRequest, SampleResultModel, WorkerInfo  # noqa: E402
from placectl.schemas.wire import MessageTooLargeError, decode_request, encode_error, encode_message  # noqa: E402
from placectl.settings_util import run_main  # noqa: E402
from placectl.sim.cost import CostWeights  # noqa: E402
from placectl.sim.samples import EvaluatorOptions, SampleEvaluator  # noqa: E402
from placectl.sim.scene import SceneConfig  # noqa: E402
from placectl.sim_worker.settings import PROG, SimWorkerSettings, parse_settings  # noqa: E402
from placectl.transport.runner import serve  # noqa: E402

SHUTDOWN_GRACE_S = 5.0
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
                f"{settings.max_request_bytes} bytes (PLACE_MAX_REQUEST_BYTES on the worker); send fewer samples per request"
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
        if not isinstance(err, PlaceError):
            print(f"{PROG}: unexpected error while simulating:", file=sys.stderr)
            traceback.print_exc(file=sys.stderr)
            sys.stderr.flush()
        return False, encode_error(err)


class SimWorkerService:
    """The rollout and info queryables, the worker thread and the liveliness token on one open session."""

    def __init__(self, session: zenoh.Session, settings: SimWorkerSettings, evaluate: EvaluateFn | None = None) -> None:
        self._session, self._settings = session, settings
        self._cache = EvaluatorCache()
        self._evaluate = evaluate or self._cache.evaluate
        self._warm_up = evaluate is None
        self._queue: queue.Queue[zenoh.Query | None] = queue.Queue()
        self._slots = threading.BoundedSemaphore(1 + settings.max_queued)  # in progress + waiting
        self._closing = threading.Event()
        self._thread = threading.Thread(target=self._work, name="sim-worker", daemon=True)
        self._lock = threading.Lock()  # guards the counters below
        self._busy, self._waiting = False, 0
        self._served = self._failed = self._refused = 0
        self._started_at = time.time()
        self._host = socket.gethostname()
        self._rollout_key = worker_rollout_key(settings.worker_id)
        self._info_key = worker_info_key(settings.worker_id)
        self._entities: list = []

    def start(self) -> None:
        """Compile the default scene (so the first request does not pay for it), then serve and announce."""
        if self._warm_up:
            self._cache.evaluator(SceneConfig())
        self._thread.start()
        self._entities.append(self._session.declare_queryable(self._rollout_key, self._on_rollout))
        self._entities.append(self._session.declare_queryable(self._info_key, self._on_info))
        # The token last: once it is visible, both queryables are known to the router.
        self._entities.append(self._session.liveliness().declare_token(worker_token_key(self._settings.worker_id)))

    def _on_rollout(self, query: zenoh.Query) -> None:
        """Runs on a zenoh thread: never block here."""
        if self._closing.is_set():
            self._reply_now(
                query,
                UnavailableError(
                    f"worker {self._settings.worker_id} is shutting down; send the request to another worker"
                ),
            )
        elif not self._slots.acquire(blocking=False):
            with self._lock:
                self._refused += 1
            self._reply_now(
                query,
                RefusedError(
                    f"worker {self._settings.worker_id} is busy (1 request in progress, {self._settings.max_queued} waiting); "
                    "send the request to another worker or retry later"
                ),
            )
        else:
            with self._lock:
                self._waiting += 1
            self._queue.put(query)

    def _on_info(self, query: zenoh.Query) -> None:
        """Runs on a zenoh thread; answers at once (a few counters under a short lock)."""
        try:
            query.reply(self._info_key, encode_message(self.info()))
        except Exception:  # noqa: BLE001 - the querier may be gone
            traceback.print_exc(file=sys.stderr)
        finally:
            query.drop()

    def info(self) -> WorkerInfo:
        """This worker's self-report now."""
        try:
            load_1m: float | None = os.getloadavg()[0]
        except OSError:
            load_1m = None
        with self._lock:
            return WorkerInfo(
                worker_id=self._settings.worker_id,
                host=self._host[:255],
                pid=os.getpid(),
                busy=self._busy,
                served=self._served,
                failed=self._failed,
                refused=self._refused,
                queued=self._waiting,
                max_queued=self._settings.max_queued,
                started_at=self._started_at,
                load_1m=load_1m,
            )

    @staticmethod
    def _reply_now(query: zenoh.Query, err: PlaceError) -> None:
        try:
            query.reply_err(encode_error(err))
        except Exception:  # noqa: BLE001 - the querier may be gone
            traceback.print_exc(file=sys.stderr)
        finally:
            query.drop()

    def _work(self) -> None:
        while (query := self._queue.get()) is not None:
            with self._lock:
                self._waiting -= 1
                self._busy = True
            ok: bool | None = None
            try:
                if self._closing.is_set():
                    query.reply_err(
                        encode_error(
                            UnavailableError(
                                f"worker {self._settings.worker_id} shut down before simulating the request; send it to another worker"
                            )
                        )
                    )
                    continue
                payload = b"" if query.payload is None else query.payload.to_bytes()
                ok, reply = handle_request(payload, self._settings, self._evaluate)
                if ok:
                    query.reply(self._rollout_key, reply)
                else:
                    query.reply_err(reply)
            except Exception:  # noqa: BLE001 - a failed reply (querier gone) must not kill the worker
                traceback.print_exc(file=sys.stderr)
            finally:
                query.drop()
                with self._lock:
                    self._busy = False
                    self._served += ok is True
                    self._failed += ok is False
                self._slots.release()

    def stop(self, grace_s: float = SHUTDOWN_GRACE_S) -> None:
        """Stop taking queries (token first), answer the waiting ones, let the current one finish (bounded)."""
        self._closing.set()
        for entity in reversed(self._entities):
            entity.undeclare()
        self._entities.clear()
        self._queue.put(None)
        if self._thread.is_alive():
            self._thread.join(timeout=grace_s)


def run(settings: SimWorkerSettings) -> int:
    """Connect, serve until SIGINT/SIGTERM, shut down cleanly."""
    return serve(
        PROG,
        settings,
        lambda session: SimWorkerService(session, settings),
        lambda service: (
            f"serving {worker_rollout_key(settings.worker_id)} and {worker_info_key(settings.worker_id)} "
            f"(max request {settings.max_request_bytes} bytes, {settings.max_queued} queued)"
        ),
        stopped_line=f"{PROG} {settings.worker_id} stopped",
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Console-script entry point."""
    return run_main(PROG, parse_settings, run, argv)


if __name__ == "__main__":
    sys.exit(main())
