"""Parse and validate a scene file's document (YAML or JSON) into a :class:`SceneFile`, every problem one line.

A line names the file, where (``line:column`` for a syntax error; the field's path, such as
``part.meshes[0].file``, for a value), the value given and what was expected.
"""

from __future__ import annotations

import json

import yaml
from pydantic import ValidationError

from placectl.errors import SceneError
from placectl.schemas.scene_file import SceneFile


def _loc(loc: tuple) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif part in ("joint", "points", "contact") and out.startswith("capture"):
            continue  # the discriminated union's tag adds nothing the user wrote
        else:
            out += ("." if out else "") + str(part)
    return out or "(document)"


def _shown(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def validation_lines(source: str, err: ValidationError) -> list[str]:
    lines = []
    for e in err.errors(include_url=False):
        where = _loc(tuple(e["loc"]))
        if e["type"] == "missing":
            lines.append(f"{source}: field {where}: missing; {e['msg'].lower()}")
        elif e["type"] == "extra_forbidden":
            lines.append(f"{source}: field {where}: not a field of a scene file (value {_shown(e['input'])})")
        else:
            lines.append(f"{source}: field {where}: value {_shown(e['input'])}: {e['msg']}")
    return lines


def parse_document(source: str, fmt: str, document: bytes) -> SceneFile:
    """The validated document; SceneError with one line per problem."""
    try:
        text = document.decode("utf-8")
    except UnicodeDecodeError as err:
        raise SceneError([f"{source}: byte {err.start}: not UTF-8 text (a scene file is YAML or JSON)"]) from None
    try:
        data = yaml.safe_load(text) if fmt == "yaml" else json.loads(text)
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark
        where = f"{source}:{mark.line + 1}:{mark.column + 1}" if mark else source
        raise SceneError([f"{where}: not valid YAML ({err.problem})"]) from None
    except yaml.YAMLError as err:
        raise SceneError([f"{source}: not valid YAML ({err})"]) from None
    except json.JSONDecodeError as err:
        raise SceneError([f"{source}:{err.lineno}:{err.colno}: not valid JSON ({err.msg})"]) from None
    if not isinstance(data, dict):
        raise SceneError(
            [f"{source}: expected a mapping of scene fields (scene, name, part, ...), got {type(data).__name__}"]
        )
    try:
        return SceneFile.model_validate(data)
    except ValidationError as err:
        raise SceneError(validation_lines(source, err)) from None


def document_files(scene: SceneFile) -> list[str]:
    """The files the document names, in the order written: the part's, then the fixture's."""
    names: list[str] = []
    for owner in (scene.part, scene.fixture):
        if owner.mjcf is not None:
            names.append(owner.mjcf)
        for piece in owner.meshes or ():
            names.append(piece.file)
    return names
