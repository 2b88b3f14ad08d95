"""A learning problem: the encoded demonstration, where the jig stands now, and the switches.

Switches beyond the thesis (each measured against it in benchmarks/experiments/):

- ``smooth_s``: smooth the recording before encoding (encoder option, smoothing.py; 0.6 s measured:
  0.3 s left enough wobble for 3 of 10 noisy recordings to hit the jig at over 100 N);
- ``jig_frame``: the demonstration's goals are relative to the jig (its pose is known, thesis 6.2.2),
  so when the jig has moved every segment's goal moves with it and the reference trajectory of the cost
  moves too, blending in over the first segment (the robot still starts where it is). Thesis 8.2.5
  found that the shift was needed in all segments but the first; in our scene the first segment
  already ends at the jig, so it moves as well;
- ``known_target``: the end of the placement is known from the jig's pose: it is the pre-check's
  target, and the last goal is set to it (as the thesis did for its partial demonstration, 8.2.4),
  pressed ``PRESS_M`` further along the jig's -z: a snap fit clicks only when pressed past the pose
  it rests in, as the operator's own demonstration does (measured: at the rest pose 2 of 6 partial
  demonstrations placed, pressed 0.5-2 mm 6 of 6);
- ``shaping``: a dense "how far from placed" added to the binary final cost (shaping.placement_shaping).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from placectl.dmp.dmp import DmpSequence
from placectl.dmp.orientation import chart_of
from placectl.dmp.pose import ANGLE_DOFS, POSITION_DOFS
from placectl.scenes.description import SceneDescription, default_scene
from placectl.schemas.options import DEFAULTS
from placectl.sim.compliance import compliance_of
from placectl.sim.placement_path import placed_tool_pose
from placectl.sim.scene import JigPose, SceneConfig

PRESS_M = 0.001


@dataclass(frozen=True)
class Switches:
    """The switches; the defaults are the user's (schemas/options.py DEFAULTS), :data:`SWITCHES_OFF` is the
    thesis's problem."""

    smooth_s: float | None = DEFAULTS.smooth_s or None  # Savitzky-Golay window [s]; None = off
    jig_frame: bool = DEFAULTS.jig_frame
    known_target: bool = DEFAULTS.known_target
    shaping: float = DEFAULTS.shaping  # weight of the dense placement cost (shaping.placement_shaping); 0 = binary
    jerk_weight: float = 0.0  # the jerk term of 8.2.2 (cost.CostWeights.jerk_weight)
    force_limit_n: float = DEFAULTS.force_limit_n  # cost.CostWeights.force_limit_n [N]
    force_weight: float = DEFAULTS.force_weight  # cost.CostWeights.force_weight (0: off)
    compliant_s: float | None = DEFAULTS.compliant_s  # the compliant final approach (sim/compliance.py); None: rigid


SWITCHES_OFF = Switches(smooth_s=None, jig_frame=False, known_target=False, shaping=0.0)


@dataclass(frozen=True)
class Problem:
    """sequence: DMPs to start from; demo_pose (T, 6): the cost's reference; target_end_pose (6,): the
    pre-check's target; scene: where the jig really stands; spread: (params,) std of each parameter
    (search/params.py's layout) across several demonstrations, the search's initial sigma (None: one).
    Poses in the sequence's coordinates (x, y, z and roll, pitch, yaw, or the quat chart's rx, ry, rz:
    dmp/orientation.py)."""

    sequence: DmpSequence
    demo_pose: np.ndarray
    target_end_pose: np.ndarray
    scene: SceneConfig
    shaping: float = 0.0
    jerk_weight: float = 0.0
    force_limit_n: float = 60.0  # cost.CostWeights.force_limit_n [N]
    force_weight: float = 0.0  # cost.CostWeights.force_weight (0: no force term, the thesis's cost)
    spread: np.ndarray | None = None


def prepare(
    seq: DmpSequence,
    demo_pose: np.ndarray,
    switches: Switches,
    jig_offset_m=(0.0, 0.0, 0.0),
    demo_jig: JigPose | None = None,
    spread: np.ndarray | None = None,
    scene: SceneDescription | None = None,
) -> Problem:
    """Apply the switches to an encoded demonstration recorded at ``demo_jig`` (default: the scene's JigPose()),
    for a jig now moved by ``jig_offset_m`` (3,) [m], in ``scene`` (default: the cover and jig)."""
    scene_file = scene or default_scene()
    demo_jig = JigPose(scene_file.fixture_pos_m, scene_file.fixture_yaw_rad) if demo_jig is None else demo_jig
    offset = np.asarray(jig_offset_m, dtype=float)
    scene = SceneConfig(
        jig_pose=demo_jig.moved(offset),
        scene=scene_file,
        compliance=compliance_of(switches.compliant_s),
        tcp=seq.tcp,
    )
    demo_pose = np.asarray(demo_pose, dtype=float).copy()
    target = demo_pose[-1].copy()
    if switches.jig_frame and np.any(offset):
        seq = _shift_goals(seq, offset)
        first_end = int(round((seq.segments[0].end_s - seq.segments[0].start_s) / seq.dt_s))
        blend = np.clip(np.arange(demo_pose.shape[0]) / max(first_end, 1), 0.0, 1.0)
        demo_pose[:, POSITION_DOFS] += blend[:, None] * offset[None]
        target[POSITION_DOFS] += offset
    if switches.known_target:
        target = placed_tool_pose(scene.scene, scene.jig_pose, scene.tcp)  # of the sequence's TCP
        target[2] -= PRESS_M  # the jig's z is the base frame's z (the jig only turns about z)
        if seq.orientation == "quat":  # into the chart: the rotation vector from q_ref, no branch to choose
            target = chart_of(seq).from_xyzrpy(target)
        else:
            a = ANGLE_DOFS  # the angles on the same branch as the demo's
            target[a] = demo_pose[-1, a] + _wrap(target[a] - demo_pose[-1, a])
        last = seq.segments[-1]
        seq = replace(seq, segments=seq.segments[:-1] + (replace(last, goal=target.copy()),))
    return Problem(
        seq,
        demo_pose,
        target,
        scene,
        switches.shaping,
        switches.jerk_weight,
        switches.force_limit_n,
        switches.force_weight,
        spread,
    )


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def _shift_goals(seq: DmpSequence, offset: np.ndarray) -> DmpSequence:
    shift = np.concatenate([offset, np.zeros(seq.n_dof - 3)])
    segments = []
    for k, s in enumerate(seq.segments):
        x0 = s.x0 if k == 0 else s.x0 + shift
        segments.append(replace(s, x0=x0, goal=s.goal + shift))
    return replace(seq, segments=tuple(segments))
