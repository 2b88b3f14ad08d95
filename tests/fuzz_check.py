"""What a fuzzed service's answer to one case was, and the tally of many (no I/O).

An answer is one of:

    ok           an ok reply that decodes as the key's reply type (the mutated message was still valid)
    <wire code>  an error reply: exactly the envelope {v, type: "error", code, message}, a known
                 WireCode, a one-line message without a traceback (``internal`` is counted, and fails)
    dropped      no reply within the bound (a hang: no key of placectl drops a query by design)
    bad_reply    an ok reply that is not the key's reply type, or an error reply that is no envelope

:data:`FAILURES` are the answers that fail a property: internal, dropped, bad_reply.
"""

from __future__ import annotations

import statistics
from collections import Counter
from dataclasses import dataclass, field

import msgpack

from placectl.errors import PlaceError, WireCode
from placectl.schemas.messages import MESSAGE_TYPES
from placectl.schemas.wire import ERROR_TYPE, MAX_ERROR_CHARS, decode_message

DROPPED = "dropped"
BAD_REPLY = "bad_reply"
OK = "ok"
FAILURES = frozenset({WireCode.INTERNAL.value, DROPPED, BAD_REPLY})
MAX_REPLY_BYTES = 1 << 27


def answer_of(ok: bool | None, payload: bytes, reply_type: str | None) -> tuple[str, str]:
    """(answer, detail) of one reply; ``ok`` None: no reply. ``reply_type`` None: any registered type."""
    if ok is None:
        return DROPPED, "no reply"
    if ok:
        return _ok_answer(payload, reply_type)
    try:
        envelope = msgpack.unpackb(payload, raw=False)
    except Exception as exc:  # noqa: BLE001 - any undecodable error reply is the finding
        return BAD_REPLY, f"error reply is not msgpack: {exc}"
    if not isinstance(envelope, dict) or set(envelope) != {"v", "type", "code", "message"}:
        return BAD_REPLY, f"error reply is not an error envelope: {str(envelope)[:200]}"
    code, message = envelope["code"], envelope["message"]
    if envelope["v"] != 1 or envelope["type"] != ERROR_TYPE or code not in {c.value for c in WireCode}:
        return BAD_REPLY, f"error envelope with version {envelope['v']!r}, type {envelope['type']!r}, code {code!r}"
    if not isinstance(message, str) or "\n" in message or "Traceback" in message or len(message) > MAX_ERROR_CHARS:
        return BAD_REPLY, f"{code} message is not one line: {str(message)[:200]!r}"
    return code, message


def _ok_answer(payload: bytes, reply_type: str | None) -> tuple[str, str]:
    try:
        kind = msgpack.unpackb(payload, raw=False).get("type")
        if reply_type is not None and kind != reply_type:
            return BAD_REPLY, f"ok reply of type {kind!r}, expected {reply_type!r}"
        decode_message(payload, MESSAGE_TYPES[kind], max_bytes=MAX_REPLY_BYTES)
    except (PlaceError, KeyError, AttributeError, TypeError, ValueError) as exc:
        return BAD_REPLY, f"ok reply that does not decode: {exc}"
    return OK, kind


@dataclass
class Tally:
    """Answers, reply times and failures of one service (``crashes``: the process died, or a handler raised)."""

    service: str
    answers: Counter = field(default_factory=Counter)
    reply_s: list[float] = field(default_factory=list)
    crashes: int = 0
    failures: list[str] = field(default_factory=list)  # first few: "<answer> <key> <case kind: what>: <detail>"
    kinds: Counter = field(default_factory=Counter)
    keys: Counter = field(default_factory=Counter)

    def add(self, answer: str, detail: str, reply_s: float, key: str, kind: str, what: str) -> None:
        self.answers[answer] += 1
        self.kinds[kind] += 1
        self.keys[key] += 1
        self.reply_s.append(reply_s)
        if answer in FAILURES and len(self.failures) < 20:
            self.failures.append(f"{answer} on {key} for {kind} ({what[:160]}): {detail[:300]}")

    @property
    def cases(self) -> int:
        return sum(self.answers.values())

    @property
    def hangs(self) -> int:
        return self.answers[DROPPED]

    @property
    def failed(self) -> int:
        return sum(n for answer, n in self.answers.items() if answer in FAILURES) + self.crashes

    def summary(self) -> dict:
        times = sorted(self.reply_s) or [0.0]
        return {
            "service": self.service,
            "cases": self.cases,
            "kinds": dict(sorted(self.kinds.items())),
            "keys": len(self.keys),
            "cases_by_key": dict(sorted(self.keys.items())),
            "answers": dict(sorted(self.answers.items())),
            "dropped": self.hangs,
            "crashes": self.crashes,
            "hangs": self.hangs,
            "internal": self.answers[WireCode.INTERNAL.value],
            "bad_replies": self.answers[BAD_REPLY],
            "median_reply_s": statistics.median(times),
            "max_reply_s": times[-1],
            "failures": self.failures,
        }
