"""Typer flags declared from a pydantic options model: one flag per field, so ``learn`` and ``submit`` share
JobOptions's names, help texts and defaults instead of declaring them twice.

    @app.command()
    @job_option_flags()
    def learn(demo: Path = typer.Argument(...), ..., options: JobOptions = None): ...

The command's own parameters stay as they are; the decorator replaces ``options`` by a flag per field
(``--`` and the field's name with dashes, or :data:`FLAG_NAMES`; a bool defaulting to True gets
``--name/--no-name``, one defaulting to False is a plain switch; a list or tuple is one comma-separated
flag) and calls the command with the model built from them; a flag not given on the command line is left
out, so the model's default (or its own rule for a missing field) applies. Help: the field's description (a
Literal's choices appended); default: the field's. Numbers are parsed by the model, so a value the model
refuses, a non-number included, is one OptionError line naming the flag and its range (exit 3), as
``--iterations must be between 0 and 100000; got -1``.
"""

from __future__ import annotations

import functools
import importlib
import inspect
import types
import typing
from dataclasses import dataclass
from typing import Any, Literal

import typer
import typer.core
from pydantic import BaseModel, ValidationError
from pydantic.fields import FieldInfo

from placectl.cli.common import parse_floats
from placectl.errors import OptionError

FLAG_NAMES = {
    "jig_offset_m": "--jig-offset",
    "split_s": "--split",
    "smooth_s": "--smooth",
    "rate_hz": "--rate",
    "force_limit_n": "--force-limit",
}
METAVARS = {
    "jig_offset_m": "DX,DY,DZ",
    "split_s": "T1,T2,...",
    "rms_target": "M[,RAD]",
    "columns": "NAME,NAME,...",
    "jig_tolerance": "XY_MM,Z_MM,YAW_DEG",
    "risk": "mean|cvar:A",
    "tcp": "X,Y,Z,RX,RY,RZ",
}
EXAMPLES = {"jig_tolerance": "2,1,0.5", "tcp": "0,0,0.1,0,0,0"}
FILE_LOADERS = {"scene": "placectl.cli.scene_option:scene_model_of"}  # a field read from the file a flag names


@dataclass(frozen=True)
class Flag:
    """One field as a flag. kind: bool | int | float | str | choice | floats | strings; count: a tuple's length."""

    field: str
    flag: str
    kind: str
    choices: tuple[str, ...] = ()
    count: int | None = None
    range: str = ""  # the valid values in words, for a refusal of a list flag (its field's json_schema_extra)


def _strip(annotation: Any) -> Any:
    """The annotation without None (Optional) and without Annotated metadata."""
    if typing.get_origin(annotation) is typing.Annotated:
        annotation = typing.get_args(annotation)[0]
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        rest = [a for a in typing.get_args(annotation) if a is not type(None)]
        annotation = rest[0] if len(rest) == 1 else annotation
    if typing.get_origin(annotation) is typing.Annotated:
        annotation = typing.get_args(annotation)[0]
    return annotation


def flag_of(name: str, info: FieldInfo) -> Flag:
    flag = FLAG_NAMES.get(name, "--" + name.replace("_", "-"))
    annotation = _strip(info.annotation)
    origin = typing.get_origin(annotation)
    if origin is Literal:
        return Flag(name, flag, "choice", choices=tuple(str(a) for a in typing.get_args(annotation)))
    if origin in (tuple, list):
        inner = [_strip(a) for a in typing.get_args(annotation) if a is not Ellipsis]
        kind = "strings" if inner and inner[0] is str else "floats"
        extra = info.json_schema_extra if isinstance(info.json_schema_extra, dict) else {}
        return Flag(name, flag, kind, count=len(inner) if origin is tuple else None, range=str(extra.get("range", "")))
    if annotation in (bool, int, float, str):
        return Flag(name, flag, annotation.__name__)
    if name in FILE_LOADERS:
        return Flag(name, flag, "file")
    raise TypeError(f"no flag for field {name!r} of type {info.annotation!r}")


def _typer_param(f: Flag, info: FieldInfo) -> inspect.Parameter:
    """The command parameter of one flag: its typer Option and its annotation."""
    help_text = info.description or ""
    if f.kind == "choice":
        help_text = f"{help_text}: {' | '.join(f.choices)}" if help_text else " | ".join(f.choices)
    if typer.core.DEFAULT_MARKUP_MODE == "rich":  # units in brackets, [m] or [s], are not rich's style tags
        help_text = help_text.replace("[", "\\[")
    default = info.default
    if f.kind == "bool":
        decls = (f"{f.flag}/--no-{f.flag[2:]}",) if default else (f.flag,)
        return _param(f.field, bool, typer.Option(bool(default), *decls, help=help_text))
    if f.kind == "file":
        return _param(f.field, str | None, typer.Option(None, f.flag, help=help_text, metavar="FILE"))
    if f.kind in ("floats", "strings"):  # one comma-separated flag; absent: the model's default
        option = typer.Option(None, f.flag, help=help_text, metavar=METAVARS.get(f.field))
        return _param(f.field, str | None, option)
    # numbers reach the model as text: its refusal of a non-number names the flag and the range (exit 3)
    metavar = {"int": "INTEGER", "float": "FLOAT"}.get(f.kind, METAVARS.get(f.field))
    annotation = str if default is not None else str | None
    return _param(f.field, annotation, typer.Option(default, f.flag, help=help_text, metavar=metavar))


def _param(name: str, annotation: Any, option: Any) -> inspect.Parameter:
    return inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=option, annotation=annotation)


def _parse(f: Flag, value: Any) -> Any:
    """A flag's value as the model's field takes it (comma lists split; choices checked with the flag's name)."""
    if value is None:
        return None
    if f.kind == "choice" and value not in f.choices:
        raise OptionError(f"{f.flag} must be one of {', '.join(f.choices)}; got {value!r}")
    if f.kind == "floats":
        example = EXAMPLES.get(f.field) or (",".join(["0"] * f.count) if f.count else "2.1,4.5,7.0")
        try:
            return parse_floats(value, f.flag, count=f.count, example=example)
        except OptionError as err:
            raise OptionError(f"{err} ({f.range})" if f.range else str(err)) from None
    if f.kind == "strings":
        return [part.strip() for part in value.split(",")]
    if f.kind == "file":
        module, _, function = FILE_LOADERS[f.field].partition(":")
        return getattr(importlib.import_module(module), function)(value)
    return value


def _bounds(info: FieldInfo) -> str | None:
    """'between 0 and 100000', 'more than 0 and at most 30', '>= 0': a numeric field's bounds, or None."""
    b = {
        k: _number(getattr(m, k))
        for m in info.metadata
        for k in ("ge", "gt", "le", "lt")
        if getattr(m, k, None) is not None
    }
    if "ge" in b and "le" in b:
        return f"between {b['ge']} and {b['le']}"
    low = f"more than {b['gt']}" if "gt" in b else f"at least {b['ge']}" if "ge" in b else None
    high = f"at most {b['le']}" if "le" in b else f"less than {b['lt']}" if "lt" in b else None
    return " and ".join(p for p in (low, high) if p) or None


def _number(v: float) -> str:
    return str(int(v)) if float(v).is_integer() else f"{v:g}"


RANGE_ERRORS = {"greater_than", "greater_than_equal", "less_than", "less_than_equal"}
NUMBER_ERRORS = {"float_parsing", "float_type", "int_parsing", "int_type", "int_from_float", "finite_number"}


def _refusal(model: type[BaseModel], flags: dict[str, Flag], exc: ValidationError) -> OptionError:
    first = exc.errors()[0]
    name = str(first["loc"][0]) if first["loc"] else ""
    flag = flags[name].flag if name in flags else name or "options"
    got = first.get("input")
    info = model.model_fields.get(name)
    if len(first["loc"]) == 1 and info is not None and (bounds := _bounds(info)):
        if first["type"] in RANGE_ERRORS:
            return OptionError(f"{flag} must be {bounds}; got {got!r}")
        if first["type"] in NUMBER_ERRORS:
            what = "an integer" if first["type"].startswith("int") else "a number"
            return OptionError(f"{flag} must be {what} {bounds}; got {got!r}")
    message = first["msg"].removeprefix("Value error, ").replace("Input should be", "must be")
    return OptionError(f"{flag}: {message} (got {got!r})")


def options_from_flags(model: type[BaseModel], flags: dict[str, Flag], values: dict[str, Any]) -> BaseModel:
    """The model of the flags' values (a flag left at None takes the model's default)."""
    fields = {name: _parse(flags[name], v) for name, v in values.items()}
    try:
        return model(**{k: v for k, v in fields.items() if v is not None})
    except ValidationError as exc:
        raise _refusal(model, flags, exc) from None


CONTEXT_PARAM = "_typer_context"


def _not_given(ctx: typer.Context, name: str) -> bool:
    """The flag ``name`` took its default (not given on the command line nor from an environment variable).
    By the source's name: typer's parameter-source enum is not public API."""
    source = ctx.get_parameter_source(name)
    return source is not None and source.name in ("DEFAULT", "DEFAULT_MAP")


def option_flags(model: type[BaseModel], *, param: str = "options", exclude: frozenset[str] = frozenset()):
    """Decorator: the command's ``param`` parameter becomes a flag per field of ``model``."""

    def decorate(fn):
        sig = inspect.signature(fn, eval_str=True)
        own = [p for p in sig.parameters.values() if p.name != param]
        infos = {n: i for n, i in model.model_fields.items() if n not in exclude}
        flags = {n: flag_of(n, i) for n, i in infos.items()}
        if clash := set(flags) & {p.name for p in own}:
            raise TypeError(f"{fn.__name__}: parameters named like fields of {model.__name__}: {sorted(clash)}")
        added = [_typer_param(flags[n], infos[n]) for n in flags]
        # typer passes its Context to a parameter of that type (no flag): it says which flags were given
        # (a command with two sets of option flags: the inner decorator declared it and reads it too)
        inner_reads = any(p.name == CONTEXT_PARAM for p in own)
        context = inspect.Parameter(CONTEXT_PARAM, inspect.Parameter.KEYWORD_ONLY, annotation=typer.Context)

        @functools.wraps(fn)
        def command(*args, **kwargs):
            ctx = kwargs.get(CONTEXT_PARAM) if inner_reads else kwargs.pop(CONTEXT_PARAM, None)
            values = {n: kwargs.pop(n) for n in flags}
            if ctx is not None:  # a flag not given: the model's default, or its rule for a missing field
                values = {n: None if _not_given(ctx, n) else v for n, v in values.items()}
            return fn(*args, **kwargs, **{param: options_from_flags(model, flags, values)})

        params = [*(p for p in own if p.name != CONTEXT_PARAM), *added, context]  # one context, last
        command.__signature__ = sig.replace(parameters=params)
        command.__annotations__ = {p.name: p.annotation for p in params}
        return command

    return decorate


def job_option_flags(**kw):
    """:func:`option_flags` of JobOptions (``learn``, ``submit``)."""
    from placectl.schemas.options import JobOptions

    return option_flags(JobOptions, **kw)
