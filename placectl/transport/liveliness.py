"""Following liveliness tokens: which processes are up, and waiting for one to appear.

Every service declares its token (schemas/keys.py) only once it serves: the token is declared after its
queryables on the same session, so once a token is visible its queryables are known to the router.
:class:`TokenWatch` keeps the set of live token keys under a selector from a liveliness subscriber with
history (the tokens already there, then every change), so ``placectl up`` waits for tokens without
polling the router or reading any process's output.
"""

from __future__ import annotations

import threading
from collections.abc import Iterable

import zenoh


def matches(selector: str, key: str) -> bool:
    """Whether the token ``key`` is under ``selector`` (a key expression, may hold ``*`` and ``**``)."""
    return zenoh.KeyExpr(selector).intersects(zenoh.KeyExpr(key))


class TokenWatch:
    """The live token keys under ``selector``, kept by a liveliness subscriber with history."""

    def __init__(self, session: zenoh.Session, selector: str) -> None:
        self._alive: set[str] = set()
        self._version = 0  # counts the changes, so that a waiter misses none
        self._changed = threading.Condition()
        self._subscriber = session.liveliness().declare_subscriber(selector, self._on_sample, history=True)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        """On a zenoh thread: record the token's appearance or disappearance, wake the waiters."""
        with self._changed:
            if sample.kind == zenoh.SampleKind.PUT:
                self._alive.add(str(sample.key_expr))
            else:
                self._alive.discard(str(sample.key_expr))
            self._version += 1
            self._changed.notify_all()

    def alive(self) -> set[str]:
        with self._changed:
            return set(self._alive)

    def version(self) -> int:
        """The number of changes seen so far (for :meth:`wait_change`)."""
        with self._changed:
            return self._version

    def any_alive(self, selector: str) -> bool:
        """Whether a live token is under ``selector``."""
        return any(matches(selector, key) for key in self.alive())

    def wait(self, selectors: Iterable[str], timeout_s: float) -> bool:
        """Block until every selector has a live token (True) or ``timeout_s`` passed (False)."""
        wanted = list(selectors)
        with self._changed:
            return self._changed.wait_for(
                lambda: all(any(matches(s, key) for key in self._alive) for s in wanted), timeout=timeout_s
            )

    def wait_change(self, since: int, timeout_s: float) -> None:
        """Block until a token appeared or went after :meth:`version` was ``since``, or ``timeout_s`` passed."""
        with self._changed:
            self._changed.wait_for(lambda: self._version != since, timeout=timeout_s)

    def close(self) -> None:
        self._subscriber.undeclare()
