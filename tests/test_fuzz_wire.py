"""Property-based wire fuzzing over Zenoh: a real router, place-gateway, place-encoder and place-sim-worker as
processes (tests/fuzz_stack.py); the keys they serve and the message type of each are discovered, not
listed (tests/fuzz_wire_client.py); the cases are tests/fuzz_mutate.py's, made from a real exchange.

Properties: every query is answered within fuzz_wire_client.REPLY_TIMEOUT_S (no key of placectl drops a
query by design, so a missing answer is a hang) with one reply, an ok reply of the key's reply type or an
error envelope with a known code that is not ``internal``; after every BATCH cases each process still
runs and answers a good request; at the end each exits 0 on SIGTERM. Every served key is covered: it
takes a message type that has valid examples, or reads no payload.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from fuzz_check import FAILURES, Tally
from fuzz_corpus import RESEAL
from fuzz_mutate import cases
from fuzz_stack import fuzz_stack
from fuzz_wire_client import SCENARIOS, Wire
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from placectl.schemas.jobs import GATEWAY_OPS
from placectl.schemas.messages import MESSAGE_TYPES
from placectl.schemas.wire import message_type_of

BATCH = 20
EXAMPLES = {"gateway": 120, "encoder": 60, "worker": 80}
FUZZ = settings(deadline=None, derandomize=True, database=None, suppress_health_check=list(HealthCheck))


@pytest.fixture(scope="module")
def wire(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Wire]:
    with fuzz_stack(Path(tmp_path_factory.mktemp("fuzz-wire"))) as stack:
        yield Wire(stack.session, stack.procs)


@pytest.mark.zenoh
def test_every_served_key_is_discovered_and_covered(wire: Wire) -> None:
    """Every queryable under place/ takes a message type with valid examples, or reads no payload; the
    gateway's keys are one per operation of GATEWAY_OPS, each taking that operation's request."""
    assert {s.role for s in wire.served} == set(SCENARIOS), wire.served
    for served in wire.served:
        assert served.request_type != "?", f"{served.key} did not say which message type it takes"
        if served.request_type is not None:
            assert served.request_type in MESSAGE_TYPES, served
            assert wire.corpus.examples(served.request_type), f"{served.key} ({served.request_type}) has no example"
        assert served.reply_type in MESSAGE_TYPES, f"{served.key} never answered a good request: {served}"
    gateway_types = sorted(s.request_type for s in wire.of("gateway"))
    assert gateway_types == sorted(message_type_of(req) for req, _ in GATEWAY_OPS.values())
    assert any(s.request_type is None for s in wire.of("worker")), "the worker's info key was not found"


@pytest.mark.zenoh
@pytest.mark.parametrize("role", sorted(EXAMPLES))
def test_every_case_over_the_wire_is_answered_and_the_service_lives_on(wire: Wire, role: str) -> None:
    tally = Tally(role)
    served = wire.of(role)

    @settings(FUZZ, max_examples=EXAMPLES[role])
    @given(data=st.data())
    def fuzz(data: st.DataObject) -> None:
        target = data.draw(st.sampled_from(served), label="key")
        case = data.draw(cases(wire.corpus.examples(target.request_type or ""), RESEAL), label="case")
        answer = wire.send(target, case.payload, tally, case.kind, case.what)
        assert answer not in FAILURES, tally.failures[-1]
        if tally.cases % BATCH == 0:
            assert not (why := wire.alive(role)), why

    fuzz()
    assert not (why := wire.alive(role)), why
    assert tally.cases >= EXAMPLES[role] and tally.failed == 0, tally.summary()
    assert set(tally.keys) == {s.key for s in served}, f"keys never fuzzed: {tally.keys}"
    print(tally.summary())
