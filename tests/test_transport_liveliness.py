"""TokenWatch on a real router: it sees tokens declared before and after it, and their going."""

from __future__ import annotations

from pathlib import Path

import pytest

from placectl.schemas.keys import alive_selector, encoder_token_key, encoder_tokens_selector, worker_token_key
from placectl.transport.config import connect_session
from placectl.transport.liveliness import TokenWatch, matches

WAIT_S = 10.0


def test_matches_follows_key_expressions() -> None:
    assert matches(encoder_tokens_selector(), encoder_token_key("abc"))
    assert matches(alive_selector(), worker_token_key("w-1"))
    assert not matches(encoder_tokens_selector(), worker_token_key("w-1"))


@pytest.mark.zenoh
def test_token_watch_sees_tokens_come_and_go(router: str, zenoh_config_file: Path) -> None:
    service = connect_session([router], config_path=zenoh_config_file)
    watcher = connect_session([router], config_path=zenoh_config_file)
    try:
        early = service.liveliness().declare_token(worker_token_key("w-early"))
        watch = TokenWatch(watcher, alive_selector())
        try:
            assert watch.wait([worker_token_key("w-early")], WAIT_S)  # from the history
            version = watch.version()
            late = service.liveliness().declare_token(encoder_token_key("e-1"))
            watch.wait_change(version, WAIT_S)
            assert watch.wait([encoder_tokens_selector(), worker_token_key("w-early")], WAIT_S)
            version = watch.version()
            late.undeclare()
            watch.wait_change(version, WAIT_S)
            assert not watch.any_alive(encoder_tokens_selector()) and watch.any_alive(worker_token_key("w-early"))
            assert not watch.wait([encoder_tokens_selector()], 0.05)
            early.undeclare()
        finally:
            watch.close()
    finally:
        watcher.close()
        service.close()
