"""TokenWatch on a real router: it sees tokens declared before and after it, and their going."""

from __future__ import annotations

from pathlib import Path

import pytest

from placectl.schemas.keys import alive_selector, token_key, tokens_selector
from placectl.transport.config import connect_session
from placectl.transport.liveliness import TokenWatch, matches

WAIT_S = 10.0


def test_matches_follows_key_expressions() -> None:
    assert matches(tokens_selector("encoder"), token_key("encoder", "abc"))
    assert matches(alive_selector(), token_key("worker", "w-1"))
    assert not matches(tokens_selector("encoder"), token_key("worker", "w-1"))


@pytest.mark.zenoh
def test_token_watch_sees_tokens_come_and_go(router: str, zenoh_config_file: Path) -> None:
    service = connect_session([router], config_path=zenoh_config_file)
    watcher = connect_session([router], config_path=zenoh_config_file)
    try:
        early = service.liveliness().declare_token(token_key("worker", "w-early"))
        watch = TokenWatch(watcher, alive_selector())
        try:
            assert watch.wait([token_key("worker", "w-early")], WAIT_S)  # from the history
            version = watch.version()
            late = service.liveliness().declare_token(token_key("encoder", "e-1"))
            watch.wait_change(version, WAIT_S)
            assert watch.wait([tokens_selector("encoder"), token_key("worker", "w-early")], WAIT_S)
            version = watch.version()
            late.undeclare()
            watch.wait_change(version, WAIT_S)
            assert not watch.any_alive(tokens_selector("encoder")) and watch.any_alive(token_key("worker", "w-early"))
            assert not watch.wait([tokens_selector("encoder")], 0.05)
            early.undeclare()
        finally:
            watch.close()
    finally:
        watcher.close()
        service.close()
