"""The settings base (placectl/settings.py): env names and flags derived from the fields, precedence, errors.

No processes, no network: every service's settings class is checked against the names the README and
deploy/ use.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import ClassVar, Literal

import pytest
from pydantic import Field, SecretStr

from placectl.errors import OptionError
from placectl.settings import DEFAULT_CONNECT_TEXT, PlaceSettings, ZenohClientSettings, env


class Demo(PlaceSettings):
    """A settings class of the kind a service declares."""

    env_prefix: ClassVar[str] = "PLACE_DEMO_"

    count: int = Field(default=3, ge=1, le=10, description="how many")
    rate_hz: float = Field(default=125.0, gt=0, description="sample rate [Hz]")
    mode: Literal["fast", "slow"] = Field(default="fast", description="which way")
    path: Path | None = Field(default=None, description="a file", json_schema_extra=env("PLACE_SHARED_PATH"))
    hidden: str | None = Field(
        default=None, description="not on a command line", json_schema_extra=env("PLACE_KEY", flag=False)
    )
    token: SecretStr | None = Field(default=None, description="a secret: never a flag")


def test_env_names_are_derived_unless_a_field_names_its_own() -> None:
    assert Demo.env_names() == {
        "count": "PLACE_DEMO_COUNT",
        "rate_hz": "PLACE_DEMO_RATE_HZ",
        "mode": "PLACE_DEMO_MODE",
        "path": "PLACE_SHARED_PATH",
        "hidden": "PLACE_KEY",
        "token": "PLACE_DEMO_TOKEN",
    }

    class Plain(PlaceSettings):
        max_queued: int = 2

    assert Plain.env_names() == {"max_queued": "PLACE_MAX_QUEUED"}


def test_flags_are_derived_with_type_choices_and_help() -> None:
    parser = Demo.add_flags(argparse.ArgumentParser(prog="demo"))
    actions = {a.dest: a for a in parser._actions if a.dest != "help"}
    assert set(actions) == {"count", "rate_hz", "mode", "path"}  # none for hidden and the secret
    assert actions["rate_hz"].option_strings == ["--rate-hz"] and actions["rate_hz"].type is float
    assert actions["count"].type is int and actions["mode"].choices == ("fast", "slow")
    assert actions["count"].help == "how many (env PLACE_DEMO_COUNT; default 3)"
    assert actions["path"].help == "a file (env PLACE_SHARED_PATH)"
    assert all(a.default is None for a in actions.values())  # None = not given: the environment decides
    assert "--hidden" not in parser.format_help() and "--token" not in parser.format_help()


def test_flags_over_environment_over_defaults() -> None:
    environ = {"PLACE_DEMO_COUNT": "5", "PLACE_DEMO_MODE": " slow ", "PLACE_KEY": "k", "PLACE_DEMO_RATE_HZ": "  "}
    from_env = Demo.parse([], {**environ, "PLACE_DEMO_TOKEN": "t0k"}, prog="demo", description="")
    assert (from_env.count, from_env.mode, from_env.hidden, from_env.rate_hz) == (5, "slow", "k", 125.0)
    assert from_env.token is not None and from_env.token.get_secret_value() == "t0k" and "t0k" not in repr(from_env)
    flags = Demo.parse(["--count", "7", "--path", "/x"], environ, prog="demo", description="")
    assert (flags.count, flags.path, flags.mode) == (7, Path("/x"), "slow")
    assert Demo.parse([], {}, prog="demo", description="") == Demo()
    with pytest.raises(Exception, match="frozen"):
        flags.count = 1  # type: ignore[misc]


def test_errors_are_one_line_naming_flag_and_environment() -> None:
    with pytest.raises(OptionError, match=r"^setting --count / PLACE_DEMO_COUNT: .*less than or equal to 10$"):
        Demo.parse([], {"PLACE_DEMO_COUNT": "11"}, prog="demo", description="")
    with pytest.raises(OptionError, match=r"^setting --mode / PLACE_DEMO_MODE: Input should be 'fast' or 'slow'"):
        Demo.parse([], {"PLACE_DEMO_MODE": "medium"}, prog="demo", description="")
    with pytest.raises(OptionError, match=r"^setting PLACE_KEY: "):  # no flag to name
        Demo.from_sources({"hidden": 3}, {})
    with pytest.raises(SystemExit):  # no such flag
        Demo.parse(["--token", "t"], {}, prog="demo", description="")
    with pytest.raises(SystemExit):  # argparse: a flag that is not a number, as before
        Demo.parse(["--count", "many"], {}, prog="demo", description="")


def test_a_bool_setting_is_refused_until_it_has_a_flag_form() -> None:
    class WithBool(PlaceSettings):
        on: bool = False

    with pytest.raises(TypeError, match="bool"):
        WithBool.add_flags(argparse.ArgumentParser())


def test_every_service_keeps_its_documented_names() -> None:
    from placectl.encoder.settings import EncoderSettings
    from placectl.gateway.settings import GatewaySettings
    from placectl.learner.settings import LearnerSettings
    from placectl.router import RouterSettings
    from placectl.sim_worker.settings import SimWorkerSettings
    from placectl.transport.config import DEFAULT_CONNECT

    assert DEFAULT_CONNECT_TEXT == DEFAULT_CONNECT
    zenoh = ZenohClientSettings.env_names()
    assert zenoh == {
        "connect": "PLACE_ZENOH_CONNECT",
        "config": "PLACE_ZENOH_CONFIG",
        "connect_timeout_s": "PLACE_ZENOH_CONNECT_TIMEOUT_S",
        "zenoh_user": "PLACE_ZENOH_USER",
        "zenoh_password_file": "PLACE_ZENOH_PASSWORD_FILE",
    }
    own = {
        EncoderSettings: {
            "max_demo_bytes": "PLACE_MAX_DEMO_BYTES",
            "workers": "PLACE_ENCODER_WORKERS",
            "max_queued": "PLACE_ENCODER_MAX_QUEUED",
        },
        SimWorkerSettings: {
            "worker_id": "PLACE_WORKER_ID",
            "max_request_bytes": "PLACE_MAX_REQUEST_BYTES",
            "max_queued": "PLACE_WORKER_MAX_QUEUED",
            "max_problems": "PLACE_MAX_PROBLEMS",
            "max_problem_bytes": "PLACE_MAX_PROBLEM_BYTES",
            "fault_test": "PLACE_WORKER_FAULT_TEST",
        },
        GatewaySettings: {
            "db": "PLACE_GATEWAY_DB",
            "max_demo_bytes": "PLACE_MAX_DEMO_BYTES",
            "max_scene_bytes": "PLACE_MAX_SCENE_BYTES",
            "max_jobs_per_client": "PLACE_MAX_JOBS_PER_CLIENT",
            **{f: f"PLACE_GATEWAY_{f.upper()}" for f in ("lease_s", "max_claims", "max_queued", "max_queued_submits")},
            **{f: f"PLACE_GATEWAY_{f.upper()}" for f in ("max_budget", "max_iterations", "max_wall_s", "max_worlds")},
            **{f: f"PLACE_GATEWAY_{f.upper()}" for f in ("retention", "prune_every_s", "max_db_bytes")},
        },
    }
    for cls, names in own.items():
        assert cls.env_names() == {**zenoh, **names}, cls.__name__
    learner = LearnerSettings.env_names()
    assert learner["learner_id"] == "PLACE_LEARNER_ID"
    assert (
        learner["checkpoint_key"] == "PLACE_LEARNER_CHECKPOINT_KEY"
        and LearnerSettings.flag_of("checkpoint_key") is None
    )
    assert all(v.startswith("PLACE_LEARNER_") for k, v in learner.items() if k not in zenoh)
    assert RouterSettings.env_names() == {"listen": "PLACE_ZENOH_LISTEN", "config": "PLACE_ZENOH_CONFIG"}


def test_readme_documents_every_setting_with_its_default() -> None:
    """Each PLACE_* name a service reads is in README's settings table, and the defaults it states are the code's."""
    from placectl.encoder.settings import EncoderSettings
    from placectl.gateway.settings import GatewaySettings
    from placectl.learner.settings import LearnerSettings
    from placectl.router import RouterSettings
    from placectl.sim_worker.settings import SimWorkerSettings
    from placectl.web.settings import WebSettings

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    rows = {}
    for line in readme.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 3 and cells[0].startswith("`PLACE_"):
            for name in cells[0].replace("`", "").split(","):
                rows[name.strip()] = cells[1]
    for cls in (EncoderSettings, SimWorkerSettings, LearnerSettings, GatewaySettings, RouterSettings, WebSettings):
        for field, name in cls.env_names().items():
            assert name in rows, f"{name} ({cls.__name__}.{field}) is not in README's settings table"
            default = cls.model_fields[field].default
            if isinstance(default, (int, float)) and not isinstance(default, bool) and rows[name][:1].isdigit():
                documented = rows[name].split()[0]
                assert float(documented) == default, f"README says {name} defaults to {documented}, the code {default}"
    assert rows["PLACE_WORKER_ID"] == rows["PLACE_LEARNER_ID"] == "`<host>-<pid>`"
