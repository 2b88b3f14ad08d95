"""A compliant final approach: the gripper free to give way sideways while the part goes in.

An open-loop, position-controlled program cannot place a part into a jig that stands further off than the
fixture's play: the cover's side rails leave 1 mm each side, and a part 1.5 mm off in x lands on a rail's
square top and is pressed into it at 300-650 N (docs/experiments.md, robust learning). Integrators solve
this with compliance, in software (UR's ``force_mode`` with the tool's x and y compliant, zero target
force) or in hardware (a lockable x-y compensation unit between flange and gripper).

The simulation models both the same way: two slide joints along tool0's x and y between tool0 and the
gripper, with a spring of ``stiffness_n_per_m``, damping of ``damping_ratio`` (of the gripper-and-part
mass's critical damping) and ``travel_m`` of travel each way, locked by joint equality constraints for
the plan but its last ``duration_s``, then free (the locks are switched per step like the gripper's weld).
The robot's own motion is unchanged: IK and the plan are those of the rigid tool. In the URScript export
the compliant phase is a ``force_mode`` (export.py). This is a model of force mode, not UR's controller:
the real force mode is an admittance loop with its own speed limits; its stiffness is not published.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from placectl.errors import OptionError

COMPLIANCE_BODY = "compliance"
COMPLIANT_JOINTS = ("compliance_x", "compliance_y")
LOCK_PREFIX = "lock_"
MOVING_MASS_KG = 0.35  # the cup (0.3 kg) and the part (0.05 kg) that the spring carries


@dataclass(frozen=True)
class Compliance:
    """The lateral compliance of the final approach (module docstring): spring [N/m], damping ratio,
    travel each way [m], and the duration of the compliant phase at the end of the plan [s]."""

    stiffness_n_per_m: float = 1000.0
    damping_ratio: float = 1.0
    travel_m: float = 0.004
    duration_s: float = 3.5

    def __post_init__(self) -> None:
        bounds = {
            "stiffness_n_per_m": (10.0, 1e6),
            "damping_ratio": (0.05, 10.0),
            "travel_m": (0.0005, 0.02),
            "duration_s": (0.1, 60.0),
        }
        for name, (low, high) in bounds.items():
            value = float(getattr(self, name))
            if not (math.isfinite(value) and low <= value <= high):
                raise OptionError(f"compliance {name} must be a number from {low:g} to {high:g}, got {value!r}")
            object.__setattr__(self, name, value)

    @property
    def damping_ns_per_m(self) -> float:
        return 2.0 * self.damping_ratio * math.sqrt(self.stiffness_n_per_m * MOVING_MASS_KG)


def compliance_of(duration_s: float | None) -> Compliance | None:
    """The default compliance for a compliant phase of ``duration_s`` [s] (a job's ``--compliant-s``);
    None (a rigid tool) for None."""
    return None if duration_s is None else Compliance(duration_s=duration_s)


def add_compliance(spec: mujoco.MjSpec, parent: mujoco.MjsBody, compliance: Compliance) -> mujoco.MjsBody:
    """A body under ``parent`` (tool0) on two sprung slide joints, each with its lock; returns the body
    the gripper and the part's weld attach to."""
    body = parent.add_body(name=COMPLIANCE_BODY)
    for name, axis in zip(COMPLIANT_JOINTS, ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0])):
        joint = body.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis)
        joint.stiffness = [compliance.stiffness_n_per_m, 0.0, 0.0]
        joint.damping = [compliance.damping_ns_per_m, 0.0, 0.0]
        joint.range = [-compliance.travel_m, compliance.travel_m]
        joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        lock = spec.add_equality(
            name=LOCK_PREFIX + name, type=mujoco.mjtEq.mjEQ_JOINT, objtype=mujoco.mjtObj.mjOBJ_JOINT
        )
        lock.name1 = name  # no second joint, polycoef 0: the joint held at 0
        lock.data[:5] = [0.0, 0.0, 0.0, 0.0, 0.0]
    carrier = body.add_geom(name="compliance_carrier", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.004, 0, 0])
    carrier.mass = 0.02  # a body on joints needs mass of its own; the cup carries the rest
    carrier.contype, carrier.conaffinity = 0, 0
    return body


def lock_ids(model: mujoco.MjModel) -> np.ndarray:
    """Equality ids of the compliance locks (empty for a rigid tool)."""
    return np.array(
        [model.equality(LOCK_PREFIX + name).id for name in COMPLIANT_JOINTS if _has_eq(model, LOCK_PREFIX + name)],
        dtype=np.intp,
    )


def unlock_step(n_move: int, timestep_s: float, compliance: Compliance | None) -> int:
    """The first physics step of the compliant phase (n_move: the plan's steps); n_move when rigid."""
    if compliance is None:
        return n_move
    return max(0, n_move - int(round(compliance.duration_s / timestep_s)))


def _has_eq(model: mujoco.MjModel, name: str) -> bool:
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, name) >= 0
