"""One options model, one result document: JobOptions declares ``learn``'s and ``submit``'s flags and the
search's defaults; JobResult is what ``learn --out`` writes and ``export`` reads; every command has --json."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
import typer

from placectl.cli.app import _register, app, main
from placectl.cli.option_flags import FLAG_NAMES, flag_of, options_from_flags
from placectl.cli.result_files import read_result_file, write_result_files
from placectl.errors import OptionError
from placectl.schemas.options import DEFAULTS, JobOptions
from placectl.schemas.result import JobResult
from placectl.search.job import JobSpec, spec_from_options
from placectl.search.loop import LearnConfig
from placectl.search.problem import Switches

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "placectl" / "examples"


def commands() -> dict:
    """Every leaf command of ``placectl``, by its full name ("demo generate")."""
    _register()
    found: dict = {}

    def walk(cmd, name: str) -> None:  # typer's own click: groups have commands
        if getattr(cmd, "commands", None):
            for sub_name, sub in cmd.commands.items():
                walk(sub, f"{name} {sub_name}".strip())
        else:
            found[name] = cmd

    walk(typer.main.get_command(app), "")
    return found


def options_of(cmd) -> dict:
    return {opt: p for p in cmd.params if p.param_type_name == "option" for opt in [*p.opts, *p.secondary_opts]}


def test_every_command_has_json() -> None:
    found = commands()
    assert {"learn", "submit", "export", "demo generate", "encode", "simulate", "up", "result"} <= set(found)
    assert [name for name, cmd in found.items() if "--json" not in options_of(cmd)] == []


@pytest.mark.parametrize("command", ["learn", "submit"])
def test_learn_and_submit_take_a_flag_per_option_with_its_default_and_help(command: str) -> None:
    opts = options_of(commands()[command])
    for name, info in JobOptions.model_fields.items():
        flag = flag_of(name, info).flag
        assert flag in opts, (command, name)
        assert (info.description or "") in opts[flag].help.replace("\\[", "["), (command, name)
        if isinstance(info.default, (bool, int, float, str)):
            assert opts[flag].default == info.default, (command, name)
    for flag in ("--jig-offset", "--split", "--smooth", "--rate", "--target-cost", "--no-known-target", "--keep-going"):
        assert flag in opts, (command, flag)
    assert set(FLAG_NAMES) <= set(JobOptions.model_fields)


def test_the_search_takes_its_defaults_from_job_options() -> None:
    assert spec_from_options(JobOptions()) == JobSpec()
    assert LearnConfig().optimizer == DEFAULTS.optimizer == "cma" and LearnConfig().max_rollouts == DEFAULTS.budget
    assert Switches().known_target and Switches().jig_frame and Switches().shaping == DEFAULTS.shaping
    options = JobOptions(format="rpy", length_unit="mm", rate_hz=50.0, columns=["x", "y"], target_cost=2.5)
    spec = spec_from_options(options, workers=3)
    assert spec.encode.read.format == "rpy" and spec.encode.read.length_unit == "mm" and spec.encode.read.rate_hz == 50
    assert spec.config.target_cost == 2.5 and spec.workers == 3


def test_flag_values_become_job_options_or_one_line_naming_the_flag() -> None:
    flags = {n: flag_of(n, i) for n, i in JobOptions.model_fields.items()}
    got = options_from_flags(
        JobOptions, flags, {"jig_offset_m": "0.01, 0, 0", "split_s": "1,2.5", "columns": "t, x,_", "budget": 7}
    )
    assert got == JobOptions(jig_offset_m=(0.01, 0, 0), split_s=[1.0, 2.5], columns=["t", "x", "_"], budget=7)
    for values, message in [
        ({"iterations": -1}, "--iterations must be between 0 and 100000; got -1"),
        ({"max_wall_s": 0.0}, "--max-wall-s must be more than 0 and at most 2592000"),
        ({"target_cost": -1.0}, "--target-cost must be at least 0"),
        ({"length_unit": "km"}, "--length-unit must be one of m, mm; got 'km'"),
        ({"jig_offset_m": "1,2"}, "--jig-offset expects 3 comma-separated numbers"),
    ]:
        with pytest.raises(OptionError) as err:
            options_from_flags(JobOptions, flags, values)
        assert message in str(err.value), (values, str(err.value))


def local_result() -> JobResult:
    from placectl.dmp.pipeline import encode_demo
    from placectl.schemas.convert_dmp import sequence_from_model
    from placectl.schemas.convert_result import job_result
    from placectl.schemas.encode import EncodeOptions
    from placectl.search.loop import LearnResult, Progress

    encoded = encode_demo((EXAMPLES / "demo_clean.csv").read_bytes(), EncodeOptions())
    seq = sequence_from_model(encoded.sequence)
    progress = Progress(
        iteration=0,
        rollouts=1,
        best_cost=2.5,
        current_cost=2.5,
        placed=True,
        first_placed_rollout=1,
        executed=1,
        sigma_norms={"weights": 0.1, "goals": 0.2},
    )
    result = LearnResult(
        best_theta=np.arange(3.0),
        best_cost=2.5,
        placed=True,
        iterations=0,
        rollouts=1,
        first_placed_rollout=1,
        stopped_because="placed",
        history=(progress,),
    )
    return job_result(
        initial=seq, learned=seq, result=result, placed=True, reason="", optimizer="cma", seed=3, demo_pose=None
    )


def test_learn_outs_files_read_back_as_the_document(tmp_path: Path) -> None:
    doc = local_result()
    assert write_result_files(tmp_path, doc) == ["result.json", "learned.json", "initial.json", "history.json"]
    assert "learned" not in json.loads((tmp_path / "result.json").read_text())
    back = read_result_file(tmp_path)
    assert back.summary == doc.summary and back.history == doc.history and back.best_theta == [0.0, 1.0, 2.0]
    assert back.learned.model_dump_json() == doc.learned.model_dump_json()
    assert json.loads(back.to_json()) == json.loads(doc.to_json())


def test_export_json_prints_what_it_wrote(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    write_result_files(tmp_path / "r", local_result())
    code = main(["export", "--result", str(tmp_path / "r"), "--format", "joints-csv", "-o", str(tmp_path / "j.csv")])
    assert code == 0 and capsys.readouterr().out == ""
    code = main(["export", "--result", str(tmp_path / "r"), "--format", "joints-csv", "--json"])
    out, err = capsys.readouterr()
    assert code == 3 and out == "" and "--json" in err
    code = main(["export", "--result", str(tmp_path / "r"), "--format", "json", "-o", str(tmp_path / "t"), "--json"])
    out, _ = capsys.readouterr()
    shown = json.loads(out)
    assert code == 0 and shown["job_id"] == "local" and shown["out"] == str(tmp_path / "t") and shown["seed"] == 3
    assert shown["samples"] == json.loads((tmp_path / "t").read_text())["n_samples"]


def test_the_result_documents_json_schema_is_checked_in() -> None:
    spec = importlib.util.spec_from_file_location("export_schemas", ROOT / "scripts" / "export_schemas.py")
    exporter = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(exporter)
    text = (ROOT / "schemas" / "json" / "files" / "job_result.json").read_text(encoding="utf-8")
    assert text == exporter.render(exporter.document_schema("job_result")), "run python scripts/export_schemas.py"
    assert exporter.out_of_date(ROOT / "schemas" / "json") == []
