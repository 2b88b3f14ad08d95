"""The learner's lease on one job (renewed from a background thread) and its stop signals.

:class:`Lease` renews the job's lease every third of ``lease_s`` (``gateway.client.renew_lease``); a
renewal that says the job was cancelled or is no longer this learner's sets :attr:`Lease.lost`, and the
learner stops the job after the current iteration without finishing it. While the gateway is away the
renewals are retried (the gateway extends running leases when it comes back).
"""

from __future__ import annotations

import signal
import sys
import threading
import traceback

import zenoh

from placectl.clients import gateway as gw
from placectl.errors import PlaceError
from placectl.learner.settings import PROG

CALL_TIMEOUT_S = 10.0


def log(text: str) -> None:
    print(f"{PROG}: {text}", file=sys.stderr, flush=True)


class StopSignals:
    """SIGINT / SIGTERM: the first asks to stop after the iteration (``stop``), a second to abandon it (``abort``)."""

    def __init__(self) -> None:
        self.stop, self.abort = threading.Event(), threading.Event()

    def install(self) -> StopSignals:
        for signum in (signal.SIGINT, signal.SIGTERM):
            signal.signal(signum, self._handle)
        return self

    def _handle(self, *_: object) -> None:
        (self.abort if self.stop.is_set() else self.stop).set()


class Lease:
    """Renews one job's lease from a background thread every third of it; says why the job must stop."""

    def __init__(self, session: zenoh.Session, job_id: str, learner_id: str, lease_s: float) -> None:
        self._session, self.job_id, self.learner_id, self.lease_s = session, job_id, learner_id, lease_s
        self._closing = threading.Event()
        self.lost = threading.Event()  # cancelled, or no longer ours
        self.cancelled = False
        self.message = ""
        self._thread = threading.Thread(target=self._renew_loop, name=f"lease-{job_id}", daemon=True)

    def start(self) -> Lease:
        self._thread.start()
        return self

    def give_up(self, message: str, cancelled: bool = False) -> None:
        if not self.lost.is_set():
            self.message, self.cancelled = message, cancelled
            self.lost.set()

    def _renew_loop(self) -> None:
        every_s = self.lease_s / 3.0
        complained = False
        while not self._closing.wait(every_s):
            try:
                timeout_s = max(0.5, min(CALL_TIMEOUT_S, every_s))
                reply = gw.renew_lease(self._session, self.job_id, self.learner_id, self.lease_s, timeout_s=timeout_s)
            except PlaceError as err:  # the gateway is away: keep trying (it extends running leases when it is back)
                if not complained:
                    log(f"job {self.job_id}: could not renew the lease ({err}); retrying")
                    complained = True
                continue
            except Exception:  # noqa: BLE001 - a bug here must not kill the thread silently
                traceback.print_exc(file=sys.stderr)
                continue
            complained = False
            if not reply.ok:
                self.give_up(reply.message, reply.cancelled)
                return

    def close(self) -> None:
        self._closing.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=CALL_TIMEOUT_S + 1.0)
