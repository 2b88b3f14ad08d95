"""A sim worker's problems, kept by content digest: least recently used first out, bounded by count and bytes.

A rollout request names its problem (the DMP sequence, the demonstration, the scene, the cost options:
schemas/problem.py) by the sha256 of the problem's canonical encoding, and carries the problem itself
only when the worker may not hold it. :meth:`ProblemCache.put` takes the canonical bytes with the value
made of them and refuses them when they do not hash to the digest they were sent under
(:class:`DigestMismatchError`): a worker never files one problem under another's name. :meth:`get` is
None for a digest it does not hold (never sent, or evicted), and the worker answers ``needs_problem``.

Bounds: at most ``max_problems`` entries and ``max_bytes`` of canonical bytes (a problem's size is its
encoding's; the decoded value is of the same order). The least recently used go first; the entry just
put always stays, even alone over ``max_bytes`` (the request that brought it is served). Pure Python,
no I/O; used from one thread (the worker's).
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from typing import Generic, TypeVar

from placectl.errors import BadMessageError

V = TypeVar("V")

DIGEST_HEX_CHARS = 64
DEFAULT_MAX_PROBLEMS = 16
DEFAULT_MAX_BYTES = 256 * 1024 * 1024


class DigestMismatchError(BadMessageError):
    """A problem whose canonical bytes do not hash to the digest it was sent under (``bad_message``)."""


def content_digest(content: bytes) -> str:
    """The sha256 of ``content`` as 64 lower-case hex digits: a problem's name on the wire."""
    return hashlib.sha256(content).hexdigest()


@dataclass
class CacheStats:
    hits: int = 0
    misses: int = 0
    puts: int = 0  # problems taken in (each checked against its digest)
    refused: int = 0  # problems whose content did not match their digest
    evicted: int = 0


class ProblemCache(Generic[V]):
    """digest -> value, LRU, at most ``max_problems`` entries and ``max_bytes`` of content."""

    def __init__(self, max_problems: int = DEFAULT_MAX_PROBLEMS, max_bytes: int = DEFAULT_MAX_BYTES) -> None:
        if max_problems < 1 or max_bytes < 1:
            raise ValueError(f"a problem cache holds at least 1 problem and 1 byte, got {max_problems}, {max_bytes}")
        self.max_problems, self.max_bytes = int(max_problems), int(max_bytes)
        self._entries: OrderedDict[str, tuple[V, int]] = OrderedDict()
        self._bytes = 0
        self.stats = CacheStats()

    def __len__(self) -> int:
        return len(self._entries)

    def __contains__(self, digest: object) -> bool:
        return digest in self._entries

    @property
    def bytes(self) -> int:
        """Content bytes held now."""
        return self._bytes

    def get(self, digest: str) -> V | None:
        """The value filed under ``digest`` (now the most recently used), or None."""
        entry = self._entries.get(digest)
        if entry is None:
            self.stats.misses += 1
            return None
        self._entries.move_to_end(digest)
        self.stats.hits += 1
        return entry[0]

    def put(self, digest: str, content: bytes, make: Callable[[], V]) -> V:
        """File ``make()`` under ``digest`` if ``content`` hashes to it (DigestMismatchError if not); the value
        already held for it if any (``make`` is then not called). Evicts the least recently used entries
        beyond the bounds."""
        got = content_digest(content)
        if got != digest:
            self.stats.refused += 1
            shown = digest[:DIGEST_HEX_CHARS] if isinstance(digest, str) else repr(digest)[:40]
            raise DigestMismatchError(
                f"problem sent under digest {shown} has content of digest {got}: "
                "a problem's digest is the sha256 of its canonical encoding (schemas/problem.py)"
            )
        self.stats.puts += 1
        if digest in self._entries:
            self._entries.move_to_end(digest)
            return self._entries[digest][0]
        value = make()
        self._entries[digest] = (value, len(content))
        self._bytes += len(content)
        while len(self._entries) > 1 and (len(self._entries) > self.max_problems or self._bytes > self.max_bytes):
            _, (_, size) = self._entries.popitem(last=False)
            self._bytes -= size
            self.stats.evicted += 1
        return value

    def clear(self) -> None:
        self._entries.clear()
        self._bytes = 0
