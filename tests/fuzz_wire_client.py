"""Fuzzing over the wire: the real services as processes on a real router, fuzz cases sent as Zenoh queries.

Nothing here names a key. :func:`discover` asks the router's admin space (``@/<zid>/router/**``, enabled by
:data:`ADMIN_CONFIG`) for every queryable under ``place/`` and the sessions that declared it (the JSON
value lists them); the role of a session is the one its liveliness token names
(``place/alive/<role>/<id>``); a wildcard chunk in a served key expression is taken as the fuzzer's user
(:func:`concrete_key`). :func:`probe` asks each key which message type it takes by sending an
envelope of a type no key takes: the answer names the expected type (wire.py: "expected a 'X'
message"), or is an ok reply (the key reads no payload, as a worker's ``info``). So a key or a
message type added later is fuzzed without editing the fuzzer, and a key whose type has no valid
example (fuzz_corpus.py) shows up as uncovered.

:class:`Wire` runs the good scenarios over Zenoh to build its corpus, then sends cases and checks each
answer (fuzz_check.py) and, per role, that the process is alive and answers a good request.
"""

from __future__ import annotations

import json
import re
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from subprocess import Popen

import msgpack
import zenoh
from fuzz_check import BAD_REPLY, DROPPED, OK, Tally, answer_of
from fuzz_corpus import CLIENT, Corpus, encoder_scenario, gateway_scenario, worker_scenario
from pydantic import BaseModel

from placectl.schemas.wire import encode_message, message_type_of
from placectl.transport.request import ReplyKind, classify_reply

ADMIN_CONFIG = """{
  // placectl wire fuzzing: no multicast discovery; the admin space (read only) lists what is served
  scouting: { multicast: { enabled: false } },
  adminspace: { enabled: true, permissions: { read: true, write: false } },
}
"""
REPLY_TIMEOUT_S = 20.0  # an unanswered query after this is a hang
ADMIN_TIMEOUT_S = 5.0
PROBE_TYPE = "fuzz_probe_no_such_type"
_QUERYABLE = re.compile(r"@/[0-9a-f]+/router/queryable/(place/.+)")
_TOKEN = re.compile(r"@/[0-9a-f]+/router/token/place/alive/([^/]+)/.+")
_EXPECTED = re.compile(r"expected an? '([a-z_]+)' message")
SCENARIOS: dict[str, Callable[..., object]] = {
    "gateway": gateway_scenario,
    "encoder": encoder_scenario,
    "worker": worker_scenario,
}
GOOD = {"gateway": "job_show_request", "encoder": "encode_request", "worker": "rollout_request"}


def write_admin_config(path: Path) -> Path:
    path.write_text(ADMIN_CONFIG, encoding="utf-8")
    return path


@dataclass(frozen=True)
class Served:
    """One served key: the session that serves it, its role, its request type (None: any payload) and
    its reply type (None until a good request was answered)."""

    key: str
    zid: str
    role: str
    request_type: str | None
    reply_type: str | None


def admin_entries(session: zenoh.Session) -> list[tuple[str, list[str]]]:
    """(key, the sessions that declared it) of every queryable and token the router's admin space lists."""
    out = []
    for reply in session.get("@/*/router/**", timeout=ADMIN_TIMEOUT_S):
        if reply.ok is None:
            continue
        try:
            declarers = json.loads(reply.ok.payload.to_bytes())
            zids = [*declarers.get("clients", []), *declarers.get("peers", [])]
        except (ValueError, AttributeError):
            continue
        out.append((str(reply.ok.key_expr), zids))
    return out


def probe(session: zenoh.Session, key: str) -> tuple[str | None, str | None]:
    """(request type, reply type) of ``key``, asked of the key itself; ("?", None) if it does not say."""
    payload = msgpack.packb({"v": 1, "type": PROBE_TYPE, "body": {}}, use_bin_type=True)
    for reply in session.get(key, payload=payload, timeout=REPLY_TIMEOUT_S):
        if reply.ok is not None:
            return None, msgpack.unpackb(reply.ok.payload.to_bytes()).get("type")
        envelope = msgpack.unpackb(reply.err.payload.to_bytes())
        found = _EXPECTED.search(str(envelope.get("message", "")))
        return (found.group(1) if found else "?"), None
    return "?", None


def discover(session: zenoh.Session) -> list[Served]:
    """Every queryable under ``place/`` the router's admin space lists, with the role of the session that
    declared it and its probed types; sorted by key."""
    entries = admin_entries(session)
    roles = {zid: m.group(1) for key, zids in entries if (m := _TOKEN.fullmatch(key)) for zid in zids}
    served = []
    for key, zids in sorted(entries):
        if (m := _QUERYABLE.fullmatch(key)) is None:
            continue
        concrete = concrete_key(m.group(1))
        for zid in zids:
            request_type, reply_type = probe(session, concrete)
            served.append(Served(concrete, zid, roles.get(zid, "unknown"), request_type, reply_type))
    return served


def concrete_key(key_expr: str) -> str:
    """``key_expr`` with each wildcard chunk (``*``, ``**``, ``$*`` within one) as fuzz_corpus.CLIENT: the
    gateway serves every user's operations on ``place/gateway/*/<op>`` and answers as the user in the key."""
    return "/".join(CLIENT if "*" in chunk else chunk for chunk in key_expr.split("/"))


class Wire:
    """The fuzzer's client session, the discovered keys and the corpus of a real exchange with each role."""

    def __init__(self, session: zenoh.Session, procs: dict[str, Popen]) -> None:
        self.session, self.procs = session, procs
        self.served = discover(session)
        self.corpus = Corpus()
        for role, scenario in SCENARIOS.items():
            if any(s.role == role for s in self.served):
                scenario(self._sender(role), self.corpus)
        for s in self.served:
            if s.request_type is None:  # reads no payload: its answer to nothing is a real example too
                ok, payload = self._query(s.key, b"")[:2]
                if ok:
                    self.corpus.messages.setdefault(str(s.reply_type), []).append(payload)

    def _sender(self, role: str) -> Callable[[BaseModel], tuple[bool, bytes]]:
        def send(model: BaseModel) -> tuple[bool, bytes]:
            name = message_type_of(type(model))
            answers = []
            for served in [s for s in self.served if s.role == role and s.request_type == name]:
                ok, payload, _ = self._query(served.key, encode_message(model))  # every key of that type
                if ok:
                    self._learn_reply_type(served, payload)
                answers.append((bool(ok), payload))
            return answers[0]  # the first key's (sorted: the user's events before a learner's job_events)

        return send

    def _learn_reply_type(self, served: Served, payload: bytes) -> None:
        kind = msgpack.unpackb(payload).get("type")
        self.served = [replace(s, reply_type=kind) if s == served else s for s in self.served]

    def _query(self, key: str, payload: bytes) -> tuple[bool | None, bytes, str]:
        """(ok, payload, note) of the one reply; ok None: none within REPLY_TIMEOUT_S; note: what else was odd."""
        sent_s = time.monotonic()
        got: list[tuple[bool, bytes]] = []
        for reply in self.session.get(key, payload=payload, timeout=REPLY_TIMEOUT_S):
            kind, data = classify_reply(reply, elapsed_s=time.monotonic() - sent_s, timeout_s=REPLY_TIMEOUT_S)
            if kind is not ReplyKind.TIMEOUT:
                got.append((kind is ReplyKind.OK, data))
        if not got:
            return None, b"", "no reply"
        return got[0][0], got[0][1], "" if len(got) == 1 else f"{len(got)} replies to one query"

    def of(self, role: str) -> list[Served]:
        return [s for s in self.served if s.role == role]

    def send(self, served: Served, payload: bytes, tally: Tally, kind: str, what: str) -> str:
        """Send one case; add its answer to ``tally``; the answer."""
        started_s = time.perf_counter()
        ok, reply, note = self._query(served.key, payload)
        elapsed_s = time.perf_counter() - started_s
        answer, detail = answer_of(ok, reply, served.reply_type)
        if note and answer != DROPPED:
            answer, detail = BAD_REPLY, note
        tally.add(answer, detail, elapsed_s, served.key, kind, what)
        return answer

    def good(self, role: str) -> tuple[Served, bytes]:
        (served,) = [s for s in self.of(role) if s.request_type == GOOD[role]]
        return served, self.corpus.examples(GOOD[role])[0]

    def alive(self, role: str) -> str:
        """'' if the role's process runs and answers a good request ok, else what is wrong."""
        proc = self.procs.get(role)
        if proc is not None and proc.poll() is not None:
            return f"the {role} process exited with {proc.returncode}"
        served, payload = self.good(role)
        ok, reply, note = self._query(served.key, payload)
        answer, detail = answer_of(ok, reply, served.reply_type)
        return "" if answer == OK and not note else f"the {role} answered a good request with {answer}: {detail}"
