"""Human-like teach-in recordings of the placement, made by driving the real scene.

An operator's movement (placement_path.py: approach with a yaw change, a roll change, the hook, the
turning click) with human timing drawn from ``rng`` (sub-movements of varying length, hesitations),
a still start, pressed 0.5 mm past the click as people do, is executed by the simulated UR5; what is
recorded is tool0 as MuJoCo executed it at 125 Hz (what UR's RTDE records), plus the still tail after
the click (the thesis's recording kept running, 8.2.1). The recording must place the part when
replayed; the generator checks that.

Variants (thesis 8.2.2-8.2.5):
- clean: the recording as is; its encoded DMPs place the part;
- noisy: white Gaussian noise added to every sample (8.2.3), so the initial DMPs do not place;
- partial: the recording stops part-way through the final turning movement (8.2.4);
- shifted: the clean recording, while the jig stands ``SHIFT_M`` further in x (8.2.5): simulate it with
  ``--jig-offset 0.02,0,0``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from placectl.dmp.rotations import quat_to_rpy
from placectl.errors import OptionError, PlaceError
from placectl.scenes.description import Keyframe
from placectl.sim.placement_path import (
    Timing,
    nominal_timing,
    operator_keyframes,
    operator_of,
    part_poses_in_jig,
    sample_keyframes,
    tool_poses,
)
from placectl.sim.rollout import Simulator
from placectl.sim.scene import SceneConfig

VARIANTS = ("clean", "noisy", "partial", "shifted")
RATE_HZ = 125.0
NOISE_POS_M = 0.004  # sigma of the white noise of the noisy variant (vision-like input, thesis 8.2.3)
NOISE_ROT_RAD = 0.04
PARTIAL_FRACTION = 0.55  # of the final turning movement recorded in the partial variant
SHIFT_M = (0.02, 0.0, 0.0)


@dataclass(frozen=True)
class GeneratedDemo:
    """t_s (P,) from 0 [s]; pose (P, 6) tool0 x, y, z [m], roll, pitch, yaw [rad] in UR's base frame;
    jig_offset_m (3,): where the jig stands for this variant relative to the scene's; notes: what was done."""

    variant: str
    t_s: np.ndarray
    pose: np.ndarray
    jig_offset_m: tuple[float, float, float]
    notes: tuple[str, ...]


def human_timing(scene, rng: np.random.Generator) -> Timing:
    """The scene's operator timing as a person varies it: each move 0.85-1.15x, each pause 0.6-1.4x as long."""
    base = nominal_timing(operator_of(scene))
    scale = rng.uniform(0.85, 1.15, len(base.durations_s))
    paused = [k for k, p in enumerate(base.pauses_s) if p > 0]
    pause_scale = rng.uniform(0.6, 1.4, len(paused))
    pauses = list(base.pauses_s)
    for k, f in zip(paused, np.asarray([base.pauses_s[k] for k in paused]) * pause_scale):
        pauses[k] = float(f)
    return Timing(tuple(d * f for d, f in zip(base.durations_s, scale)), tuple(pauses))


def generate(
    variant: str, rng: np.random.Generator, scene: SceneConfig | None = None, simulator: Simulator | None = None
) -> GeneratedDemo:
    """Drive the scene through a human-like placement and record it (see module docstring)."""
    if variant not in VARIANTS:
        raise OptionError(f"--variant must be one of {', '.join(VARIANTS)}; got {variant!r}")
    scene = scene or SceneConfig()
    sim = simulator or Simulator(scene)
    still_start_s, still_tail_s = rng.uniform(0.8, 1.2), rng.uniform(1.2, 1.8)
    keys = operator_keyframes(scene.scene, human_timing(scene.scene, rng), start_s=still_start_s)
    last = keys[-1]
    pressed = list(last.values)
    pressed[2] -= operator_of(scene.scene).press_m
    keys[-1] = Keyframe(last.t_s, tuple(pressed))
    dt = 1.0 / RATE_HZ
    t_move = np.arange(0.0, keys[-1].t_s + 0.2 + 1e-9, dt)
    commanded = tool_poses(
        scene.jig_pose, part_poses_in_jig(scene.scene, sample_keyframes(keys, t_move)), scene=scene.scene
    )
    outcome = sim.run(commanded, dt)
    if not outcome.placed:
        raise PlaceError(
            f"demo generation: the operator's movement did not place the part ({outcome.evaluation.reason})"
        )
    executed = np.column_stack([outcome.tool_pos_m, np.unwrap(quat_to_rpy(np.asarray(outcome.tool_quat)), axis=0)])
    n_tail = int(round(still_tail_s * RATE_HZ))
    pose = np.vstack([executed, np.repeat(executed[-1:], n_tail, axis=0)])
    notes = [f"recorded from the simulated UR5: {len(executed)} samples executed, {still_tail_s:.2f} s still tail"]
    offset = (0.0, 0.0, 0.0)
    if variant == "noisy":
        pose = pose + np.concatenate(
            [rng.normal(0.0, NOISE_POS_M, (len(pose), 3)), rng.normal(0.0, NOISE_ROT_RAD, (len(pose), 3))], axis=1
        )
        notes.append(f"white Gaussian noise added: {NOISE_POS_M * 1e3:g} mm, {NOISE_ROT_RAD:g} rad")
    elif variant == "partial":
        turn_start = int(round(keys[-2].t_s * RATE_HZ))
        stop = turn_start + int(PARTIAL_FRACTION * (len(executed) - turn_start))
        pose = pose[:stop]
        notes.append(f"recording stopped {PARTIAL_FRACTION:.0%} into the final turning movement, at {stop * dt:.2f} s")
    elif variant == "shifted":
        offset = SHIFT_M
        notes.append("jig moved 2 cm in x after the demonstration: simulate with --jig-offset 0.02,0,0")
    t_s = np.arange(len(pose)) * dt
    return GeneratedDemo(variant, t_s, pose, offset, tuple(notes))
