#!/usr/bin/env python
"""Write the JSON Schemas of the wire messages into ``schemas/json/`` (checked in; tests compare them).

    schemas/json/<type>.json    the body of each type registered in schemas/messages.py:MESSAGE_TYPES
                                (``model_json_schema()``, as ``schemas.wire.message_json_schemas()``)
    schemas/json/envelope.json  the msgpack envelope: {"v": 1, "type": <type>, "body": <that type's body>}
                                or the error envelope {"v": 1, "type": "error", "code": <WireCode>, "message"}
    schemas/json/files/<name>.json  documents users read as files, not messages (DOCUMENTS: the result
                                of a job, schemas/result.py JobResult, as ``placectl learn --out`` writes it;
                                a scene file, schemas/scene_file.py SceneFile, as ``--scene FILE`` reads it)

Files are JSON with sorted keys, indent 2 and a trailing newline. A ``<type>.json`` whose type is no
longer registered is deleted. Run after changing a message model or the registry:

    python scripts/export_schemas.py            # rewrite schemas/json/
    python scripts/export_schemas.py --check    # exit 1 if schemas/json/ is out of date (writes nothing)
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from placectl.errors import WireCode
from placectl.schemas.messages import MESSAGE_TYPES
from placectl.schemas.result import JobResult
from placectl.schemas.scene_file import SceneFile
from placectl.schemas.wire import ERROR_TYPE, MAX_ERROR_CHARS, WIRE_VERSION, message_json_schemas

JSON_DIR = Path(__file__).resolve().parents[1] / "schemas" / "json"
ENVELOPE_FILE = "envelope.json"
JSON_SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"
FILES_DIR = "files"
DOCUMENTS = {"job_result": JobResult, "scene_file": SceneFile}


def render(schema: dict) -> str:
    """The checked-in text of one schema: sorted keys, indent 2, trailing newline."""
    return json.dumps(schema, sort_keys=True, indent=2, allow_nan=False) + "\n"


def envelope_schema() -> dict:
    """JSON Schema of the envelope of every message (schemas/wire.py); bodies refer to ``<type>.json``."""
    names = sorted(MESSAGE_TYPES)
    message = {
        "type": "object",
        "description": "A request or an OK reply: the body of the registered message type named by 'type'.",
        "properties": {
            "v": {"const": WIRE_VERSION, "description": "wire version"},
            "type": {"enum": names, "description": "registered message type (schemas/messages.py:MESSAGE_TYPES)"},
            "body": {"type": "object", "description": "the model's fields, as in <type>.json"},
        },
        "required": ["v", "type", "body"],
        "additionalProperties": False,
        "allOf": [
            {
                "if": {"properties": {"type": {"const": name}}},
                "then": {"properties": {"body": {"$ref": f"{name}.json"}}},
            }
            for name in names
        ],
    }
    error = {
        "type": "object",
        "description": "An error reply: the sender's wire code and a one-line message.",
        "properties": {
            "v": {"const": WIRE_VERSION, "description": "wire version"},
            "type": {"const": ERROR_TYPE},
            "code": {"enum": [code.value for code in WireCode], "description": "placectl.errors.WireCode value"},
            "message": {"type": "string", "maxLength": MAX_ERROR_CHARS, "description": "one line"},
        },
        "required": ["v", "type", "code", "message"],
        "additionalProperties": False,
    }
    return {
        "$schema": JSON_SCHEMA_DIALECT,
        "title": "placectl message envelope",
        "description": (
            "The versioned msgpack envelope every placectl message travels in (schemas/wire.py). "
            "bytes fields are msgpack bin values (contentEncoding binary in the body schemas)."
        ),
        "oneOf": [message, error],
    }


def document_schema(name: str) -> dict:
    """JSON Schema of a document of DOCUMENTS (a file, not a message)."""
    return {"$schema": JSON_SCHEMA_DIALECT, **DOCUMENTS[name].model_json_schema(mode="serialization")}


def expected_files() -> dict[str, str]:
    """File name (relative to ``schemas/json/``) -> text of everything ``schemas/json/`` should hold."""
    files = {f"{name}.json": render(schema) for name, schema in message_json_schemas().items()}
    if ENVELOPE_FILE in files:
        raise RuntimeError(f"a message type may not be named {ENVELOPE_FILE[:-5]!r}: its file would be the envelope's")
    files[ENVELOPE_FILE] = render(envelope_schema())
    files.update({f"{FILES_DIR}/{name}.json": render(document_schema(name)) for name in DOCUMENTS})
    return dict(sorted(files.items()))


def stale_files(out: Path, files: dict[str, str]) -> list[Path]:
    """``*.json`` files in ``out`` (and ``out/files``) that no registered type, document or the envelope
    accounts for."""
    found = [*out.glob("*.json"), *(out / FILES_DIR).glob("*.json")]
    return sorted(p for p in found if p.relative_to(out).as_posix() not in files)


def out_of_date(out: Path) -> list[str]:
    """One line per file that is missing, different, or stale in ``out``; empty when up to date."""
    files = expected_files()
    problems = []
    for name, text in files.items():
        path = out / name
        if not path.is_file():
            problems.append(f"missing {path}")
        elif path.read_text(encoding="utf-8") != text:
            problems.append(f"out of date {path}")
    problems += [f"stale {path} (no registered message type)" for path in stale_files(out, files)]
    return problems


def export(out: Path) -> list[Path]:
    """Write every schema file into ``out`` and delete stale ones; the paths written or deleted."""
    out.mkdir(parents=True, exist_ok=True)
    files = expected_files()
    changed = []
    for path in stale_files(out, files):
        path.unlink()
        changed.append(path)
    for name, text in files.items():
        path = out / name
        if not path.is_file() or path.read_text(encoding="utf-8") != text:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text, encoding="utf-8")
            changed.append(path)
    return changed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Export the JSON Schemas of the placectl wire messages.")
    parser.add_argument("--out", type=Path, default=JSON_DIR, help=f"directory (default {JSON_DIR})")
    parser.add_argument("--check", action="store_true", help="only report whether the directory is up to date")
    args = parser.parse_args(argv)
    if args.check:
        problems = out_of_date(args.out)
        for line in problems:
            print(line, file=sys.stderr)
        if problems:
            print("run python scripts/export_schemas.py", file=sys.stderr)
        return 1 if problems else 0
    changed = export(args.out)
    print(f"{len(expected_files())} schema files in {args.out}; {len(changed)} written or deleted", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
