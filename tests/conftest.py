"""Fixtures that run real Zenoh processes (see tests/zenoh_helpers.py), and the order the files run in."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from zenoh_helpers import running_router, write_zenoh_config

# The longest files (about 20-110 s each on two cores, `scripts/test.sh --durations=40`), run first: with
# pytest-xdist's --dist loadfile each process takes the next file when it is free, so long files left to
# the end keep one process busy while the other idles (longest-first scheduling). Order only; nothing
# depends on it.
LONGEST_FIRST = (
    "test_job_faults.py",
    "test_learner_service.py",
    "test_load.py",
    "test_same_result.py",
    "test_faults_more.py",
    "test_poison_workers.py",
    "test_poison_jobs.py",
    "test_up_restarts.py",
    "test_multihost.py",
    "test_robust_service.py",
    "test_deploy_zenoh.py",
    "test_web_api.py",
    "test_video_browser.py",
    "test_web_browser.py",
)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: the rest keep their order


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
