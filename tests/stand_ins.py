"""Stand-in values the dispatcher and worker tests share (no process, no physics)."""

from __future__ import annotations

import numpy as np

from placectl.schemas.rollout import SampleResultModel


def sample_result(
    cost: float,
    *,
    placed: bool = False,
    executed: bool = True,
    ik_fraction: float = 1.0,
    reason: str = "",
    peak_force_n: float = 0.0,
) -> SampleResultModel:
    """A one-segment rollout result whose cost (and its one segment's cost) is ``cost``."""
    return SampleResultModel(
        placed=placed,
        executed=executed,
        ik_fraction=ik_fraction,
        reason=reason,
        pose_error=np.zeros(6),
        peak_force_n=peak_force_n,
        cost=cost,
        segment_costs=np.array([cost]),
    )
