"""Reading and writing one key of a ``zenoh.Config`` (as JSON), and zenoh's error text as one line."""

from __future__ import annotations

import json
import re

import zenoh

_RUST_LOCATION = re.compile(r"\s+at\s+/\S+\.rs:\d+\.?")


def zerror_text(err: BaseException) -> str:
    """zenoh's error text as one line, without the Rust source locations it carries."""
    return " ".join(_RUST_LOCATION.sub("", str(err)).split())


def get_value(config: zenoh.Config, key: str) -> object:
    """The value at ``key`` (a ``/`` path), decoded from zenoh's JSON."""
    return json.loads(config.get_json(key))


def set_value(config: zenoh.Config, key: str, value: object) -> None:
    """Set ``key`` to ``value`` (encoded as JSON); zenoh.ZError if zenoh refuses it."""
    config.insert_json5(key, json.dumps(value))
