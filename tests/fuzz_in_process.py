"""Every service's decode-and-handle function called directly, without Zenoh: the in-process fuzz targets.

    gateway   one target per operation of schemas/jobs.py:GATEWAY_OPS (a user's on keys.gateway_user_key(user,
              op) as fuzz_corpus.CLIENT, a learner's on keys.gateway_key(op)), each
              answered as GatewayService answers it: decode_request on the intake thread, then run_op on
              a real JobStore (SQLite in a temporary directory), its events drained as the service does
    encoder   keys.encoder_key(): encoder.service.handle_request with the real encode_demo
    worker    keys.worker_rollout_key(id): sim_worker.service.handle_request with a real WorkerCore
              (MuJoCo). The info key answers every payload with a WorkerInfo and reads none of it: fuzzed
              over the wire only (tests/fuzz_wire_client.py)

Each target names its request and reply message types (schemas/messages.py) so the fuzzer mutates the
right examples (tests/fuzz_corpus.py). :meth:`InProcess.handle` never lets an exception out: one that
escapes a handler is a crash (the real server would answer it ``internal``).
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from fuzz_check import DROPPED, Tally, answer_of
from fuzz_corpus import CLIENT, WORKER, Corpus, encoder_scenario, gateway_scenario, worker_info, worker_scenario
from pydantic import BaseModel

from placectl.dmp import pipeline
from placectl.encoder.service import handle_request as encoder_handle
from placectl.encoder.settings import EncoderSettings
from placectl.gateway.handlers import answer, decode_request, failure_reply, run_op
from placectl.gateway.settings import GatewaySettings
from placectl.gateway.store import JobStore
from placectl.schemas.jobs import GATEWAY_OPS, USER_OPS
from placectl.schemas.keys import encoder_key, gateway_key, gateway_user_key, worker_rollout_key
from placectl.schemas.messages import EncodeRequest
from placectl.schemas.rollout import RolloutReply, RolloutRequest
from placectl.schemas.wire import encode_message, message_type_of
from placectl.sim_worker.service import WorkerCore
from placectl.sim_worker.service import handle_request as worker_handle
from placectl.sim_worker.settings import SimWorkerSettings

Handler = Callable[[bytes], tuple[bool, bytes]]
HANG_S = 30.0  # an in-process answer slower than this counts as a hang


@dataclass(frozen=True)
class Target:
    """One key a service serves: its request and reply message type names (request None: any payload)."""

    service: str
    key: str
    request_type: str | None
    reply_type: str


def gateway_handler(op: str, store: JobStore, settings: GatewaySettings, user: str | None) -> Handler:
    """GatewayService's answer to one query of ``op`` asked as ``user`` (None: a learner's), on one thread."""

    def handle(payload: bytes) -> tuple[bool, bytes]:
        try:
            request = decode_request(op, payload, settings)
        except Exception as err:  # noqa: BLE001 - as GatewayService._handler
            return False, failure_reply(op, err)
        reply = answer(op, functools.partial(run_op, op, request, store, settings, user))
        store.drain_events()  # the service publishes them
        return reply

    return handle


class InProcess:
    """The three services' handlers and their good-request corpus, built by running each scenario."""

    def __init__(self, tmp: Path) -> None:
        self.gateway_settings = GatewaySettings(db=tmp / "fuzz-jobs.sqlite3", max_jobs_per_client=50)
        self.store = JobStore(self.gateway_settings.db, limits=self.gateway_settings.limits())
        self.core = WorkerCore(WORKER)
        worker_settings = SimWorkerSettings(worker_id=WORKER)
        encoder_settings = EncoderSettings()
        self.handlers: dict[str, Handler] = {}
        self.targets: list[Target] = []
        for op, (request_cls, reply_cls) in GATEWAY_OPS.items():
            user = CLIENT if op in USER_OPS else None
            key = gateway_key(op) if user is None else gateway_user_key(user, op)
            self._add(
                Target("gateway", key, message_type_of(request_cls), message_type_of(reply_cls)),
                gateway_handler(op, self.store, self.gateway_settings, user),
            )
        self._add(
            Target("encoder", encoder_key(), message_type_of(EncodeRequest), "encode_result"),
            lambda payload: encoder_handle(payload, encoder_settings, pipeline.encode_demo),
        )
        self._add(
            Target(
                "worker", worker_rollout_key(WORKER), message_type_of(RolloutRequest), message_type_of(RolloutReply)
            ),
            lambda payload: worker_handle(payload, worker_settings, self.core.evaluate),
        )
        self.corpus = Corpus()
        gateway_scenario(self._sender("gateway"), self.corpus)
        encoder_scenario(self._sender("encoder"), self.corpus)
        worker_scenario(self._sender("worker"), self.corpus)
        self.corpus.add(worker_info())  # the info key is fuzzed over the wire only

    def _add(self, target: Target, handler: Handler) -> None:
        self.targets.append(target)
        self.handlers[target.key] = handler

    def _sender(self, service: str) -> Callable[[BaseModel], tuple[bool, bytes]]:
        def send(model: BaseModel) -> tuple[bool, bytes]:
            name = message_type_of(type(model))
            target = next(t for t in self.targets if t.service == service and t.request_type == name)
            return self.handlers[target.key](encode_message(model))  # the first key of that type (events: the user's)

        return send

    def of(self, service: str) -> list[Target]:
        return [t for t in self.targets if t.service == service]

    def handle(self, target: Target, payload: bytes, tally: Tally, kind: str, what: str) -> str:
        """Answer one case; add it to ``tally``; the answer."""
        started_s = time.perf_counter()
        try:
            ok, reply = self.handlers[target.key](payload)
        except Exception as exc:  # noqa: BLE001 - a handler that raises is the finding
            tally.crashes += 1
            tally.failures.append(f"crash on {target.key} for {kind} ({what[:160]}): {type(exc).__name__}: {exc}")
            return "crash"
        elapsed_s = time.perf_counter() - started_s
        answer_, detail = answer_of(ok, reply, target.reply_type)
        if elapsed_s > HANG_S:
            answer_, detail = DROPPED, f"answered after {elapsed_s:.1f} s (bound {HANG_S:g} s)"
        tally.add(answer_, detail, elapsed_s, target.key, kind, what)
        return answer_

    def good(self, service: str) -> tuple[Target, bytes]:
        """A good, repeatable request of ``service``: the gateway's show of job A, the encoder's request, the
        worker's request with its problem attached."""
        wanted = {"gateway": "job_show_request", "encoder": "encode_request", "worker": "rollout_request"}[service]
        (target,) = [t for t in self.of(service) if t.request_type == wanted]
        return target, self.corpus.examples(wanted)[0]

    def close(self) -> None:
        self.store.close()
