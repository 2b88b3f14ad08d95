"""A robust job on a real stack (router, gateway, encoder, a sim worker, a learner, each a process): the
gateway refuses more worlds than PLACE_GATEWAY_MAX_WORLDS (``refused``, exit 7, one line); a robust job gives
the result of ``placectl learn`` with the same flags, validation included, and ``status`` and ``result``
report its robustness.

The rollouts of a robust job carry their worlds; until the rollout request has a ``worlds`` field (being
added with the learner's ``RemoteEvaluator(weights, goals, worlds)``), the learner simulates a robust job
itself (its fallback for what a request cannot carry, ``--unsupported local``, job_run.wire_gap): the
wrapping, the validation and the result document are the service's either way; ``evaluator`` says where
the rollouts ran."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest
from test_same_result import learn_and_submit, learning_stack, placectl

from placectl.errors import ExitCode
from placectl.schemas.rollout import RolloutRequest

pytestmark = pytest.mark.zenoh

DEMO = Path(__file__).resolve().parents[1] / "placectl" / "examples" / "demo_clean.csv"
WORKERS_TAKE_WORLDS = "worlds" in RolloutRequest.model_fields
FLAGS = [
    *("--seed", "3", "--worlds", "2", "--jig-tolerance", "1.5,0.5,0.2", "--risk", "cvar:0.5"),
    *("--budget", "22", "--keep-going", "--validation-worlds", "2", "--format", "ur"),
]
SAME = ("placed", "best_cost", "iterations", "rollouts", "first_placed_rollout", "stopped_because", "reason")


@pytest.fixture(scope="module")
def stack(zenoh_config_file: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[list[str]]:
    db = tmp_path_factory.mktemp("robust") / "jobs.sqlite3"
    with learning_stack(zenoh_config_file, db, "robust", gateway=("--max-worlds", "4")) as flags:
        yield flags


def test_more_worlds_than_the_gateway_allows_are_refused(stack: list[str]) -> None:
    proc = placectl("submit", str(DEMO), "--worlds", "5", *stack)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == ExitCode.REFUSED and len(lines) == 1, proc.stderr
    assert "worlds=5 refused" in lines[0] and "1 to 4 worlds (PLACE_GATEWAY_MAX_WORLDS)" in lines[0]


def test_a_robust_job_gives_the_local_result_and_reports_its_robustness(stack: list[str], tmp_path: Path) -> None:
    mine, theirs, job_id = learn_and_submit(DEMO, FLAGS, stack, tmp_path, "--out", str(tmp_path / "job"))
    assert {k: mine[k] for k in SAME} == {k: theirs["summary"][k] for k in SAME}
    assert mine["rollouts"] == 22 and mine["robustness"] == theirs["robustness"]
    assert mine["robustness"]["validation_worlds"] == 2 and len(mine["robustness"]["envelope"]) == 4
    assert json.loads((tmp_path / "local" / "result.json").read_text())["best_theta"] == theirs["best_theta"]
    assert theirs["summary"]["evaluator"] == ("remote" if WORKERS_TAKE_WORLDS else "local")
    assert (tmp_path / "job" / "robustness.png").stat().st_size > 1000
    assert (tmp_path / "local" / "robustness.png").stat().st_size > 1000

    status = placectl("status", job_id, "--json", *stack)
    assert status.returncode == 0 and json.loads(status.stdout)["robustness"] == mine["robustness"], status.stderr
    shown = placectl("status", job_id, *stack)
    assert "robustness: placed in training" in shown.stdout and "fresh worlds" in shown.stdout, shown.stdout
