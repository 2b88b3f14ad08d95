"""One sample's rollout result (pure numpy, no MuJoCo: the wire schemas check their results with it).

The sim worker's evaluator (samples.py) makes one per sample and rollout; ``schemas/convert_sim.py``
carries it over the wire and back bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from placectl.dmp.pose import N_POSE_DOF
from placectl.frozen import frozen_array, is_final

RESULT_ARRAYS = ("pose_error", "segment_costs", "tool_pose")


@dataclass(frozen=True)
class SampleResult:
    """One sample's rollout. pose_error (6,): part in the jig frame minus placed [m, rad] (NaN if not
    simulated); segment_costs (n_seg,) sum to cost; tool_pose (T, 6) executed tool trajectory (the TCP's
    with one; the plan where not simulated; (0, 6) when it did not cross the wire), x, y, z [m], roll,
    pitch, yaw [rad] (or the quat chart's rx, ry, rz: the plan's coordinates, dmp/orientation.py).

    Built, it checks these shapes (:func:`result_arrays`) and holds them as read-only float64 arrays.
    """

    placed: bool
    executed: bool
    ik_fraction: float
    reason: str
    pose_error: np.ndarray
    peak_force_n: float
    cost: float
    segment_costs: np.ndarray
    tool_pose: np.ndarray

    def __post_init__(self) -> None:
        for name, value in zip(RESULT_ARRAYS, result_arrays(self.pose_error, self.segment_costs, self.tool_pose)):
            object.__setattr__(self, name, value)
        object.__setattr__(self, "reason", str(self.reason))
        for name in ("placed", "executed"):
            object.__setattr__(self, name, bool(getattr(self, name)))
        for name in ("ik_fraction", "peak_force_n", "cost"):
            object.__setattr__(self, name, float(getattr(self, name)))

    @classmethod
    def of_fields(cls, values: dict) -> SampleResult:
        """``SampleResult(**values)``, faster when every field already has its final form (bool, float and str
        scalars; read-only float64 arrays of the right shapes that frozen_array takes as they are, as a
        decoded wire result's are): then the fields are set as they are, with nothing to convert or copy.
        Anything else goes through the constructor. The learner turns hundreds of results a generation
        into core values at the end of the generation (benchmarks/bench_request_path.py)."""
        pose_error, segment_costs, tool_pose = (values.get(name) for name in RESULT_ARRAYS)
        if (
            values.keys() == _FIELD_NAMES
            and values["placed"].__class__ is bool
            and values["executed"].__class__ is bool
            and values["ik_fraction"].__class__ is float
            and values["peak_force_n"].__class__ is float
            and values["cost"].__class__ is float
            and values["reason"].__class__ is str
            and _final(pose_error)
            and _final(segment_costs)
            and _final(tool_pose)
            and result_shapes_fit(pose_error, segment_costs, tool_pose)
        ):
            result = object.__new__(cls)
            result.__dict__.update(values)
            return result
        return cls(**values)


_FIELD_NAMES = frozenset(f.name for f in fields(SampleResult))


def _final(value: object) -> bool:
    return value.__class__ is np.ndarray and is_final(value)


def result_shapes_fit(pose_error: np.ndarray, segment_costs: np.ndarray, tool_pose: np.ndarray | None) -> bool:
    """The shapes of :func:`result_arrays`'s law, checked without converting anything: pose_error (6,),
    segment_costs (n_seg,), tool_pose (T, 6) or None (the fast check before it; it says why not)."""
    return (
        pose_error.shape == (N_POSE_DOF,)
        and segment_costs.ndim == 1
        and (tool_pose is None or (tool_pose.ndim == 2 and tool_pose.shape[1] == N_POSE_DOF))
    )


def result_arrays(
    pose_error: object, segment_costs: object, tool_pose: object | None, owner: str = "SampleResult"
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The shape law of a result: pose_error (6,), segment_costs (n_seg,), tool_pose (T, 6) or None.
    Returns them as read-only float64 arrays; :class:`~placectl.errors.ShapeError` names the field."""
    return (
        frozen_array(pose_error, f"{owner}.pose_error", (N_POSE_DOF,)),
        frozen_array(segment_costs, f"{owner}.segment_costs", ("n_seg",)),
        None if tool_pose is None else frozen_array(tool_pose, f"{owner}.tool_pose", ("T", N_POSE_DOF)),
    )
