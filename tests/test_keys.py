"""Key-expression layout and the identifier check that keeps wildcards out of keys."""

from __future__ import annotations

import pytest

from placectl.errors import InputError
from placectl.schemas import keys


@pytest.mark.parametrize(
    "bad",
    [
        "*",
        "**",
        "$*",
        "a*b",
        "a/b",
        "/",
        "..",
        "a..b",
        ".hidden",
        "",
        "x" * 65,
        "caf\u00e9",
        "\u0661\u0662",
        "a?b",
        "a#b",
        "a$b",
        "a b",
        "a\n",
        "a\x00",
    ],
)
def test_validate_id_refuses(bad: str) -> None:
    with pytest.raises(InputError) as info:
        keys.validate_id(bad)
    message = str(info.value)
    assert "\n" not in message
    assert "A-Z a-z 0-9 _ - ." in message


@pytest.mark.parametrize("good", ["w1", "worker-03", "job_2024.06.01", "a", "x" * 64, "A.b-c_d", "0"])
def test_validate_id_accepts(good: str) -> None:
    assert keys.validate_id(good) == good


def test_validate_id_refuses_non_strings() -> None:
    with pytest.raises(InputError, match="must be a string"):
        keys.validate_id(3)  # type: ignore[arg-type]


def test_layout() -> None:
    assert keys.encoder_key() == "place/encoder/encode"
    assert keys.worker_rollout_key("w1") == "place/worker/w1/rollout"
    assert keys.token_key("worker", "w1") == "place/alive/worker/w1"
    assert keys.job_progress_key("j-1") == "place/job/j-1/progress"
    assert keys.gateway_key("submit") == "place/gateway/submit"
    assert keys.token_key("encoder", "abc") == "place/alive/encoder/abc"


def test_every_key_function_validates_its_identifier() -> None:
    for fn in (
        keys.worker_rollout_key,
        keys.job_progress_key,
        keys.gateway_key,
    ):
        with pytest.raises(InputError):
            fn("**")
    for role in keys.ROLES:
        with pytest.raises(InputError, match="id"):
            keys.token_key(role, "**")


def test_token_keys_name_their_role() -> None:
    for role in keys.ROLES:
        assert keys.token_key(role, "x1") == f"place/alive/{role}/x1"
        assert keys.tokens_selector(role) == f"place/alive/{role}/*"
    with pytest.raises(InputError, match="expected one of encoder, worker, gateway, learner"):
        keys.tokens_selector("robot")  # type: ignore[arg-type]


def test_keys_are_valid_zenoh_key_expressions() -> None:
    zenoh = pytest.importorskip("zenoh")
    for key in (
        keys.encoder_key(),
        keys.worker_rollout_key("w.1"),
        keys.tokens_selector("encoder"),
        keys.job_progress_key("j_1"),
        keys.gateway_key("status"),
    ):
        assert str(zenoh.KeyExpr(key)) == key
