"""Who sees which job, without Zenoh: the gateway's operations run as the user their key named
(services/gateway/identity.py through handlers.run_op) on a real SQLite store.

The production router's part (each login may name only itself in the key) is tests/test_access.py.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from placectl.errors import NotFoundError, RefusedError, RemoteError, WireCode
from placectl.gateway.handlers import answer, run_op
from placectl.gateway.settings import parse_settings
from placectl.gateway.store import JobStore
from placectl.schemas.jobs import (
    CancelRequest,
    EventsRequest,
    JobState,
    ListRequest,
    ResultRequest,
    ShowRequest,
    SubmitRequest,
)
from placectl.schemas.keys import OPERATOR
from placectl.schemas.wire import decode_message

DEMO = b"timestamp,x,y,z,rx,ry,rz\n0,0.4,-0.2,0.3,3.14,0,0\n"
SETTINGS = parse_settings([], {})


@pytest.fixture
def store(tmp_path: Path):
    with JobStore(tmp_path / "jobs.sqlite3") as s:
        yield s


def error_of(reply: bytes) -> RemoteError:
    """The error an error reply carries (as a client decodes it)."""
    with pytest.raises(RemoteError) as info:
        decode_message(reply, ShowRequest, max_bytes=1 << 20)
    return info.value


def op(store: JobStore, name: str, request, user: str):
    return run_op(name, request, store, SETTINGS, user)


def submit(store: JobStore, user: str, **fields) -> str:
    return op(store, "submit", SubmitRequest(demo=DEMO, filename="a.csv", **fields), user).job_id


def test_the_submitter_is_the_user_of_the_key_never_the_payload(store: JobStore) -> None:
    job_id = submit(store, "alice")
    assert store.get(job_id).job.client == "alice"
    assert store.get(submit(store, "alice", client="alice")).job.client == "alice"  # an older client: agrees
    with pytest.raises(RefusedError, match="says client 'bob' but was sent as user 'alice'"):
        submit(store, "alice", client="bob")
    assert [j.client for j in store.list()] == ["alice", "alice"], "the refused submission stored nothing"


def test_keys_are_per_user(store: JobStore) -> None:
    """The same job key of two users names two jobs; a resubmission re-attaches to its own user's only."""
    a = op(store, "submit", SubmitRequest(demo=DEMO, key="k1"), "alice")
    b = op(store, "submit", SubmitRequest(demo=DEMO, key="k1"), "bob")
    assert a.created and b.created and a.job_id != b.job_id
    again = op(store, "submit", SubmitRequest(demo=DEMO, key="k1"), "bob")
    assert (again.job_id, again.created) == (b.job_id, False)


def test_another_users_job_is_answered_as_a_job_that_does_not_exist(store: JobStore) -> None:
    job_id = submit(store, "alice")
    before = (store.get(job_id), store.events(job_id))
    missing = "job-000000000000"
    requests = {
        "show": lambda j: ShowRequest(job_id=j),
        "cancel": lambda j: CancelRequest(job_id=j),
        "events": lambda j: EventsRequest(job_id=j),
        "result": lambda j: ResultRequest(job_id=j),
    }
    for name, make in requests.items():
        ok, theirs = answer(name, lambda make=make, name=name: op(store, name, make(job_id), "bob"))
        ok_missing, nothing = answer(name, lambda make=make, name=name: op(store, name, make(missing), "bob"))
        assert not ok and not ok_missing
        err, err_missing = error_of(theirs), error_of(nothing)
        assert err.code is WireCode.NOT_FOUND and err_missing.code is WireCode.NOT_FOUND, name
        assert str(err) == str(err_missing).replace(missing, job_id), "the reply tells nothing more than 'no job'"
    assert (store.get(job_id), store.events(job_id)) == before, "nothing changed for alice"
    assert store.get(job_id).job.state is JobState.QUEUED


def test_a_user_lists_its_own_jobs_only_and_the_operator_everyones(store: JobStore) -> None:
    mine, theirs = submit(store, "alice"), submit(store, "bob")

    def listed(user: str, **fields) -> list[str]:
        return [j.job_id for j in op(store, "list", ListRequest(**fields), user).jobs]

    assert listed("alice") == [mine] and listed("bob") == [theirs]
    assert listed("bob", client="alice") == [], "asking for another user's jobs lists nothing"
    assert listed("alice", client="alice") == [mine]
    assert listed("carol") == []
    assert listed(OPERATOR) == [theirs, mine]
    assert listed(OPERATOR, client="alice") == [mine]
    assert listed("alice", state="queued") == [mine]


def test_the_operator_sees_and_cancels_any_job_and_its_owner_sees_that(store: JobStore) -> None:
    job_id = submit(store, "alice")
    assert op(store, "show", ShowRequest(job_id=job_id), OPERATOR).job.client == "alice"
    assert op(store, "events", EventsRequest(job_id=job_id), OPERATOR).events[0].kind == "submitted"
    assert op(store, "cancel", CancelRequest(job_id=job_id), OPERATOR).cancelled
    assert op(store, "show", ShowRequest(job_id=job_id), "alice").job.state is JobState.CANCELLED
    assert op(store, "result", ResultRequest(job_id=job_id), "alice").state is JobState.CANCELLED


def test_a_user_cancels_its_own_job(store: JobStore) -> None:
    job_id = submit(store, "alice")
    with pytest.raises(NotFoundError):
        op(store, "cancel", CancelRequest(job_id=job_id), "bob")
    assert store.get(job_id).job.state is JobState.QUEUED
    assert op(store, "cancel", CancelRequest(job_id=job_id), "alice").cancelled


def test_the_cli_asks_as_its_zenoh_login_else_as_user_or_client_id(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    from placectl.cli.connection import cli_user
    from placectl.errors import InputError, OptionError

    for name in ("PLACE_ZENOH_USER", "PLACE_CLIENT_ID"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("PLACE_CLIENT_ID", "from-env")
    assert cli_user(None, None) == "from-env"
    assert cli_user("bob", None) == "bob"
    with pytest.raises(InputError, match="invalid user"):
        cli_user("*", None)
    config = tmp_path / "client.json5"
    config.write_text('{ mode: "client", transport: { auth: { usrpwd: { user: "alice", password: "" } } } }')
    assert cli_user(None, config) == "alice", "the config file's login"
    assert cli_user("alice", config) == "alice"
    with pytest.raises(OptionError, match="'bob' is not your Zenoh login 'alice'"):
        cli_user("bob", config)
    monkeypatch.setenv("PLACE_ZENOH_USER", "carol")
    assert cli_user(None, config) == "carol", "PLACE_ZENOH_USER overrides the file's user"
    monkeypatch.setenv("PLACE_ZENOH_USER", "ca@rol")
    with pytest.raises(InputError, match="Zenoh login user"):
        cli_user(None, None)
