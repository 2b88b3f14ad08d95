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
    assert keys.job_progress_key("alice", "j-1") == "place/job/alice/j-1/progress"
    assert keys.job_progress_selector("j-1") == "place/job/*/j-1/progress"
    assert keys.gateway_key("claim") == "place/gateway/claim"
    assert keys.gateway_user_key("alice", "submit") == "place/gateway/alice/submit"
    assert keys.token_key("encoder", "abc") == "place/alive/encoder/abc"


def test_every_key_function_validates_its_identifier() -> None:
    for fn in (
        keys.worker_rollout_key,
        keys.job_progress_selector,
        keys.gateway_key,
        keys.gateway_users_selector,
    ):
        with pytest.raises(InputError):
            fn("**")
    for fn in (keys.job_progress_key, keys.gateway_user_key):
        for bad in (("*", "x"), ("x", "**"), ("a/b", "x")):
            with pytest.raises(InputError):
                fn(*bad)


def test_the_user_of_a_gateway_key_is_its_third_chunk_and_nothing_else() -> None:
    assert keys.user_of_gateway_key("place/gateway/alice/list", "list") == "alice"
    assert keys.user_of_gateway_key(keys.gateway_user_key("b.o-b_1", "show"), "show") == "b.o-b_1"
    for key in (
        "place/gateway/*/list",
        "place/gateway/**/list",
        "place/gateway/$*/list",
        "place/gateway/list",
        "place/gateway/alice/x/list",
        "place/gateway/alice/show",
        "place/job/alice/list",
        "other/gateway/alice/list",
    ):
        with pytest.raises(InputError, match="ask the gateway on place/gateway/<user>/list"):
            keys.user_of_gateway_key(key, "list")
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
        keys.job_progress_key("u.1", "j_1"),
        keys.gateway_key("status"),
        keys.gateway_user_key("u-1", "list"),
    ):
        assert str(zenoh.KeyExpr(key)) == key
