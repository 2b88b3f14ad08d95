"""A scene file and the files it names, as a job carries it (``JobOptions.scene``) and a rollout's problem does
(``SceneModel.bundle``): placectl/scenes/bundle.py's SceneBundle on the wire.

Bytes travel as msgpack bin on the wire and as base64 in JSON (the job store keeps a job's options as JSON).
The bound here is what any service could accept; a gateway refuses more than its own ``PLACE_MAX_SCENE_BYTES``.
Its content is checked where it is used: the gateway's submit check and the worker's build refuse a scene that
does not validate or build (placectl/scenes/document.py, placectl/sim/scene_build.py).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

MAX_BUNDLE_BYTES = 64 * 1024 * 1024
MAX_BUNDLE_FILES = 256


class SceneFileEntry(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", ser_json_bytes="base64", val_json_bytes="base64")

    name: Annotated[str, Field(min_length=1, max_length=255)] = Field(description="as the scene file names it")
    data: bytes = Field(max_length=MAX_BUNDLE_BYTES)


class SceneBundleModel(BaseModel):
    """The scene file's text (``document``, in ``format``) and every file it names (``files``)."""

    model_config = ConfigDict(frozen=True, extra="forbid", ser_json_bytes="base64", val_json_bytes="base64")

    source: Annotated[str, Field(max_length=1024)] = Field(description="the scene file's name, for messages")
    format: Literal["yaml", "json"]
    document: bytes = Field(max_length=MAX_BUNDLE_BYTES, description="the scene file as written")
    files: list[SceneFileEntry] = Field(default_factory=list, max_length=MAX_BUNDLE_FILES)

    @model_validator(mode="after")
    def _bounded(self) -> SceneBundleModel:
        total = len(self.document) + sum(len(f.data) for f in self.files)
        if total > MAX_BUNDLE_BYTES:
            raise ValueError(f"scene of {total} bytes exceeds the limit of {MAX_BUNDLE_BYTES} bytes")
        names = [f.name for f in self.files]
        if len(set(names)) != len(names):
            raise ValueError("scene files must have distinct names")
        return self

    @property
    def size(self) -> int:
        return len(self.document) + sum(len(f.data) for f in self.files)
