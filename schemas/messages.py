"""The catalogue of wire messages: each pydantic model that crosses Zenoh has one ``type`` name here.

The envelope (``schemas/wire.py``) carries ``type`` so that a receiver refuses a message meant for
another endpoint before validating it. Names are stable: renaming one is a wire-version change.
To add a message type, define (or import) the model and add it to :data:`MESSAGE_TYPES`.
Models defined here are the ones that have no other home; the encoder's result and options live in
``schemas/encode.py``.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

from placectl.schemas.encode import EncodeOptions, EncodeResult
from placectl.schemas.rollout import RolloutReply, RolloutRequest, WorkerInfo


class EncodeRequest(BaseModel):
    """Ask the encoder service to encode one demonstration file (query on ``place/encoder/encode``)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    demo: bytes = Field(description="the demonstration file, raw bytes as read from disk")
    filename: str = Field(default="<demo>", max_length=4096, description="file name, used in error messages")
    options: EncodeOptions = EncodeOptions()


MESSAGE_TYPES: dict[str, type[BaseModel]] = {
    "encode_request": EncodeRequest,
    "encode_result": EncodeResult,
    "rollout_request": RolloutRequest,
    "rollout_reply": RolloutReply,
    "worker_info": WorkerInfo,
}
"""type name -> model class. ``error`` is reserved for the error envelope."""
