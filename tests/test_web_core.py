"""place-web's pure parts in milliseconds: the token buckets, the SSE feed, Last-Event-ID, the status map,
the settings' loopback and token rules."""

from __future__ import annotations

from pathlib import Path

import pytest

from placectl.errors import (
    DemoTooLargeError,
    InputError,
    NotFoundError,
    OptionError,
    RemoteError,
    TrajectoryRefusedError,
    WireCode,
)
from placectl.schemas.jobs import JobState, ProgressEvent
from placectl.web.errors import error_body, http_status
from placectl.web.feed import EventFeed, resume_seq, sse_text
from placectl.web.limits import TokenBuckets
from placectl.web.settings import WebSettings


def ev(seq: int, kind: str = "progress") -> ProgressEvent:
    return ProgressEvent(job_id="job-00ab", seq=seq, kind=kind, at=1.0, data={})


def test_a_bucket_sheds_past_its_burst_and_refills_at_its_rate() -> None:
    b = TokenBuckets(rate_per_s=2.0, burst=3)
    assert [b.take("a", 0.0) for _ in range(3)] == [0, 0, 0]
    assert b.take("a", 0.0) == 1  # empty: a token in 0.5 s, said as 1 whole second
    assert b.take("other", 0.0) == 0  # another client has its own bucket
    assert b.take("a", 0.5) == 0 and b.take("a", 0.5) == 1
    assert [b.take("a", 100.0) for _ in range(4)] == [0, 0, 0, 1]  # refilled to the burst, not beyond


def test_the_buckets_forget_idle_clients_at_their_bound() -> None:
    b = TokenBuckets(rate_per_s=1.0, burst=1, max_clients=2)
    b.take("a", 0.0), b.take("b", 0.0)
    assert b.take("c", 10.0) == 0 and len(b._buckets) <= 2


def test_the_feed_merges_replay_and_live_in_order_once() -> None:
    feed = EventFeed(0, max_buffered=8)
    feed.offer(ev(2))  # live before the replay answered
    feed.replayed([ev(0), ev(1)], job_next_seq=2, state=JobState.RUNNING)
    assert [e.seq for e in feed.take()] == [0, 1, 2]
    feed.offer(ev(2))  # a duplicate
    feed.offer(ev(4))  # a gap: 3 was lost
    assert feed.take() == [] and feed.needs_replay
    feed.replayed([ev(3), ev(4)], job_next_seq=5, state=JobState.RUNNING)
    feed.offer(ev(5, "finished"))
    assert [e.seq for e in feed.take()] == [3, 4, 5] and feed.ended


def test_the_feed_resumes_after_a_number_and_ends_on_an_ended_job() -> None:
    feed = EventFeed(3, max_buffered=8)
    feed.replayed([ev(3), ev(4, "cancelled")], job_next_seq=5, state=JobState.CANCELLED)
    assert [e.seq for e in feed.take()] == [3, 4] and feed.ended
    late = EventFeed(9, max_buffered=8)  # resumed after the last event of an ended job
    late.replayed([], job_next_seq=9, state=JobState.PLACED)
    assert late.take() == [] and late.ended


def test_a_client_too_far_behind_is_dropped() -> None:
    feed = EventFeed(0, max_buffered=2)
    feed.replayed([], job_next_seq=0, state=JobState.RUNNING)
    for seq in (0, 1, 2):
        feed.offer(ev(seq))
    assert feed.dropped


def test_sse_text_and_last_event_id() -> None:
    assert sse_text(ev(7)).startswith("id: 7\nevent: progress\ndata: {") and sse_text(ev(7)).endswith("\n\n")
    assert resume_seq("4", None) == 5 and resume_seq(None, 2) == 2 and resume_seq(None, None) == 0
    with pytest.raises(ValueError, match="Last-Event-ID"):
        resume_seq("x1", None)


def test_errors_map_to_http_statuses() -> None:
    assert http_status(InputError("x")) == 400
    assert http_status(DemoTooLargeError("big")) == 413
    assert http_status(NotFoundError("x")) == 404
    assert http_status(RemoteError(WireCode.REFUSED, "limit")) == 429
    assert http_status(RemoteError(WireCode.UNAVAILABLE, "down")) == 503
    assert http_status(RemoteError(WireCode.TIMEOUT, "slow")) == 504
    assert http_status(TrajectoryRefusedError("ik")) == 422
    assert http_status(OptionError("options: iterations")) == 422
    assert http_status(RuntimeError("bug")) == 500
    assert error_body(RuntimeError("secret detail"))["message"].startswith("internal error")


def test_loopback_and_the_token_file(tmp_path: Path) -> None:
    assert WebSettings().loopback and WebSettings(listen="[::1]:8750").loopback
    assert not WebSettings(listen="0.0.0.0:8750").loopback and not WebSettings(listen="example.org:80").loopback
    short = tmp_path / "short"
    short.write_text("abc\n")
    with pytest.raises(InputError, match="short:1: a token must be at least 16 characters"):
        WebSettings(token_file=short).tokens()
    good = tmp_path / "good"
    good.write_text("0123456789abcdef0123\n")
    assert WebSettings(token_file=good).tokens() == {"0123456789abcdef0123": "web"}
    assert WebSettings(token_file=good, zenoh_user="login").tokens() == {"0123456789abcdef0123": "login"}
    assert WebSettings(user="someone").gateway_user() == "someone"
    assert WebSettings(user="someone", zenoh_user="login").gateway_user() == "login"


def test_a_token_file_of_people_maps_each_token_to_its_user_and_names_the_line_of_a_problem() -> None:
    from placectl.web.visitors import parse_tokens, visitor_of

    text = "# place-web's visitors\nalice 0123456789abcdef-alice\n\nbob   0123456789abcdef-bob  # bob's\n"
    tokens = parse_tokens(text, "tokens", "web")
    assert tokens == {"0123456789abcdef-alice": "alice", "0123456789abcdef-bob": "bob"}
    known = {t.encode(): u for t, u in tokens.items()}
    assert visitor_of(b"0123456789abcdef-bob", known) == "bob"
    assert visitor_of(b"0123456789abcdef-bo", known) is None and visitor_of(b"", known) is None
    bad = {
        "": "tokens: no token",
        "# only a comment\n": "tokens: no token",
        "alice 0123456789abcdef-alice\nbob\n": "tokens:2: expected `USER TOKEN` .* got 1 word",
        "alice 0123456789abcdef-a x\n": "tokens:1: expected `USER TOKEN` .* got 3 word",
        "alice short-token\n": "tokens:1: a token must be at least 16 characters .* got 11",
        "a/b 0123456789abcdef-alice\n": "tokens:1: user",
        "alice 0123456789abcdef-same\nbob 0123456789abcdef-same\n": "tokens:2: this token is also user 'alice''s",
    }
    for text, message in bad.items():
        with pytest.raises(InputError, match=message):
            parse_tokens(text, "tokens", "web")
