"""``--scene FILE``: the scene file a command runs in (placectl/scenes/), read with its files.

The size limit is ``PLACE_MAX_SCENE_BYTES`` (default 16 MiB), the whole bundle: the scene file and every file it
names, checked before each file is read.
"""

from __future__ import annotations

import os
from pathlib import Path

import typer

from placectl.errors import OptionError
from placectl.scenes.bundle import DEFAULT_MAX_SCENE_BYTES

SCENE_HELP = "scene file (YAML or JSON: the part, fixture, grasp, placed pose; README 'Your part, your fixture')"


SCENE_OPTION = typer.Option(None, "--scene", help=SCENE_HELP)  # one shared typer default (ruff B008)


def max_scene_bytes() -> int:
    raw = os.environ.get("PLACE_MAX_SCENE_BYTES", str(DEFAULT_MAX_SCENE_BYTES))
    try:
        value = int(raw)
    except ValueError:
        raise OptionError(f"PLACE_MAX_SCENE_BYTES must be a whole number of bytes; got {raw!r}") from None
    if value < 1:
        raise OptionError(f"PLACE_MAX_SCENE_BYTES must be at least 1; got {value}")
    return value


def scene_model_of(path: str | Path):
    """``--scene FILE`` of learn and submit: the bundle (JobOptions.scene), checked here first (the gateway checks
    it again: it trusts no client)."""
    from placectl.schemas.convert_scene import bundle_to_model

    return bundle_to_model(load_scene_option(Path(path)).bundle)


def load_scene_option(path: Path | None):
    """The SceneDescription of ``--scene`` (None when not given), checked as ``placectl scene check`` checks it
    (SceneError: every problem, one line each)."""
    if path is None:
        return None
    from placectl.errors import SceneError
    from placectl.scenes.description import load_scene
    from placectl.sim.scene_check import check_path, check_scene

    try:
        desc = load_scene(path, max_scene_bytes())
    except SceneError:
        check_path(path, max_scene_bytes()).raise_if_refused()  # every missing or oversized file, if that was it
        raise
    check_scene(desc).raise_if_refused()
    return desc
