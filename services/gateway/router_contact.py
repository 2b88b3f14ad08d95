"""Whether the gateway may take jobs away from learners now: a router outage is nobody's lease expiring.

A learner renews its lease through the router. While the gateway has lost the router it had, no learner
can renew, so the gateway neither requeues expired leases nor lets a claim take them; once a router is
back every running job's lease lasts one more lease from then (as after a gateway restart), before any
request that arrived over the new connection is served. A gateway that never had a router (peers
only) is not affected.

Sans-I/O: :meth:`RouterContact.observe` is fed the ids of the routers connected now (the service asks
zenoh's ``session.info.routers_zid()`` before each store operation and each sweep) and answers what to
do. A router that restarted between two looks has a new id: that counts as an outage too.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass


class Contact(enum.Enum):
    SERVE = "serve"  # as usual: expired leases may be requeued or claimed
    HOLD = "hold"  # the router is gone: requeue nothing
    EXTEND = "extend"  # a router is back: extend the running leases first, then serve


@dataclass
class RouterContact:
    """The gateway's contact with its router over time (mutable, owned by the store thread)."""

    routers: frozenset[str] = frozenset()  # the ids last seen connected
    lost: bool = False  # none connected since some were

    def observe(self, routers: frozenset[str]) -> Contact:
        """What to do given the ids of the routers connected now (see the module docstring)."""
        if not routers:
            self.lost = self.lost or bool(self.routers)
            return Contact.HOLD if self.lost else Contact.SERVE
        back = self.lost or bool(self.routers and not routers & self.routers)
        self.routers, self.lost = routers, False
        return Contact.EXTEND if back else Contact.SERVE
