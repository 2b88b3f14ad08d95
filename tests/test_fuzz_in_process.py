"""Property-based wire fuzzing, in process: every service's decode-and-handle function (tests/fuzz_in_process.py)
is fed random bytes, truncated, bit-flipped and field-mutated valid messages (tests/fuzz_mutate.py) made from
a real exchange with it (tests/fuzz_corpus.py). Real SQLite, real MuJoCo, no Zenoh.

Properties, for every case at every key: the handler returns (it never raises: a crash), within
fuzz_in_process.HANG_S (no hang), with an ok reply of the key's reply type or an error envelope with a
known code that is not ``internal`` (fuzz_check.py); and every BATCH cases the service still answers a
good request. The message readers of the services' peers (the learner's of a worker's reply, every
client's) turn any case into a model or a PlaceError, never another exception.

Deterministic: derandomize=True, no example database.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from fuzz_check import FAILURES, OK, Tally, answer_of
from fuzz_corpus import CLIENT, RESEAL, reseal_rollout, rollout_request, scene_bundle, submission
from fuzz_in_process import InProcess, Target
from fuzz_mutate import Case, cases, nested, pack, unpack
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from placectl.errors import PlaceError
from placectl.learner.dispatch_replies import error_of, item_results
from placectl.learner.dispatch_state import Item
from placectl.schemas.jobs import GATEWAY_OPS, USER_OPS, JobOptions
from placectl.schemas.keys import gateway_key, gateway_user_key
from placectl.schemas.messages import MESSAGE_TYPES
from placectl.schemas.rollout import RolloutReply
from placectl.schemas.wire import decode_message, encode_message

BATCH = 25
MIN_PER_KEY = 20
EXAMPLES = {"gateway": 300, "encoder": 200, "worker": 300}
FUZZ = settings(deadline=None, derandomize=True, database=None, suppress_health_check=list(HealthCheck))
MAX_BYTES = 1 << 27


@pytest.fixture(scope="module")
def services(tmp_path_factory: pytest.TempPathFactory) -> Iterator[InProcess]:
    ip = InProcess(Path(tmp_path_factory.mktemp("fuzz")))
    try:
        yield ip
    finally:
        ip.close()


def assert_serves_a_good_request(services: InProcess, service: str) -> None:
    target, payload = services.good(service)
    ok, reply = services.handlers[target.key](payload)
    answer, detail = answer_of(ok, reply, target.reply_type)
    assert answer == OK, f"{service} refused a good request after fuzzing: {answer}: {detail}"


@pytest.mark.parametrize("service", sorted(EXAMPLES))
def test_every_case_is_answered_with_a_valid_reply_or_a_wire_error(services: InProcess, service: str) -> None:
    tally = Tally(service)
    targets = services.of(service)

    def fuzz_key(target: Target) -> None:
        @settings(FUZZ, max_examples=max(MIN_PER_KEY, EXAMPLES[service] // len(targets)))
        @given(case=cases(services.corpus.examples(target.request_type or ""), RESEAL))
        def fuzz(case: Case) -> None:
            answer = services.handle(target, case.payload, tally, case.kind, case.what)
            assert answer not in FAILURES and answer != "crash", tally.failures[-1]
            if tally.cases % BATCH == 0:
                assert_serves_a_good_request(services, service)

        fuzz()

    for target in targets:  # each key its share: hypothesis's draws of an index favour the first ones
        fuzz_key(target)
    assert tally.cases >= EXAMPLES[service] * 0.9 and tally.failed == 0, tally.summary()
    assert_serves_a_good_request(services, service)
    kinds = set(tally.kinds)
    assert {"random", "truncated", "bitflip", "field"} <= kinds, f"not every kind of case was tried: {kinds}"
    assert len(set(tally.answers)) >= 2, f"every case got the same answer: {tally.answers}"
    print(tally.summary())


def spliced(path: tuple[str, ...], raw: bytes, kind: str = "job_list_request", body: dict | None = None) -> bytes:
    """An envelope of type ``kind`` whose value at ``path`` (in the envelope) is the raw msgpack ``raw``."""
    envelope: dict = {"v": 1, "type": kind, "body": body or {}}
    parent = envelope
    for step in path[:-1]:
        parent = parent.setdefault(step, {})
    parent[path[-1]] = "\x00mark\x00"
    return pack(envelope).replace(pack("\x00mark\x00"), raw, 1)


FOUND = {  # what fuzzing found answered ``internal`` before its fix (the fixes: docs/fuzzing.md)
    "version nested 1000 deep (arrays)": spliced(("v",), nested(1000, maps=False)),
    "version nested 1000 deep (maps)": spliced(("v",), nested(1000, maps=True)),
    "type nested 1000 deep (arrays)": spliced(("type",), nested(1000, maps=False)),
    "type nested 1023 deep (maps)": spliced(("type",), nested(1023, maps=True)),
    "an enum field nested 1000 deep": spliced(("body", "state"), nested(1000, maps=True)),
    "an array dtype nested 999 deep": spliced(
        ("body", "params", "dtype"),
        nested(999, maps=False),
        "rollout_request",
        {"params": {"shape": [1, 1], "data": bytes(8)}},
    ),
    "a field nested 33 deep": spliced(("body", "state"), nested(33, maps=False)),
}


@pytest.mark.parametrize("name", sorted(FOUND))
def test_what_fuzzing_found_is_now_a_bad_message_at_every_key(services: InProcess, name: str) -> None:
    for target in services.targets:
        ok, reply = services.handlers[target.key](FOUND[name])
        answer, detail = answer_of(ok, reply, target.reply_type)
        assert answer == "bad_message", f"{target.key}: {answer}: {detail}"


@pytest.mark.parametrize(
    ("where", "value"), [("alpha", math.inf), ("K", math.inf), ("tau_s", math.inf), ("start_velocity", math.nan)]
)
def test_a_problem_with_a_non_finite_dmp_value_is_a_bad_message(services: InProcess, where: str, value: float) -> None:
    """Found by fuzzing: alpha = inf passed validation and reached the planner (NaN phases) under its own digest."""
    envelope = unpack(encode_message(rollout_request(with_problem=True)))
    sequence = envelope["body"]["problem"]["sequence"]
    if where == "start_velocity":
        sequence[where]["data"] = np.array([value, 0, 0, 0, 0, 0], dtype="<f8").tobytes()
    else:
        sequence["segments"][0][where] = value
    reseal_rollout(envelope["body"])
    target, _ = services.good("worker")
    ok, reply = services.handlers[target.key](pack(envelope))
    answer, detail = answer_of(ok, reply, target.reply_type)
    assert answer == "bad_message" and "finite" in detail and where in detail, detail


@pytest.mark.parametrize(
    ("where", "value"), [("end_s", 1e308), ("tau_s", 1e7), ("dt_s", 1e-300), ("demo_dt_s", 5e-324)]
)
def test_extreme_times_are_a_bad_message(services: InProcess, where: str, value: float) -> None:
    """Found by the benchmark: end_s = 1e308 made the plan's step count infinite (OverflowError: internal)."""
    envelope = unpack(encode_message(rollout_request(with_problem=True)))
    problem = envelope["body"]["problem"]
    if where == "dt_s":
        problem["sequence"]["dt_s"] = value
    elif where == "demo_dt_s":
        problem["demo"]["dt_s"] = value
    else:
        problem["sequence"]["segments"][0][where] = value
    reseal_rollout(envelope["body"])
    target, _ = services.good("worker")
    ok, reply = services.handlers[target.key](pack(envelope))
    answer, detail = answer_of(ok, reply, target.reply_type)
    assert answer == "bad_message" and ("at most" in detail or "at least" in detail), detail


@pytest.mark.parametrize("service", ["gateway", "worker"])
def test_a_scene_bundle_without_a_file_it_names_is_a_bad_input(services: InProcess, service: str) -> None:
    """Found by fuzzing: a submitted scene (or a rollout problem's) whose bundle lacks its fixture's MJCF file
    raised KeyError while the scene was compiled: ``internal``."""
    bundle = scene_bundle()
    lacking = bundle.model_copy(update={"files": [f for f in bundle.files if f.name != "fixture.xml"]})
    if service == "gateway":
        request = submission("lacking.csv").model_copy(update={"options": JobOptions(scene=lacking)})
        target = next(t for t in services.of("gateway") if t.request_type == "job_submit_request")
        payload = encode_message(request)
    else:
        envelope = unpack(encode_message(rollout_request(with_problem=True)))
        envelope["body"]["problem"]["scene"]["bundle"] = lacking.model_dump(mode="python")
        reseal_rollout(envelope["body"])
        target, payload = services.good("worker")[0], pack(envelope)
    ok, reply = services.handlers[target.key](payload)
    answer, detail = answer_of(ok, reply, target.reply_type)
    assert answer in ("bad_input", "bad_message") and "fixture.xml" in detail, f"{answer}: {detail}"


HUGE = [
    ("params", 1e300),
    ("params", -1e308),
    ("x0", 1e300),
    ("positions", 1e300),
    ("widths", 1e300),
    ("widths", 1e-300),
    ("centers", -1e300),
]


@pytest.mark.parametrize(("where", "value"), HUGE)
def test_huge_finite_values_are_a_failed_sample_or_a_bad_message(services: InProcess, where: str, value: float) -> None:
    """Found by fuzzing: x0 = 1e300 (resealed) or params of 1e300 overflowed the cost's squares (RuntimeWarning,
    an infinite cost). Huge parameters are a failed sample whose plan diverged; a huge pose in the problem is
    refused (schemas/dmp.py MAX_POSE_ABS), and so is a basis width or centre beyond MAX_PHASE_ABS or below
    MIN_WIDTH (widths of 1e300 overflowed the features' squares)."""
    envelope = unpack(encode_message(rollout_request(with_problem=True)))
    body = envelope["body"]
    if where == "params":
        params = np.frombuffer(body["params"]["data"], dtype="<f8").copy()
        params[3] = value
        body["params"]["data"] = params.tobytes()
    else:
        segment = body["problem"]["sequence"]["segments"][0]
        arrays = {
            **{k: segment[k] for k in ("x0", "widths", "centers")},
            "positions": body["problem"]["demo"]["positions"],
        }
        data = np.frombuffer(arrays[where]["data"], dtype="<f8").copy()
        data[0] = value
        arrays[where]["data"] = data.tobytes()
        reseal_rollout(body)
    target, _ = services.good("worker")
    ok, reply = services.handlers[target.key](pack(envelope))
    answer, detail = answer_of(ok, reply, target.reply_type)
    if where == "params":
        assert answer == "ok", detail
        (result,) = decode_message(reply, RolloutReply, max_bytes=MAX_BYTES).results
        assert not result.placed and "diverged" in result.reason and np.isfinite(result.cost), result
    else:
        assert answer == "bad_message" and where in detail and ("within" in detail or "beyond" in detail), detail


def test_every_registered_message_type_has_a_valid_example(services: InProcess) -> None:
    """A message type added to MESSAGE_TYPES without a place in a scenario (tests/fuzz_corpus.py) fails here."""
    assert services.corpus.missing() == []
    for name, examples in services.corpus.messages.items():
        for payload in examples:
            decode_message(payload, MESSAGE_TYPES[name], max_bytes=MAX_BYTES)


def test_every_gateway_operation_and_service_key_is_a_target(services: InProcess) -> None:
    keys = {t.key for t in services.of("gateway")}
    assert keys == {gateway_user_key(CLIENT, op) if op in USER_OPS else gateway_key(op) for op in GATEWAY_OPS}
    assert {t.service for t in services.targets} == set(EXAMPLES)
    for target in services.targets:
        assert services.corpus.examples(target.request_type or ""), f"{target} has no valid example to mutate"


@settings(FUZZ, max_examples=300)
@given(data=st.data())
def test_any_case_read_as_any_message_type_is_a_model_or_a_place_error(services: InProcess, data) -> None:
    """The readers of every receiver: clients and the learner decode replies, events and worker answers."""
    name = data.draw(st.sampled_from(sorted(MESSAGE_TYPES)), label="type")
    case = data.draw(cases(services.corpus.examples(name), RESEAL), label="case")
    with contextlib.suppress(PlaceError):
        decode_message(case.payload, MESSAGE_TYPES[name], max_bytes=MAX_BYTES)
    if name == "rollout_reply":
        with contextlib.suppress(PlaceError):
            item_results(case.payload, Item(job_id="fuzz-job", iteration=0, first=0, count=1), MAX_BYTES)
        code, text = error_of(case.payload, MAX_BYTES)
        assert isinstance(text, str) and "\n" not in text
