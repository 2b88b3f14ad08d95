"""Fixtures that run real Zenoh processes (see tests/zenoh_helpers.py). Kept only for these."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from zenoh_helpers import running_router, write_zenoh_config


@pytest.fixture(scope="session")
def zenoh_config_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A json5 zenoh config with multicast scouting off, passed to every process and session."""
    return write_zenoh_config(tmp_path_factory.mktemp("zenoh") / "test-zenoh.json5")


@pytest.fixture
def router(zenoh_config_file: Path) -> Iterator[str]:
    """A place-router process on a free 127.0.0.1 port; yields its endpoint, e.g. ``tcp/127.0.0.1:40123``.

    Stopped by PID at the end (SIGTERM, SIGKILL after a timeout); the test fails unless it exited 0.
    """
    with running_router(zenoh_config_file) as endpoint:
        yield endpoint
