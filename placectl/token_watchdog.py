"""Which running services ``placectl up`` must restart because their Zenoh session is gone (sans-I/O).

A service whose process runs but whose liveliness token has been missing for ``grace_s`` while ``up``'s
own session is connected to the router has lost its session and not re-opened it (zenoh's client mode
reconnects by itself after a router restart, within about a second here: docs/supervision.md): ``up``
kills it and the restart policy starts it again. The watchdog is fed what ``up`` sees, with the time
(monotonic seconds): :meth:`token` (a service's token present or not), :meth:`connected` (``up``'s
session has a router or not) and :meth:`forget` (the process exited: nothing to judge until its
token is seen again); :meth:`due` names the services to kill, each once.
"""

from __future__ import annotations


class TokenWatchdog:
    def __init__(self, grace_s: float) -> None:
        if grace_s <= 0:
            raise ValueError(f"grace_s must be > 0; got {grace_s}")
        self.grace_s = grace_s
        self._lost_at: dict[str, float | None] = {}  # name -> when its token went (None: present)
        self._connected_since: float | None = None

    def token(self, name: str, present: bool, at_s: float) -> None:
        """A service's token as seen at ``at_s``; a service is watched from the first time it is present."""
        if present:
            self._lost_at[name] = None
        elif name in self._lost_at and self._lost_at[name] is None:
            self._lost_at[name] = at_s

    def connected(self, yes: bool, at_s: float) -> None:
        """Whether ``up``'s own session has a router at ``at_s`` (without one nothing can be judged)."""
        if not yes:
            self._connected_since = None
        elif self._connected_since is None:
            self._connected_since = at_s

    def forget(self, name: str) -> None:
        self._lost_at.pop(name, None)

    def due(self, now_s: float) -> list[str]:
        """The services whose token has been missing for ``grace_s`` of connected time; each is then forgotten."""
        if self._connected_since is None:
            return []
        late = [
            name
            for name, lost_at in self._lost_at.items()
            if lost_at is not None and now_s - max(lost_at, self._connected_since) >= self.grace_s
        ]
        for name in late:
            self.forget(name)
        return late
