"""One settings base for every service process: flags over PLACE_* environment variables over defaults.

A service declares a frozen :class:`PlaceSettings` subclass and nothing else: each field's environment
name is derived, ``<env_prefix><FIELD>`` (the class's ``env_prefix``, ``PLACE_`` unless it says
otherwise), unless the field names its own with ``json_schema_extra=env("PLACE_...")``; each field's
flag is derived too, ``--field-name``, its help the field's description plus the environment name and
the default, its type the annotation's (``int``, ``float``, a ``Literal``'s choices, else a string
that the model validates). A secret (``SecretStr``) never gets a flag: process listings show command
lines; nor does a field that says ``env(..., flag=False)``.

:meth:`PlaceSettings.parse` merges flags (given), the environment (non-empty) and the defaults, and
turns the first validation error into one line, ``setting --flag / PLACE_NAME: message`` (an
:class:`~placectl.errors.OptionError`). Every service reaches and logs in to the router the same way:
:class:`ZenohClientSettings`.
"""

from __future__ import annotations

import argparse
import os
import types
import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal, Self

from pydantic import BaseModel, ConfigDict, Field, SecretBytes, SecretStr, ValidationError
from pydantic.fields import FieldInfo
from pydantic_core import PydanticUndefined

from placectl.errors import InputError, OptionError
from placectl.schemas.keys import validate_id
from placectl.settings_util import CommaList

# transport.config.DEFAULT_CONNECT, written out: this module imports no zenoh (a test checks they agree).
DEFAULT_CONNECT_TEXT = "tcp/127.0.0.1:7447"


def env(name: str, *, flag: bool = True) -> dict[str, Any]:
    """A field's own environment name (``json_schema_extra=env("PLACE_ZENOH_CONNECT")``); ``flag=False``: no flag."""
    return {"env": name, "flag": flag}


MaxDemoBytes = Annotated[
    int,
    Field(
        ge=1,
        le=1024**3,
        description="largest demo file accepted [bytes]",
        json_schema_extra=env("PLACE_MAX_DEMO_BYTES"),
    ),
]
"""PLACE_MAX_DEMO_BYTES, a setting of the gateway and the encoder: ``max_demo_bytes: MaxDemoBytes = <default>``."""

MaxSceneBytes = Annotated[
    int,
    Field(
        ge=1,
        le=64 * 1024**2,
        description="largest scene accepted, the scene file and every file it names [bytes]",
        json_schema_extra=env("PLACE_MAX_SCENE_BYTES"),
    ),
]
"""PLACE_MAX_SCENE_BYTES, a setting of the gateway (the CLI reads the same variable: placectl/cli/scene_option.py)."""


def checked_id(value: str, what: str) -> str:
    """``validate_id`` for a field validator: ``value`` if a safe key chunk, else the ValueError pydantic reports."""
    try:
        return validate_id(value, what=what)
    except InputError as err:
        raise ValueError(str(err)) from None


def _extra(info: FieldInfo) -> dict[str, Any]:
    extra = info.json_schema_extra
    return extra if isinstance(extra, dict) else {}


def _unwrapped(annotation: Any) -> Any:
    """``X`` of ``Annotated[X, ...]`` and of ``X | None``."""
    while typing.get_origin(annotation) is typing.Annotated:
        annotation = typing.get_args(annotation)[0]
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(annotation) if a is not type(None)]
        if len(args) == 1:
            return _unwrapped(args[0])
    return annotation


def _flag_type(annotation: Any) -> tuple[Any, tuple[str, ...] | None]:
    """The argparse ``type`` and ``choices`` of a field's annotation."""
    annotation = _unwrapped(annotation)
    if typing.get_origin(annotation) is Literal:
        return None, tuple(str(a) for a in typing.get_args(annotation))
    if annotation is bool:
        raise TypeError("a bool setting needs its own flag form; none is declared yet")
    if annotation in (int, float):
        return annotation, None
    return None, None


def _default_text(info: FieldInfo) -> str | None:
    default = info.default
    if default is PydanticUndefined or default is None:
        return None
    if isinstance(default, float):
        return f"{default:g}"
    if isinstance(default, int) and default >= 1 << 20 and default % (1 << 20) == 0:
        return f"{default} = {default >> 20} MiB"
    return str(default)


class PlaceSettings(BaseModel):
    """Base of every service's settings: frozen, no unknown fields, flags and env names derived from the fields."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    env_prefix: ClassVar[str] = "PLACE_"

    @classmethod
    def env_names(cls) -> dict[str, str]:
        """``{field: "PLACE_..."}`` for every field: its own name if it declares one, else the derived one."""
        return {name: _extra(info).get("env", cls.env_prefix + name.upper()) for name, info in cls.model_fields.items()}

    @classmethod
    def flag_of(cls, field: str) -> str | None:
        """``--field-name``, or None for a field without a flag: one that says so, and every secret."""
        info = cls.model_fields[field]
        if not _extra(info).get("flag", True) or _unwrapped(info.annotation) in (SecretStr, SecretBytes):
            return None
        return f"--{field.replace('_', '-')}"

    @classmethod
    def add_flags(cls, parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
        """One flag per field (default None = not given): ``--field-name``, typed, help with env name and default."""
        names = cls.env_names()
        for field, info in cls.model_fields.items():
            flag = cls.flag_of(field)
            if flag is None:
                continue
            kind, choices = _flag_type(info.annotation)
            default = _default_text(info)
            where = f"env {names[field]}" + ("" if default is None else f"; default {default}")
            help_text = f"{info.description} ({where})" if info.description else where
            parser.add_argument(flag, dest=field, type=kind, choices=choices, default=None, help=help_text)
        return parser

    @classmethod
    def from_sources(cls, flags: argparse.Namespace | Mapping[str, Any], environ: Mapping[str, str]) -> Self:
        """Flags (not None) > environment (non-empty, stripped) > the class defaults, validated by the class."""
        given = vars(flags) if isinstance(flags, argparse.Namespace) else dict(flags)
        names = cls.env_names()
        values: dict[str, Any] = {}
        for field in cls.model_fields:
            if given.get(field) is not None:
                values[field] = given[field]
            elif environ.get(names[field], "").strip():
                values[field] = environ[names[field]].strip()
        try:
            return cls(**values)
        except ValidationError as exc:
            raise OptionError(cls._error_line(exc)) from None

    @classmethod
    def _error_line(cls, exc: ValidationError) -> str:
        errors = exc.errors(include_url=False, include_input=False)
        loc = errors[0]["loc"] if errors else ()
        field = str(loc[0]) if loc else "?"
        if field in cls.model_fields:
            flag = cls.flag_of(field)
            where = " / ".join(w for w in (flag, cls.env_names()[field]) if w)
        else:
            where = f"--{field.replace('_', '-')}"
        msg = errors[0]["msg"] if errors else "invalid value"
        return f"setting {where}: {msg}"

    @classmethod
    def parse(
        cls,
        argv: Sequence[str] | None = None,
        environ: Mapping[str, str] | None = None,
        *,
        prog: str,
        description: str,
    ) -> Self:
        """Parse a service's command line (``sys.argv[1:]`` when None) over ``environ`` (``os.environ`` when None)."""
        parser = cls.add_flags(argparse.ArgumentParser(prog=prog, description=description))
        return cls.from_sources(parser.parse_args(argv), os.environ if environ is None else environ)


class ZenohClientSettings(PlaceSettings):
    """How a service reaches the router: endpoints, config file, how long to try, and the login to it.

    The login (``transport/auth/usrpwd``) is applied over the config file's. There is no password
    setting: the password is read from ``zenoh_password_file`` (a secret on a command line or in the
    environment is visible to other users and in process listings)."""

    connect: CommaList | None = Field(
        default=None,
        min_length=1,
        description=f"comma-separated router endpoints; None = the config file's, else {DEFAULT_CONNECT_TEXT}",
        json_schema_extra=env("PLACE_ZENOH_CONNECT"),
    )
    config: Path | None = Field(
        default=None,
        description="json5 zenoh config file, applied before the flags",
        json_schema_extra=env("PLACE_ZENOH_CONFIG"),
    )
    connect_timeout_s: float = Field(
        default=10.0,
        gt=0,
        le=3600,
        description="bound on reaching the router at start [s]",
        json_schema_extra=env("PLACE_ZENOH_CONNECT_TIMEOUT_S"),
    )
    zenoh_user: str | None = Field(
        default=None,
        min_length=1,
        max_length=128,
        pattern=r"^[^\s:]+$",
        description="user name to log in to the router; None = the config file's (transport/auth/usrpwd/user)",
        json_schema_extra=env("PLACE_ZENOH_USER"),
    )
    zenoh_password_file: Path | None = Field(
        default=None,
        description="file holding the password of zenoh_user (one line); None = the config file's",
        json_schema_extra=env("PLACE_ZENOH_PASSWORD_FILE"),
    )


ZENOH_LOGIN_ENV = {field: ZenohClientSettings.env_names()[field] for field in ("zenoh_user", "zenoh_password_file")}
