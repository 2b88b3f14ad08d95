"""The checked-in JSON Schemas (schemas/json/) match the message models and the error codes."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

from placectl.errors import WireCode
from placectl.schemas.messages import MESSAGE_TYPES
from placectl.schemas.wire import ERROR_TYPE, WIRE_VERSION, message_json_schemas

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "export_schemas.py"
JSON_DIR = ROOT / "schemas" / "json"
RERUN = "run python scripts/export_schemas.py"


def _load_exporter():
    spec = importlib.util.spec_from_file_location("export_schemas", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


exporter = _load_exporter()


def _checked_in(name: str) -> str:
    path = JSON_DIR / f"{name}.json"
    assert path.is_file(), f"schemas/json/{name}.json is missing: {RERUN}"
    return path.read_text(encoding="utf-8")


def _envelope() -> dict:
    return json.loads(_checked_in("envelope"))


@pytest.mark.parametrize("name", sorted(MESSAGE_TYPES))
def test_checked_in_schema_equals_the_model(name: str) -> None:
    text = _checked_in(name)
    exported = message_json_schemas()[name]
    assert json.loads(text) == json.loads(json.dumps(exported)), (
        f"schemas/json/{name}.json differs from {MESSAGE_TYPES[name].__name__}.model_json_schema(): {RERUN}"
    )
    assert text == exporter.render(exported), f"schemas/json/{name}.json is not in the exporter's format: {RERUN}"


def test_every_registered_type_has_a_file_and_every_file_a_type() -> None:
    files = {p.stem for p in JSON_DIR.glob("*.json")} - {"envelope"}
    assert not set(MESSAGE_TYPES) - files, f"no schema file for {sorted(set(MESSAGE_TYPES) - files)}: {RERUN}"
    assert not files - set(MESSAGE_TYPES), (
        f"schema files of unregistered types {sorted(files - set(MESSAGE_TYPES))}: {RERUN}"
    )
    assert "envelope" not in MESSAGE_TYPES and ERROR_TYPE not in MESSAGE_TYPES


def test_envelope_equals_the_export() -> None:
    assert _checked_in("envelope") == exporter.render(exporter.envelope_schema()), (
        f"schemas/json/envelope.json is out of date: {RERUN}"
    )


def test_envelope_error_codes_are_the_wire_codes() -> None:
    message, error = _envelope()["oneOf"]
    assert error["properties"]["type"] == {"const": ERROR_TYPE}
    codes = error["properties"]["code"]["enum"]
    assert sorted(codes) == sorted(code.value for code in WireCode), (
        f"envelope.json error codes differ from WireCode: {RERUN}"
    )
    assert len(codes) == len(set(codes))
    assert set(error["required"]) == {"v", "type", "code", "message"} and error["additionalProperties"] is False


def test_envelope_message_lists_every_type_with_its_body_schema() -> None:
    message, _ = _envelope()["oneOf"]
    assert message["properties"]["v"]["const"] == WIRE_VERSION
    assert message["properties"]["type"]["enum"] == sorted(MESSAGE_TYPES), (
        f"envelope.json message types differ: {RERUN}"
    )
    refs = {
        rule["if"]["properties"]["type"]["const"]: rule["then"]["properties"]["body"]["$ref"]
        for rule in message["allOf"]
    }
    assert refs == {name: f"{name}.json" for name in MESSAGE_TYPES}
    assert set(message["required"]) == {"v", "type", "body"} and message["additionalProperties"] is False


def test_export_script_writes_the_checked_in_files_and_drops_stale_ones(tmp_path: Path) -> None:
    (tmp_path / "retired_type.json").write_text("{}\n", encoding="utf-8")
    (tmp_path / "notes.txt").write_text("kept\n", encoding="utf-8")
    done = subprocess.run(
        [sys.executable, str(SCRIPT), "--out", str(tmp_path)], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    written = {p.name: p.read_text(encoding="utf-8") for p in tmp_path.glob("*.json")}
    checked_in = {p.name: p.read_text(encoding="utf-8") for p in JSON_DIR.glob("*.json")}
    assert written == checked_in
    assert (tmp_path / "notes.txt").exists()
    assert all(text.endswith("}\n") and not text.endswith("\n\n") for text in written.values())


def test_check_mode_reports_a_changed_file(tmp_path: Path) -> None:
    assert exporter.main(["--out", str(tmp_path)]) == 0
    assert exporter.main(["--check", "--out", str(tmp_path)]) == 0
    (tmp_path / "worker_info.json").write_text("{}\n", encoding="utf-8")
    assert exporter.out_of_date(tmp_path) == [f"out of date {tmp_path / 'worker_info.json'}"]
    assert exporter.main(["--check", "--out", str(tmp_path)]) == 1
