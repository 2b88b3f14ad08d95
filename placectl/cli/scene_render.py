"""``placectl scene render``'s work: the scene compiled, the part posed (placed, or at a demonstration's start),
the arm holding it by the UR5's closed-form IK, one picture (placectl/render.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from placectl.cli.common import read_demo_files
from placectl.cli.encode_cmd import max_demo_bytes


def demo_start_pose(path: Path) -> np.ndarray:
    """(4, 4) T_base_tool0 [m] of a demonstration's first pose (read as ``placectl encode`` reads it)."""
    from placectl.dmp.reading import load_demo
    from placectl.dmp.rotations import rpy_to_matrix
    from placectl.schemas.read_options import ReadOptions

    [(data, source)] = read_demo_files([path], max_demo_bytes())
    pose = load_demo(data, ReadOptions(), source=source).pose[0]
    T = np.eye(4)
    T[:3, :3] = rpy_to_matrix(pose[3:])
    T[:3, 3] = pose[:3]
    return T


def render_scene(file: Path, out: Path, demo: Path | None, max_bytes: int) -> dict:
    """Write the PNG; what was drawn: {png, pose: placed | demo start, part_pos_mm (3,) in the UR5's base frame,
    held: whether the arm holds the part there (else it stands at home)}."""
    from placectl.render import render_png
    from placectl.scenes.description import load_scene
    from placectl.sim.scene import SceneConfig, compile_scene
    from placectl.sim.scene_state import holding_q, part_state, placed_part_pose

    config = SceneConfig(scene=load_scene(file, max_bytes))
    model = compile_scene(config)
    if demo is None:
        T_base_part, distance_m = placed_part_pose(config), 0.3
    else:
        T_base_part, distance_m = demo_start_pose(demo) @ config.T_tool0_part(), 0.45
    data = part_state(model, config, T_base_part, hold=True)
    lookat = (np.asarray(config.jig_pose.pos_m) + T_base_part[:3, 3]) / 2
    render_png(model, data, out, lookat_m=lookat, distance_m=distance_m)
    return {
        "png": str(out),
        "pose": "placed" if demo is None else "demo start",
        "part_pos_mm": [round(float(v) * 1e3, 3) for v in T_base_part[:3, 3]],
        "held": holding_q(config, T_base_part) is not None,
    }
