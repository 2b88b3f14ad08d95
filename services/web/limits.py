"""Per-client request shedding: a token bucket per client address (sans-I/O: fed a clock in seconds).

Each client starts with ``burst`` tokens; every request takes one; tokens come back at ``rate_per_s``
up to ``burst``. An empty bucket sheds the request (HTTP 429) with the whole seconds until the next token
(``Retry-After``). At most ``max_clients`` buckets are kept: beyond, the fullest (idle longest) go first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass
class _Bucket:
    tokens: float
    at_s: float


class TokenBuckets:
    """``take(client, now_s)`` -> 0 when the request may go on, else the seconds to wait (>= 1, whole)."""

    def __init__(self, rate_per_s: float, burst: int, max_clients: int = 10_000) -> None:
        if rate_per_s <= 0 or burst < 1:
            raise ValueError(f"rate_per_s must be > 0 and burst >= 1; got {rate_per_s}, {burst}")
        self.rate_per_s, self.burst, self.max_clients = rate_per_s, burst, max_clients
        self._buckets: dict[str, _Bucket] = {}

    def take(self, client: str, now_s: float) -> int:
        bucket = self._buckets.get(client)
        if bucket is None:
            if len(self._buckets) >= self.max_clients:
                self._forget_idle(now_s)
            bucket = self._buckets[client] = _Bucket(float(self.burst), now_s)
        bucket.tokens = min(float(self.burst), bucket.tokens + max(0.0, now_s - bucket.at_s) * self.rate_per_s)
        bucket.at_s = now_s
        if bucket.tokens >= 1.0:
            bucket.tokens -= 1.0
            return 0
        return max(1, math.ceil((1.0 - bucket.tokens) / self.rate_per_s))

    def _forget_idle(self, now_s: float) -> None:
        """Drop the buckets that would be full by now (their clients lose nothing), else the oldest half."""
        full = [c for c, b in self._buckets.items() if b.tokens + (now_s - b.at_s) * self.rate_per_s >= self.burst]
        gone = full or sorted(self._buckets, key=lambda c: self._buckets[c].at_s)[: len(self._buckets) // 2 + 1]
        for client in gone:
            del self._buckets[client]
