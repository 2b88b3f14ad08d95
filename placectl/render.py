"""Headless pictures of a simulated scene (MuJoCo's renderer; EGL by default, OSMesa as the fallback)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from placectl.errors import PlaceError


class RenderError(PlaceError):
    pass


def open_renderer(model, height: int, width: int):
    """A mujoco.Renderer of height x width pixels; RenderError (one line) when GL cannot be set up."""
    import mujoco

    try:
        return mujoco.Renderer(model, height, width)
    except Exception as exc:  # noqa: BLE001 - GL set-up failures come as many types
        backend = os.environ.get("MUJOCO_GL", "default")
        raise RenderError(
            f"cannot render with MUJOCO_GL={backend}: {exc}; try MUJOCO_GL=egl, or MUJOCO_GL=osmesa "
            "after installing Debian's libosmesa6"
        ) from None


def render_png(
    model, data, path: Path, *, lookat_m, distance_m: float = 0.32, width: int = 640, height: int = 480
) -> None:
    """Write a PNG of the current state, looking at ``lookat_m`` (3,) in the world frame."""
    import mujoco

    renderer = open_renderer(model, height, width)
    try:
        cam = mujoco.MjvCamera()
        cam.lookat[:] = np.asarray(lookat_m, dtype=float)
        cam.distance, cam.azimuth, cam.elevation = distance_m, 135.0, -30.0
        renderer.update_scene(data, cam)
        image = renderer.render()
    finally:
        renderer.close()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.imsave(path, image)
