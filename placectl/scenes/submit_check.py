"""The gateway's check of a submitted scene, before a job is accepted: its size, then its document.

A scene over ``max_bytes`` (PLACE_MAX_SCENE_BYTES) is ``too_large``; one whose document does not validate is
``bad_input`` with one line per problem joined (the CLI's exit 3 either way). Nothing is lost by refusing here:
a job is stored only once its scene passed.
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
    from placectl.scenes.description import describe

    try:
        describe(bundle_from_model(model))
    except SceneError as err:
        raise SceneError(["; ".join(err.problems)]) if len(err.problems) > 1 else err from None
