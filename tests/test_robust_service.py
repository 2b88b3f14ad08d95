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
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from test_learner_service import common, learner, processes, wait_until
from zenoh_helpers import running_router, service_env

from placectl.clients import gateway as gw
from placectl.errors import ExitCode
from placectl.schemas.rollout import RolloutRequest
from placectl.transport.config import connect_session

pytestmark = pytest.mark.zenoh

DEMO = Path(__file__).resolve().parents[1] / "placectl" / "examples" / "demo_clean.csv"
WORKERS_TAKE_WORLDS = "worlds" in RolloutRequest.model_fields
FLAGS = [
    *("--seed", "3", "--worlds", "2", "--jig-tolerance", "1.5,0.5,0.2", "--risk", "cvar:0.5"),
    *("--budget", "22", "--keep-going", "--validation-worlds", "2", "--format", "ur"),
]
SAME = ("placed", "best_cost", "iterations", "rollouts", "first_placed_rollout", "stopped_because", "reason")


def placectl(*args: str, timeout: float = 240) -> subprocess.CompletedProcess:
    argv = [sys.executable, "-m", "placectl", *args]
    return subprocess.run(argv, capture_output=True, text=True, timeout=timeout, env=service_env({"MPLBACKEND": "Agg"}))


@pytest.fixture(scope="module")
def stack(zenoh_config_file: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[list[str]]:
    from placectl.clients.workers import live_workers

    db = tmp_path_factory.mktemp("robust") / "jobs.sqlite3"
    with running_router(zenoh_config_file) as endpoint:
        c = common(endpoint, zenoh_config_file)
        with processes(
            (["-m", "placectl.gateway.service", *c, "--db", str(db), "--max-worlds", "4"], "place-gateway serving"),
            (["-m", "placectl.encoder.service", *c], "place-encoder serving"),
            (["-m", "placectl.sim_worker.service", *c, "--worker-id", "robust-w1"], "place-sim-worker serving"),
            learner(endpoint, zenoh_config_file, "robust-learner"),
        ):
            s = connect_session([endpoint], config_path=zenoh_config_file)
            try:
                wait_until(lambda: gw.gateways_alive(s, timeout_s=1.0), "the gateway up")
                wait_until(lambda: live_workers(s, timeout_s=1.0) == ["robust-w1"], "the worker up")
            finally:
                s.close()
            yield c


def test_more_worlds_than_the_gateway_allows_are_refused(stack: list[str]) -> None:
    proc = placectl("submit", str(DEMO), "--worlds", "5", *stack)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == ExitCode.REFUSED and len(lines) == 1, proc.stderr
    assert "worlds=5 refused" in lines[0] and "1 to 4 worlds (PLACE_GATEWAY_MAX_WORLDS)" in lines[0]


def test_a_robust_job_gives_the_local_result_and_reports_its_robustness(stack: list[str], tmp_path: Path) -> None:
    local = placectl("learn", str(DEMO), *FLAGS, "--json", "--out", str(tmp_path / "local"))
    assert local.returncode in (0, 10), local.stderr
    submitted = placectl("submit", str(DEMO), *FLAGS, "--wait", "--json", "--timeout", "200", *stack)
    assert submitted.returncode == local.returncode, submitted.stderr
    job_id = json.loads(submitted.stdout)["job_id"]
    fetched = placectl("result", job_id, "--json", "--out", str(tmp_path / "job"), *stack)
    assert fetched.returncode == 0, fetched.stderr

    mine, theirs = json.loads(local.stdout), json.loads(fetched.stdout)["result"]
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
