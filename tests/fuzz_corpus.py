"""Valid wire messages to mutate, taken from real exchanges: each service is sent a short scenario of
good requests (in-process or over Zenoh, whichever ``send`` is) and every request and reply is kept.

    gateway   submit A, claim A, renew, progress, checkpoint A (A stays running), submit B, claim and
              finish B, result B, submit C with the bundled cover scene and cancel it, list, show A,
              events A (no job is left queued: a learner fuzzed beside it claims its own)
    encoder   one small demonstration (3 s at 125 Hz, tests/test_encoder_service.py's smooth_demo_csv)
    worker    one sample of that demonstration's problem, its goals 1 m off, so the end-point pre-check
              refuses it in ms (a fuzz case that stays valid costs no rollout), with the problem attached
              and by digest; its WorkerInfo. :data:`RESEAL` recomputes a mutated problem's digest, as a
              hostile sender would, so that mutated problems reach the worker's core

:class:`Corpus` maps a message type name (schemas/messages.py:MESSAGE_TYPES) to its encoded examples;
``ProgressEvent`` examples are the events of the EventsReply. A scenario's requests are models; ``send``
returns the (ok, reply bytes) of one, so the same scenario feeds the in-process and the wire fuzzers.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cache

import numpy as np
from pydantic import BaseModel, ValidationError
from test_encoder_service import smooth_demo_csv

from placectl.schemas.encode import EncodeOptions, EncodeResult
from placectl.schemas.jobs import (
    CancelReply,
    CancelRequest,
    CheckpointRequest,
    ClaimReply,
    ClaimRequest,
    EventsReply,
    EventsRequest,
    FinishRequest,
    JobAck,
    JobOptions,
    ListReply,
    ListRequest,
    ProgressRequest,
    RenewReply,
    RenewRequest,
    ResultReply,
    ResultRequest,
    ShowReply,
    ShowRequest,
    SubmitReply,
    SubmitRequest,
)
from placectl.schemas.messages import MESSAGE_TYPES, EncodeRequest
from placectl.schemas.problem import RolloutProblemModel, problem_digest
from placectl.schemas.rollout import RolloutReply, RolloutRequest, WorkerInfo
from placectl.schemas.scene import SceneModel
from placectl.schemas.wire import decode_message, encode_message, message_type_of

Send = Callable[[BaseModel], tuple[bool, bytes]]
CLIENT = "fuzz-client"
LEARNER = "fuzz-learner"
WORKER = "fuzz-worker"
LEASE_S = 3600.0
MAX_REPLY_BYTES = 1 << 26
GOAL_OFFSET_M = 1.0


@dataclass
class Corpus:
    """Encoded valid examples by message type name."""

    messages: dict[str, list[bytes]] = field(default_factory=dict)

    def add(self, model: BaseModel) -> None:
        self.messages.setdefault(message_type_of(type(model)), []).append(encode_message(model))

    def exchange(self, send: Send, request: BaseModel, reply_type: type[BaseModel]) -> BaseModel:
        """Send a good request, keep it and its reply; the decoded reply (AssertionError if refused)."""
        ok, payload = send(request)
        self.add(request)
        assert ok, f"a good {message_type_of(type(request))} was refused: {payload[:300]!r}"
        reply = decode_message(payload, reply_type, max_bytes=MAX_REPLY_BYTES)
        self.messages.setdefault(message_type_of(reply_type), []).append(payload)
        return reply

    def examples(self, type_name: str) -> list[bytes]:
        return self.messages.get(type_name, [])

    def missing(self) -> list[str]:
        """Registered message types with no example."""
        return [name for name in MESSAGE_TYPES if not self.messages.get(name)]


def demo_bytes() -> bytes:
    return smooth_demo_csv()


@cache
def scene_bundle():
    """The bundled cover scene as a submission carries it (a SceneBundleModel: its YAML and mesh files)."""
    from placectl.scenes.bundle import read_bundle
    from placectl.scenes.description import bundled_path
    from placectl.schemas.convert_scene import bundle_to_model

    return bundle_to_model(read_bundle(bundled_path("cover")))


def submission(filename: str, key: str | None = None, scene: bool = False) -> SubmitRequest:
    options = JobOptions(iterations=1, seed=3, scene=scene_bundle() if scene else None)
    return SubmitRequest(demo=demo_bytes(), filename=filename, client=CLIENT, key=key, options=options)


def gateway_scenario(send: Send, corpus: Corpus) -> str:
    """Run the gateway scenario through ``send``; the id of job A (running, held by LEARNER)."""
    a = corpus.exchange(send, submission("fuzz-a.csv", key="fuzz-a"), SubmitReply).job_id
    claimed = corpus.exchange(send, ClaimRequest(learner_id=LEARNER, lease_s=LEASE_S), ClaimReply)
    assert claimed.job is not None and claimed.job.job_id == a, "the gateway was not empty: job A was not claimed"
    corpus.exchange(send, RenewRequest(job_id=a, learner_id=LEARNER, lease_s=LEASE_S), RenewReply)
    report = {"iteration": 0, "rollouts": 10, "best_cost": 1.5, "placed": False, "note": "fuzz"}
    corpus.exchange(send, ProgressRequest(job_id=a, learner_id=LEARNER, data=report), JobAck)
    checkpoint = CheckpointRequest(job_id=a, learner_id=LEARNER, iteration=0, state=b"\x01" * 64, progress=report)
    corpus.exchange(send, checkpoint, JobAck)
    b = corpus.exchange(send, submission("fuzz-b.csv"), SubmitReply).job_id
    corpus.exchange(send, ClaimRequest(learner_id=LEARNER), ClaimReply)
    done = FinishRequest(job_id=b, learner_id=LEARNER, state="placed", result=b'{"ok": true}', summary=report)
    corpus.exchange(send, done, JobAck)
    corpus.exchange(send, ResultRequest(job_id=b), ResultReply)
    c = corpus.exchange(send, submission("fuzz-c.csv", scene=True), SubmitReply).job_id  # a scene file too
    corpus.exchange(send, CancelRequest(job_id=c), CancelReply)
    corpus.exchange(send, ListRequest(client=CLIENT, limit=10), ListReply)
    corpus.exchange(send, ShowRequest(job_id=a), ShowReply)
    events = corpus.exchange(send, EventsRequest(job_id=a), EventsReply)
    for event in events.events:  # type: ignore[attr-defined]
        corpus.add(event)
    return a


@cache
def encoded_demo() -> EncodeResult:
    from placectl.dmp.pipeline import encode_demo

    return encode_demo(demo_bytes(), EncodeOptions())


def encode_request() -> EncodeRequest:
    return EncodeRequest(demo=demo_bytes(), filename="fuzz.csv")


def encoder_scenario(send: Send, corpus: Corpus) -> None:
    corpus.exchange(send, encode_request(), EncodeResult)


@cache
def rollout_problem() -> RolloutProblemModel:
    enc = encoded_demo()
    n_seg, n_basis = len(enc.sequence.segments), enc.sequence.segments[0].weights.shape[1]
    return RolloutProblemModel(
        sequence=enc.sequence,
        demo=enc.demo,
        scene=SceneModel(),
        target_end_pose=np.array(enc.demo.positions[-1]),
        learned_weights=np.ones((n_seg, 6, n_basis), dtype=bool),
        learned_goals=np.ones((n_seg, 6), dtype=bool),
    )


def rollout_request(with_problem: bool, shared: bool = False) -> RolloutRequest:
    """One sample: the demonstration's own weights, its goals GOAL_OFFSET_M off (refused by the pre-check);
    ``shared``: two samples sharing that row (``sample_rows``), as a robust generation sends them."""
    segments = encoded_demo().sequence.segments
    weights = np.stack([s.weights for s in segments]).reshape(1, -1)
    goals = np.stack([s.goal for s in segments]).reshape(1, -1) + GOAL_OFFSET_M
    problem = rollout_problem()
    return RolloutRequest(
        job_id="fuzz-job",
        iteration=0,
        first_sample=0,
        problem_digest=problem_digest(problem),
        problem=problem if with_problem else None,
        params=np.concatenate([weights, goals], axis=1),
        sample_rows=np.zeros(2, dtype=np.int32) if shared else None,
    )


def worker_scenario(send: Send, corpus: Corpus) -> None:
    corpus.exchange(send, rollout_request(with_problem=True), RolloutReply)
    corpus.exchange(send, rollout_request(with_problem=False), RolloutReply)
    corpus.exchange(send, rollout_request(with_problem=False, shared=True), RolloutReply)


def worker_info(worker_id: str = WORKER) -> WorkerInfo:
    return WorkerInfo(
        worker_id=worker_id, host="fuzz-host", pid=1, busy=False, served=0, failed=0, refused=0, queued=0,
        max_queued=2, started_at=0.0,
    )  # fmt: skip


def reseal_rollout(body: dict) -> None:
    """A hostile learner names its mutated problem by that problem's digest: recompute it (if it validates)."""
    try:
        problem = RolloutProblemModel.model_validate(body.get("problem"))
    except (ValidationError, ValueError, TypeError):
        return
    body["problem_digest"] = problem_digest(problem)


RESEAL = {"rollout_request": reseal_rollout}
"""fuzz_mutate's reseal functions by message type."""
