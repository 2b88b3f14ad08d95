"""The gateway's check of a submitted scene, before a job is accepted: its size, its document, then all of
``placectl scene check`` (placectl/sim/scene_check.py: meshes, compiling, stepping, clearance, reach).

A scene over ``max_bytes`` (PLACE_MAX_SCENE_BYTES) is ``too_large``; any other problem is ``bad_input`` with the
problems' lines joined by "; " (the CLI's exit 3 either way). Nothing is lost by refusing here: a job is stored
only once its scene passed. MuJoCo is imported only when a job brings a scene (about 0.2 s per check after that),
so a gateway serving the bundled scene never loads it; the bundled cover is never checked again.
"""

from __future__ import annotations

from placectl.errors import SceneError, SceneTooLargeError
from placectl.schemas.convert_scene import bundle_from_model
from placectl.schemas.scene_bundle import SceneBundleModel


def check_submitted_scene(model: SceneBundleModel, max_bytes: int) -> None:
    if model.size > max_bytes:
        raise SceneTooLargeError(
            [
                f"{model.source}: scene of {model.size} bytes is over the gateway's limit of {max_bytes} bytes "
                "(PLACE_MAX_SCENE_BYTES)"
            ]
        )
    from placectl.scenes.description import default_scene, describe

    try:
        desc = describe(bundle_from_model(model))
        if desc != default_scene():
            from placectl.sim.scene_check import check_scene

            check_scene(desc).raise_if_refused()
    except SceneError as err:
        raise SceneError(["; ".join(err.problems)]) if len(err.problems) > 1 else err from None
